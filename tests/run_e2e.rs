//! End-to-end: `balltrack run` on the bundled recording with the fake sysfs PWM tree and the UT390B
//! simulator on a pseudo-terminal: the real drivers, with mocks only where the hardware would be.

mod common;
use common::{balltrack, s};
use gimbal::pwm::fake;
use gimbal::rangefinder::sim::{Fault, SimSettings, Simulator};
use std::path::Path;
use std::time::Duration;

fn config(dir: &Path, laser_port: &str, realtime: bool, loops: u32) -> std::path::PathBuf {
    let root = dir.join("sys");
    fake::beaglebone(&root, fake::Naming::Beagle).unwrap();
    let cfg = format!(
        "[camera]\ninput = \"{}\"\nrealtime = {realtime}\ndrop_late = false\nloops = {loops}\n\n[pwm]\nroot = \"{}\"\n\n[laser]\nport = \"{laser_port}\"\nmode = \"single\"\n# A replayed recording does not follow the gimbal, so the laser is not gated on target here.\ngate_on_target = false\nshot_timeout_ms = 500\n\n[log]\ndir = \"{}\"\nflush_ms = 200\n\n[sync]\nenabled = true\nled_roi = [0, 0, 16, 16]\n",
        s(&common::sample()),
        s(&root),
        s(&dir.join("logs"))
    );
    let p = dir.join("balltrack.toml");
    std::fs::write(&p, cfg).unwrap();
    p
}

