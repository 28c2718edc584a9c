//! The world around the virtual camera: the servos' mechanics driven by the pulses the loop wrote,
//! the camera's pose at any recent instant, what the laser beam hits, and the truth of each frame.

use super::motion::{Motion, Pose};
use super::render::Instant;
use super::scenario::{LaserSpec, Scenario};
use super::servo_model::ServoModel;
use crate::control::Intrinsics;
use crate::flight::PanTilt;
use crate::geometry::{body_from_mount, mount_from_gimbal, ned_from_body, Mounting};
use nalgebra::{Rotation3, Vector3};
use std::collections::VecDeque;

/// The servos' mechanics are integrated in steps of this much, s.
pub const SUBSTEP_S: f64 = 0.001;
/// How much of the gimbal's past is kept (for exposures and latency), s.
const HISTORY_S: f64 = 0.5;

/// The rotation from NED to the camera's axes for an attitude and gimbal angles.
pub fn cam_from_ned(
    rpy_deg: [f64; 3],
    pan_deg: f64,
    tilt_deg: f64,
    m: &Mounting,
) -> Rotation3<f64> {
    let ned_from_cam = ned_from_body(rpy_deg[0], rpy_deg[1], rpy_deg[2])
        * body_from_mount(m)
        * mount_from_gimbal(pan_deg, tilt_deg);
    ned_from_cam.inverse()
}

/// What the beam meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamHit {
    /// The beam meets the ball.
    pub on_ball: bool,
    /// Distance to what it meets, m (none: nothing within the laser's range).
    pub range_m: Option<f64>,
    /// Angle between the beam and the ball's centre, degrees.
    pub error_deg: f64,
    /// The ball's angular radius, degrees.
    pub ball_deg: f64,
    /// The true distance to the ball's near surface, m.
    pub ball_range_m: f64,
}

/// The truth of one captured frame, at the middle of its exposure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTruth {
    /// Capture index.
    pub frame: u64,
    /// Middle of the exposure, s.
    pub t_s: f64,
    /// The ball's centre and radius in the image, px (also when outside it).
    pub ball_px: Option<[f64; 3]>,
    /// The ball is in the frame and not hidden by the occluder.
    pub visible: bool,
    /// Where the beam went at that instant.
    pub beam: BeamHit,
    /// The gimbal's real angles (pan, tilt), degrees.
    pub gimbal_deg: [f64; 2],
    /// The gimbal could point at the ball: its direction is within the pan and tilt limits.
    pub in_reach: bool,
}

/// The servos, the motion and the gimbal's recent past.
pub struct World {
    /// The scenario's motion.
    pub motion: Motion,
    servos: PanTilt<ServoModel>,
    history: VecDeque<(f64, [f64; 2])>,
    /// Time, s.
    pub t_s: f64,
    mounting: Mounting,
    ball_radius_m: f64,
    occluder_radius_m: f64,
    altitude_m: f64,
    backdrop_m: f64,
    laser: LaserSpec,
    /// The pointing law's pan and tilt limits, degrees.
    reach: [(f64, f64); 2],
}

impl World {
    /// The world at time 0 with the gimbal at `start` (pan, tilt), degrees.
    pub fn new(s: &Scenario, mounting: &Mounting, start: [f64; 2]) -> World {
        World {
            motion: Motion::new(s),
            servos: PanTilt {
                pan: ServoModel::new(&s.servo, start[0]),
                tilt: ServoModel::new(&s.servo, start[1]),
            },
            history: VecDeque::from([(0.0, start)]),
            t_s: 0.0,
            mounting: mounting.clone(),
            ball_radius_m: s.target.diameter_m / 2.0,
            occluder_radius_m: s.occluder.as_ref().map_or(0.0, |o| o.radius_m),
            altitude_m: s.observer.altitude_m,
            backdrop_m: s.background.backdrop_m,
            laser: s.laser.clone(),
            reach: [s.controller.pan_limits_deg, s.controller.tilt_limits_deg],
        }
    }

