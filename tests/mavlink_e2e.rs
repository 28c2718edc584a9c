//! `balltrack mavlink ... status --json` and `balltrack run` against an independent autopilot
//! written on pymavlink (tests/mavlink_peer.py), on a pseudo-terminal and on UDP localhost: the
//! Pixhawk clock's offset within 2 ms of the peer's truth (a known boot age and drift), the attitude
//! it streams, and what the peer decoded from balltrack. In `run` (the bundled recording, the fake
//! PWM tree, no laser): the ball's inertial position in frames.csv against `balltrack locate` on the
//! same frames and the peer's true attitude and position (LOCAL_POSITION_NED) within 1 cm, and the
//! LANDING_TARGET angles against the detections; with `--flood-hz` the vision loop's frame times with and without a flooded link.
//!
//! Without pymavlink (`pip install pymavlink`) the tests say SKIPPED loudly and pass; with `CI` set
//! they fail instead, unless `.ci/run` said it could not install it (`BALLTRACK_NO_PYMAVLINK`).

// Not under qemu-arm: a Python autopilot against an emulated binary misses its timing there (seen
// failing in session 8); the plain and board suites run these natively.
#![cfg(not(target_arch = "arm"))]

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

const BOOT_AGE_US: i64 = 123_456_789;
const DRIFT_PPM: f64 = 40.0;
const ROLL_DEG: f64 = 12.5;
const PITCH_DEG: f64 = -4.0;
const YAW_DEG: f64 = 135.0;
const SYSTEM_ID: u8 = 42;
/// How far the offset may be from the truth.
const OFFSET_TOLERANCE_US: f64 = 2000.0;

struct Peer {
    child: Child,
    out: BufReader<ChildStdout>,
    hello: Value,
}

fn start_peer(side: &str) -> Peer {
    start_peer_with(side, &["--seconds", "7"])
}

fn start_peer_with(side: &str, extra: &[&str]) -> Peer {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mavlink_peer.py");
    let mut child = Command::new("python3")
        .arg(script)
        .arg(side)
        .args(["--system-id", &SYSTEM_ID.to_string()])
        .args(["--boot-age-us", &BOOT_AGE_US.to_string()])
        .args(["--drift-ppm", &DRIFT_PPM.to_string()])
        .args(["--roll-deg", &ROLL_DEG.to_string()])
        .args(["--pitch-deg", &PITCH_DEG.to_string()])
        .args(["--yaw-deg", &YAW_DEG.to_string()])
        .args(["--attitude-hz", "50"])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let mut out = BufReader::new(child.stdout.take().expect("piped"));
    let hello = read_json_line(&mut out);
    Peer { child, out, hello }
}

fn read_json_line(r: &mut impl BufRead) -> Value {
    let mut line = String::new();
    r.read_line(&mut line).expect("the peer writes a line");
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("not JSON from the peer: {line:?}: {e}"))
}

