//! End-to-end tests of the `balltrack` binary.

mod common;
use common::{balltrack, s};

#[test]
fn track_writes_one_row_per_frame_with_the_documented_header() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let ov = dir.path().join("overlays");
    let (code, _, err) = balltrack(&[
        "track",
        "--input",
        s(&common::sample()),
        "--output",
        s(&csv),
        "--overlay",
        s(&ov),
    ]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "frame,source,t_us,detected,x,y,r,score,p_ball,state,raw_x,raw_y,raw_r,warm_cast,gain,error"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 41);
    assert!(rows[0].starts_with("0,frame_0000.jpg,0,1,"), "{}", rows[0]);
    assert!(
        rows[0].ends_with(",0.0,1.0,"),
        "daylight: no light correction: {}",
        rows[0]
    );
    assert!(
        rows[10].contains(",track,"),
        "frame 10 should be tracked: {}",
        rows[10]
    );
    assert_eq!(std::fs::read_dir(&ov).unwrap().count(), 41);
    // A user who ran the quick start is told where its outputs went.
    assert!(
        err.contains(&format!("the CSV is {}", csv.display())),
        "{err}"
    );
    assert!(
        err.contains(&format!("the overlays are in {}/", ov.display())),
        "{err}"
    );
}

#[test]
fn eval_scores_the_sample_as_json() {
    let t = common::sample().join("truth.json");
    let (code, out, err) = balltrack(&[
        "eval",
        "--input",
        s(&common::sample()),
        "--truth",
        s(&t),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["frames"], 5);
    assert_eq!(v["detection_rate"], 1.0);
    assert_eq!(v["false_rate"], 0.0);
}

#[test]
fn bad_frames_are_counted_skips_and_tracking_goes_on() {
    let bad = common::repo().join("tests/data/bad");
    let (code, out, err) = balltrack(&["track", "--input", s(&bad), "--stills"]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<&str> = out.lines().skip(1).collect();
    assert_eq!(rows.len(), 5);
    let skipped: Vec<&&str> = rows.iter().filter(|r| r.contains(",skipped,")).collect();
    assert_eq!(skipped.len(), 4, "{out}");
    assert!(
        rows.iter()
            .any(|r| r.contains("good.jpg") && r.contains(",1,")),
        "{out}"
    );
    assert!(
        out.contains("empty frame") && out.contains("not an image"),
        "{out}"
    );
    assert!(err.contains("4 skipped"), "{err}");
}

#[test]
fn an_mjpeg_stream_with_a_cut_last_frame_replays_up_to_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let stream = dir.path().join("cam.mjpeg");
    let mut bytes = Vec::new();
    for i in 0..3 {
        bytes.extend(std::fs::read(common::sample().join(format!("frame_000{i}.jpg"))).unwrap());
    }
    let last = std::fs::read(common::sample().join("frame_0003.jpg")).unwrap();
    bytes.extend_from_slice(&last[..last.len() / 2]);
    std::fs::write(&stream, bytes).unwrap();
    let (code, out, err) = balltrack(&["track", "--input", s(&stream)]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<&str> = out.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{out}");
    assert!(rows[..3].iter().all(|r| r.contains(",1,")), "{out}");
    assert!(rows[3].contains("truncated"), "{out}");
}

#[test]
fn inputs_that_cannot_be_used_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = balltrack(&["track", "--input", s(dir.path())]);
    assert_ne!(code, 0);
    assert!(err.contains("no frames"), "{err}");
    let (code, _, err) = balltrack(&["track", "--input", "/no/such/place"]);
    assert_ne!(code, 0);
    assert!(err.contains("/no/such/place"), "{err}");
    let model = dir.path().join("m.json");
    std::fs::write(
        &model,
        r#"{"kernel":"rbf","gamma":4,"support_vectors":[[0.1,0.2,0.3]],"intercept":1}"#,
    )
    .unwrap();
    let (code, _, err) = balltrack(&[
        "track",
        "--input",
        s(&common::sample()),
        "--model",
        s(&model),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("dual_coef"), "{err}");
    let (code, _, err) = balltrack(&[
        "eval",
        "--input",
        s(&common::sample()),
        "--truth",
        s(&model),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("truth file"), "{err}");
    for bad in ["0", "-3", "NaN", "big", "1001", "1e30"] {
        let arg = format!("--min-radius={bad}");
        let (code, _, err) = balltrack(&["track", "--input", s(&common::sample()), &arg]);
        assert_ne!(code, 0);
        assert!(err.contains("not a radius in pixels"), "{bad}: {err}");
    }
    for bad in ["-1", "NaN", "inf", "lots"] {
        let arg = format!("--acquire-budget={bad}");
        let (code, _, err) = balltrack(&["track", "--input", s(&common::sample()), &arg]);
        assert_ne!(code, 0);
        assert!(err.contains("not a budget"), "{bad}: {err}");
    }
    for bad in ["1,2,3", "1,2,0,5", "1,2,3,-5", "1,2,NaN,5", "a,b,c,d"] {
        let arg = format!("--cue={bad}");
        let (code, _, err) = balltrack(&["bench", "--input", s(&common::sample()), &arg]);
        assert_ne!(code, 0);
        assert!(
            err.contains("X,Y,R,SIGMA") || err.contains("invalid float"),
            "{bad}: {err}"
        );
    }
    // Stills are each searched whole: a budget would search only a band of each.
    let (code, _, err) = balltrack(&[
        "track",
        "--input",
        s(&common::sample()),
        "--stills",
        "--acquire-budget",
        "30",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("cannot be used with"), "{err}");
}

#[test]
fn bench_reports_every_stage_as_json() {
    let (code, out, err) = balltrack(&[
        "bench",
        "--input",
        s(&common::sample()),
        "--repeat",
        "1",
        "--max-frames",
        "5",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for stage in [
        "decode",
        "classify",
        "morphology",
        "blur",
        "hough",
        "refine",
        "filter",
        "total",
    ] {
        assert!(
            v["all"][stage]["median_us"].as_f64().unwrap() >= 0.0,
            "{stage}"
        );
    }
    assert!(v["all"]["decode"]["median_us"].as_f64().unwrap() > 0.0);
    assert!(v["states"]["track"]["frames"].as_u64().unwrap() >= 3);
}

#[test]
fn every_subcommand_has_help() {
    for (sub, flag) in [
        ("track", "--input"),
        ("eval", "--truth"),
        ("bench", "--repeat"),
        ("convert", "--out"),
        ("gimbal", "--pwm-root"),
        ("sim", "--json"),
        ("laser", "--port"),
        ("laser-sim", "--fault"),
        ("sync", "--led-roi"),
        ("run", "--config"),
    ] {
        let (code, out, _) = balltrack(&[sub, "--help"]);
        assert_eq!(code, 0);
        assert!(out.contains("Usage:") && out.contains(flag), "{sub}: {out}");
    }
}

#[test]
fn a_converted_mjpeg_recording_replays_with_region_decoding_and_keeps_its_timestamps() {
    let (_dir, rec, v) = common::convert_and_eval("mjpeg", &["--fps", "25"]);
    assert_eq!(v["detection_rate"], 1.0, "{v}");
    assert!(v["err_p90"].as_f64().unwrap() <= 4.0, "{v}");
    let (code, out, _) = balltrack(&["track", "--input", s(&rec)]);
    assert_eq!(code, 0);
    let mut rd = csv::Reader::from_reader(out.as_bytes());
    let t = rd
        .headers()
        .unwrap()
        .iter()
        .position(|c| c == "t_us")
        .unwrap();
    let row3 = rd.records().nth(3).unwrap().unwrap();
    assert_eq!(&row3[t], "120000", "t_us of frame 3 at 25 fps: {row3:?}");
}

/// `convert --restart-rows` is refused without libjpeg-turbo, and for YUYV (the board build's
/// conversion with restart markers is tested in scaled_acquire.rs).
#[test]
fn restart_markers_are_refused_for_yuyv_and_without_libjpeg_turbo() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    for format in ["mjpeg", "yuyv"] {
        let (code, _, err) = balltrack(&[
            "convert",
            "--input",
            s(&common::sample()),
            "--out",
            s(&out),
            "--format",
            format,
            "--restart-rows",
            "1",
        ]);
        if format == "mjpeg" && cfg!(feature = "turbojpeg") {
            assert_eq!(code, 0, "{err}");
        } else {
            assert_ne!(code, 0, "{format}: {err}");
        }
    }
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&common::sample()),
        "--out",
        s(&dir.path().join("rec2")),
        "--restart-rows",
        "1",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("--format mjpeg"), "{err}");
}

#[test]
fn a_yuyv_recording_tracks_like_the_jpeg_frames() {
    let (_dir, _rec, v) = common::convert_and_eval("yuyv", &[]);
    assert_eq!(v["detection_rate"], 1.0, "{v}");
    assert!(v["err_p50"].as_f64().unwrap() <= 1.5, "{v}");
}

#[test]
fn gimbal_commands_write_the_fake_sysfs_tree_and_a_missing_chip_is_explained() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("sys");
    let r = s(&root);
    let (code, out, err) = balltrack(&[
        "gimbal",
        "--pwm-root",
        r,
        "--make-fake-tree",
        "set",
        "--pan",
        "20",
        "--tilt",
        "-90",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["pan_deg"], 20.0);
    assert_eq!(v["tilt_deg"], -45.0, "clamped to the limit");
    let pan = root.join("devices/platform/ocp/48302000.epwmss/48302200.pwm/pwm/pwmchip4/pwm-4:0");
    let tilt = root.join("devices/platform/ocp/48300000.epwmss/48300200.pwm/pwm/pwmchip1/pwm-1:1");
    let read = |p: &std::path::Path| std::fs::read_to_string(p).unwrap().trim().to_string();
    assert_eq!(read(&pan.join("period")), "20000000");
    assert_eq!(read(&pan.join("duty_cycle")), "1722222");
    assert_eq!(read(&tilt.join("duty_cycle")), "1000000");
    assert_eq!(read(&pan.join("enable")), "1");
    // A second run starts where the first left the servos and parks them.
    let (code, _, err) = balltrack(&["gimbal", "--pwm-root", r, "park"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(read(&pan.join("duty_cycle")), "1500000");
    let (code, _, err) = balltrack(&[
        "gimbal",
        "--pwm-root",
        s(&dir.path().join("empty")),
        "center",
    ]);
    assert_ne!(code, 0);
    // Not /sys: the tree is missing, and config-pin would not help (issue 20).
    assert!(
        err.contains("not a sysfs tree") && !err.contains("config-pin"),
        "{err}"
    );
}

#[test]
fn the_gimbal_simulation_meets_its_figures() {
    let (code, out, err) = balltrack(&["sim", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(
        v["step_10deg"]["settling_s"].as_f64().unwrap() <= 0.5,
        "{out}"
    );
    assert!(
        v["step_10deg"]["overshoot"].as_f64().unwrap() <= 0.10,
        "{out}"
    );
    assert!(
        v["swing_30deg_s"]["on_target"].as_f64().unwrap() >= 0.95,
        "{out}"
    );
}

#[test]
fn laser_measure_reads_the_simulator_over_a_pseudo_terminal() {
    use gimbal::rangefinder::sim::{Fault, SimSettings, Simulator};
    use std::time::Duration;
    let settings = |fault| SimSettings {
        single_delay: Duration::from_millis(60),
        distances_mm: vec![1500, 2500, 3500],
        fault,
        ..Default::default()
    };
    let sim = Simulator::start(settings(Fault::None)).unwrap();
    let (code, out, err) = balltrack(&["laser", "--port", sim.path(), "measure", "--count", "3"]);
    assert_eq!(code, 0, "{err}");
    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mm: Vec<u64> = rows
        .iter()
        .map(|r| r["distance_mm"].as_u64().unwrap())
        .collect();
    assert_eq!(mm, vec![1500, 2500, 3500]);
    assert!(rows
        .windows(2)
        .all(|w| w[1]["t_us"].as_u64() > w[0]["t_us"].as_u64()));
    drop(sim);
    // Out of range every time: error objects and a non-zero exit.
    let sim = Simulator::start(settings(Fault::OutOfRange)).unwrap();
    let (code, out, _) = balltrack(&["laser", "--port", sim.path(), "measure", "--count", "2"]);
    assert_ne!(code, 0);
    assert_eq!(
        out.lines().filter(|l| l.contains("out_of_range")).count(),
        2,
        "{out}"
    );
    let (code, _, err) = balltrack(&["laser", "--port", "/dev/no-such-tty", "measure"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("/dev/no-such-tty") && err.contains("dialout"),
        "{err}"
    );
}

#[test]
fn sync_finds_the_pixhawk_led_in_a_start_up_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, on_us) = common::led_recording(dir.path());
    let (code, out, err) = balltrack(&["sync", "--input", s(&rec), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["led_frame"], 13, "{out}");
    let on = v["led_on_us"].as_f64().unwrap();
    assert!(
        (on - on_us).abs() <= 5_000.0,
        "LED on at {on} us, truth {on_us}"
    );
    assert!(
        (v["pixhawk_zero_us"].as_f64().unwrap() - on - 343_670.0).abs() < 2.0,
        "{out}"
    );
}

#[test]
fn device_files_as_model_config_or_table_are_refused_not_read_forever() {
    for args in [
        vec![
            "track",
            "--input",
            "tests/data/sunny_sample",
            "--model",
            "/dev/zero",
        ],
        vec![
            "track",
            "--input",
            "tests/data/sunny_sample",
            "--lut",
            "/dev/zero",
        ],
        vec!["config", "check", "/dev/zero"],
        vec!["run", "--config", "/dev/zero"],
    ] {
        let (code, _, err) = balltrack(&args);
        assert_ne!(code, 0, "{args:?}");
        assert!(err.contains("regular file"), "{args:?}: {err}");
    }
}
