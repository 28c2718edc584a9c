//! The pointing law: from the ball's pixel position to pan/tilt commands that put the laser on it.
//!
//! The camera rides on the gimbal with the laser, and both lag: a frame reaches the loop a camera
//! latency after its exposure, and the servos follow a command with their own lag. So the law works
//! in the vehicle's frame and in time, per frame:
//! 1. where the gimbal pointed *at the frame's exposure* ([`gimbal_model`]: the commands issued, with
//!    their times, through the servos' first-order lag);
//! 2. the ball's direction in the vehicle's frame: those angles composed with the ball's offset in the
//!    image through the intrinsics ([`direction`]);
//! 3. a small Kalman filter of angle, rate and acceleration per axis on the frames' timestamps
//!    ([`estimator`]);
//! 4. the command: the direction predicted for the middle of the time the command will be held (from
//!    its arrival, a camera latency after the exposure, to the next one), plus the predicted rate
//!    times the servo time constant (so a first-order servo following it has no steady lag).
//!
//! The deadband (a command change smaller than it is not sent, so a held ball does not make the
//! servos hunt), the rate limit, the position limits and NaN safety act on the command. Nothing
//! integrates the pointing error, so a command held at a limit winds nothing up: the estimate stays
//! the ball's measured direction and the gimbal follows as soon as the ball is back in reach. Through a
//! short gap in the detections (`coast_s`) the gimbal keeps following the prediction; after that it
//! holds still for `lost_hold_s`, then returns slowly to park. The settings are justified by the
//! closed-loop simulation in [`sim`] and the virtual flights (`balltrack sim`).

pub mod direction;
pub mod estimator;
pub mod gimbal_model;
pub mod sim;

use estimator::{DirectionEstimator, EstimatorSettings};
use gimbal_model::GimbalModel;
use serde::{Deserialize, Serialize};

/// The camera model, which lives with the geometry.
pub use crate::geometry::Intrinsics;

/// Controller settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// From the middle of a frame's exposure to its command reaching the servos, s (the camera's
    /// latency plus the processing).
    pub latency_s: f64,
    /// The servos' time constant (s): the controller follows where the gimbal really is, not where it
    /// was told to be, and leads its commands by this times the ball's rate.
    pub servo_tau_s: f64,
    /// Standard deviation of one measured ball direction, degrees (detection noise through the lens).
    pub meas_noise_deg: f64,
    /// How hard the ball's motion changes: its jerk's spread over one second, degrees/s³ (the
    /// estimator's one tuning knob: larger follows manoeuvres faster and passes more noise).
    pub jerk_deg_s3: f64,
    /// After the ball is lost, keep following its predicted direction this long, s.
    pub coast_s: f64,
    /// Command changes smaller than this (degrees) are not sent, so a held ball does not make the
    /// servos hunt.
    pub deadband_deg: f64,
    /// Fastest commanded rate, degrees per second.
    pub max_rate_deg_s: f64,
    /// The laser's aim point relative to the camera axis, pan degrees (boresight calibration).
    pub boresight_pan_deg: f64,
    /// The laser's aim point relative to the camera axis, tilt degrees.
    pub boresight_tilt_deg: f64,
    /// After the ball is lost (and the coast is over), hold this long (seconds) before returning to
    /// park.
    pub lost_hold_s: f64,
    /// Rate of the return to park, degrees per second.
    pub park_rate_deg_s: f64,
    /// Park pan angle, degrees.
    pub park_pan_deg: f64,
    /// Park tilt angle, degrees.
    pub park_tilt_deg: f64,
    /// Command limits (the servos clamp as well): lowest and highest pan, degrees.
    pub pan_limits_deg: (f64, f64),
    /// Lowest and highest tilt, degrees.
    pub tilt_limits_deg: (f64, f64),
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            // The latency and the servo lag are the hardware's (the C920's 40 ms at 30 fps; a
            // hobby servo's 40 ms): measure them, do not tune them. The noise is the detector's
            // (0.02-0.04 deg at 640x480 on the virtual flights). The jerk is the one gain, chosen on
            // the gain grid (`cargo test --profile bench --lib control::sim::sweep -- --ignored
            // --nocapture`) and the virtual flights on seeds other than the shipped scenarios': see
            // README "Virtual flight".
            latency_s: 0.04,
            servo_tau_s: 0.04,
            meas_noise_deg: 0.03,
            jerk_deg_s3: 50.0,
            coast_s: 0.15,
            deadband_deg: 0.05,
            max_rate_deg_s: 240.0,
            boresight_pan_deg: 0.0,
            boresight_tilt_deg: 0.0,
            lost_hold_s: 1.0,
            park_rate_deg_s: 10.0,
            park_pan_deg: 0.0,
            park_tilt_deg: 0.0,
            pan_limits_deg: (-45.0, 45.0),
            tilt_limits_deg: (-45.0, 45.0),
        }
    }
}

