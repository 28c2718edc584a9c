//! The README's desktop recipe, step by step as `scripts/desktop-run.sh` runs it: a start-up recording
//! with a Pixhawk LED (`led-startup`), `run` with fake servos, the laser simulator and the LED sync,
//! then `sync`, `locate` and `plot`.

mod common;

use common::{repo, s};

#[cfg_attr(
    target_arch = "arm",
    ignore = "the recipe is a bash script that runs the binary itself, which bash cannot exec under qemu-arm"
)]
#[test]
fn the_desktop_recipe_runs_from_recording_to_plot_and_finds_pixhawk_time() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("desktop-run");
    let out = common::command(
        "bash",
        &[s(&repo().join("scripts/desktop-run.sh")), s(&work)],
    )
    .env("BALLTRACK", env!("CARGO_BIN_EXE_balltrack"))
    .output()
    .expect("run the script");
    let err = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{err}");
    let truth: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(work.join("startup/led-truth.json")).unwrap(),
    )
    .unwrap();
    let zero_true = truth["pixhawk_zero_us"].as_f64().unwrap();
    let run = work.join("logs/run-0001");
    let sync: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("sync.json")).unwrap()).unwrap();
    let live_us = sync["sync"]["pixhawk_zero_us"]
        .as_f64()
        .expect("run found the LED");
    // The offline sync, on the recording's own timestamps, finds the truth.
    let line = stdout
        .lines()
        .find(|l| l.contains("Pixhawk log time zero at"))
        .unwrap_or_else(|| panic!("{stdout}"));
    let ms = |key: &str| -> f64 {
        let at = line.find(key).unwrap_or_else(|| panic!("{line}")) + key.len();
        let rest = line[at..].trim_start();
        let end = rest
            .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
            .unwrap();
        rest[..end].parse().unwrap()
    };
    let (zero_ms, sigma_ms) = (ms("Pixhawk log time zero at"), ms("(+-"));
    assert!(
        (zero_ms * 1e3 - zero_true).abs() <= (3.0 * sigma_ms * 1e3).max(2_000.0),
        "{line} vs {zero_true} us"
    );
    // The live sync in `run`, at wall-clock pace on a machine however loaded, is on the frames' own
    // timestamps too and sees every start-up frame whole: it says what the offline one says (to the
    // 0.1 ms the offline line prints), whichever frames the loop was late for afterwards.
    assert!(
        (live_us - zero_ms * 1e3).abs() <= 50.0,
        "live {sync} vs offline {line}"
    );
    // Every frame of the recording was either processed or dropped as late, and counted.
    let summary: serde_json::Value = err
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find_map(|v| v.get("summary").cloned())
        .unwrap_or_else(|| panic!("no summary: {err}"));
    let (done, late) = (summary["frames"].as_u64(), summary["late_dropped"].as_u64());
    assert_eq!(done.zip(late).map(|(d, l)| d + l), Some(41), "{summary}");
    let located = std::fs::read_to_string(run.join("located.csv")).unwrap();
    assert!(located.lines().count() > 5, "{located}");
    let svg = std::fs::read_to_string(run.join("flight.svg")).unwrap();
    assert!(svg.contains("<svg"), "flight.svg");
}