fn duty(dir: &Path, pan: bool) -> u64 {
    let p = if pan {
        "sys/devices/platform/ocp/48302000.epwmss/48302200.pwm/pwm/pwmchip4/pwm-4:0/duty_cycle"
    } else {
        "sys/devices/platform/ocp/48300000.epwmss/48300200.pwm/pwm/pwmchip1/pwm-1:1/duty_cycle"
    };
    // The run may be between truncating the plain file and writing the number (sysfs has no
    // such moment): read again until it holds one.
    for _ in 0..100 {
        let text = std::fs::read_to_string(dir.join(p)).unwrap();
        if let Ok(v) = text.trim().parse() {
            return v;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("{p} never held a number")
}

/// Waits (at most a minute) until the file has more than `lines` lines.
fn wait_for_lines(p: &Path, lines: usize) {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_secs(60)
        && std::fs::read_to_string(p)
            .map(|t| t.lines().count())
            .unwrap_or(0)
            <= lines
    {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A UT390B simulator answering single shots after 30 ms.
fn laser_sim(fault: Fault) -> Simulator {
    Simulator::start(SimSettings {
        single_delay: Duration::from_millis(30),
        fault,
        ..Default::default()
    })
    .unwrap()
}

/// Starts `balltrack run --config cfg` in the background.
fn spawn_run(cfg: &Path, stderr: std::process::Stdio) -> std::process::Child {
    common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &["run", "--config", s(cfg)],
    )
    .stderr(stderr)
    .spawn()
    .unwrap()
}

/// The `summary` object a run prints last on stderr (`null` when there is none).
fn summary(stderr: &str) -> serde_json::Value {
    stderr
        .lines()
        .find(|l| l.contains("\"summary\""))
        .and_then(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|v| v["summary"].clone())
        .unwrap_or_default()
}

/// A log's rows, each a map from column name to cell: a test reads columns by name, so a column
/// added to a log moves nothing it reads.
type Row = std::collections::HashMap<String, String>;

fn rows(p: &Path) -> Vec<Row> {
    let mut rd = csv::Reader::from_path(p).unwrap();
    let header = rd.headers().unwrap().clone();
    rd.records().map(|r| named(&header, &r.unwrap())).collect()
}

/// Where column `name` is in `header`.
fn col_of(header: &csv::StringRecord, name: &str) -> usize {
    header
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn named(header: &csv::StringRecord, r: &csv::StringRecord) -> Row {
    header
        .iter()
        .map(String::from)
        .zip(r.iter().map(String::from))
        .collect()
}

#[test]
fn a_run_logs_every_frame_moves_the_servos_reads_the_laser_and_parks() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulator::start(SimSettings {
        single_delay: Duration::from_millis(30),
        distances_mm: vec![5000, 5100],
        ..Default::default()
    })
    .unwrap();
    let cfg = config(dir.path(), sim.path(), false, 1);
    let (code, _, err) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    // Replaying as fast as possible is quicker than the laser: slow it to about 60 fps so some shots land.
    let cfg_text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("realtime = false", "realtime = true");
    std::fs::write(&cfg, cfg_text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("\"parked\":true"), "{err}");
    // It said what it drives: a replay, a fake tree, the simulator's pty, and an ungated laser.
    for said in [
        "camera: a replay of",
        "servos: PWM under",
        "a pseudo-terminal",
        "laser gate: off",
    ] {
        assert!(err.contains(said), "{said} not in {err}");
    }
    let run = dir.path().join("logs/run-0001");
    let frames = rows(&run.join("frames.csv"));
    assert_eq!(frames.len(), 41, "a record per frame");
    let detected = frames.iter().filter(|r| r["detected"] == "1").count();
    assert!(detected >= 40, "{detected}");
    // The ball sits left of the aim point (x < cx) at the start: pan must have gone left, i.e. the pan
    // pulse shortened, within the first frames.
    let pan: Vec<f64> = frames
        .iter()
        .map(|r| r["pan_deg"].parse().unwrap())
        .collect();
    let x0: f64 = frames[0]["x"].parse().unwrap();
    assert!(x0 < 362.0, "premise: ball left of centre, x {x0}");
    assert!(pan[10] < -0.5, "pan followed the ball: {:?}", &pan[..12]);
    let laser = rows(&run.join("laser.csv"));
    let dist: Vec<&Row> = laser.iter().filter(|r| r["kind"] == "distance").collect();
    assert!(!dist.is_empty(), "distances logged: {laser:?}");
    assert!(
        dist.iter()
            .all(|r| r["distance_mm"] == "5000" || r["distance_mm"] == "5100"),
        "no invented distances"
    );
    assert!(dist
        .windows(2)
        .all(|w| w[1]["t_us"].parse::<u64>().unwrap() > w[0]["t_us"].parse::<u64>().unwrap()));
    // The start-up LED sync ran over the first frames (this recording has no LED: it says so).
    let sync = std::fs::read_to_string(run.join("sync.json")).unwrap();
    assert!(sync.contains("\"found\":false"), "{sync}");
    assert_eq!(duty(dir.path(), true), 1_500_000, "pan parked at the end");
    assert_eq!(duty(dir.path(), false), 1_500_000, "tilt parked at the end");
}

#[test]
fn sigterm_mid_run_parks_the_servos_and_keeps_the_logs_up_to_the_signal() {
    let dir = tempfile::tempdir().unwrap();
    let sim = laser_sim(Fault::None);
    let cfg = config(dir.path(), sim.path(), true, 0);
    let child = spawn_run(&cfg, std::process::Stdio::piped());
    let frames_csv = dir.path().join("logs/run-0001/frames.csv");
    // Wait until it has logged a while (the replay runs at 30 fps, forever).
    wait_for_lines(&frames_csv, 25);
    // The servos moved off centre before the signal.
    assert_ne!(duty(dir.path(), true), 1_500_000);
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("\"parked\":true"), "{err}");
    assert_eq!(duty(dir.path(), true), 1_500_000);
    let text = std::fs::read_to_string(&frames_csv).unwrap();
    assert!(text.ends_with('\n'), "the last record is complete");
    let n = rows(&frames_csv).len();
    // Every record on disk when the signal was sent (25 and the header) is still there.
    assert!(n >= 25, "{n} records");
    // Every record the run counted was written.
    let logged = summary(&err)["frames"].as_u64().unwrap_or(0);
    assert_eq!(n as u64, logged, "{err}");
}

#[test]
fn sigkill_leaves_logs_readable_up_to_the_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let sim = laser_sim(Fault::None);
    let cfg = config(dir.path(), sim.path(), true, 0);
    let mut child = spawn_run(&cfg, std::process::Stdio::null());
    let frames_csv = dir.path().join("logs/run-0001/frames.csv");
    wait_for_lines(&frames_csv, 39);
    // An arbitrary moment between flushes.
    std::thread::sleep(Duration::from_millis(137));
    child.kill().unwrap();
    let _ = child.wait();
    let (header, rows, _partial) =
        balltrack::telemetry::read_csv_log_with_headers(&frames_csv).unwrap();
    assert!(rows.len() >= 39, "{} records survived", rows.len());
    let frame = col_of(&header, "frame");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "record {i} has all its fields");
        assert_eq!(
            &r[frame],
            (i % 41).to_string().as_str(),
            "records in order, none lost before the cut"
        );
    }
}

