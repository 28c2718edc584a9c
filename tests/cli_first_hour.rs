//! What a new user trips on in the first hour (issue 20): each test pins one rough edge of the command
//! line, run as the user runs it, through the binary.

mod common;

use common::{balltrack, s, sample};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;

#[cfg(not(feature = "v4l2"))]
#[test]
fn record_and_probe_in_a_desktop_build_say_they_need_the_board_feature() {
    for args in [
        &["record", "--device", "/dev/video0", "--out", "/tmp/x"][..],
        &["probe"][..],
    ] {
        let (code, _, err) = balltrack(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(!err.contains("unrecognized subcommand"), "{args:?}: {err}");
        assert!(err.contains("--features board"), "{args:?}: {err}");
    }
    let (_, help, _) = balltrack(&["--help"]);
    assert!(help.contains("record") && help.contains("probe"), "{help}");
}

/// `record` into an existing recording is refused before the camera is opened, with the remedy.
#[cfg(feature = "v4l2")]
#[test]
fn record_into_an_existing_recording_says_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    std::fs::create_dir(&rec).unwrap();
    std::fs::write(rec.join("recording.json"), "{}").unwrap();
    let (code, _, err) = balltrack(&[
        "record",
        "--device",
        "/dev/no-such-camera",
        "--format",
        "yuyv",
        "--size",
        "640x480",
        "--fps",
        "30",
        "--out",
        s(&rec),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("already holds a recording") && err.contains("remove it"),
        "{err}"
    );
}

#[test]
fn convert_and_sync_neither_list_nor_accept_tracker_options() {
    let dir = tempfile::tempdir().unwrap();
    for sub in ["convert", "sync"] {
        let (code, help, _) = balltrack(&[sub, "--help"]);
        assert_eq!(code, 0);
        for opt in [
            "--model",
            "--lut",
            "--stills",
            "--verifier",
            "--no-light-correction",
        ] {
            assert!(!help.contains(opt), "{sub} --help lists {opt}: {help}");
        }
        assert!(help.contains("recording director"), "{help}");
    }
    let out = dir.path().join("rec");
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&sample()),
        "--out",
        s(&out),
        "--max-frames",
        "2",
        "--model",
        "/no/such/model.json",
    ]);
    assert_ne!(code, 0, "a nonexistent --model was taken silently");
    assert!(err.contains("--model"), "{err}");
    assert!(
        !out.exists(),
        "nothing is written when the options are refused"
    );
    let (code, _, err) = balltrack(&[
        "sync",
        "--input",
        s(&sample()),
        "--model",
        "/no/such/model.json",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("--model"), "{err}");
}

#[test]
fn input_help_names_recording_directories() {
    for sub in ["track", "eval", "bench"] {
        let (_, help, _) = balltrack(&[sub, "--help"]);
        assert!(help.contains("A recording directory"), "{sub}: {help}");
    }
}

