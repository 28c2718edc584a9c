//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The bundled sample recording (41 frames of the sunny recording, truth every 10th frame).
pub fn sample() -> PathBuf {
    repo().join("tests/data/sunny_sample")
}

/// The detector settings of the BeagleBone's configuration file (firmware/balltrack.toml): what
/// `run` searches with on the board (its ACQUIRE budget, for one).
pub fn board_detector() -> balltrack::vision::detect::DetectorConfig {
    balltrack::config::Config::load(&repo().join("firmware/balltrack.toml"))
        .expect("firmware/balltrack.toml loads")
        .detector
}

/// The detector settings a test of this build tracks a recording with: the board's configuration
/// in the board build (libjpeg-turbo), the defaults in the pure-Rust one.
pub fn build_detector() -> balltrack::vision::detect::DetectorConfig {
    if cfg!(feature = "turbojpeg") {
        board_detector()
    } else {
        balltrack::vision::detect::DetectorConfig::default()
    }
}

/// The .jpg files of `dir`, sorted by name.
pub fn jpg_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    files.sort();
    files
}

/// `../shared/data`, when this checkout has it beside it (CI and developer machines do). Tests that
/// need it carry `#[cfg_attr(shared_data_missing, ignore = ...)]`: the build script sets that cfg when
/// the data is absent, so a bare clone's test summary counts them as ignored, with the reason. Under
/// CI (the `CI` variable set) its absence fails the build instead. A test that still gets here
/// without the data (it appeared or went after the build) says so and returns.
pub fn shared_data() -> Option<PathBuf> {
    let p = repo().join("../shared/data");
    if p.join("stills/truth.json").is_file() {
        Some(p)
    } else if std::env::var_os("CI").is_some() {
        // CI has ../shared beside the clone: a missing copy there is a broken run, not a skip.
        panic!("CI is set but ../shared/data is missing: the shared-data checks cannot run");
    } else {
        eprintln!("NOTE: ../shared/data not found: the shared-data accuracy checks are skipped");
        None
    }
}

/// Runs the balltrack binary; returns (exit code, stdout, stderr).
pub fn balltrack(args: &[&str]) -> (i32, String, String) {
    let out = command(env!("CARGO_BIN_EXE_balltrack"), args)
        .output()
        .expect("run balltrack");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A command for a binary built by this test run. Under qemu-user (the armv7 test run) the host
/// cannot execute an ARM binary directly (no binfmt), so it goes through qemu-arm like the test itself.
pub fn command(bin: &str, args: &[&str]) -> std::process::Command {
    if cfg!(target_arch = "arm")
        && !std::path::Path::new("/proc/sys/fs/binfmt_misc/qemu-arm").exists()
    {
        let probe = std::process::Command::new(bin).arg("--version").output();
        // The exec fails with ENOEXEC; through qemu's emulated posix_spawn that surfaces as exit 127.
        let cannot_exec = match &probe {
            Err(e) => e.raw_os_error() == Some(8),
            Ok(o) => o.status.code() == Some(127) && o.stdout.is_empty(),
        };
        if cannot_exec {
            let mut c = std::process::Command::new("qemu-arm");
            c.args(["-L", "/usr/arm-linux-gnueabihf", "-cpu", "cortex-a8", bin])
                .args(args);
            return c;
        }
    }
    let mut c = std::process::Command::new(bin);
    c.args(args);
    c
}

/// A path as &str.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A start-up recording (YUYV) of 30 frames: the sample's first frame with an 8x8 "LED" at
/// (100, 400) lighting 10 ms into frame 13 (30 % lit in that frame: exposure = the frame period).
/// Returns the recording and the true LED-on time, µs.
pub fn led_recording(dir: &Path) -> (PathBuf, f64) {
    let frames = dir.join("led_frames");
    std::fs::create_dir_all(&frames).unwrap();
    let base = image::open(sample().join("frame_0000.jpg"))
        .unwrap()
        .to_rgb8();
    let on_us = 13.0 * 33_333.0 + 23_333.0;
    for k in 0..30 {
        let t0 = k as f64 * 33_333.0;
        let lit = ((t0 + 33_333.0 - on_us) / 33_333.0).clamp(0.0, 1.0);
        let mut im = base.clone();
        // A dark Pixhawk case (96..112, 396..412) and in it the LED, near 255 once on (the auto
        // search wants a saturating step), not clipped.
        for y in 396..412 {
            for x in 96..112 {
                let led = (100..108).contains(&x) && (400..408).contains(&y);
                let p = im.get_pixel_mut(x, y);
                for c in p.0.iter_mut() {
                    *c = (*c as f64 * 0.1 + if led { 215.0 * lit } else { 0.0 }) as u8;
                }
            }
        }
        im.save(frames.join(format!("f{k:03}.png"))).unwrap();
    }
    let rec = dir.join("led_rec");
    let (code, _, err) = balltrack(&[
        "convert",
        "--input",
        s(&frames),
        "--out",
        s(&rec),
        "--format",
        "yuyv",
    ]);
    assert_eq!(code, 0, "{err}");
    (rec, on_us)
}

pub mod led;
pub mod locate;

/// Whether a test that drives an independent peer written on pymavlink can run: false, after a
/// loud note, when pymavlink is missing and `.ci/run` said it could not install it
/// (`BALLTRACK_NO_PYMAVLINK`) or outside CI; under CI without that note a missing pymavlink fails.
pub fn pymavlink_ready(what: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import pymavlink"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok && std::env::var_os("BALLTRACK_NO_PYMAVLINK").is_some() {
        eprintln!("!! SKIPPED: {what}: .ci/run could not install pymavlink");
        return false;
    }
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "pymavlink is missing (pip install pymavlink): {what} cannot run in CI"
        );
        eprintln!("!! SKIPPED: {what} needs python3 with pymavlink (pip install pymavlink)");
    }
    ok
}

/// Converts the sample into a recording of `format` and scores it against the sample's truth.
pub fn convert_and_eval(
    format: &str,
    extra: &[&str],
) -> (tempfile::TempDir, std::path::PathBuf, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let input = sample();
    let mut args = vec![
        "convert",
        "--input",
        s(&input),
        "--out",
        s(&rec),
        "--format",
        format,
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = balltrack(&args);
    assert_eq!(code, 0, "{err}");
    let t = sample().join("truth.json");
    // The recording's frames are named by sequence number; the truth matches them by frame index.
    let (code, out, err) = balltrack(&["eval", "--input", s(&rec), "--truth", s(&t), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v = serde_json::from_str(out.trim()).unwrap();
    (dir, rec, v)
}
