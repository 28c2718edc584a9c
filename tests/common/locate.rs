//! What the `locate --attitude` log tests share: a run's track to locate, and running `locate`.

use std::path::Path;

/// A run's frames.csv: detections across the log's span (between its samples, on the laser or
/// not), one without Pixhawk time and one after the log.
pub fn write_track(path: &Path, first_ms: u64) {
    let mut w = csv::Writer::from_path(path).unwrap();
    w.write_record(balltrack::record::LOCATE_COLUMNS).unwrap();
    for i in 0..12u64 {
        let px_us = first_ms * 1000 + 5_000 + i * 611_111;
        let f = i as f64;
        w.serialize((
            i,
            300.0 + 3.5 * f,
            220.0 - 2.25 * f,
            1.5 * f - 6.0,
            f - 20.0,
            i % 2,
            25_000 + 100 * i,
            40,
            px_us,
        ))
        .unwrap();
    }
    w.write_record(["99", "320", "240", "0", "-10", "0", "", "", ""])
        .unwrap();
    let after = (first_ms + 60_000) * 1000;
    w.write_record([
        "100",
        "320",
        "240",
        "0",
        "-10",
        "0",
        "",
        "",
        &after.to_string(),
    ])
    .unwrap();
    w.flush().unwrap();
}

pub fn located(args: &[&str]) -> (Vec<csv::StringRecord>, String) {
    let (code, out, err) = super::balltrack(args);
    assert_eq!(code, 0, "{out}\n{err}");
    let out_path = args[args.iter().position(|a| *a == "--out").unwrap() + 1];
    let mut rd = csv::Reader::from_path(out_path).unwrap();
    (rd.records().map(Result::unwrap).collect(), err)
}

/// The largest difference between two `locate` outputs' numeric columns (m, or m² for the
/// covariance), after checking that their frame, time and range source agree row for row.
pub fn largest_difference(a: &[csv::StringRecord], b: &[csv::StringRecord]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (a, b) in a.iter().zip(b) {
        let head = |r: &csv::StringRecord| r.iter().take(3).map(str::to_string).collect::<Vec<_>>();
        assert_eq!(head(a), head(b), "frame, time and range source");
        for (x, y) in a.iter().zip(b.iter()).skip(3) {
            let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
            worst = worst.max((x - y).abs());
        }
    }
    worst
}
