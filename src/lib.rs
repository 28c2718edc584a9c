//! balltrack: finds a neon-pink ball in camera frames, fast enough for a BeagleBone Black.
//!
//! * [`vision`]: the per-frame kernels (colour table, morphology, blur, Hough, filter). No clocks, no devices.
//! * [`config`]: the TOML configuration of `balltrack run`.
//! * [`control`]: the pointing law (PI on the angular error) and its closed-loop simulation.
//! * [`flight`]: the onboard loop of `balltrack run` as a library, generic over its devices and clock.
//! * [`geometry`]: frames, and the ball's 3-D position from gimbal angles and laser range.
//! * [`sync`]: Pixhawk time from the power LED filmed at start-up.
//! * [`telemetry`]: reading logs back, whole or cut by a crash.
//! * [`training`]: training the colour classifier (SVM), labelling from truth, hard negative mining.
//! * [`tracking`]: the ACQUIRE / TRACK / LOST state machine around the detector.
//! * [`frames`]: frame sources (image files, MJPEG streams) and JPEG handling.
//! * [`truth`]: ground-truth files and scoring.
//! * [`capture`]: a camera capture session as a frame source.
//! * [`os`]: what the process asks of the scheduler for its background threads.
//! * [`sim`]: the virtual flight: the real loop on a rendered camera that sees what the gimbal points at.
//! * [`output`]: the per-frame CSV record.
//! * [`record`]: what the loop logs and counts per frame ([`record::FrameRecord`], [`record::health::Health`]) and the sinks it hands each frame to: below both `flight` and `view`.
//! * [`recording`]: recordings of camera payloads, replayable with their timestamps (in [`frames`]).
#![deny(missing_docs)]

pub mod capture;
pub mod config;
pub mod control;
pub mod flight;
pub mod frames;
pub mod geometry;
pub mod icount;
pub mod os;
pub mod output;
pub mod record;
pub use frames::recording;
pub mod sim;
pub mod sync;
pub mod telemetry;
pub mod tracking;
pub mod training;
pub mod truth;
pub mod view;
pub mod vision;

#[cfg(test)]
mod build_checks {
    /// The test command (`cargo test --profile bench`) builds this crate with overflow checks and
    /// debug assertions (Cargo.toml's bench profile): arithmetic that overflows in a test panics.
    #[test]
    #[cfg_attr(
        target_arch = "arm",
        ignore = "the board suite is built as the board's program is (release: no checks)"
    )]
    fn the_tests_run_with_overflow_checks_and_debug_assertions() {
        let asserted = std::panic::catch_unwind(|| debug_assert!(std::hint::black_box(false)));
        assert!(
            asserted.is_err(),
            "a failed debug_assert! did not panic: debug assertions are off"
        );
        let sum =
            std::panic::catch_unwind(|| std::hint::black_box(u8::MAX) + std::hint::black_box(1u8));
        assert!(
            sum.is_err(),
            "u8::MAX + 1 did not panic: overflow checks are off"
        );
    }
}
