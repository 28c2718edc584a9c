//! The configuration as a new user meets it (issue 20): where its paths point, what `config check`
//! says, what `run` says it is driving, and a recording cut short. Each test runs the binary.

mod common;

use common::{balltrack, s, sample};
use std::path::{Path, PathBuf};

/// A fake BeagleBone PWM tree at `dir/name`.
fn fake_tree(dir: &Path, name: &str) -> PathBuf {
    let root = dir.join(name);
    let (code, _, err) = balltrack(&[
        "gimbal",
        "--pwm-root",
        s(&root),
        "--make-fake-tree",
        "center",
    ]);
    assert_eq!(code, 0, "{err}");
    root
}

#[test]
fn relative_paths_written_in_a_config_are_relative_to_it_wherever_balltrack_runs() {
    let dir = tempfile::tempdir().unwrap();
    let conf_dir = dir.path().join("conf");
    std::fs::create_dir(&conf_dir).unwrap();
    fake_tree(&conf_dir, "sys");
    std::os::unix::fs::symlink(sample(), conf_dir.join("rec")).unwrap();
    let cfg = conf_dir.join("balltrack.toml");
    std::fs::write(
        &cfg,
        "[camera]\ninput = \"rec\"\n[pwm]\nroot = \"sys\"\nwatchdog_ms = 0\n[laser]\nport = \"\"\n[log]\ndir = \"logs\"\n",
    )
    .unwrap();
    // The tests run in the checkout, not in conf/: every path above is still found.
    let (code, out, _) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 0, "{out}");
    for key in ["camera.input", "pwm.root"] {
        let line = out.lines().find(|l| l.contains(key)).unwrap_or_default();
        assert!(
            line.contains(s(&conf_dir)) && line.ends_with(": exists"),
            "{out}"
        );
    }
    assert!(
        out.contains("log.dir") && out.contains("missing (created at start)"),
        "{out}"
    );

    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    assert!(conf_dir.join("logs/run-0001/frames.csv").is_file(), "{err}");
    // It says what is real and what is not, and the empty port means no laser.
    for said in [
        "camera: a replay of",
        "(41 frames, as fast as possible",
        "servos: PWM under",
        "not /sys",
        "laser: none (laser.port is empty)",
    ] {
        assert!(err.contains(said), "{said} not in {err}");
    }
}

#[test]
fn a_config_that_sets_no_input_says_so_instead_of_naming_a_path_never_written() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("empty.toml");
    std::fs::write(&cfg, "").unwrap();
    let (code, out, _) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("camera.input: not set"), "{out}");
    assert!(!out.contains("sunny_sample"), "{out}");
    // The defaults are listed as such.
    assert!(out.contains("pwm.root = /sys (default)"), "{out}");
}

#[test]
fn a_config_named_without_a_directory_resolves_against_the_working_directory_it_is_in() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.toml"), "[pwm]\nroot = \"sys\"\n").unwrap();
    let out = common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &["config", "check", "c.toml"],
    )
    .current_dir(dir.path())
    .output()
    .unwrap();
    let out = String::from_utf8_lossy(&out.stdout);
    let want = format!("pwm.root = {}: MISSING", s(&dir.path().join("sys")));
    assert!(out.contains(&want), "{out}");
}

#[test]
fn nonsensical_values_fail_config_check_naming_the_field_and_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    let text = format!(
        "[camera]\ninput = \"{}\"\nwidth = 0\nfps = 0\n[controller]\npan_limits_deg = [-90.0, 90.0]\n[mounting]\nrange_offset_mm = nan\n",
        s(&sample())
    );
    std::fs::write(&cfg, text).unwrap();
    let (code, out, _) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 1, "{out}");
    for key in [
        "camera.width = 0",
        "camera.fps = 0",
        "controller.pan_limits_deg",
        "mounting",
    ] {
        let line = out.lines().find(|l| l.contains(key));
        assert!(
            line.is_some_and(|l| l.starts_with(&format!("{}: ", cfg.display()))),
            "{key}: {out}"
        );
    }
}

