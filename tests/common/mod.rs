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
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_balltrack")).args(args).output().expect("run balltrack");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A path as &str.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}