/// A `[controller]` setting that cannot be used; the message starts with its key.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControllerConfigError {
    /// A time, a deadband or a rate that is negative or not a number.
    #[error("controller: latency_s, servo_tau_s, coast_s, deadband_deg, max_rate_deg_s, lost_hold_s and park_rate_deg_s must be finite and >= 0")]
    Negative,
    /// A noise figure that is not a positive number.
    #[error("controller: meas_noise_deg and jerk_deg_s3 must be finite and > 0")]
    NotPositive,
    /// Limits that are not a range.
    #[error("controller.{name}: need low < high, got ({lo}, {hi})")]
    Limits {
        /// The field (`pan_limits_deg`).
        name: &'static str,
        /// Its low end, degrees.
        lo: f64,
        /// Its high end, degrees.
        hi: f64,
    },
}

impl ControllerConfig {
    /// Checks the ranges; the message names the field.
    ///
    /// # Errors
    /// [`ControllerConfigError`], naming the bad field.
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        let vals = [
            self.latency_s,
            self.servo_tau_s,
            self.coast_s,
            self.deadband_deg,
            self.max_rate_deg_s,
            self.lost_hold_s,
            self.park_rate_deg_s,
        ];
        if vals.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(ControllerConfigError::Negative);
        }
        if [self.meas_noise_deg, self.jerk_deg_s3]
            .iter()
            .any(|v| !v.is_finite() || *v <= 0.0)
        {
            return Err(ControllerConfigError::NotPositive);
        }
        for (name, (lo, hi)) in [
            ("pan_limits_deg", self.pan_limits_deg),
            ("tilt_limits_deg", self.tilt_limits_deg),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ControllerConfigError::Limits { name, lo, hi });
            }
        }
        Ok(())
    }

    fn estimator(&self) -> EstimatorSettings {
        EstimatorSettings {
            meas_noise_deg: self.meas_noise_deg,
            jerk_deg_s3: self.jerk_deg_s3,
            initial_rate_deg_s: INITIAL_RATE_DEG_S,
            initial_accel_deg_s2: INITIAL_ACCEL_DEG_S2,
            reseed_sigmas: RESEED_SIGMAS,
            reseed_min_deg: RESEED_MIN_DEG,
        }
    }
}

/// The spread of a newly seen ball's rate, degrees/s.
const INITIAL_RATE_DEG_S: f64 = 60.0;
/// The spread of its acceleration, degrees/s².
const INITIAL_ACCEL_DEG_S2: f64 = 200.0;
/// A direction this many standard deviations off the prediction is a new ball.
const RESEED_SIGMAS: f64 = 8.0;
/// ... and at least this far off, degrees.
const RESEED_MIN_DEG: f64 = 3.0;

/// Pan and tilt angles, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct GimbalAngles {
    /// Pan, degrees.
    pub pan_deg: f64,
    /// Tilt, degrees.
    pub tilt_deg: f64,
}

impl GimbalAngles {
    /// These angles.
    pub const fn new(pan_deg: f64, tilt_deg: f64) -> GimbalAngles {
        GimbalAngles { pan_deg, tilt_deg }
    }
}

/// The ball as seen in a frame: centre and radius, px of that frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallSighting {
    /// Centre column, px.
    pub x_px: f64,
    /// Centre row, px.
    pub y_px: f64,
    /// Radius, px.
    pub r_px: f64,
}

impl BallSighting {
    /// A sighting at `(x, y)` with radius `r`, px.
    pub const fn new(x_px: f64, y_px: f64, r_px: f64) -> BallSighting {
        BallSighting { x_px, y_px, r_px }
    }

    fn is_usable(&self) -> bool {
        self.x_px.is_finite() && self.y_px.is_finite() && self.r_px.is_finite() && self.r_px > 0.0
    }
}