#[test]
fn a_missing_model_is_reported_with_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("m.toml");
    std::fs::write(
        &cfg,
        format!(
            "model = \"nope.json\"\n[camera]\ninput = \"{}\"\n",
            s(&sample())
        ),
    )
    .unwrap();
    let (code, out, _) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 1, "{out}");
    let line = out
        .lines()
        .find(|l| l.contains(": model"))
        .unwrap_or_default();
    // Resolved against the file, and the OS error behind it.
    assert!(
        line.contains(s(&dir.path().join("nope.json"))) && line.contains("No such file"),
        "{out}"
    );
}

#[test]
fn a_custom_pwm_root_that_is_missing_gets_no_config_pin_hint() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(
        &cfg,
        format!(
            "[camera]\ninput = \"{}\"\n[pwm]\nroot = \"nosys\"\n[log]\ndir = \"logs\"\n",
            s(&sample())
        ),
    )
    .unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(s(&dir.path().join("nosys"))), "{err}");
    assert!(!err.contains("config-pin"), "{err}");
    assert!(err.contains("--make-fake-tree"), "{err}");
}

#[test]
fn a_recording_cut_short_is_warned_about_once_with_counts() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&sample()),
        "--out",
        s(&rec),
        "--format",
        "mjpeg",
    ]);
    assert_eq!(code, 0, "{err}");
    // Keep the payloads of the first 16 frames only (a copy that stopped early).
    let index = std::fs::read_to_string(rec.join("index.csv")).unwrap();
    let line = index.lines().nth(16).unwrap();
    let f: Vec<u64> = line.split(',').map(|v| v.parse().unwrap()).collect();
    let data = std::fs::OpenOptions::new()
        .write(true)
        .open(rec.join("frames.bin"))
        .unwrap();
    data.set_len(f[2] + f[3]).unwrap();
    let (code, _, err) = balltrack(&[
        "track",
        "--input",
        s(&rec),
        "--output",
        s(&dir.path().join("t.csv")),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(err.matches("warning").count(), 1, "{err}");
    assert!(err.contains("16 of the 41 frames"), "{err}");
    assert!(
        err.contains("16 frames") && err.contains("25 missing"),
        "{err}"
    );
    // eval too: its misses past frame 15 are the cut, not the tracker.
    let truth = sample().join("truth.json");
    let (code, _, err) = balltrack(&["eval", "--input", s(&rec), "--truth", s(&truth)]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(err.matches("cut short: 16 of the 41").count(), 1, "{err}");
}

/// The README's desktop recipe, as written: the laser fires with the gate off (the script's
/// default), and never with the shipped default, which a replay never satisfies.
#[cfg(not(target_arch = "arm"))]
#[test]
fn the_desktop_run_recipe_fires_the_laser_only_with_the_gate_off() {
    let dir = tempfile::tempdir().unwrap();
    for (gate, fired) in [("false", true), ("true", false)] {
        let work = dir.path().join(gate);
        let out = std::process::Command::new(common::repo().join("scripts/desktop-run.sh"))
            .arg(&work)
            .env("BALLTRACK", env!("CARGO_BIN_EXE_balltrack"))
            .env("GATE_ON_TARGET", gate)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert!(
            err.contains(&format!("laser.gate_on_target = {gate}")),
            "{err}"
        );
        let run = work.join("logs/run-0001");
        assert!(run.join("flight.svg").is_file(), "{err}");
        let laser = std::fs::read_to_string(run.join("laser.csv")).unwrap();
        assert_eq!(laser.contains(",distance,"), fired, "gate {gate}: {laser}");
    }
}

/// The pan command of the first frame with a detection, in a run of the sample with `extra` in
/// `[camera]`. The first command is the ball's angle through the lens alone (the estimator has no rate
/// yet); later ones are not, because a replay does not answer the servos.
fn first_pan_deg(dir: &Path, extra: &str) -> f64 {
    fake_tree(dir, "sys");
    let cfg = dir.join("balltrack.toml");
    let text = format!(
        "[camera]\ninput = \"{}\"\n{extra}\n[pwm]\nroot = \"sys\"\n[laser]\nmode = \"off\"\n[log]\ndir = \"logs\"\n",
        s(&sample())
    );
    std::fs::write(&cfg, text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    let mut rd = csv::Reader::from_path(dir.join("logs/run-0001/frames.csv")).unwrap();
    let col = rd
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "pan_deg")
        .unwrap();
    let det = rd
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "detected")
        .unwrap();
    let first = rd
        .records()
        .map(|r| r.unwrap())
        .find(|r| &r[det] == "1")
        .expect("a detection");
    first[col].parse().unwrap()
}

#[test]
fn the_configured_lens_is_the_one_run_points_with() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("c920"), dir.path().join("long"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let c920 = first_pan_deg(&a, "");
    // Twice the focal length: the same pixel offset is half the angle.
    let long = first_pan_deg(&b, "lens = { focal_px = [3056.0, 3048.0] }");
    assert!(c920.abs() > 1.0, "premise: the gimbal turned, {c920}");
    assert!(
        (long / c920 - 0.5).abs() < 0.15,
        "c920 {c920}, long lens {long}"
    );
}

#[test]
fn three_typos_are_reported_in_one_run_with_the_keys_each_section_takes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("typos.toml");
    let text = format!(
        "[camera]\ninput = \"{}\"\nwidht = 640\n[laser]\ngate_on_targte = true\n[veiw]\nenabled = true\n",
        s(&sample())
    );
    std::fs::write(&cfg, text).unwrap();
    let (code, out, err) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 1, "{out}{err}");
    let line = |key: &str| {
        out.lines()
            .find(|l| l.starts_with(&format!("{}: {key}: ", cfg.display())))
            .unwrap_or_else(|| panic!("no line for {key} in\n{out}{err}"))
            .to_string()
    };
    let w = line("camera.widht");
    assert!(
        w.contains("did you mean `width`?") && w.contains("[camera] takes: "),
        "{w}"
    );
    let g = line("laser.gate_on_targte");
    assert!(
        g.contains("`gate_on_target`") && g.contains("[laser] takes: "),
        "{g}"
    );
    assert!(
        g.contains("port") && g.contains("mode"),
        "the keys [laser] takes: {g}"
    );
    let l = line("veiw");
    assert!(
        l.contains("unknown section [veiw]") && l.contains("`view`"),
        "{l}"
    );
    // `run` refuses the same file with the same three, before anything starts.
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_ne!(code, 0);
    for key in ["camera.widht", "laser.gate_on_targte", "veiw"] {
        assert!(err.contains(key), "{key} missing from\n{err}");
    }
}

