//! The devices of balltrack's laser gimbal. This crate is the only code that touches `/sys`, `/dev` or termios.
//!
//! * [`pwm`]: one PWM output, as a trait with a Linux sysfs backend ([`pwm::SysfsPwm`], with an
//!   injectable root so tests run it against a fake tree) and a recording fake ([`pwm::MockPwm`]).
//! * [`servo`]: a hobby servo on a PWM output: calibration, limits, slew, angle to pulse.
//! * [`rangefinder`]: the UT390B laser rangefinder on a UART: protocol, driver, pty simulator.
//! * [`clock`]: the one monotonic clock, with a manual fake.
#![deny(missing_docs)]

pub mod clock;
pub mod pwm;
pub mod rangefinder;
pub mod servo;
