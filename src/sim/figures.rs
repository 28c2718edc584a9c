//! The figures of a virtual flight, from the loop's frame records, the truth of every frame and
//! the rangefinder's record of what it sent.

use super::laser::SentReading;
use super::scenario::Scenario;
use super::world::FrameTruth;
use crate::record::FrameRecord;
use serde::Serialize;

/// A laser distance within this of the ball's true distance is right, mm.
pub const RANGE_TOLERANCE_MM: f64 = 50.0;
/// A detection farther than this many true radii (and at least `MIN_MATCH_PX`) from the ball is false.
const MATCH_RADII: f64 = 2.0;
/// See `MATCH_RADII`, px.
const MIN_MATCH_PX: f64 = 8.0;
/// A movement of a servo smaller than this does not count as a reversal, degrees.
const REVERSAL_DEG: f64 = 0.05;
/// After this many frames out of view (or hidden), the ball's return is a reacquisition.
const ABSENCE_FRAMES: usize = 5;

/// What the figures are computed from.
pub struct FlightRecord<'a> {
    /// The scenario flown.
    pub scenario: &'a Scenario,
    /// The loop's record of every frame it processed.
    pub records: &'a [FrameRecord],
    /// The truth of every frame delivered, in order.
    pub truth: &'a [FrameTruth],
    /// Every distance the rangefinder sent.
    pub sent: &'a [SentReading],
    /// Shots that failed.
    pub failed_shots: u64,
    /// The loop's `laser.max_age_ms`.
    pub max_age_ms: u64,
    /// Real time the loop took, s.
    pub wall_s: f64,
    /// The renderer's real time per frame, ms.
    pub render_ms: Vec<f64>,
}

/// Pointing error percentiles, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
}

/// What the laser did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct LaserFigures {
    /// Distances it sent.
    pub distances: u64,
    /// Of those, taken with the beam on the ball.
    pub on_ball: u64,
    /// Taken with the beam on something else.
    pub off_ball: u64,
    /// On-ball distances within 5 cm of the ball's true distance.
    pub within_5cm: u64,
    /// Shots that failed (out of range, weak signal).
    pub failed: u64,
    /// Distinct distances the loop logged as on target (used for the ball's position).
    pub logged_on_target: u64,
    /// Of those, distances that were not a hit on the ball.
    pub logged_on_target_not_hit: u64,
}

/// A virtual flight's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Figures {
    /// The scenario's name.
    pub scenario: String,
    /// Frames the camera captured.
    pub frames: u64,
    /// Frames the loop processed.
    pub processed: u64,
    /// Frames lost (dropped by the camera or skipped by the loop).
    pub lost: u64,
    /// Processed frames in which the ball was in view and not hidden.
    pub visible: u64,
    /// When the ball was first in view, s.
    pub first_sight_s: Option<f64>,
    /// From first sight to the first frame with the beam on the ball, s.
    pub time_to_on_target_s: Option<f64>,
    /// Share of the in-view frames, from the first on the ball, with the beam on the ball.
    pub on_ball_once_acquired: f64,
    /// Share of all in-view frames with the beam on the ball.
    pub on_ball_all: f64,
    /// The angle between the beam and the ball's centre in the in-view frames once acquired.
    pub error_deg: Percentiles,
    /// The detector's share of the error budget: the angle between the detected and the true ball
    /// centre in the frames where the ball was found, degrees (the rest of `error_deg` is the loop's:
    /// prediction, servo lag and the servo model's backlash).
    pub detection_error_deg: Percentiles,
    /// In-view frames, once acquired, with the beam on something else.
    pub pointed_elsewhere: u64,
    /// Frames the loop called on target while the beam was not on the ball.
    pub claimed_on_target_off_ball: u64,
    /// Detections not on the ball (or with no ball in view).
    pub false_detections: u64,
    /// Of those, while the ball was out of view or hidden.
    pub detections_while_absent: u64,
    /// In-view frames with no detection.
    pub missed_detections: u64,
    /// After each absence, frames from the ball's return to the beam on it (never: none).
    pub reacquire_frames: Vec<Option<u64>>,
    /// After each time the ball was beyond the gimbal's reach, frames from its return within the
    /// limits to the beam on it (never: none).
    pub reach_frames: Vec<Option<u64>>,
    /// The laser.
    pub laser: LaserFigures,
    /// The gimbal's total travel (pan, tilt), degrees.
    pub servo_travel_deg: [f64; 2],
    /// Its reversals of direction (pan, tilt).
    pub servo_reversals: [u64; 2],
    /// Simulated time, s.
    pub sim_s: f64,
    /// Real time, s.
    pub wall_s: f64,
    /// The renderer's mean real time per frame, ms.
    pub render_ms_per_frame: f64,
    /// The rest of the loop's real time per frame (tracker, control, logging), ms.
    pub loop_ms_per_frame: f64,
}

impl Figures {
    /// The figures of a flight.
    pub fn new(f: &FlightRecord) -> Figures {
        let s = f.scenario;
        let frames = (s.duration_s * s.camera.fps).round() as u64;
        let processed = f.records.len() as u64;
        let render_total: f64 = f.render_ms.iter().sum();
        let per = |total: f64| total / f.render_ms.len().max(1) as f64;
        let mut fig = Figures {
            scenario: s.name.clone(),
            frames,
            processed,
            lost: frames.saturating_sub(processed),
            sim_s: s.duration_s,
            wall_s: f.wall_s,
            render_ms_per_frame: per(render_total),
            loop_ms_per_frame: (f.wall_s * 1000.0 - render_total).max(0.0)
                / processed.max(1) as f64,
            laser: laser_figures(f),
            ..Figures::default()
        };
        fig.pointing(f);
        fig.detections(f);
        fig.servos(f.truth);
        fig
    }

