//! Tells the test suite whether the shared 2015 footage (`../shared/data`, beside the checkout on CI
//! and on developer machines) is there. Without it, the tests that need it are reported as *ignored*,
//! with the reason, in the test runner's summary, instead of passing without checking anything.
//! Under CI (the `CI` variable set) a missing copy stops the build: there it is a broken run.
//!
//! The `rerun-if` lines name exactly what this reads: the truth file and the `CI` variable. Without
//! them cargo would run this again, and rebuild the crate, whenever any file of the checkout changed
//! (a `sample.csv` written by the quick start). A checkout that gains `../shared` later is re-checked
//! once the truth file is there if it was watched, else after `touch build.rs`.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_data_missing)");
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=CI");
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let truth = Path::new(&manifest).join("../shared/data/stills/truth.json");
    if truth.is_file() {
        // Watched only when it is there: cargo reruns a script whose watched file is missing on
        // every build, which is the trap this avoids.
        println!("cargo::rerun-if-changed={}", truth.display());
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
        "cargo::warning=../shared/data not found: the tests that need it will be reported as ignored (touch build.rs once it is there)"
    );
}