fn status(port: &str) -> Value {
    // Under the armv7 run the binary goes through qemu-arm; python3 runs natively either way.
    let args = ["mavlink", "--port", port, "--baud", "115200", "status"];
    let out = common::command(env!("CARGO_BIN_EXE_balltrack"), &args)
        .args(["--seconds", "3", "--json"])
        .output()
        .expect("balltrack runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "status failed: {text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON: {text:?}: {e}"))
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}

/// The peer's boot-clock offset against balltrack's local clock at local time `local_us`.
fn true_offset_us(hello: &Value, epoch_kernel_us: f64, local_us: f64) -> f64 {
    let k0 = f(hello, &["k0_us"]);
    let k = epoch_kernel_us + local_us;
    BOOT_AGE_US as f64 + (k - k0) * (1.0 + DRIFT_PPM * 1e-6) - local_us
}

fn check_link(side: &str) {
    if !common::pymavlink_ready("the MAVLink end-to-end test") {
        return;
    }
    let mut peer = start_peer(side);
    let port = match side {
        "--pty" => peer.hello["path"].as_str().expect("a pty path").to_string(),
        _ => format!("udp:127.0.0.1:{}", peer.hello["udp_port"]),
    };
    let v = status(&port);
    let s = &v["status"];
    let clock = &s["clock"];
    assert_eq!(clock["source"], "timesync", "{v}");
    let got = f(clock, &["offset_us"]);
    let at = f(clock, &["measured_at_us"]);
    let truth = true_offset_us(&peer.hello, f(&v, &["clock_epoch_kernel_us"]), at);
    let err = got - truth;
    let unc = f(clock, &["uncertainty_us"]);
    eprintln!("{side}: offset error {err:+.0} us, stated uncertainty {unc} us");
    assert!(
        err.abs() <= OFFSET_TOLERANCE_US,
        "offset {got} vs truth {truth}"
    );
    assert!(
        err.abs() <= unc + 2.0,
        "the truth lies outside ±{unc} us: {err}"
    );
    assert_eq!(s["system_id"], u64::from(SYSTEM_ID));
    assert!(f(s, &["heartbeats"]) >= 2.0);
    let a = &s["attitude"];
    for (key, deg) in [
        ("roll_rad", ROLL_DEG),
        ("pitch_rad", PITCH_DEG),
        ("yaw_rad", YAW_DEG),
    ] {
        assert!((f(a, &[key]) - deg.to_radians()).abs() < 1e-5, "{key}: {a}");
    }
    let hz = f(s, &["attitude_hz"]);
    assert!(
        (20.0..=80.0).contains(&hz),
        "ATTITUDE at {hz} Hz, sent at 50"
    );
    assert_eq!(f(s, &["frames", "garbage_bytes"]), 0.0, "{s}");
    let summary = read_json_line(&mut peer.out);
    let _ = peer.child.wait();
    assert!(
        summary["onboard_heartbeats"].as_u64() >= Some(1),
        "{summary}"
    );
    assert!(
        summary["timesync_answered"].as_u64() >= Some(4),
        "{summary}"
    );
}

#[test]
fn status_over_a_pseudo_terminal_matches_the_pymavlink_peer() {
    check_link("--pty");
}

#[test]
fn status_over_udp_matches_the_pymavlink_peer() {
    check_link("--udp");
}

/// The yaw rate of the peer in the `run` tests, degrees per second.
const YAW_RATE_DPS: f64 = 3.0;
/// The peer's vehicle position at its boot age (LOCAL_POSITION_NED, north, east, down), m...
const VEHICLE_NED_M: [f64; 3] = [120.0, -35.0, -40.0];
/// ...moving north at this speed, m/s.
const NORTH_SPEED_M_S: f64 = 4.0;
/// How close `run`'s inertial position must be to `locate`'s, m.
const LOCATE_TOLERANCE_M: f64 = 0.01;

fn port_of(side: &str, peer: &Peer) -> String {
    match side {
        "--pty" => peer.hello["path"].as_str().expect("a pty path").to_string(),
        _ => format!("udp:127.0.0.1:{}", peer.hello["udp_port"]),
    }
}

/// A `run` config on the bundled recording with the fake PWM tree and the link on `port`.
fn run_config(dir: &Path, port: &str, realtime: bool, loops: u32) -> PathBuf {
    let root = dir.join("sys");
    gimbal::pwm::fake::beaglebone(&root, gimbal::pwm::fake::Naming::Beagle).unwrap();
    let cfg = format!(
        "[camera]\ninput = \"{}\"\nrealtime = {realtime}\ndrop_late = false\nloops = {loops}\n\n[pwm]\nroot = \"{}\"\n\n[laser]\nport = \"\"\n\n[log]\ndir = \"{}\"\n\n[sync]\nenabled = false\n\n[mavlink]\nport = \"{port}\"\nbaud = 115200\nsystem_id = {SYSTEM_ID}\ntimesync_ms = 100\nsend_hz = 30\n",
        common::s(&common::sample()),
        common::s(&root),
        common::s(&dir.join("logs"))
    );
    let p = dir.join("balltrack.toml");
    std::fs::write(&p, cfg).unwrap();
    p
}

/// Runs `balltrack run`; its run directory.
fn run(cfg: &Path, dir: &Path) -> PathBuf {
    let out = common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &["run", "--config", common::s(cfg)],
    )
    .output()
    .expect("balltrack runs");
    assert!(
        out.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir.join("logs/run-0001")
}

fn table(p: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let mut rd = csv::Reader::from_path(p).unwrap();
    let h = rd.headers().unwrap().clone();
    (h, rd.records().map(|r| r.unwrap()).collect())
}

fn col(h: &csv::StringRecord, r: &csv::StringRecord, name: &str) -> Option<f64> {
    let i = h
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no {name}"));
    r.get(i).and_then(|v| v.parse().ok())
}

fn jsonl(p: &Path) -> Vec<Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The peer's attitude and position as `locate --attitude` reads them, every 10 ms over
/// `from_us..to_us`.
fn true_attitude_csv(path: &Path, from_us: f64, to_us: f64) {
    let mut text = String::from("time_us,roll_deg,pitch_deg,yaw_deg,north_m,east_m,down_m\n");
    let mut t = (from_us / 10_000.0).floor() * 10_000.0;
    while t <= to_us {
        let yaw = YAW_DEG + YAW_RATE_DPS * (t - BOOT_AGE_US as f64) / 1e6;
        let north = VEHICLE_NED_M[0] + NORTH_SPEED_M_S * (t - BOOT_AGE_US as f64) / 1e6;
        let [_, east, down] = VEHICLE_NED_M;
        text.push_str(&format!(
            "{t},{ROLL_DEG},{PITCH_DEG},{yaw},{north},{east},{down}\n"
        ));
        t += 10_000.0;
    }
    std::fs::write(path, text).unwrap();
}

fn check_run(side: &str) {
    if !common::pymavlink_ready("the MAVLink end-to-end test") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rate = YAW_RATE_DPS.to_string();
    let [n, e, d] = VEHICLE_NED_M.map(|v| v.to_string());
    let speed = NORTH_SPEED_M_S.to_string();
    let mut peer = start_peer_with(
        side,
        &[
            "--seconds",
            "25",
            "--yaw-rate-dps",
            &rate,
            "--north-speed-m-s",
            &speed,
            "--north-m",
            &n,
            "--east-m",
            &e,
            "--down-m",
            &d,
        ],
    );
    let cfg = run_config(dir.path(), &port_of(side, &peer), true, 2);
    let logs = run(&cfg, dir.path());
    let _ = Command::new("kill")
        .arg(peer.child.id().to_string())
        .status();
    let summary = read_json_line(&mut peer.out);
    let _ = peer.child.wait();
    let lines = jsonl(&logs.join("mavlink.jsonl"));
    // The clock: every estimate the run logged, against the peer's truth.
    let epoch = f(&lines[0], &["clock_epoch_kernel_us"]);
    let clocks: Vec<&Value> = lines.iter().filter(|l| l["event"] == "clock").collect();
    assert!(clocks.len() >= 3, "{lines:?}");
    let error = |c: &Value| {
        let truth = true_offset_us(&peer.hello, epoch, f(c, &["measured_at_us"]));
        f(c, &["offset_us"]) - truth
    };
    let mut worst = 0.0f64;
    for c in clocks.iter().map(|c| &c["clock"]) {
        let (err, unc) = (error(c), f(c, &["uncertainty_us"]));
        assert!(
            err.abs() <= unc + 100.0,
            "{side}: the truth is {err:+.0} us off, outside ±{unc}: {c}"
        );
        if c["source"] == "timesync" {
            worst = worst.max(err.abs());
        }
    }
    let best = &clocks.last().unwrap()["clock"];
    assert_eq!(best["source"], "timesync", "{best}");
    let last_err = error(best);
    eprintln!("{side}: {} estimates, the last {last_err:+.0} us from the truth (worst TIMESYNC one {worst:.0} us)", clocks.len());
    assert!(
        last_err.abs() <= OFFSET_TOLERANCE_US,
        "{side}: offset {last_err:+.0} us off"
    );
    // The ball's inertial position against `locate` on the same frames and the true attitude.
    let frames = logs.join("frames.csv");
    let (h, rows) = table(&frames);
    let px: Vec<f64> = rows
        .iter()
        .filter_map(|r| col(&h, r, "pixhawk_us"))
        .collect();
    assert!(px.len() >= 40, "{} frames on Pixhawk time", px.len());
    let (lo, hi) = px
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
    let att = dir.path().join("attitude.csv");
    true_attitude_csv(&att, lo - 1e6, hi + 1e6);
    let located = dir.path().join("located.csv");
    let (code, _, err) = common::balltrack(&[
        "locate",
        "--track",
        common::s(&frames),
        "--attitude",
        common::s(&att),
        "--config",
        common::s(&cfg),
        "--size",
        "720x480",
        "--out",
        common::s(&located),
    ]);
    assert_eq!(code, 0, "{err}");
    let (lh, lrows) = table(&located);
    let mut compared = 0;
    let mut worst_m = 0.0f64;
    for l in &lrows {
        let frame_px = col(&lh, l, "pixhawk_us");
        let r = rows
            .iter()
            .find(|r| col(&h, r, "pixhawk_us") == frame_px)
            .unwrap();
        if col(&h, r, "north_m").is_none() {
            continue;
        }
        for name in ["north_m", "east_m", "down_m"] {
            let d = (col(&h, r, name).unwrap() - col(&lh, l, name).unwrap()).abs();
            worst_m = worst_m.max(d);
            assert!(
                d <= LOCATE_TOLERANCE_M,
                "{side}: {name} {d} m from locate's"
            );
        }
        compared += 1;
    }
    eprintln!(
        "{side}: {compared} positions against locate, worst {:.2} mm",
        worst_m * 1e3
    );
    assert!(
        compared * 10 >= lrows.len() * 8,
        "{compared} of {} located",
        lrows.len()
    );
    // LANDING_TARGET against the detections (the C920's lens at 720x480).
    let (fx, fy, cx, cy) = (
        1528.0 * 0.375,
        1524.0 * 480.0 / 1080.0,
        967.0 * 0.375,
        572.0 * 480.0 / 1080.0,
    );
    let targets = summary["landing_targets"]
        .as_array()
        .expect("landing targets");
    assert!(
        targets.len() >= 20,
        "{} LANDING_TARGETs: {summary}",
        targets.len()
    );
    let mut matched = 0;
    for t in targets {
        let t: Vec<f64> = t
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        if t[0] < BOOT_AGE_US as f64 {
            continue; // sent before the link's clock was known: stamped with the run's clock
        }
        let r = rows
            .iter()
            .find(|r| col(&h, r, "pixhawk_us") == Some(t[0]))
            .unwrap_or_else(|| panic!("no frame at {}", t[0]));
        let (x, y) = (col(&h, r, "x").unwrap(), col(&h, r, "y").unwrap());
        assert!(
            (t[1] - ((x - cx) / fx).atan()).abs() < 1e-4,
            "angle_x {t:?} vs x {x}"
        );
        assert!(
            (t[2] - ((y - cy) / fy).atan()).abs() < 1e-4,
            "angle_y {t:?} vs y {y}"
        );
        matched += 1;
    }
    assert!(matched >= 20, "{matched} LANDING_TARGETs on Pixhawk time");
    let vects = summary["debug_vects"].as_array().unwrap();
    assert!(vects.iter().any(|v| v[1] == "BALL_VEH"), "{vects:?}");
}

#[test]
fn run_over_a_pseudo_terminal_matches_the_pymavlink_peer_and_locate() {
    check_run("--pty");
}

#[test]
fn run_over_udp_matches_the_pymavlink_peer_and_locate() {
    check_run("--udp");
}

fn median_p95(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() * 95 / 100).min(v.len() - 1)])
}

