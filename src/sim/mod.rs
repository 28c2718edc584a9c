//! The virtual flight: the real onboard loop flown on a laptop, with a camera that sees what the
//! gimbal points at.
//!
//! * [`scenario`]: the scenario file (observer wobble, the ball's path, occluder, light, servo
//!   mechanics, camera latency, the laser), seeded.
//! * [`motion`]: the world's truth at any time; [`servo_model`]: the servos' mechanics;
//!   [`world`]: both together, the camera's pose and what the laser beam meets.
//! * [`scenery`] and [`render`]: real background and ball pixels rendered through the C920's
//!   intrinsics with exposure, motion blur and sensor noise.
//! * [`camera`]: the virtual camera, a [`crate::frames::FrameSource`] that reads the servo pulses
//!   back from the PWM outputs and moves the run's manual clock.
//! * [`laser`]: the UT390B on a virtual serial line, answering with what the beam meets.
//! * [`gps`]: the target aircraft's position as the observer receives it, for the cue.
//! * [`fly`]: the real [`crate::flight::Flight`] on all of it; [`figures`]: what came of it;
//!   [`overlay`]: frames with the truth and the loop's detection drawn on.
//!
//! None of this is on the board's frame path: the loop sees only its traits (frame source, PWM
//! channel, serial port, clock).

pub mod camera;
pub mod figures;
pub mod fly;
pub mod gps;
pub mod laser;
pub mod motion;
pub mod overlay;
pub mod render;
mod rng;
pub mod scenario;
pub mod scenery;
pub mod servo_model;
pub mod world;

pub use fly::{bundled_scenarios, flight_config, fly, fly_with, FlyError, Outcome};
pub use scenario::Scenario;
