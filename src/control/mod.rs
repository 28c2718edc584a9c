//! The pointing law: from the ball's pixel position to pan/tilt commands that put the laser on it.
//!
//! The camera rides on the gimbal with the laser, so the ball's angular offset from the laser's aim point
//! *is* the remaining pointing error. The controller turns it into a pan/tilt rate, proportional plus
//! integral (the integral removes the lag on a steadily moving ball), with a deadband against jitter, a
//! rate limit, and anti-windup (the integral stops while the rate is limited or the command sits at a
//! limit). When the ball is lost the gimbal holds still for a while, then returns slowly to park.
//! Gains are justified by the closed-loop simulation in [`sim`].

pub mod sim;

use serde::{Deserialize, Serialize};

/// The camera model, which lives with the geometry.
pub use crate::geometry::Intrinsics;

/// Controller settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Proportional gain, 1/s: the share of the position residual taken per second (`kp * dt` per frame).
    pub kp: f64,
    /// Integral gain, 1/s²: how fast the residual is integrated into the ball's rate estimate.
    pub ki: f64,
    /// How far ahead (s) the command leads the estimate: camera latency plus servo lag.
    pub lead_s: f64,
    /// Frames between the exposure of a frame and the command computed from it.
    pub latency_frames: usize,
    /// The servos' time constant (s): the controller follows where the gimbal really is, not where it
    /// was told to be.
    pub servo_tau_s: f64,
    /// Errors smaller than this (degrees) are treated as zero, so a held ball does not make the servos hunt.
    pub deadband_deg: f64,
    /// Fastest commanded rate, degrees per second.
    pub max_rate_deg_s: f64,
    /// The laser's aim point relative to the camera axis, pan degrees (boresight calibration).
    pub boresight_pan_deg: f64,
    /// The laser's aim point relative to the camera axis, tilt degrees.
    pub boresight_tilt_deg: f64,
    /// After the ball is lost, hold this long (seconds) before returning to park.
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
            // From the simulation's gain grid (`cargo test --release --lib sweep -- --ignored --nocapture`):
            // 10 degree step settles in 0.17 s with < 1 % overshoot, a 30 degree/s swing is on target in
            // every frame after the first second. The lead is latency + servo lag + the frame of hold.
            kp: 9.0,
            ki: 120.0,
            lead_s: 0.1,
            latency_frames: 1,
            servo_tau_s: 0.04,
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

impl ControllerConfig {
    /// Checks the ranges; the message names the field.
    ///
    /// # Errors
    /// A message naming the bad field.
    pub fn validate(&self) -> Result<(), String> {
        let vals = [
            self.kp,
            self.ki,
            self.lead_s,
            self.servo_tau_s,
            self.deadband_deg,
            self.max_rate_deg_s,
            self.lost_hold_s,
            self.park_rate_deg_s,
        ];
        if vals.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err("controller: kp, ki, lead_s, deadband_deg, max_rate_deg_s, lost_hold_s and park_rate_deg_s must be finite and >= 0".into());
        }
        for (name, (lo, hi)) in [
            ("pan_limits_deg", self.pan_limits_deg),
            ("tilt_limits_deg", self.tilt_limits_deg),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(format!(
                    "controller.{name}: need low < high, got ({lo}, {hi})"
                ));
            }
        }
        Ok(())
    }
}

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

/// One axis of the ball's direction estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisEstimate {
    /// Direction, degrees.
    pos_deg: f64,
    /// Rate, degrees/s.
    rate_deg_s: f64,
}

/// The longest frame interval the controller integrates over, s.
const MAX_DT_S: f64 = 0.5;
/// Gimbal positions remembered, to know where it pointed when a frame was taken.
const HISTORY_LEN: usize = 8;
/// How far beyond the reachable range the estimate may run before anti-windup pulls it back, degrees.
const WINDUP_MARGIN_DEG: f64 = 10.0;

/// The pointing controller.
///
/// Per axis it estimates where the ball is (the gimbal angle when the frame was taken, plus the error
/// seen in it) and how fast it moves, with a proportional-integral update of that estimate (`kp` on the
/// position residual, `ki` integrating the residual into the rate), and commands the estimate led by
/// `lead_s` (camera latency plus servo lag), so a moving ball is not chased from behind.
#[derive(Debug, Clone)]
pub struct PointingController {
    cfg: ControllerConfig,
    cmd: GimbalAngles,
    /// Ball direction estimate, pan and tilt.
    est: Option<[AxisEstimate; 2]>,
    /// Where the gimbal is believed to be (the commands through the servo model).
    actual: GimbalAngles,
    /// Past values of `actual`, newest last, to know where the gimbal pointed when a frame was taken.
    history: std::collections::VecDeque<GimbalAngles>,
    lost_s: f64,
}

impl PointingController {
    /// A controller starting at the park position.
    pub fn new(cfg: ControllerConfig) -> Self {
        let cmd = GimbalAngles::new(cfg.park_pan_deg, cfg.park_tilt_deg);
        PointingController {
            cfg,
            cmd,
            actual: cmd,
            est: None,
            history: std::collections::VecDeque::new(),
            lost_s: 0.0,
        }
    }

    /// The current command.
    pub fn command(&self) -> GimbalAngles {
        self.cmd
    }