#[test]
fn lut_build_speaks_in_the_names_it_takes() {
    let (code, help, _) = balltrack(&["lut", "build", "--help"]);
    assert_eq!(code, 0);
    assert!(!help.contains("--rgb"), "no such flag: {help}");
    let dir = tempfile::tempdir().unwrap();
    let lut = dir.path().join("t.lut");
    let (code, out, err) = balltrack(&["lut", "build", "--space", "ycbcr-full", "--out", s(&lut)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("(ycbcr-full)") && !out.contains("YCbCr"),
        "{out}"
    );
    let (code, out, err) = balltrack(&["lut", "check", "--lut", s(&lut)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("(ycbcr-full)") && !out.contains("YCbCr"),
        "{out}"
    );
}

/// True when some ": "-separated part of the message is followed by the same text again.
fn repeats_itself(msg: &str) -> bool {
    let parts: Vec<&str> = msg.trim().split(": ").collect();
    parts.windows(2).any(|w| w[0] == w[1])
}

#[test]
fn errors_say_things_once_and_an_existing_recording_says_what_to_do() {
    let (code, _, err) = balltrack(&["track", "--input", "/no/such/place"]);
    assert_eq!(code, 2);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(!repeats_itself(&err), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let convert = || {
        balltrack(&[
            "convert",
            "--input",
            s(&sample()),
            "--out",
            s(&rec),
            "--max-frames",
            "2",
        ])
    };
    let (code, _, err) = convert();
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = convert();
    assert_eq!(code, 2);
    assert!(!repeats_itself(&err), "{err}");
    assert!(
        err.contains("already holds a recording") && err.contains("remove it"),
        "{err}"
    );
}

#[test]
fn gimbal_set_beyond_the_limits_says_it_was_clamped() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("sys");
    let (code, out, err) = balltrack(&[
        "gimbal",
        "--pwm-root",
        s(&root),
        "--make-fake-tree",
        "set",
        "--pan",
        "200",
        "--tilt",
        "-10",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["pan_deg"].as_f64(), Some(45.0), "{out}");
    assert!(
        err.contains("--pan 200") && err.contains("clamped to +45"),
        "{err}"
    );
    assert!(!err.contains("--tilt"), "tilt was within the limits: {err}");
}

#[test]
fn a_fake_pwm_tree_at_a_relative_path_works() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &[
            "gimbal",
            "--pwm-root",
            "fakesys",
            "--make-fake-tree",
            "center",
        ],
    )
    .current_dir(dir.path())
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let duty = dir
        .path()
        .join("fakesys/class/pwm/pwmchip4/pwm-4:0/duty_cycle");
    assert_eq!(std::fs::read_to_string(&duty).unwrap().trim(), "1500000");
}

#[test]
fn laser_sim_single_ms_is_the_time_a_shot_takes() {
    let mut sim = common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &["laser-sim", "--single-ms", "300", "--seconds", "20"],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    let mut path = String::new();
    BufReader::new(sim.stdout.take().unwrap())
        .read_line(&mut path)
        .unwrap();
    let (code, out, err) = balltrack(&["laser", "--port", path.trim(), "measure", "--count", "4"]);
    let _ = sim.kill();
    let _ = sim.wait();
    assert_eq!(code, 0, "{err}");
    // The driver stamps each reading when its packet completes, and fires the next shot at once.
    let t: Vec<f64> = out
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["t_us"]
                .as_f64()
                .unwrap()
        })
        .collect();
    assert_eq!(t.len(), 4, "{out}");
    for gap in t.windows(2).map(|w| (w[1] - w[0]) / 1e6) {
        // 0.3 s give or take the driver's polling; it was 0.6 s (twice the setting).
        assert!((0.25..0.45).contains(&gap), "a shot took {gap:.3} s: {out}");
    }
}

/// A run's frames.csv: 20 frames of 720x480 footage, the ball moving right to x = 700; two laser
/// readings, each shown by ten frames as the latest (its age growing).
fn write_run(dir: &Path) -> std::path::PathBuf {
    let mut csv = String::from(
        "frame,t_us,mono_us,x,y,r,pan_deg,tilt_deg,on_target,distance_mm,distance_age_ms,ball_mount_x_m,ball_mount_z_m,pixhawk_us\n",
    );
    for k in 0..20u64 {
        let (mm, age) = if k < 10 {
            (4321, k * 33)
        } else {
            (4400, (k - 10) * 33)
        };
        csv += &format!(
            "{k},{},{},{},240,12,0,0,1,{mm},{age},,,\n",
            k * 33_333,
            5_000_000 + k * 33_333,
            300 + k * 20
        );
    }
    let track = dir.join("frames.csv");
    std::fs::write(&track, csv).unwrap();
    track
}

#[test]
fn plot_counts_laser_readings_not_frames_and_fits_the_footage() {
    let dir = tempfile::tempdir().unwrap();
    let track = write_run(dir.path());
    let svg = dir.path().join("f.svg");
    let plot = || balltrack(&["plot", "--track", s(&track), "--out", s(&svg)]);

    // Without laser.csv, the readings are told apart by their age in frames.csv.
    let (code, out, err) = plot();
    assert_eq!(code, 0, "{err}");
    assert!(out.contains(" 2 laser readings"), "{out}");
    assert!(
        out.contains("in 720x480"),
        "the ball reaches x = 700: {out}"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("(2 readings)"), "the panel's caption");

    // With laser.csv beside it, its readings (a timeout is not a distance).
    std::fs::write(
        dir.path().join("laser.csv"),
        "t_us,kind,distance_mm,index,pixhawk_us\n5000000,distance,4321,,\n5300000,timeout,,,\n5333000,distance,4400,,\n5700000,distance,4410,,\n",
    )
    .unwrap();
    let (code, out, err) = plot();
    assert_eq!(code, 0, "{err}");
    assert!(out.contains(" 3 laser readings"), "{out}");
}

