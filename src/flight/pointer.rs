//! The pointer: the pointing law, the two servos it drives and the laser it aims. It knows whether
//! the gimbal holds the ball, and so which laser distances are the ball's.

use super::park::park_both;
use super::{laser::LaserLink, PanTilt};
use crate::control::{BallSighting, PointingController};
use crate::geometry::Intrinsics;
use crate::record::health::Health;
use crate::record::LaserFix;
use crate::tracking::TrackResult;
use gimbal::clock::{Clock, Timestamp};
use gimbal::pwm::PwmChannel;
use gimbal::servo::Servo;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// What the loop tells the pointing law besides the track, for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steer {
    /// Seconds since the last frame.
    pub dt_s: f64,
    /// Where to look (pan, tilt degrees) if the ball is not seen and the prediction has coasted
    /// out: a formation cue's direction.
    pub look_while_lost: Option<(f64, f64)>,
    /// Do not count the gimbal on target (so the laser is not fired): the track is one the
    /// formation's cue contradicts.
    pub hold_fire: bool,
}

/// The pointing law, the servos and the laser's aim.
pub struct Pointer<P: PwmChannel> {
    ctl: PointingController,
    servos: PanTilt<Servo<P>>,
    laser: LaserLink,
    /// Whether the last frame's command pointed at the ball (a laser distance is then the ball's).
    on_target: bool,
    /// How old a distance may be and still count, ms (`laser.max_age_ms`).
    max_age_ms: u64,
}

impl<P: PwmChannel> Pointer<P> {
    /// Starts the law from where the servos are.
    pub fn new(
        mut ctl: PointingController,
        servos: PanTilt<Servo<P>>,
        laser: LaserLink,
        max_age_ms: u64,
    ) -> Self {
        ctl.set_command(servos.pan.angle(), servos.tilt.angle());
        Pointer {
            ctl,
            servos,
            laser,
            on_target: false,
            max_age_ms,
        }
    }

    /// The latest distance, when fresh and measured on target by a gimbal that was still on
    /// target at the last frame: the ball's distance, before this frame's command.
    pub fn held_range(&self, now: Timestamp) -> Option<LaserFix> {
        let on = self.on_target;
        self.laser.latest(now).filter(|f| self.usable(f, on))
    }

    /// The latest distance, and the same when it is the ball's after this frame's command.
    pub fn ranges(&self, now: Timestamp) -> (Option<LaserFix>, Option<LaserFix>) {
        let laser = self.laser.latest(now);
        (laser, laser.filter(|f| self.usable(f, self.on_target)))
    }

    fn usable(&self, f: &LaserFix, on_target: bool) -> bool {
        f.age_ms <= self.max_age_ms && f.on_target && on_target
    }

    /// The pointing law and the servo writes for one frame, as `steer` says ([`Steer`]); returns
    /// the on-target flag. Starts again from the park position when the watchdog parked the servos;
    /// a failed write is counted in [`Health::pwm_errors`].
    pub fn point<C: Clock>(
        &mut self,
        res: &TrackResult,
        intr: &Intrinsics,
        steer: Steer,
        clock: &C,
        health: &Health,
    ) -> bool {
        let dt = steer.dt_s;
        let PanTilt { pan, tilt } = &mut self.servos;
        if health.watchdog_parked.swap(false, Ordering::Relaxed) {
            // The watchdog parked the servos behind our back: start again from there.
            let _ = park_both(pan, tilt);
            self.ctl.set_command(pan.angle(), tilt.angle());
        }
        let ball = res
            .filtered
            .map(|s| BallSighting::new(s.x as f64, s.y as f64, s.r as f64));
        if let Some((p, t)) = steer.look_while_lost {
            self.ctl.look_while_lost(p, t);
        }
        let cmd = self.ctl.update(ball, intr, dt);
        let on_target = cmd.on_target && !steer.hold_fire;
        self.laser.set_on_target(on_target, clock.now());
        let d = Duration::from_secs_f64(dt);
        if pan.command(cmd.pan_deg, d).is_err() | tilt.command(cmd.tilt_deg, d).is_err() {
            Health::count(&health.pwm_errors);
        }
        self.on_target = on_target;
        on_target
    }

    /// How long the ball has not been seen, s.
    pub fn lost_for_s(&self) -> f64 {
        self.ctl.lost_for_s()
    }

    /// The servos' angles `(pan, tilt)`, degrees.
    pub fn angles(&self) -> (f64, f64) {
        (self.servos.pan.angle(), self.servos.tilt.angle())
    }

    /// The servos.
    pub fn servos(&self) -> &PanTilt<Servo<P>> {
        &self.servos
    }

    /// Parks both servos; whether that worked.
    pub fn park(&mut self) -> bool {
        park_both(&mut self.servos.pan, &mut self.servos.tilt)
    }
}
