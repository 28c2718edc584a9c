//! The README's desktop recipe, step by step as `scripts/desktop-run.sh` runs it: a start-up recording
//! with a Pixhawk LED (`led-startup`), `run` with fake servos, the laser simulator and the LED sync,
//! then `sync`, `locate` and `plot`.

mod common;

use common::{repo, s};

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
    let zero = sync["sync"]["pixhawk_zero_us"]
        .as_f64()
        .expect("run found the LED");
    let sigma = sync["sync"]["sigma_us"].as_f64().unwrap();
    assert!(
        (zero - zero_true).abs() <= (3.0 * sigma).max(2_000.0),
        "{sync} vs {zero_true}"
    );
    // The offline sync says the same.
    assert!(stdout.contains("Pixhawk log time zero at"), "{stdout}");
    let located = std::fs::read_to_string(run.join("located.csv")).unwrap();
    assert!(located.lines().count() > 5, "{located}");
    let svg = std::fs::read_to_string(run.join("flight.svg")).unwrap();
    assert!(svg.contains("<svg"), "flight.svg");
}
