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

/// `../shared/data`, when this checkout has it beside it (CI and developer machines do). Tests that
/// need it say so loudly and pass when it is absent, so the suite still runs from a bare clone.
pub fn shared_data() -> Option<PathBuf> {
    let p = repo().join("../shared/data");
    if p.join("stills/truth.json").is_file() {
        Some(p)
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