/// What the controller asks for in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PointingCommand {
    /// Pan, degrees (always finite and inside the limits).
    pub pan_deg: f64,
    /// Tilt, degrees.
    pub tilt_deg: f64,
    /// The aim point lies inside the ball's disc in this frame.
    pub on_target: bool,
    /// The pointing error when the ball was seen, degrees.
    pub error_deg: Option<GimbalAngles>,
}

/// The longest frame interval the controller integrates over, s.
const MAX_DT_S: f64 = 0.5;

/// The pointing controller: see the module's documentation.
///
/// Its clock is the frames' exposure times (the sum of the `dt`s it is given, which the loop takes
/// from the frames' timestamps, so a dropped frame shows as a longer step).
#[derive(Debug, Clone)]
pub struct PointingController {
    cfg: ControllerConfig,
    cmd: GimbalAngles,
    /// The exposure time of the current frame, s.
    t_s: f64,
    /// The commands issued, through the servos' lag.
    gimbal: GimbalModel,
    /// The ball's direction in the vehicle's frame.
    est: DirectionEstimator,
    lost_s: f64,
    /// Where to look while the ball is not seen, for the next frame only (a formation cue's
    /// direction, [`PointingController::look_while_lost`]).
    aim: Option<GimbalAngles>,
}

impl PointingController {
    /// A controller starting at the park position.
    pub fn new(cfg: ControllerConfig) -> Self {
        let cmd = GimbalAngles::new(cfg.park_pan_deg, cfg.park_tilt_deg);
        PointingController {
            gimbal: GimbalModel::at_rest([cmd.pan_deg, cmd.tilt_deg], 0.0, cfg.servo_tau_s),
            est: DirectionEstimator::new(cfg.estimator()),
            cfg,
            cmd,
            t_s: 0.0,
            lost_s: 0.0,
            aim: None,
        }
    }

    /// How long the ball has not been seen, s (0 while it is).
    pub fn lost_for_s(&self) -> f64 {
        self.lost_s
    }

    /// Where to look in the next frame if the ball is not seen in it and the prediction has
    /// coasted out: the command goes there (within the limits) instead of holding and parking.
    /// Not a number: ignored.
    pub fn look_while_lost(&mut self, pan_deg: f64, tilt_deg: f64) {
        let c = &self.cfg;
        self.aim = (pan_deg.is_finite() && tilt_deg.is_finite()).then(|| {
            GimbalAngles::new(
                pan_deg.clamp(c.pan_limits_deg.0, c.pan_limits_deg.1),
                tilt_deg.clamp(c.tilt_limits_deg.0, c.tilt_limits_deg.1),
            )
        });
    }

    /// The current command.
    pub fn command(&self) -> GimbalAngles {
        self.cmd
    }

    /// Starts from this gimbal position (e.g. the servos' current angles), at rest, with no ball.
    pub fn set_command(&mut self, pan_deg: f64, tilt_deg: f64) {
        if pan_deg.is_finite() && tilt_deg.is_finite() {
            self.cmd = GimbalAngles::new(
                pan_deg.clamp(self.cfg.pan_limits_deg.0, self.cfg.pan_limits_deg.1),
                tilt_deg.clamp(self.cfg.tilt_limits_deg.0, self.cfg.tilt_limits_deg.1),
            );
            let at = [self.cmd.pan_deg, self.cmd.tilt_deg];
            self.gimbal = GimbalModel::at_rest(at, self.t_s, self.cfg.servo_tau_s);
            self.est.reset();
        }
    }

    /// One frame: the ball as seen (`None` when not seen; non-finite values count as not seen), `dt`
    /// seconds since the last frame's exposure.
    pub fn update(
        &mut self,
        ball: Option<BallSighting>,
        intr: &Intrinsics,
        dt: f64,
    ) -> PointingCommand {
        let dt = if dt.is_finite() && dt > 0.0 {
            dt.min(MAX_DT_S)
        } else {
            0.0
        };
        self.t_s += dt;
        let aim = self.aim.take();
        let result = match ball.filter(BallSighting::is_usable) {
            None => self.lost(dt, aim),
            Some(b) => self.seen(b, intr, dt),
        };
        let arrives = self.t_s + self.cfg.latency_s;
        self.gimbal
            .command(arrives, [self.cmd.pan_deg, self.cmd.tilt_deg]);
        result
    }

