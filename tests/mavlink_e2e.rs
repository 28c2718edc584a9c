//! `balltrack mavlink ... status --json` against an independent autopilot written on pymavlink
//! (tests/mavlink_peer.py), on a pseudo-terminal and on UDP localhost: the Pixhawk clock's offset
//! within 2 ms of the peer's truth (a known boot age and drift), the attitude it streams, and what
//! the peer decoded from balltrack.
//!
//! Without pymavlink (`pip install pymavlink`) the tests say SKIPPED loudly and pass; with `CI` set
//! they fail instead, unless `.ci/run` said it could not install it (`BALLTRACK_NO_PYMAVLINK`).

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};

const BOOT_AGE_US: i64 = 123_456_789;
const DRIFT_PPM: f64 = 40.0;
const ROLL_DEG: f64 = 12.5;
const PITCH_DEG: f64 = -4.0;
const YAW_DEG: f64 = 135.0;
const SYSTEM_ID: u8 = 42;
/// How far the offset may be from the truth.
const OFFSET_TOLERANCE_US: f64 = 2000.0;

/// Whether the peer can run; false (after a loud note) when pymavlink is missing outside CI.
fn pymavlink_ready() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok && std::env::var_os("BALLTRACK_NO_PYMAVLINK").is_some() {
        eprintln!("!! SKIPPED: the MAVLink end-to-end test: .ci/run could not install pymavlink");
        return false;
    }
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "pymavlink is missing (pip install pymavlink): the MAVLink end-to-end test cannot run in CI"
        );
        eprintln!("!! SKIPPED: the MAVLink end-to-end test needs python3 with pymavlink (pip install pymavlink)");
    }
    ok
}

struct Peer {
    child: Child,
    out: BufReader<ChildStdout>,
    hello: Value,
}

fn start_peer(side: &str) -> Peer {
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
        .args(["--attitude-hz", "50", "--seconds", "7"])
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
    if !pymavlink_ready() {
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
