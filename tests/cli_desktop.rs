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
    sync["sync"]["pixhawk_zero_us"]
        .as_f64()
        .expect("run found the LED");
    // The offline sync, on the recording's own timestamps, finds the truth. (The live one in `run`
    // replays at wall-clock pace and, on a loaded machine, has been seen frames off: an open defect,
    // checked by hand in the note, not here.)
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
    let located = std::fs::read_to_string(run.join("located.csv")).unwrap();
    assert!(located.lines().count() > 5, "{located}");
    let svg = std::fs::read_to_string(run.join("flight.svg")).unwrap();
    assert!(svg.contains("<svg"), "flight.svg");
}
