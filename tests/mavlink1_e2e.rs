//! `balltrack mavlink ... status --json` against an ArduPilot of MAVLink 1 days played by pymavlink's
//! MAVLink 1 dialect (tests/mavlink1_peer.py), on a pseudo-terminal and on UDP localhost: heartbeats
//! seen, balltrack answering in MAVLink 1, the ATTITUDE bit-equal to what was sent, the Pixhawk
//! clock within 2 ms of the peer's truth with no TIMESYNC answered (from the boot stamps, sent
//! with a known random delay of up to 8 ms), and the position from GLOBAL_POSITION_INT about
//! HOME_POSITION within 0.1 m of the peer's own conversion.
//!
//! Without pymavlink the tests say SKIPPED loudly and pass; with `CI` set they fail instead, unless
//! `.ci/run` said it could not install it (`BALLTRACK_NO_PYMAVLINK`).

// Not under qemu-arm: the Python autopilot's timing against an emulated binary (as mavlink_e2e).
#![cfg(not(target_arch = "arm"))]

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

const BOOT_AGE_US: i64 = 98_765_432;
const DRIFT_PPM: f64 = -30.0;
const ROLL_DEG: f64 = -7.25;
const PITCH_DEG: f64 = 3.5;
const YAW_DEG: f64 = -100.0;
/// How far the clock may be from the truth, µs.
const CLOCK_TOLERANCE_US: f64 = 2000.0;
/// How far the position may be from the peer's conversion, m.
const POSITION_TOLERANCE_M: f64 = 0.1;

fn read_json_line(r: &mut impl BufRead) -> Value {
    let mut line = String::new();
    r.read_line(&mut line).expect("the peer writes a line");
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("not JSON from the peer: {line:?}: {e}"))
}

fn f(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}

fn check(side: &str) {
    if !common::pymavlink_ready("the MAVLink 1 end-to-end test") {
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/mavlink1_peer.py");
    let mut child = Command::new("python3")
        .arg(script)
        .arg(side)
        .args(["--boot-age-us", &BOOT_AGE_US.to_string()])
        .args(["--drift-ppm", &DRIFT_PPM.to_string()])
        .args(["--roll-deg", &ROLL_DEG.to_string()])
        .args(["--pitch-deg", &PITCH_DEG.to_string()])
        .args(["--yaw-deg", &YAW_DEG.to_string()])
        .args(["--jitter-ms", "8", "--hz", "25", "--seconds", "6"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let mut out = BufReader::new(child.stdout.take().expect("piped"));
    let hello = read_json_line(&mut out);
    let port = match side {
        "--pty" => hello["path"].as_str().expect("a pty path").to_string(),
        _ => format!("udp:127.0.0.1:{}", hello["udp_port"]),
    };
    let args = [
        "mavlink",
        "--port",
        &port,
        "--baud",
        "115200",
        "--target-system-id",
        "2",
        "status",
    ];
    let run = common::command(env!("CARGO_BIN_EXE_balltrack"), &args)
        .args(["--seconds", "4", "--json"])
        .output()
        .expect("balltrack runs");
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "status failed: {text}");
    let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{text:?}: {e}"));
    let summary = read_json_line(&mut out);
    let _ = child.wait();
    let s = &v["status"];
    // The link: MAVLink 1 heard, and answered in it.
    assert!(f(s, &["heartbeats"]) >= 3.0, "{s}");
    assert_eq!(s["autopilot_version"], 1, "{s}");
    assert_eq!(s["sending_version"], 1, "{s}");
    assert_eq!(f(s, &["frames", "frames_v2"]), 0.0, "{s}");
    assert!(f(s, &["frames", "frames_v1"]) >= 50.0, "{s}");
    assert_eq!(f(s, &["frames", "garbage_bytes"]), 0.0, "{s}");
    assert!(
        summary["onboard_heartbeats"].as_u64() >= Some(2),
        "the MAVLink 1 parser read balltrack's heartbeats: {summary}"
    );
    // The attitude, bit for bit.
    let sent = summary["attitude"].as_array().unwrap();
    let a = &s["attitude"];
    for (i, key) in ["roll_rad", "pitch_rad", "yaw_rad"].into_iter().enumerate() {
        assert_eq!(f(a, &[key]), sent[i].as_f64().unwrap(), "{key}: {a}");
    }
    // The clock, from the boot stamps alone.
    let clock = &s["clock"];
    assert_eq!(clock["source"], "boot_stamps", "{clock}");
    assert_eq!(f(s, &["timesync_answers"]), 0.0);
    let at = f(clock, &["measured_at_us"]);
    let k = f(&v, &["clock_epoch_kernel_us"]) + at;
    let truth = BOOT_AGE_US as f64 + (k - f(&hello, &["k0_us"])) * (1.0 + DRIFT_PPM * 1e-6) - at;
    let err = f(clock, &["offset_us"]) - truth;
    let unc = f(clock, &["uncertainty_us"]);
    eprintln!("{side}: clock from boot stamps {err:+.0} us from the truth, stated ±{unc} us");
    assert!(err.abs() <= CLOCK_TOLERANCE_US, "{err} us: {clock}");
    assert!(err.abs() <= unc, "the truth is outside ±{unc} us: {err}");
    // The position: GLOBAL_POSITION_INT about HOME_POSITION.
    assert_eq!(s["position_from"], "home_position", "{s}");
    let p = &s["position"];
    let ms = f(p, &["time_boot_ms"]);
    let globals = summary["globals"].as_array().unwrap();
    let g = globals
        .iter()
        .find(|g| g[0].as_f64() == Some(ms))
        .unwrap_or_else(|| panic!("no GLOBAL_POSITION_INT sent at {ms}"));
    let ned = p["ned_m"].as_array().unwrap();
    let mut worst = 0.0f64;
    for i in 0..3 {
        let d = ned[i].as_f64().unwrap() - g[4 + i].as_f64().unwrap();
        worst = worst.max(d.abs());
    }
    eprintln!(
        "{side}: position {ned:?} m, {:.3} mm from the peer's conversion",
        worst * 1e3
    );
    assert!(worst <= POSITION_TOLERANCE_M, "{ned:?} vs {g:?}");
    assert!(
        ned[0].as_f64().unwrap() > 390.0,
        "far enough from home to matter"
    );
    // The other aircraft, forwarded onto the link with its own id: placed relative to this one
    // (both built at one boot time, arriving up to the jitter apart: 5 m/s x 8 ms at most), and
    // not counted as another system's messages.
    assert_eq!(f(s, &["faults", "wrong_system"]), 0.0, "{s}");
    assert!(f(s, &["target_positions"]) >= 50.0, "{s}");
    let rel = s["target"]["rel_ned_m"].as_array().unwrap();
    let offset = summary["target_offset"].as_array().unwrap();
    for i in 0..3 {
        let d = rel[i].as_f64().unwrap() - offset[i].as_f64().unwrap();
        assert!(d.abs() <= 0.06, "{rel:?} vs {offset:?}");
    }
}

#[test]
fn status_over_a_pseudo_terminal_with_a_mavlink_1_autopilot() {
    check("--pty");
}

#[test]
fn status_over_udp_with_a_mavlink_1_autopilot() {
    check("--udp");
}
