//! The devices of balltrack's laser gimbal. This crate is the only code that touches `/sys`, `/dev` or termios.
//!
//! * [`pwm`]: one PWM output, as a trait with a Linux sysfs backend ([`pwm::SysfsPwm`], with an
//!   injectable root so tests run it against a fake tree) and a recording fake (`pwm::MockPwm`, feature `testing`).
//! * [`servo`]: a hobby servo on a PWM output: calibration, limits, slew, angle to pulse.
//! * [`rangefinder`]: the UT390B laser rangefinder on a UART: protocol, driver, pty simulator.
//! * [`camera`]: the camera trait, the V4L2 backend (feature `v4l2`), a scripted fake, and capture
//!   logic that survives timeouts, dropped frames and unplugging.
//! * [`clock`]: the one monotonic clock, with a manual fake.
//! * [`mavlink`]: the Pixhawk over MAVLink 2 (serial or UDP): heartbeat, boot clock, attitude.
#![deny(missing_docs)]

pub mod camera;
pub mod clock;
pub mod mavlink;
pub mod pwm;
pub mod rangefinder;
pub mod servo;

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