    /// Moves the world on to `t_s` with `command_deg` (pan, tilt) on the servos' inputs.
    pub fn advance_to(&mut self, t_s: f64, command_deg: [f64; 2]) {
        while self.t_s < t_s - 1e-9 {
            let dt = SUBSTEP_S.min(t_s - self.t_s);
            self.servos.pan.advance(command_deg[0], dt);
            self.servos.tilt.advance(command_deg[1], dt);
            self.t_s += dt;
            let angles = [self.servos.pan.output_deg(), self.servos.tilt.output_deg()];
            self.history.push_back((self.t_s, angles));
        }
        while self.history.len() > 2 && self.history[0].0 < self.t_s - HISTORY_S {
            self.history.pop_front();
        }
    }

    /// The gimbal's real angles at a recent time (the nearest step), degrees.
    pub fn gimbal_at(&self, t_s: f64) -> [f64; 2] {
        let i = self.history.partition_point(|(t, _)| *t < t_s);
        let i = i.min(self.history.len() - 1);
        self.history[i].1
    }

    /// The camera's view and the objects at time `t_s` (recent, so the gimbal's angles are known).
    pub fn instant(&self, t_s: f64) -> Instant {
        let pose = self.motion.at(t_s);
        let [pan, tilt] = self.gimbal_at(t_s);
        Instant {
            cam_from_ned: cam_from_ned(pose.rpy_deg, pan, tilt, &self.mounting),
            ball: pose.ball,
            occluder: pose.occluder,
        }
    }

    /// Where the beam goes at time `t_s`.
    pub fn beam(&self, t_s: f64) -> BeamHit {
        let inst = self.instant(t_s);
        let [bp, bt] = self.laser.boresight_deg.map(f64::to_radians);
        let u = bp.tan();
        let b_cam = Vector3::new(u, bt.tan() * (1.0 + u * u).sqrt(), 1.0).normalize();
        let beam = inst.cam_from_ned.inverse() * b_cam;
        let half_div = self.laser.divergence_mrad / 2000.0;
        let rb = self.ball_radius_m;
        let error = beam.angle(&inst.ball);
        let ball_ang = (rb / inst.ball.norm()).min(1.0).asin();
        let ball_range = inst.ball.norm() - rb;
        let on_ball = error <= ball_ang + half_div;
        let occluder = inst
            .occluder
            .and_then(|o| sphere_range(beam, o, self.occluder_radius_m, half_div));
        let ball =
            on_ball.then(|| sphere_range(beam, inst.ball, rb, half_div).unwrap_or(ball_range));
        let scenery = self.scenery_range(beam);
        let nearest = [ball, occluder, scenery]
            .into_iter()
            .flatten()
            .fold(f64::INFINITY, f64::min);
        let range_m = (nearest <= self.laser.max_range_m).then_some(nearest);
        BeamHit {
            on_ball: on_ball && ball.is_some_and(|b| b <= nearest),
            range_m,
            error_deg: error.to_degrees(),
            ball_deg: ball_ang.to_degrees(),
            ball_range_m: ball_range,
        }
    }

    /// The distance to the ground or the backdrop along a beam, m.
    fn scenery_range(&self, beam: Vector3<f64>) -> Option<f64> {
        let ground = (beam.z > 1e-6).then(|| self.altitude_m / beam.z);
        let backdrop = (self.backdrop_m > 0.0).then_some(self.backdrop_m);
        match (ground, backdrop) {
            (Some(g), Some(b)) => Some(g.min(b)),
            (g, b) => g.or(b),
        }
    }