    /// No ball: follow the prediction through a short gap; then look where `aim` says when it says
    /// anything, else hold for `lost_hold_s`, then return slowly to park.
    fn lost(&mut self, dt: f64, aim: Option<GimbalAngles>) -> PointingCommand {
        let c = &self.cfg;
        self.lost_s += dt;
        if self.est.is_tracking() && self.lost_s <= c.coast_s {
            self.aim(dt);
        } else if let Some(a) = aim {
            self.est.reset();
            self.cmd = a;
        } else {
            self.est.reset();
            if self.lost_s > c.coast_s + c.lost_hold_s {
                let step = c.park_rate_deg_s * dt;
                self.cmd.pan_deg += (c.park_pan_deg - self.cmd.pan_deg).clamp(-step, step);
                self.cmd.tilt_deg += (c.park_tilt_deg - self.cmd.tilt_deg).clamp(-step, step);
            }
        }
        PointingCommand {
            pan_deg: self.cmd.pan_deg,
            tilt_deg: self.cmd.tilt_deg,
            on_target: false,
            error_deg: None,
        }
    }

    /// The ball seen: its direction in the vehicle's frame into the estimate, and the command.
    fn seen(&mut self, b: BallSighting, intr: &Intrinsics, dt: f64) -> PointingCommand {
        self.lost_s = 0.0;
        let c = &self.cfg;
        let (x, y, r) = (b.x_px, b.y_px, b.r_px);
        let (bp, bt) = intr.angles_from_pixel(x, y);
        let e = GimbalAngles::new(bp - c.boresight_pan_deg, bt - c.boresight_tilt_deg);
        let (ax, ay) = intr.pixel_from_angles(c.boresight_pan_deg, c.boresight_tilt_deg);
        let in_frame = (ax - x).hypot(ay - y) <= r;
        let at_exposure = self.gimbal.angles_at(self.t_s);
        let dir = direction::in_mount(at_exposure, [bp, bt]);
        self.est.measure(self.t_s, dir);
        self.aim(dt);
        let ball_deg = (r / intr.fx).atan().to_degrees();
        PointingCommand {
            pan_deg: self.cmd.pan_deg,
            tilt_deg: self.cmd.tilt_deg,
            on_target: in_frame && self.holds(ball_deg, dt),
            error_deg: Some(e),
        }
    }

    /// Whether the laser is predicted on the ball (within `ball_deg` of its centre) from this
    /// command's arrival to the next one's.
    fn holds(&self, ball_deg: f64, dt: f64) -> bool {
        let c = &self.cfg;
        let arrives = self.t_s + c.latency_s;
        let cmd = [self.cmd.pan_deg, self.cmd.tilt_deg];
        [arrives, arrives + dt].iter().all(|&t| {
            let (Some(ball), g) = (self.est.at(t), self.gimbal.angles_with(arrives, cmd, t)) else {
                return false;
            };
            let dp = (ball[0].pos_deg - c.boresight_pan_deg - g[0]) * g[1].to_radians().cos();
            let dtilt = ball[1].pos_deg - c.boresight_tilt_deg - g[1];
            dp.hypot(dtilt) <= ball_deg
        })
    }

