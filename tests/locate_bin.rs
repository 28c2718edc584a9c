//! `balltrack locate --attitude FLIGHT.BIN` against the CSV route on the same flight: an ArduPilot
//! dataflash log written byte by byte in Python from the published record layout
//! (tests/locate_bin_peer.py), in today's layouts (TimeUS, POS, ORGN, a cut final record) and in
//! ArduCopter 3.2's (TimeMS, GPS only), and the attitude CSV that pymavlink's DFReader makes of the
//! same file (its own WGS-84 conversion). Every located row must agree. Also: a reboot within the
//! log and a file that is no dataflash log are refused.
//!
//! Without pymavlink the tests say SKIPPED loudly and pass; with `CI` set they fail instead, unless
//! `.ci/run` said it could not install it (`BALLTRACK_NO_PYMAVLINK`).

// Not under qemu-arm: the peer is Python (as mavlink_e2e).
#![cfg(not(target_arch = "arm"))]

mod common;

use common::locate::{largest_difference, located, write_track};
use std::path::Path;
use std::process::Command;

/// How far a located coordinate of the two routes may differ: the two WGS-84 conversions round
/// differently in the last bits, and centi-degrees are scaled by ×0.01 there and ÷100 here, m.
const TOLERANCE_M: f64 = 1e-6;

/// Writes the log of `style` in `dir` (and the CSV pymavlink reads of it); the peer's JSON line.
fn peer(dir: &Path, style: &str) -> serde_json::Value {
    let script = common::repo().join("tests/locate_bin_peer.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(dir)
        .arg(style)
        .output()
        .expect("python3 runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Locates the same track from the `.BIN` and from the CSV; returns the two outputs and what
/// `locate` said of the `.BIN`.
fn both_routes(style: &str) -> (Vec<csv::StringRecord>, Vec<csv::StringRecord>, String) {
    let dir = tempfile::tempdir().unwrap();
    let said = peer(dir.path(), style);
    let track = dir.path().join("frames.csv");
    write_track(&track, said["first_ms"].as_u64().unwrap());
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let bin = dir.path().join("flight.BIN");
    let csv_in = dir.path().join("attitude.csv");
    let (a_out, b_out) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    let run = |att: &Path, out: &Path| {
        let (t, a, o) = (s(&track), s(att), s(out));
        located(&["locate", "--track", &t, "--attitude", &a, "--out", &o])
    };
    let (from_bin, said_bin) = run(&bin, &a_out);
    let (from_csv, _) = run(&csv_in, &b_out);
    (from_bin, from_csv, said_bin)
}

fn agree(style: &str, from_bin: &[csv::StringRecord], from_csv: &[csv::StringRecord]) {
    assert_eq!(from_bin.len(), 12);
    let worst = largest_difference(from_bin, from_csv);
    eprintln!("locate from the {style} .BIN vs the CSV: largest difference {worst:e} m (or m²)");
    assert!(worst <= TOLERANCE_M, "{worst}");
}

#[test]
fn locate_from_a_current_bin_equals_the_csv_route_on_the_same_flight() {
    if !common::pymavlink_ready("locate from a .BIN") {
        return;
    }
    let (from_bin, from_csv, said) = both_routes("current");
    assert!(
        said.contains("200 ATT, 200 positions from POS (gps_global_origin)"),
        "{said}"
    );
    assert!(said.contains("final record cut short"), "{said}");
    assert!(said.contains("located 12 of 14"), "{said}");
    agree("current", &from_bin, &from_csv);
    // Far from the origin and moving: the inertial columns carry the position, not the origin.
    let north: f64 = from_bin[5][12].parse().unwrap();
    assert!(north > 350.0, "{:?}", from_bin[5]);
}

#[test]
fn locate_from_an_arducopter_3_2_bin_equals_the_csv_route_on_the_same_flight() {
    if !common::pymavlink_ready("locate from a .BIN") {
        return;
    }
    let (from_bin, from_csv, said) = both_routes("2015");
    assert!(
        said.contains("200 ATT, 200 positions from GPS (first_fix)"),
        "{said}"
    );
    assert!(!said.contains("cut short"), "{said}");
    agree("2015", &from_bin, &from_csv);
}

#[test]
fn a_bin_spanning_a_reboot_or_no_bin_at_all_is_refused() {
    if !common::pymavlink_ready("locate from a .BIN") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    peer(dir.path(), "reboot");
    let track = dir.path().join("frames.csv");
    write_track(&track, 183_000);
    let bin = dir.path().join("flight.BIN");
    let out = dir.path().join("out.csv");
    let run = |att: &Path| {
        let args = ["locate", "--track", common::s(&track), "--attitude"];
        let (code, _, err) =
            common::balltrack(&[&args[..], &[common::s(att), "--out", common::s(&out)]].concat());
        assert_ne!(code, 0, "{err}");
        err
    };
    let err = run(&bin);
    assert!(err.contains("rebooted within the log"), "{err}");
    let not_bin = dir.path().join("attitude.BIN");
    std::fs::copy(&track, &not_bin).unwrap();
    let err = run(&not_bin);
    assert!(err.contains("not an ArduPilot dataflash log"), "{err}");
}