#[test]
fn track_exits_2_when_every_frame_was_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    std::fs::write(frames.join("a.jpg"), b"not an image at all").unwrap();
    std::fs::write(frames.join("b.jpg"), b"").unwrap();
    let csv = dir.path().join("t.csv");
    let (code, _, err) = balltrack(&["track", "--input", s(&frames), "--output", s(&csv)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no frame"), "{err}");
    // The rows are still written, each saying why.
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.matches(",skipped,").count(), 2, "{rows}");
    // One good frame among them is a success.
    std::fs::copy(sample().join("frame_0000.jpg"), frames.join("c.jpg")).unwrap();
    let (code, _, err) = balltrack(&["track", "--input", s(&frames), "--output", s(&csv)]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn locate_without_sync_fails_clearly_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let track = write_run(dir.path());
    let att = dir.path().join("att.csv");
    std::fs::write(
        &att,
        "time_us,roll_deg,pitch_deg,yaw_deg\n0,0,0,0\n10000000,0,0,10\n",
    )
    .unwrap();
    let out = dir.path().join("located.csv");
    let (code, _, err) = balltrack(&[
        "locate",
        "--track",
        s(&track),
        "--attitude",
        s(&att),
        "--out",
        s(&out),
    ]);
    assert_ne!(code, 0, "{err}");
    assert!(
        err.contains("Pixhawk time") && err.contains("[sync]"),
        "{err}"
    );
    assert!(!out.exists(), "no empty file left behind");

    // With Pixhawk time outside the attitude log: also a failure, also no file.
    let text = std::fs::read_to_string(&track).unwrap();
    let timed: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l}\n")
            } else {
                format!("{l}99000000\n")
            }
        })
        .collect();
    std::fs::write(&track, timed).unwrap();
    let (code, _, err) = balltrack(&[
        "locate",
        "--track",
        s(&track),
        "--attitude",
        s(&att),
        "--out",
        s(&out),
    ]);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("outside the attitude log"), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_garbage_png_is_called_not_an_image_not_a_jpeg() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("frame.png"), b"this is not a picture").unwrap();
    let (_, out, _) = balltrack(&["track", "--input", s(dir.path()), "--stills"]);
    assert!(out.contains("not an image"), "{out}");
    assert!(!out.contains("not a JPEG"), "{out}");
}

/// A `run` config on the bundled sample whose PWM tree is missing (so the start fails), logging to `logs`.
fn failing_run_config(dir: &Path, logs: &Path) -> std::path::PathBuf {
    let cfg = dir.join("balltrack.toml");
    let text = format!(
        "[camera]\ninput = \"{}\"\n\n[pwm]\nroot = \"{}\"\n\n[laser]\nmode = \"off\"\n\n[log]\ndir = \"{}\"\n",
        s(&sample()),
        s(&dir.join("no-such-sys")),
        s(logs)
    );
    std::fs::write(&cfg, text).unwrap();
    cfg
}

#[test]
fn a_run_that_fails_to_start_leaves_no_empty_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    // A log directory that was there before: it stays, with nothing new in it.
    let logs = dir.path().join("logs");
    std::fs::create_dir(&logs).unwrap();
    let cfg = failing_run_config(dir.path(), &logs);
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_ne!(code, 0, "a missing PWM tree must fail the start: {err}");
    let left: Vec<_> = std::fs::read_dir(&logs)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.file_name())).collect())
        .unwrap_or_default();
    assert!(
        logs.is_dir() && left.is_empty(),
        "left behind: {left:?} ({err})"
    );
    // A log directory the start had to make (two levels here): gone again.
    let made = dir.path().join("var/log/balltrack");
    let cfg = failing_run_config(dir.path(), &made);
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_ne!(code, 0, "{err}");
    assert!(
        !dir.path().join("var").exists(),
        "the start made {} and left it behind ({err})",
        made.display()
    );
}

#[test]
fn a_pseudo_terminal_that_does_not_open_gets_no_config_pin_hint() {
    // A pty number that is not there (the simulator that held it stopped, say).
    let (code, _, err) = balltrack(&["laser", "--port", "/dev/pts/98765", "measure"]);
    assert_ne!(code, 0);
    assert!(err.contains("/dev/pts/98765"), "{err}");
    assert!(
        !err.contains("config-pin"),
        "a pty is not a UART pin: {err}"
    );
    assert!(err.contains("laser-sim"), "{err}");
    // The board's UART keeps its hint.
    let (code, _, err) = balltrack(&["laser", "--port", "/dev/ttyS98", "measure"]);
    assert_ne!(code, 0);
    assert!(err.contains("config-pin P9_24 uart"), "{err}");
}