    /// Commands the predicted direction for the middle of the time this command will be held,
    /// led by the servo lag times the predicted rate; deadband, rate limit and limits applied.
    fn aim(&mut self, dt: f64) {
        let c = &self.cfg;
        let mid = self.t_s + c.latency_s + dt / 2.0;
        let Some(st) = self.est.at(mid) else {
            return;
        };
        let want = [
            st[0].pos_deg + c.servo_tau_s * st[0].rate_deg_s - c.boresight_pan_deg,
            st[1].pos_deg + c.servo_tau_s * st[1].rate_deg_s - c.boresight_tilt_deg,
        ];
        let lim = c.max_rate_deg_s * dt;
        let step = |cur: f64, want: f64, (lo, hi): (f64, f64)| {
            if !want.is_finite() || (want - cur).abs() < c.deadband_deg {
                return cur;
            }
            (cur + (want - cur).clamp(-lim, lim)).clamp(lo, hi)
        };
        self.cmd = GimbalAngles::new(
            step(self.cmd.pan_deg, want[0], c.pan_limits_deg),
            step(self.cmd.tilt_deg, want[1], c.tilt_limits_deg),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_and_angle_round_trip() {
        let i = Intrinsics::c920(640, 480);
        for (x, y) in [(320.0, 240.0), (10.0, 470.0), (630.0, 5.0)] {
            let (p, t) = i.angles_from_pixel(x, y);
            let (x2, y2) = i.pixel_from_angles(p, t);
            assert!((x - x2).abs() < 1e-9 && (y - y2).abs() < 1e-9);
        }
        let (p, t) = i.angles_from_pixel(i.cx, i.cy);
        assert!(p.abs() < 1e-12 && t.abs() < 1e-12);
        let (p, _) = i.angles_from_pixel(i.cx + i.fx, i.cy);
        assert!((p - 45.0).abs() < 1e-9);
    }

    #[test]
    fn a_ball_tracked_to_the_limit_then_nan_input_never_drives_the_command_past_it() {
        let cfg = ControllerConfig::default();
        let mut c = PointingController::new(cfg.clone());
        let i = Intrinsics::c920(640, 480);
        // The ball runs right at 30 deg/s from 30 deg: the gimbal follows it to the 45 degree limit.
        for k in 0..60 {
            let ball = 30.0 + k as f64;
            let (x, y) = i.pixel_from_angles(ball - c.command().pan_deg, 0.0);
            let o = c.update(Some(BallSighting::new(x, y, 4.0)), &i, 1.0 / 30.0);
            assert!(o.pan_deg <= cfg.pan_limits_deg.1, "{o:?}");
        }
        assert_eq!(c.command().pan_deg, cfg.pan_limits_deg.1);
        for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
            for dt in [1.0 / 30.0, bad] {
                let o = c.update(Some(BallSighting::new(bad, bad, bad)), &i, dt);
                assert!(o.pan_deg.is_finite() && o.tilt_deg.is_finite(), "{o:?}");
                assert!(o.pan_deg <= cfg.pan_limits_deg.1 && !o.on_target, "{o:?}");
            }
        }
    }

    #[test]
    fn lost_ball_holds_then_returns_to_park_slowly() {
        let cfg = ControllerConfig::default();
        let mut c = PointingController::new(cfg.clone());
        let i = Intrinsics::c920(640, 480);
        c.set_command(20.0, -10.0);
        for _ in 0..29 {
            let o = c.update(None, &i, 1.0 / 30.0);
            assert_eq!(
                (o.pan_deg, o.tilt_deg),
                (20.0, -10.0),
                "holds for lost_hold_s"
            );
        }
        let mut last = c.command().pan_deg;
        for _ in 0..30 {
            let o = c.update(Some(BallSighting::new(f64::NAN, 1.0, 1.0)), &i, 1.0 / 30.0);
            assert!((last - o.pan_deg).abs() <= cfg.park_rate_deg_s / 30.0 + 1e-9);
            last = o.pan_deg;
        }
        assert!(last < 20.0 && last > 0.0);
    }

    /// A cue's direction, given while the ball is not seen, is where the gimbal looks once the
    /// prediction has coasted out: within the limits however wild, never a number it is not.
    #[test]
    fn while_lost_the_gimbal_looks_where_it_is_told_within_its_limits() {
        let cfg = ControllerConfig::default();
        let mut c = PointingController::new(cfg.clone());
        let i = Intrinsics::c920(640, 480);
        c.set_command(0.0, 0.0);
        c.look_while_lost(12.0, -4.0);
        let o = c.update(None, &i, 1.0 / 30.0);
        assert_eq!((o.pan_deg, o.tilt_deg), (12.0, -4.0));
        // For one frame only: without it the command holds there.
        let o = c.update(None, &i, 1.0 / 30.0);
        assert_eq!((o.pan_deg, o.tilt_deg), (12.0, -4.0));
        c.look_while_lost(1e9, -1e9);
        let o = c.update(None, &i, 1.0 / 30.0);
        assert_eq!(
            (o.pan_deg, o.tilt_deg),
            (cfg.pan_limits_deg.1, cfg.tilt_limits_deg.0)
        );
        for bad in [f64::NAN, f64::INFINITY] {
            c.look_while_lost(bad, 0.0);
            let o = c.update(None, &i, 1.0 / 30.0);
            assert_eq!(
                (o.pan_deg, o.tilt_deg),
                (cfg.pan_limits_deg.1, cfg.tilt_limits_deg.0)
            );
        }
        assert!(c.lost_for_s() > 0.1);
        // Seen again: the ball, not the cue, and the loss is over.
        let (x, y) = i.pixel_from_angles(0.0, 0.0);
        c.look_while_lost(0.0, 0.0);
        c.update(Some(BallSighting::new(x, y, 4.0)), &i, 1.0 / 30.0);
        assert_eq!(c.lost_for_s(), 0.0);
    }
}
