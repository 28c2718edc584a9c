//! `balltrack locate --attitude FLIGHT.tlog` against the CSV route on the same flight: a ground
//! station's telemetry log of a MAVLink 1 ArduCopter written on pymavlink (tests/locate_tlog_peer.py,
//! with ArduPilot's own messages and the station's heartbeats in it), and the attitude CSV that
//! pymavlink's log reader makes of the same file (its own WGS-84 conversion about HOME_POSITION).
//! Every located row must agree.
//!
//! Without pymavlink the test says SKIPPED loudly and passes; with `CI` set it fails instead, unless
//! `.ci/run` said it could not install it (`BALLTRACK_NO_PYMAVLINK`).

// Not under qemu-arm: the peer is Python (as mavlink_e2e).
#![cfg(not(target_arch = "arm"))]

mod common;

use common::locate::{largest_difference, located, write_track};
use std::path::Path;
use std::process::Command;

/// How far a located coordinate of the two routes may differ: the two WGS-84 conversions round
/// differently in the last bits, m.
const TOLERANCE_M: f64 = 1e-6;

#[test]
fn locate_from_a_tlog_equals_the_csv_route_on_the_same_flight() {
    if !common::pymavlink_ready("locate from a .tlog") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = common::repo().join("tests/locate_tlog_peer.py");
    let peer = Command::new("python3")
        .arg(script)
        .arg(dir.path())
        .output()
        .expect("python3 runs");
    assert!(
        peer.status.success(),
        "{}",
        String::from_utf8_lossy(&peer.stderr)
    );
    let said: serde_json::Value = serde_json::from_slice(&peer.stdout).unwrap();
    let track = dir.path().join("frames.csv");
    write_track(&track, said["first_ms"].as_u64().unwrap());
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (tlog, csv_in) = (
        dir.path().join("flight.tlog"),
        dir.path().join("attitude.csv"),
    );
    let (a_out, b_out) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    let run = |att: &Path, out: &Path| {
        let (t, a, o) = (s(&track), s(att), s(out));
        located(&["locate", "--track", &t, "--attitude", &a, "--out", &o])
    };
    let (from_tlog, said_tlog) = run(&tlog, &a_out);
    let (from_csv, _) = run(&csv_in, &b_out);
    assert!(
        said_tlog.contains("200 ATTITUDE of system 1") && said_tlog.contains("(home_position)"),
        "{said_tlog}"
    );
    assert!(
        said_tlog.contains("40 messages outside"),
        "the AHRS records: {said_tlog}"
    );
    assert!(said_tlog.contains("located 12 of 14"), "{said_tlog}");
    assert_eq!(from_tlog.len(), 12);
    assert_eq!(from_tlog.len(), from_csv.len());
    let worst = largest_difference(&from_tlog, &from_csv);
    eprintln!("locate from the .tlog vs the CSV: largest difference {worst:e} m (or m²)");
    assert!(worst <= TOLERANCE_M, "{worst}");
    // Far from home and moving: the inertial columns carry the position, not the origin.
    let north: f64 = from_tlog[5][12].parse().unwrap();
    assert!(north > 350.0, "{:?}", from_tlog[5]);
}