    /// The truth of a frame captured at `t_s` (the middle of its exposure).
    pub fn truth(&self, frame: u64, t_s: f64, intr: &Intrinsics, size: [usize; 2]) -> FrameTruth {
        let inst = self.instant(t_s);
        let c = inst.cam_from_ned * inst.ball;
        let ball_px = (c.z > 0.1).then(|| {
            let (x, y) = (intr.cx + intr.fx * c.x / c.z, intr.cy + intr.fy * c.y / c.z);
            [x, y, intr.fx * self.ball_radius_m / c.z]
        });
        let inside = ball_px.is_some_and(|[x, y, _]| {
            x >= 0.0 && y >= 0.0 && x < size[0] as f64 && y < size[1] as f64
        });
        FrameTruth {
            frame,
            t_s,
            ball_px,
            visible: inside && !self.hidden(&inst),
            beam: self.beam(t_s),
            gimbal_deg: self.gimbal_at(t_s),
            in_reach: self.in_reach(t_s),
        }
    }

    /// Whether the ball's direction at `t_s` is within the gimbal's limits.
    fn in_reach(&self, t_s: f64) -> bool {
        let pose = self.motion.at(t_s);
        let m = cam_from_ned(pose.rpy_deg, 0.0, 0.0, &self.mounting) * pose.ball;
        let (pan, tilt) = crate::geometry::gimbal_angles(&m);
        let within = |v: f64, (lo, hi): (f64, f64)| v >= lo && v <= hi;
        within(pan, self.reach[0]) && within(tilt, self.reach[1])
    }

    /// Whether the occluder covers the ball's centre.
    fn hidden(&self, inst: &Instant) -> bool {
        inst.occluder.is_some_and(|o| {
            o.norm() < inst.ball.norm()
                && o.angle(&inst.ball) < (self.occluder_radius_m / o.norm()).min(1.0).asin()
        })
    }

    /// The scenario's pose at a time (no gimbal).
    pub fn pose(&self, t_s: f64) -> Pose {
        self.motion.at(t_s)
    }
}

/// The distance along a unit `beam` (half divergence `half_div`, rad) to a sphere at `c` of radius
/// `r`, when the beam meets it.
fn sphere_range(beam: Vector3<f64>, c: Vector3<f64>, r: f64, half_div: f64) -> Option<f64> {
    let along = beam.dot(&c);
    if along <= 0.0 {
        return None;
    }
    let off = (c - beam * along).norm();
    let reach = r + along * half_div;
    if off > reach {
        return None;
    }
    let inside = (r * r - off * off).max(0.0).sqrt();
    Some(along - inside)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centred_gimbal_on_a_ball_ahead_hits_it_at_its_surface_and_misses_it_turned_away() {
        let mut s = Scenario::default();
        s.observer.wobble_deg = [0.0; 3];
        s.target.range_m = 10.0;
        let w = World::new(&s, &Mounting::default(), [0.0, 0.0]);
        let hit = w.beam(0.0);
        assert!(hit.on_ball, "{hit:?}");
        assert!((hit.range_m.unwrap() - 9.88).abs() < 1e-6, "{hit:?}");
        let w = World::new(&s, &Mounting::default(), [5.0, 0.0]);
        let miss = w.beam(0.0);
        assert!(
            !miss.on_ball && (miss.error_deg - 5.0).abs() < 1e-6,
            "{miss:?}"
        );
        assert_eq!(miss.range_m, Some(45.0), "the backdrop");
        // Tilted down 10 degrees from 30 m up, the beam meets the ground at 30 / sin(10).
        let w = World::new(&s, &Mounting::default(), [0.0, 10.0]);
        let r = w.beam(0.0).range_m.unwrap();
        assert!(
            (r - 45.0).abs() < 1e-9,
            "backdrop nearer than ground at {r}"
        );
        let intr = Intrinsics::c920(640, 480);
        let t = World::new(&s, &Mounting::default(), [0.0, 0.0]).truth(0, 0.0, &intr, [640, 480]);
        let [x, y, r] = t.ball_px.unwrap();
        assert!((x - intr.cx).abs() < 1e-6 && (y - intr.cy).abs() < 1e-6 && t.visible);
        assert!((r - intr.fx * 0.012).abs() < 1e-6);
    }
}