#[test]
fn corrupt_and_truncated_frames_in_the_recording_are_skipped_and_counted() {
    use balltrack::recording::{Header, PayloadFormat, RecordingWriter};
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let mut w = RecordingWriter::create(
        &rec,
        &Header {
            version: 1,
            format: PayloadFormat::Mjpeg,
            width: 720,
            height: 480,
            fps: 30.0,
        },
    )
    .unwrap();
    for i in 0..20u64 {
        let mut p = std::fs::read(common::sample().join(format!("frame_{i:04}.jpg"))).unwrap();
        match i {
            5 => p.truncate(p.len() / 2), // cut off
            9 => p
                .iter_mut()
                .skip(700)
                .step_by(3)
                .take(3000)
                .for_each(|b| *b = 0x5A), // garbage inside
            13 => p = b"not a jpeg".to_vec(),
            _ => {}
        }
        w.append(i, i as i64 * 33_333, &p, Duration::from_millis(33))
            .unwrap();
    }
    drop(w);
    let sim = laser_sim(Fault::None);
    let cfg = config(dir.path(), sim.path(), false, 1);
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace(s(&common::sample()), s(&rec));
    std::fs::write(&cfg, text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    let v = summary(&err);
    let skipped = v["skipped"].as_u64().unwrap();
    let frames = v["frames"].as_u64().unwrap();
    assert!((2..=3).contains(&skipped), "{v}");
    assert_eq!(frames + skipped, 20, "{v}");
    assert_eq!(
        rows(&dir.path().join("logs/run-0001/frames.csv")).len() as u64,
        frames
    );
    assert!(err.contains("skipped"), "each skip is logged: {err}");
}

#[test]
fn a_noisy_or_silent_laser_never_stalls_the_vision_loop() {
    for (fault, kind) in [(Fault::Garbage, "distance"), (Fault::Silent, "timeout")] {
        let dir = tempfile::tempdir().unwrap();
        let sim = laser_sim(fault);
        let cfg = config(dir.path(), sim.path(), true, 1);
        let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
        assert_eq!(code, 0, "{fault:?}: {err}");
        let run = dir.path().join("logs/run-0001");
        assert_eq!(rows(&run.join("frames.csv")).len(), 41, "{fault:?}");
        let laser = rows(&run.join("laser.csv"));
        assert!(
            laser.iter().any(|r| r["kind"] == kind),
            "{fault:?}: {laser:?}"
        );
        assert!(
            laser
                .iter()
                .filter(|r| r["kind"] == "distance")
                .all(|r| r["distance_mm"] == "4321"),
            "{fault:?}: nothing invented"
        );
    }
}

#[test]
fn pwm_files_that_become_unwritable_are_counted_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let sim = laser_sim(Fault::None);
    let cfg = config(dir.path(), sim.path(), true, 1);
    let child = spawn_run(&cfg, std::process::Stdio::piped());
    let frames_csv = dir.path().join("logs/run-0001/frames.csv");
    wait_for_lines(&frames_csv, 11);
    // The pan channel's duty file turns into something that cannot be written (as an overlay unload
    // or a driver fault would leave it).
    let duty = dir.path().join(
        "sys/devices/platform/ocp/48302000.epwmss/48302200.pwm/pwm/pwmchip4/pwm-4:0/duty_cycle",
    );
    std::fs::remove_file(&duty).unwrap();
    std::fs::create_dir(&duty).unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let v = summary(&err);
    assert_eq!(v["frames"], 41, "every frame still processed: {err}");
    assert!(v["pwm_errors"].as_u64().unwrap_or(0) > 0, "{v}");
    assert_eq!(v["parked"], false, "{v}");
    assert_eq!(
        out.status.code(),
        Some(3),
        "a failed park is the exit status"
    );
    assert_eq!(rows(&frames_csv).len(), 41);
}