    /// Starts from this gimbal position (e.g. the servos' current angles).
    pub fn set_command(&mut self, pan_deg: f64, tilt_deg: f64) {
        if pan_deg.is_finite() && tilt_deg.is_finite() {
            self.cmd = GimbalAngles::new(
                pan_deg.clamp(self.cfg.pan_limits_deg.0, self.cfg.pan_limits_deg.1),
                tilt_deg.clamp(self.cfg.tilt_limits_deg.0, self.cfg.tilt_limits_deg.1),
            );
            self.actual = self.cmd;
            self.history.clear();
        }
    }

    /// One frame: the ball as seen (`None` when not seen; non-finite values count as not seen), `dt`
    /// seconds since the last frame.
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
        let result = match ball.filter(BallSighting::is_usable) {
            None => self.lost(dt),
            Some(b) => self.seen(b, intr, dt),
        };
        self.follow_servos(dt);
        result
    }

    /// Where the gimbal pointed when this frame was exposed.
    fn at_capture(&self) -> GimbalAngles {
        self.history
            .iter()
            .rev()
            .nth(self.cfg.latency_frames)
            .or(self.history.front())
            .copied()
            .unwrap_or(self.actual)
    }

    /// No ball: hold for `lost_hold_s`, then return slowly to park.
    fn lost(&mut self, dt: f64) -> PointingCommand {
        let c = &self.cfg;
        self.lost_s += dt;
        self.est = None;
        if self.lost_s > c.lost_hold_s {
            let step = c.park_rate_deg_s * dt;
            self.cmd.pan_deg += (c.park_pan_deg - self.cmd.pan_deg).clamp(-step, step);
            self.cmd.tilt_deg += (c.park_tilt_deg - self.cmd.tilt_deg).clamp(-step, step);
        }
        PointingCommand {
            pan_deg: self.cmd.pan_deg,
            tilt_deg: self.cmd.tilt_deg,
            on_target: false,
            error_deg: None,
        }
    }

    /// The ball seen: update the estimate and command it, led by `lead_s`.
    fn seen(&mut self, b: BallSighting, intr: &Intrinsics, dt: f64) -> PointingCommand {
        let at_capture = self.at_capture();
        let c = &self.cfg;
        self.lost_s = 0.0;
        let (x, y, r) = (b.x_px, b.y_px, b.r_px);
        let (bp, bt) = intr.angles_from_pixel(x, y);
        let e = GimbalAngles::new(bp - c.boresight_pan_deg, bt - c.boresight_tilt_deg);
        let (ax, ay) = intr.pixel_from_angles(c.boresight_pan_deg, c.boresight_tilt_deg);
        let on_target = (ax - x).hypot(ay - y) <= r;
        let dead = |v: f64| if v.abs() < c.deadband_deg { 0.0 } else { v };
        let seen = [
            at_capture.pan_deg + dead(e.pan_deg),
            at_capture.tilt_deg + dead(e.tilt_deg),
        ];
        let fresh = |pos_deg| AxisEstimate {
            pos_deg,
            rate_deg_s: 0.0,
        };
        let mut est = self.est.unwrap_or([fresh(seen[0]), fresh(seen[1])]);
        let mut target = [0.0; 2];
        for k in 0..2 {
            let AxisEstimate {
                pos_deg: pos,
                rate_deg_s: rate,
            } = est[k];
            let pred = pos + rate * dt;
            let resid = seen[k] - pred;
            let new_rate = (rate + c.ki * resid * dt).clamp(-c.max_rate_deg_s, c.max_rate_deg_s);
            let new_pos = pred + (c.kp * dt).min(1.0) * resid;
            est[k] = AxisEstimate {
                pos_deg: new_pos,
                rate_deg_s: new_rate,
            };
            target[k] = new_pos + new_rate * c.lead_s;
        }
        // Slew limit on the command itself, then the position limits.
        let lim = c.max_rate_deg_s * dt;
        let step = |cur: f64, want: f64, (lo, hi): (f64, f64)| {
            (cur + (want - cur).clamp(-lim, lim)).clamp(lo, hi)
        };
        let next = GimbalAngles::new(
            step(self.cmd.pan_deg, target[0], c.pan_limits_deg),
            step(self.cmd.tilt_deg, target[1], c.tilt_limits_deg),
        );
        // Anti-windup: an estimate that runs away beyond the reachable range is pulled back.
        let m = WINDUP_MARGIN_DEG;
        est[0].pos_deg = est[0]
            .pos_deg
            .clamp(c.pan_limits_deg.0 - m, c.pan_limits_deg.1 + m);
        est[1].pos_deg = est[1]
            .pos_deg
            .clamp(c.tilt_limits_deg.0 - m, c.tilt_limits_deg.1 + m);
        self.est = Some(est);
        self.cmd = next;
        PointingCommand {
            pan_deg: next.pan_deg,
            tilt_deg: next.tilt_deg,
            on_target,
            error_deg: Some(e),
        }
    }

    /// Moves the believed gimbal position through the servo model and remembers it.
    fn follow_servos(&mut self, dt: f64) {
        let c = &self.cfg;
        let k = if c.servo_tau_s > 0.0 {
            1.0 - (-dt / c.servo_tau_s).exp()
        } else {
            1.0
        };
        self.actual = GimbalAngles::new(
            self.actual.pan_deg + (self.cmd.pan_deg - self.actual.pan_deg) * k,
            self.actual.tilt_deg + (self.cmd.tilt_deg - self.actual.tilt_deg) * k,
        );
        self.history.push_back(self.actual);
        while self.history.len() > HISTORY_LEN {
            self.history.pop_front();
        }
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
}
