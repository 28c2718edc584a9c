//! The devices of balltrack's laser gimbal. This crate is the only code that touches `/sys`.
//!
//! * [`pwm`]: one PWM output, as a trait with a Linux sysfs backend ([`pwm::SysfsPwm`], with an
//!   injectable root so tests run it against a fake tree) and a recording fake ([`pwm::MockPwm`]).
//! * [`servo`]: a hobby servo on a PWM output: calibration, limits, slew, angle to pulse.
#![deny(missing_docs)]

pub mod pwm;
pub mod servo;