    /// The beam against the ball, frame by frame.
    fn pointing(&mut self, f: &FlightRecord) {
        let visible: Vec<&FrameTruth> = f.truth.iter().filter(|t| t.visible).collect();
        self.visible = visible.len() as u64;
        let first_sight = visible.first().map(|t| t.t_s);
        let acquired = visible.iter().position(|t| t.beam.on_ball);
        self.first_sight_s = first_sight;
        self.time_to_on_target_s = first_sight
            .zip(acquired.map(|i| visible[i].t_s))
            .map(|(a, b)| b - a);
        let share = |ts: &[&FrameTruth]| {
            ts.iter().filter(|t| t.beam.on_ball).count() as f64 / ts.len().max(1) as f64
        };
        self.on_ball_all = share(&visible);
        let held = acquired.map_or(&[][..], |i| &visible[i..]);
        self.on_ball_once_acquired = share(held);
        self.pointed_elsewhere = held.iter().filter(|t| !t.beam.on_ball).count() as u64;
        self.error_deg = percentiles(held.iter().map(|t| t.beam.error_deg).collect());
        self.reacquire_frames = returns(f.truth, |t| t.visible);
        self.reach_frames = returns(f.truth, |t| t.in_reach);
    }

    /// The detections against the truth.
    fn detections(&mut self, f: &FlightRecord) {
        let c = &f.scenario.camera;
        let fx = crate::control::Intrinsics::c920(c.width, c.height).fx;
        let mut found_deg = Vec::new();
        for rec in f.records {
            let Some(t) = f.truth.iter().find(|t| t.frame == rec.frame) else {
                continue;
            };
            if rec.on_target == 1 && !t.beam.on_ball {
                self.claimed_on_target_off_ball += 1;
            }
            let det = rec.raw_x.zip(rec.raw_y);
            match (det, t.visible, t.ball_px) {
                (None, true, _) => self.missed_detections += 1,
                (Some(_), false, _) => {
                    self.false_detections += 1;
                    self.detections_while_absent += 1;
                }
                (Some((x, y)), true, Some([bx, by, br])) => {
                    let off = (x as f64 - bx).hypot(y as f64 - by);
                    if off > (MATCH_RADII * br).max(MIN_MATCH_PX) {
                        self.false_detections += 1;
                    } else {
                        found_deg.push((off / fx).atan().to_degrees());
                    }
                }
                _ => {}
            }
        }
        self.detection_error_deg = percentiles(found_deg);
    }

    /// Servo wear: travel and reversals of the real gimbal angles.
    fn servos(&mut self, truth: &[FrameTruth]) {
        for axis in 0..2 {
            let (mut last_dir, mut anchor) =
                (0.0f64, truth.first().map_or(0.0, |t| t.gimbal_deg[axis]));
            for w in truth.windows(2) {
                let (a, b) = (w[0].gimbal_deg[axis], w[1].gimbal_deg[axis]);
                self.servo_travel_deg[axis] += (b - a).abs();
                let moved = b - anchor;
                if moved.abs() >= REVERSAL_DEG {
                    if last_dir != 0.0 && moved.signum() != last_dir {
                        self.servo_reversals[axis] += 1;
                    }
                    last_dir = moved.signum();
                    anchor = b;
                }
            }
        }
    }
}

/// The 50th, 90th and 99th percentiles (NaN when empty).
fn percentiles(mut v: Vec<f64>) -> Percentiles {
    v.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        let i = ((v.len() as f64 - 1.0) * p).round().max(0.0) as usize;
        v.get(i).copied().unwrap_or(f64::NAN)
    };
    Percentiles {
        p50: pct(0.5),
        p90: pct(0.9),
        p99: pct(0.99),
    }
}

/// For each return of the ball after an absence (into view, or into reach: `present`): frames
/// until the beam is on it.
fn returns(truth: &[FrameTruth], present: impl Fn(&FrameTruth) -> bool) -> Vec<Option<u64>> {
    let mut out = Vec::new();
    let mut absent = 0usize;
    for (i, t) in truth.iter().enumerate() {
        if !present(t) {
            absent += 1;
            continue;
        }
        if absent >= ABSENCE_FRAMES && i > absent {
            let n = truth[i..]
                .iter()
                .position(|u| u.beam.on_ball)
                .map(|n| n as u64);
            out.push(n);
        }
        absent = 0;
    }
    out
}

/// The laser's figures: what it sent, and which of its distances the loop logged as on target.
fn laser_figures(f: &FlightRecord) -> LaserFigures {
    let mut l = LaserFigures {
        distances: f.sent.len() as u64,
        failed: f.failed_shots,
        ..LaserFigures::default()
    };
    for r in f.sent {
        if r.on_ball {
            l.on_ball += 1;
            if (r.distance_mm as f64 - r.ball_mm).abs() <= RANGE_TOLERANCE_MM {
                l.within_5cm += 1;
            }
        } else {
            l.off_ball += 1;
        }
    }
    let mut used = vec![false; f.sent.len()];
    for rec in f.records {
        let usable = rec.ball_mount_x_m.is_some() && rec.distance_age_ms <= Some(f.max_age_ms);
        let Some(mm) = rec.distance_mm.filter(|_| usable) else {
            continue;
        };
        let which = f
            .sent
            .iter()
            .rposition(|s| s.distance_mm == mm && s.t.as_micros() <= rec.mono_us);
        if let Some(i) = which.filter(|i| !used[*i]) {
            used[i] = true;
            l.logged_on_target += 1;
            if !f.sent[i].on_ball {
                l.logged_on_target_not_hit += 1;
            }
        }
    }
    l
}
