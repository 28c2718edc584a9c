//! Tells the test suite whether the shared 2015 footage (`../shared/data`, beside the checkout on CI
//! and on developer machines) is there. Without it, the tests that need it are reported as *ignored*,
//! with the reason, in the test runner's summary, instead of passing without checking anything.
//! Under CI (the `CI` variable set) a missing copy stops the build: there it is a broken run.
//!
//! No `rerun-if` line is printed, so cargo runs this again whenever a file of the package changes
//! (a checkout that gains `../shared` later is re-checked at its next edit, or `touch build.rs`).

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_data_missing)");
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let truth = Path::new(&manifest).join("../shared/data/stills/truth.json");
    if truth.is_file() {
        return;
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "CI is set but {} is missing: the shared-data checks cannot run",
            truth.display()
        );
    }
    println!("cargo::rustc-cfg=shared_data_missing");
    println!(
        "cargo::warning=../shared/data not found: the tests that need it will be reported as ignored"
    );
}