/// The vision loop's frame times (as fast as it goes, 20 passes of the recording) with the link
/// quiet and flooded. Figures, printed; not timed: what is asserted is that every frame was logged.
#[test]
fn frame_times_with_and_without_a_flooded_link() {
    if !common::pymavlink_ready("the MAVLink end-to-end test") {
        return;
    }
    let mut figures = Vec::new();
    for flood in ["0", "5000"] {
        let dir = tempfile::tempdir().unwrap();
        let mut peer = start_peer_with("--pty", &["--seconds", "60", "--flood-hz", flood]);
        let cfg = run_config(dir.path(), &port_of("--pty", &peer), false, 20);
        let logs = run(&cfg, dir.path());
        let _ = Command::new("kill")
            .arg(peer.child.id().to_string())
            .status();
        let _ = peer.child.wait();
        let (h, rows) = table(&logs.join("frames.csv"));
        assert_eq!(rows.len(), 20 * 41, "every frame logged");
        let mono: Vec<f64> = rows
            .iter()
            .map(|r| col(&h, r, "mono_us").unwrap())
            .collect();
        let dt: Vec<f64> = mono.windows(2).map(|w| (w[1] - w[0]) / 1000.0).collect();
        let (med, p95) = median_p95(dt);
        let last = jsonl(&logs.join("mavlink.jsonl")).pop().unwrap();
        let got = f(&last, &["status", "frames", "frames"]);
        eprintln!("flood {flood} Hz: frame time median {med:.2} ms, p95 {p95:.2} ms; {got} MAVLink frames decoded");
        figures.push((med, p95, got));
    }
    assert!(
        figures[1].2 > figures[0].2 * 5.0,
        "the flood reached balltrack: {figures:?}"
    );
}
