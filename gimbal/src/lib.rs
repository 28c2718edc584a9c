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