#[test]
fn a_camera_that_is_not_there_is_a_clear_error_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulator::start(SimSettings::default()).unwrap();
    let cfg = config(dir.path(), sim.path(), false, 1);
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("[camera]\n", "[camera]\ndevice = \"/dev/video-not-here\"\n");
    std::fs::write(&cfg, text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_ne!(code, 0);
    assert!(err.contains("/dev/video-not-here"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join(
            "sys/devices/platform/ocp/48302000.epwmss/48302200.pwm/pwm/pwmchip4/pwm-4:0/enable"
        ))
        .unwrap()
        .trim(),
        "0",
        "the servos were never started"
    );
}

/// Sends SIGTERM to a child.
fn sigterm(child: &std::process::Child) {
    unsafe extern "C" {
        fn kill(pid: i32, sig: i32) -> i32;
    }
    // SAFETY: sending a signal to our own child.
    assert_eq!(unsafe { kill(child.id() as i32, 15) }, 0);
}

/// A config whose camera is the fake camera device: the bundled sample as an MJPEG recording named
/// as `camera.device`, played through the capture path. `pwm_extra` is added to `[pwm]`.
fn camera_device_config(
    dir: &Path,
    laser_port: &str,
    pwm_extra: &str,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let rec = dir.join("camera");
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&common::sample()),
        "--out",
        s(&rec),
        "--format",
        "mjpeg",
    ]);
    assert_eq!(code, 0, "{err}");
    let cfg = config(dir, laser_port, false, 0);
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace(
            "[camera]\n",
            &format!("[camera]\ndevice = \"{}\"\n", s(&rec)),
        )
        .replace("[pwm]\n", &format!("[pwm]\n{pwm_extra}"));
    std::fs::write(&cfg, text).unwrap();
    (cfg, rec)
}

#[test]
fn a_camera_that_vanishes_for_two_seconds_is_reopened_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let sim = laser_sim(Fault::None);
    let (cfg, rec) = camera_device_config(dir.path(), sim.path(), "");
    let child = spawn_run(&cfg, std::process::Stdio::piped());
    let frames_csv = dir.path().join("logs/run-0001/frames.csv");
    wait_for_lines(&frames_csv, 30);
    // Unplug: the device disappears for two seconds, then comes back.
    let away = dir.path().join("camera.unplugged");
    std::fs::rename(&rec, &away).unwrap();
    let before = rows(&frames_csv).len();
    std::thread::sleep(Duration::from_secs(2));
    std::fs::rename(&away, &rec).unwrap();
    wait_for_lines(&frames_csv, before + 60);
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let sum = summary(&err);
    let cam = &sum["camera"];
    assert!(cam["disconnects"].as_u64() >= Some(1), "{err}");
    assert!(cam["reopens"].as_u64() >= Some(1), "{err}");
    assert!(
        sum["skipped"].as_u64() >= Some(5),
        "camera-away calls are counted: {err}"
    );
    assert!(err.contains("camera away, reconnecting"), "{err}");
    // Every record before, during and after is in the log, in order; the gap is the unplugged time.
    let r = rows(&frames_csv);
    assert_eq!(r.len() as u64, sum["frames"].as_u64().unwrap(), "{err}");
    // wait_for_lines counts the header: it returns with at least before + 60 records, and a SIGTERM
    // may land before the next one (seen on a loaded machine).
    assert!(
        r.len() >= before + 60,
        "{} records, {before} before",
        r.len()
    );
    let mono: Vec<u64> = r.iter().map(|x| x["mono_us"].parse().unwrap()).collect();
    let gap = mono.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(
        (1_500_000..4_000_000).contains(&gap),
        "the longest gap between frames is the unplugged time: {gap} µs"
    );
    // Tracking resumed after the camera came back.
    let detected_after = r[r.len() - 30..]
        .iter()
        .filter(|x| x["detected"] == "1")
        .count();
    assert!(
        detected_after > 20,
        "{detected_after} of the last 30 frames detected"
    );
    assert!(err.contains("\"parked\":true"), "{err}");
}