#[test]
fn a_run_that_cannot_listen_on_its_live_port_leaves_no_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = balltrack(&[
        "gimbal",
        "--pwm-root",
        s(&dir.path().join("sys")),
        "--make-fake-tree",
        "center",
    ]);
    assert_eq!(code, 0, "{err}");
    // The port is taken, as by a first `run` still going.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let logs = dir.path().join("logs");
    let cfg = dir.path().join("live.toml");
    let text = format!(
        "[camera]\ninput = \"{}\"\n[pwm]\nroot = \"sys\"\n[laser]\nmode = \"off\"\n[log]\ndir = \"logs\"\n[view]\nenabled = true\nlisten = \"127.0.0.1:{port}\"\n",
        s(&sample())
    );
    std::fs::write(&cfg, text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("view.listen"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&logs)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.file_name())).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "left behind under logs/: {left:?} ({err})");
}

#[test]
fn a_garbage_line_in_a_recording_index_skips_one_frame_not_the_rest() {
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
    let ip = rec.join("index.csv");
    let mut lines: Vec<String> = std::fs::read_to_string(&ip)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    lines.insert(4, "#!garbage; not an index line".into()); // after the header and 3 frames
    std::fs::write(&ip, lines.join("\n") + "\n").unwrap();
    let csv = dir.path().join("t.csv");
    let (code, _, err) = balltrack(&["track", "--input", s(&rec), "--output", s(&csv)]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("cut short"), "{err}");
    assert!(
        err.contains("malformed index line") && err.contains("line 5"),
        "{err}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    let detected = rows
        .iter()
        .filter(|r| r.split(',').nth(3) == Some("1"))
        .count();
    let skipped = rows.iter().filter(|r| r.contains(",skipped,")).count();
    assert_eq!((detected, skipped), (41, 1), "{text}");
}

#[test]
fn mavlink_wants_a_port_number_and_says_tty_s4() {
    // `status --seconds 1` bounds today's retrying, so a missing refusal fails rather than hangs.
    let (code, _, err) = balltrack(&[
        "mavlink",
        "--port",
        "udp:localhost",
        "status",
        "--seconds",
        "1",
    ]);
    assert_eq!(code, 2, "a usage error: {err}");
    assert!(err.contains("udp:HOST:PORT"), "{err}");
    let (_, help, _) = balltrack(&["mavlink", "--help"]);
    assert!(
        help.contains("/dev/ttyS4") && !help.contains("ttyO4"),
        "{help}"
    );
    assert!(help.contains("udpin:"), "{help}");
}

#[test]
fn plot_takes_the_quick_starts_own_csv_and_says_where_its_size_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("sample.csv");
    let (code, _, err) = balltrack(&["track", "--input", s(&sample()), "--output", s(&csv)]);
    assert_eq!(code, 0, "{err}");
    let svg = dir.path().join("flight.svg");
    let (code, out, err) = balltrack(&["plot", "--track", s(&csv), "--out", s(&svg)]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(svg.is_file());
    assert!(
        out.contains("does not record the frame size") && out.contains("--size"),
        "{out}"
    );
    let (code, out, err) = balltrack(&[
        "plot",
        "--track",
        s(&csv),
        "--size",
        "720x480",
        "--out",
        s(&svg),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("in 720x480,"), "{out}");
}

#[test]
fn bad_sizes_and_counts_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&sample()),
        "--out",
        s(&out),
        "--size",
        "0x0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("1..=8192"), "{err}");
    // YUYV packs two pixels in four bytes: an odd width would be padded in secret.
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&sample()),
        "--out",
        s(&out),
        "--size",
        "641x480",
    ]);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("even"), "{err}");
    assert!(!out.join("recording.json").exists());
    let (code, _, err) = balltrack(&["bench", "--input", s(&sample()), "--repeat", "0"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn laser_sim_says_which_fault_it_injects_in_words() {
    let (code, _, err) = balltrack(&["laser-sim", "--seconds", "0.2"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("no fault injected") && !err.contains("None"),
        "{err}"
    );
    let (_, _, err) = balltrack(&["laser-sim", "--fault", "bad-checksum", "--seconds", "0.2"]);
    assert!(err.contains("injecting --fault bad-checksum"), "{err}");
}
