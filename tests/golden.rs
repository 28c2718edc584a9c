//! Golden regressions: `balltrack track` on the bundled sample, on a frame with the ball painted out
//! and on a frame under tungsten-like light (corrected) writes exactly the CSV in `tests/golden/`.
//! A change that moves any of them must say so: rerun with `REGENERATE=1 cargo test --profile bench --test
//! golden` and commit the new files with the reason.
//!
//! The CSVs are made on x86_64; other machine kinds may round a float differently, so this runs there.
//! Every run pins the radius floor (`--min-radius 3.5`), which the pure-Rust and board builds default
//! differently (3.5 and 5 px), so both builds must write the same CSVs.
#![cfg(target_arch = "x86_64")]

mod common;

use std::path::PathBuf;

fn check(name: &str, args: &[&str]) {
    let args = [args, &["--min-radius", "3.5"]].concat();
    let (code, out, err) = common::balltrack(&args);
    assert_eq!(code, 0, "{name}: {err}");
    let path: PathBuf = common::repo()
        .join("tests/golden")
        .join(format!("{name}.csv"));
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &out).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (make it with REGENERATE=1)", path.display()));
    if out != want {
        let first = out
            .lines()
            .zip(want.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(out.lines().count().min(want.lines().count()));
        panic!(
            "{name}: the CSV differs from {} from line {}:\n  now:  {}\n  was:  {}\n(if the change is meant, rerun with REGENERATE=1 and say why in the commit)",
            path.display(),
            first + 1,
            out.lines().nth(first).unwrap_or("<none>"),
            want.lines().nth(first).unwrap_or("<none>"),
        );
    }
}

fn data(p: &str) -> String {
    common::repo()
        .join("tests/data")
        .join(p)
        .display()
        .to_string()
}

#[test]
fn the_bundled_sample_tracks_as_it_did() {
    check("sunny_sample", &["track", "--input", &data("sunny_sample")]);
    check(
        "sunny_sample_stills",
        &["track", "--input", &data("sunny_sample"), "--stills"],
    );
}

#[test]
fn a_frame_without_the_ball_reports_none_as_it_did() {
    check(
        "no_ball",
        &["track", "--input", &data("golden/no_ball.jpg"), "--stills"],
    );
}

#[test]
fn a_warm_lit_frame_is_corrected_and_found_as_it_was() {
    check(
        "warm",
        &["track", "--input", &data("golden/warm.jpg"), "--stills"],
    );
}