#[cfg(not(feature = "v4l2"))]
#[test]
fn config_check_judges_a_camera_device_against_this_build() {
    // The shipped config names the C920: a build without V4L2 cannot open it, so it is not "ok".
    let shipped = common::repo().join("firmware/balltrack.toml");
    let (code, out, err) = balltrack(&["config", "check", s(&shipped)]);
    assert_eq!(code, 1, "{out}{err}");
    let l = out
        .lines()
        .find(|l| l.contains(": camera.device = "))
        .unwrap_or_else(|| panic!("no camera.device problem in\n{out}"));
    assert!(
        l.contains("no V4L2") && l.contains("--features board"),
        "{l}"
    );
    assert!(!out.contains(": ok"), "{out}");
}

#[test]
fn a_missing_pwm_tree_off_the_board_gets_the_desktop_remedy() {
    if std::fs::read_to_string("/proc/device-tree/model").is_ok_and(|m| m.contains("BeagleBone")) {
        return; // on the board, /sys is the real tree and config-pin is the remedy
    }
    let (code, _, err) = balltrack(&["gimbal", "center"]);
    assert_ne!(code, 0, "{err}");
    assert!(
        !err.contains("config-pin"),
        "a desktop has no pins to mux: {err}"
    );
    assert!(err.contains("--make-fake-tree"), "{err}");
}