#[test]
fn a_full_log_disk_is_counted_the_log_so_far_stays_readable_and_logging_resumes() {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let sim = laser_sim(Fault::None);
    let cfg = config(dir.path(), sim.path(), true, 0);
    // The disk "fills" at 16 kB per file: RLIMIT_FSIZE makes writes past it fail (EFBIG), through the
    // same error path as ENOSPC.
    const LIMIT: u64 = 16_000;
    let mut cmd = common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &["run", "--config", s(&cfg)],
    );
    cmd.stderr(std::process::Stdio::piped());
    // SAFETY: only async-signal-safe setrlimit between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: LIMIT as libc::rlim_t,
                rlim_max: LIMIT as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let child = cmd.spawn().unwrap();
    let logs = dir.path().join("logs/run-0001");
    let resumed = logs.join("frames.2.csv");
    let t0 = std::time::Instant::now();
    while !resumed.exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        resumed.exists(),
        "logging resumed in new files after the disk filled"
    );
    std::thread::sleep(Duration::from_millis(300));
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("\"parked\":true"), "{err}");
    let sum = summary(&err);
    let errors = sum["log_errors"].as_u64().unwrap();
    assert!(errors >= 30, "refused records are counted: {err}");
    // Each file: at most the limit, every record whole and in order (a cut last line is dropped).
    let mut total = 0u64;
    let mut last_frame = None;
    for name in ["frames.csv", "frames.1.csv", "frames.2.csv"] {
        let p = logs.join(name);
        assert!(std::fs::metadata(&p).unwrap().len() <= LIMIT);
        let (header, rows, _partial) = balltrack::telemetry::read_csv_log_with_headers(&p).unwrap();
        let least = if name == "frames.2.csv" { 1 } else { 20 };
        assert!(rows.len() >= least, "{name}: {} records", rows.len());
        let mono = col_of(&header, "mono_us");
        let t = |r: &csv::StringRecord| r[mono].parse::<u64>().unwrap();
        for w in rows.windows(2) {
            assert!(t(&w[1]) > t(&w[0]), "{name}: records in time order");
        }
        for r in &rows {
            assert_eq!(r.len(), header.len(), "{name}: whole records");
        }
        if let Some(prev) = last_frame {
            assert!(
                t(&rows[0]) > prev,
                "{name} continues after the previous file"
            );
        }
        last_frame = rows.last().map(t);
        total += rows.len() as u64;
    }
    let frames = sum["frames"].as_u64().unwrap();
    assert!(
        total < frames,
        "some records were refused while the disk was full"
    );
    assert!(
        total + errors + 2 >= frames,
        "every frame is either in the log or counted as lost: {total} + {errors} vs {frames}"
    );
}

#[test]
fn a_stuck_camera_driver_trips_the_watchdog_which_parks_the_servos() {
    let dir = tempfile::tempdir().unwrap();
    let sim = laser_sim(Fault::None);
    let (cfg, rec) = camera_device_config(dir.path(), sim.path(), "watchdog_ms = 400\n");
    let mut child = spawn_run(&cfg, std::process::Stdio::piped());
    let frames_csv = dir.path().join("logs/run-0001/frames.csv");
    wait_for_lines(&frames_csv, 30);
    assert_ne!(
        duty(dir.path(), true),
        1_500_000,
        "tracking moved the pan servo"
    );
    // The driver wedges: dequeues hang past their timeout.
    std::fs::write(rec.join("STALL"), b"").unwrap();
    let t0 = std::time::Instant::now();
    while duty(dir.path(), true) != 1_500_000 && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let parked_after = t0.elapsed();
    if duty(dir.path(), true) != 1_500_000 {
        child.kill().unwrap();
        let out = child.wait_with_output().unwrap();
        panic!("not parked: {}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(duty(dir.path(), false), 1_500_000, "tilt parked too");
    assert!(parked_after < Duration::from_secs(3), "{parked_after:?}");
    // It comes back: the loop takes over and tracks again.
    std::fs::remove_file(rec.join("STALL")).unwrap();
    let n = rows(&frames_csv).len();
    wait_for_lines(&frames_csv, n + 40);
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("watchdog: no progress for"), "{err}");
    assert!(err.contains("in stage capture"), "{err}");
    assert!(err.contains("running again"), "{err}");
    assert!(summary(&err)["watchdog_trips"].as_u64() >= Some(1), "{err}");
    let r = rows(&frames_csv);
    let moved_again = r[n..].iter().any(|x| x["detected"] == "1");
    assert!(moved_again, "tracking resumed after the stall");
}

#[test]
fn records_before_the_led_sync_are_re_stamped_with_pixhawk_time_and_none_is_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, on_us) = common::led_recording(dir.path());
    let sim = laser_sim(Fault::None);
    let cfg = config(dir.path(), sim.path(), true, 1);
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace(s(&common::sample()), s(&rec))
        .replace(
            "led_roi = [0, 0, 16, 16]",
            "led_roi = [96, 396, 16, 16]\nframes = 30",
        )
        .replace("[log]\n", "[log]\njson_lines = true\n");
    std::fs::write(&cfg, text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("re-stamped with Pixhawk time"), "{err}");
    let logs = dir.path().join("logs/run-0001");
    let sync: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(logs.join("sync.json")).unwrap()).unwrap();
    let zero = sync["sync"]["pixhawk_zero_us"]
        .as_f64()
        .expect("sync found");
    assert!((zero - on_us - 343_670.0).abs() < 5_000.0, "{sync}");
    let frames = rows(&logs.join("frames.csv"));
    assert_eq!(frames.len(), 30, "every frame logged once");
    for r in &frames {
        let t: f64 = r["t_us"].parse().unwrap();
        let px: i64 = r["pixhawk_us"]
            .parse()
            .unwrap_or_else(|_| panic!("no Pixhawk time in {r:?}"));
        // sync.json rounds the zero to the µs.
        assert!((px - (t - zero).round() as i64).abs() <= 1, "{r:?}");
    }
    // Detected frames carry the ball in the camera and body frames with its covariance.
    for r in frames.iter().filter(|r| r["detected"] == "1") {
        let source = &r["range_source"];
        assert!(source == "laser" || source == "baseline", "{r:?}");
        let v = |c: &str| -> f64 { r[c].parse().unwrap() };
        let norm = |a: &str, b: &str, c: &str| (v(a).powi(2) + v(b).powi(2) + v(c).powi(2)).sqrt();
        let cam = norm("cam_x_m", "cam_y_m", "cam_z_m");
        let body = norm("body_x_m", "body_y_m", "body_z_m");
        assert!((cam - body).abs() < 1e-6 && cam > 0.5, "{r:?}");
        assert!(
            v("body_cov_xx") >= 0.0 && v("body_cov_yy") >= 0.0 && v("body_cov_zz") >= 0.0,
            "variances: {r:?}"
        );
    }
    // The same records as JSON lines, re-stamped alike.
    let jsonl = std::fs::read_to_string(logs.join("frames.jsonl")).unwrap();
    let objs: Vec<serde_json::Value> = jsonl
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(objs.len(), frames.len());
    for (o, r) in objs.iter().zip(&frames) {
        assert_eq!(o["frame"].as_u64().unwrap().to_string(), r["frame"]);
        assert_eq!(
            o["pixhawk_us"].as_i64().unwrap().to_string(),
            r["pixhawk_us"],
            "{o}"
        );
    }
    // The first frames are before Pixhawk time zero (the LED lit, then 343.67 ms).
    assert!(frames[0]["pixhawk_us"].starts_with('-'));
    let laser = rows(&logs.join("laser.csv"));
    assert!(!laser.is_empty());
    assert!(
        laser.iter().all(|r| !r["pixhawk_us"].is_empty()),
        "laser records carry Pixhawk time too: {laser:?}"
    );

    // Offline: locate the ball with a Pixhawk attitude log (facing east at 30 m up, 10 m north).
    let att = dir.path().join("att.csv");
    std::fs::write(
        &att,
        "time_us,roll_deg,pitch_deg,yaw_deg,north_m,east_m,down_m\n-2000000,0,0,90,10,0,-30\n5000000,0,0,90,10,0,-30\n",
    )
    .unwrap();
    let out = dir.path().join("located.csv");
    let (code, _, err) = balltrack(&[
        "locate",
        "--track",
        s(&logs.join("frames.csv")),
        "--attitude",
        s(&att),
        "--size",
        "720x480",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let located = rows(&out);
    let detected = frames.iter().filter(|r| r["detected"] == "1").count();
    assert_eq!(located.len(), detected, "{err}");
    for r in &located {
        let v = |c: &str| -> f64 { r[c].parse().unwrap() };
        let rel = [v("north_m") - 10.0, v("east_m"), v("down_m") + 30.0];
        let d = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
        let cam = (v("cam_x_m").powi(2) + v("cam_y_m").powi(2) + v("cam_z_m").powi(2)).sqrt();
        assert!((d - cam).abs() < 1e-6, "same range in every frame: {r:?}");
        if r["range"] == "baseline" {
            assert!((d - 10.0).abs() < 1e-6, "{r:?}");
            // Variance along the ray: (30 % of 10 m)^2, without the laser.
            let u = [rel[0] / d, rel[1] / d, rel[2] / d];
            let c = [
                [v("cov_nn"), v("cov_ne"), v("cov_nd")],
                [v("cov_ne"), v("cov_ee"), v("cov_ed")],
                [v("cov_nd"), v("cov_ed"), v("cov_dd")],
            ];
            let along: f64 = (0..3)
                .map(|i| (0..3).map(|j| u[i] * c[i][j] * u[j]).sum::<f64>())
                .sum();
            assert!((along - 9.0).abs() < 1e-3, "{along}: {r:?}");
            let trace = v("cov_nn") + v("cov_ee") + v("cov_dd");
            assert!(trace - along < 0.01, "tight across the ray: {r:?}");
        }
        // Facing east: north = -body right, east = body forward, down = body down.
        assert!(
            (v("vehicle_n_m") + v("body_y_m")).abs() < 1e-9
                && (v("vehicle_e_m") - v("body_x_m")).abs() < 1e-9,
            "{r:?}"
        );
        assert!((v("vehicle_d_m") - v("body_z_m")).abs() < 1e-9, "{r:?}");
    }

    // And a picture of it.
    let svg = dir.path().join("flight.svg");
    let (code, stdout, err) = balltrack(&[
        "plot",
        "--track",
        s(&logs.join("frames.csv")),
        "--located",
        s(&out),
        "--size",
        "720x480",
        "--out",
        s(&svg),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains(&format!("{} located", located.len())),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("seen from above"));
    assert!(text.matches("<circle").count() >= 2 * located.len());
}

/// The bundled recording re-lit by tungsten-like light (red x1.08, green x0.95, blue x0.78), which
/// the 2015 model calls background: the tracker asks for colour tables corrected for the light, the
/// low-priority table thread compiles them (seconds under qemu), and from then on the ball is found
/// in nearly every frame of a replay; with the correction off it is not.
#[test]
fn in_warm_light_the_run_compiles_corrected_tables_and_finds_the_ball() {
    let dir = tempfile::tempdir().unwrap();
    let warm = dir.path().join("warm");
    std::fs::create_dir(&warm).unwrap();
    for e in std::fs::read_dir(common::sample()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "jpg") {
            let mut im = image::open(&p).unwrap().to_rgb8();
            for px in im.pixels_mut() {
                for (v, g) in px.0.iter_mut().zip([1.08f32, 0.95, 0.78]) {
                    *v = (*v as f32 * g).round().min(255.0) as u8;
                }
            }
            im.save(warm.join(p.with_extension("png").file_name().unwrap()))
                .unwrap();
        }
    }
    let sim = laser_sim(Fault::None);
    let warm_config = |name: &str, correct: bool, loops: u32| {
        let d = dir.path().join(name);
        std::fs::create_dir(&d).unwrap();
        let cfg = config(&d, sim.path(), true, loops);
        let text = std::fs::read_to_string(&cfg)
            .unwrap()
            .replace(s(&common::sample()), s(&warm))
            + &format!("\n[detector]\nlight_correction = {correct}\n");
        std::fs::write(&cfg, text).unwrap();
        (cfg, d.join("logs/run-0001/frames.csv"))
    };

    // Replayed over and over until 41 frames in a row (a whole replay) have the ball found at least
    // 37 times, or two minutes have passed.
    let (cfg, frames_csv) = warm_config("corrected", true, 1000);
    let child = spawn_run(&cfg, std::process::Stdio::piped());
    let t0 = std::time::Instant::now();
    let (mut best, mut logged_cast) = (0, 0.0f64);
    while t0.elapsed() < Duration::from_secs(120) && best < 37 {
        std::thread::sleep(Duration::from_millis(250));
        // Read while it is written: a last line cut short is left out.
        let text = std::fs::read_to_string(&frames_csv).unwrap_or_default();
        let mut rd = csv::ReaderBuilder::new()
            .flexible(true)
            .from_reader(text.as_bytes());
        // Not even the header yet (a slow start): look again.
        let header = match rd.headers() {
            Ok(h) if !h.is_empty() => h.clone(),
            _ => continue,
        };
        let rows: Vec<csv::StringRecord> = rd
            .records()
            .map_while(Result::ok)
            .filter(|r| r.len() == header.len())
            .collect();
        let (detected, cast) = (col_of(&header, "detected"), col_of(&header, "warm_cast"));
        if rows.len() >= 41 {
            let last = &rows[rows.len() - 41..];
            best = best.max(last.iter().filter(|r| &r[detected] == "1").count());
        }
        // The correction each frame was classified with is logged (warm_cast).
        for r in &rows {
            logged_cast = logged_cast.max(r[cast].parse().unwrap_or(0.0));
        }
    }
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    assert!(
        best >= 37,
        "with light correction at best {best} of 41 frames in a row: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    assert!(
        logged_cast >= 0.2,
        "frames.csv logs the warm cast taken out: {logged_cast}"
    );

    let (cfg, frames_csv) = warm_config("uncorrected", false, 1);
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    let rows = rows(&frames_csv);
    assert_eq!(rows.len(), 41, "a record per frame: {err}");
    let without = rows.iter().filter(|r| r["detected"] == "1").count();
    // The verifier accepts a ball less pink than the old fixed checks did (28 of 41 are found
    // uncorrected, 4 before it): the correction must still find clearly more.
    assert!(
        without + 5 <= best,
        "without it {without} of 41, with it {best}: the light does not test the correction"
    );
}
