//! What the loop logs: one [`FrameRecord`] per frame (`frames.csv`) and one [`LaserRecord`] per
//! rangefinder reading (`laser.csv`). The field order is the column order of the logs.
//!
//! Below both the loop (`flight`) and the web view (`view`), with the run's counters ([`health`])
//! and the trait every consumer of a frame implements ([`sink`]), so that neither imports the other.

pub mod health;
pub mod sink;

use crate::geometry::cue::{CueFix, CueView};
use crate::geometry::Located;
use crate::output::{round2, VisionColumns};
use crate::tracking::TrackResult;
use gimbal::rangefinder::Reading;
use serde::Serialize;

/// The `frames.csv` columns `balltrack locate` reads, in the order it reads them: a frame's
/// detection, the gimbal's angles, the laser and the Pixhawk time.
pub const LOCATE_COLUMNS: [&str; 9] = [
    "frame",
    "x",
    "y",
    "pan_deg",
    "tilt_deg",
    "on_target",
    "distance_mm",
    "distance_age_ms",
    "pixhawk_us",
];

/// One line of `frames.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameRecord {
    /// 0-based position in the source.
    pub frame: u64,
    /// Capture time on the frames' clock, µs.
    pub t_us: i64,
    /// When the record was made, on the run's clock, µs.
    pub mono_us: u64,
    /// The tracker state the frame was processed in.
    pub state: &'static str,
    /// 1 when the detector found the ball.
    pub detected: u8,
    /// The filtered estimate, px.
    pub x: Option<f32>,
    /// The filtered estimate, px.
    pub y: Option<f32>,
    /// The filtered radius, px.
    pub r: Option<f32>,
    /// The unfiltered detection, px.
    pub raw_x: Option<f32>,
    /// The unfiltered detection, px.
    pub raw_y: Option<f32>,
    /// The unfiltered radius, px.
    pub raw_r: Option<f32>,
    /// The detection's confidence, 0..1.
    pub score: Option<f32>,
    /// The pan angle after this frame's command, degrees.
    pub pan_deg: f64,
    /// The tilt angle after this frame's command, degrees.
    pub tilt_deg: f64,
    /// 1 when the gimbal points at the ball.
    pub on_target: u8,
    /// The latest laser distance, mm.
    pub distance_mm: Option<u32>,
    /// Its age, ms.
    pub distance_age_ms: Option<u64>,
    /// The ball in the mount frame from the laser, m.
    pub ball_mount_x_m: Option<f64>,
    /// The ball in the mount frame from the laser, m.
    pub ball_mount_y_m: Option<f64>,
    /// The ball in the mount frame from the laser, m.
    pub ball_mount_z_m: Option<f64>,
    /// Pixhawk log time, µs, once the LED sync has been found.
    pub pixhawk_us: Option<i64>,
    /// What the 3-D position below rests on: `laser` (a fresh on-target reading) or `baseline`.
    pub range_source: Option<&'static str>,
    /// The ball in the camera frame (x right, y down, z forward), m.
    pub cam_x_m: Option<f64>,
    /// The ball in the camera frame, m.
    pub cam_y_m: Option<f64>,
    /// The ball in the camera frame, m.
    pub cam_z_m: Option<f64>,
    /// The ball in the body frame (x forward, y right, z down), m, and its covariance, m².
    pub body_x_m: Option<f64>,
    /// The ball in the body frame, m.
    pub body_y_m: Option<f64>,
    /// The ball in the body frame, m.
    pub body_z_m: Option<f64>,
    /// Covariance of the body-frame position, m².
    pub body_cov_xx: Option<f64>,
    /// Covariance of the body-frame position, m².
    pub body_cov_xy: Option<f64>,
    /// Covariance of the body-frame position, m².
    pub body_cov_xz: Option<f64>,
    /// Covariance of the body-frame position, m².
    pub body_cov_yy: Option<f64>,
    /// Covariance of the body-frame position, m².
    pub body_cov_yz: Option<f64>,
    /// Covariance of the body-frame position, m².
    pub body_cov_zz: Option<f64>,
    /// The light correction the frame was classified with: warm cast taken out (ln red/blue) and gain.
    pub warm_cast: f32,
    /// The brightening of that correction.
    pub gain: f32,
    /// The verifier's probability that the most likely candidate searched is the ball (reported or
    /// not; empty when the search found none).
    pub p_ball: Option<f32>,
    /// 1 when that candidate's radius agrees with a fresh on-target laser distance, 0 when it does
    /// not (its `p_ball` was then halved), empty without both (or without `[ball]`).
    pub range_consistent: Option<u8>,
    /// Where the formation's cue (`[cue]`) says the ball is in this frame, px; empty without a
    /// fresh cue in front of the camera.
    pub cue_x: Option<f32>,
    /// The cue's centre, px.
    pub cue_y: Option<f32>,
    /// The radius the cue's range gives the ball, px (with `[ball]`).
    pub cue_r: Option<f32>,
    /// One standard deviation of the cue's centre, px.
    pub cue_sigma_px: Option<f32>,
    /// Where the cue came from: `mavlink` (the target's own position) or `formation` (the
    /// configured geometry).
    pub cue_source: Option<&'static str>,
    /// The age of the cue's fix at this frame, ms.
    pub cue_age_ms: Option<u64>,
    /// Where `pixhawk_us` came from: `led`, `timesync` or `system_time` (empty: unknown). `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pixhawk_source: Link<&'static str>,
    /// The frame's Pixhawk boot time from the MAVLink clock estimate, µs. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link_pixhawk_us: Link<i64>,
    /// Half-width of that estimate's interval, µs. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link_uncertainty_us: Link<u64>,
    /// The LED's Pixhawk time less the link's, µs, when both exist. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub led_minus_link_us: Link<i64>,
    /// The vehicle's roll at `link_pixhawk_us` (ATTITUDE, interpolated), degrees. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roll_deg: Link<f64>,
    /// Its pitch, degrees. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pitch_deg: Link<f64>,
    /// Its yaw, degrees. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Link<f64>,
    /// `interpolated` between two ATTITUDE samples, or `carried` forward from the newest by its rates. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attitude_from: Link<&'static str>,
    /// The ball in the vehicle-carried level frame (north, east, down from the body origin), m. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle_n_m: Link<f64>,
    /// The ball in the vehicle frame, m. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle_e_m: Link<f64>,
    /// The ball in the vehicle frame, m. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle_d_m: Link<f64>,
    /// The ball in the inertial frame (NED from the autopilot's local origin: the vehicle at its LOCAL_POSITION_NED position, or at the origin without one), m. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub north_m: Link<f64>,
    /// The ball in the inertial frame, m. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub east_m: Link<f64>,
    /// The ball in the inertial frame, m. `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub down_m: Link<f64>,
    /// The vehicle position the inertial columns rest on: `interpolated` between two LOCAL_POSITION_NED samples, `carried` forward from the newest by its velocity, empty: none (the vehicle taken at the origin). `[mavlink]` runs only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_from: Link<&'static str>,
}

/// A column that exists only in `[mavlink]` runs: `None` leaves it out of the log (the logs of a run
/// without the link stay as they were), `Some(None)` is an empty cell.
pub type Link<T> = Option<Option<T>>;

/// A laser reading as the loop used it for a frame: the latest distance and how old it was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserFix {
    /// The distance, mm.
    pub distance_mm: u32,
    /// Its age when the frame was logged, ms.
    pub age_ms: u64,
    /// Whether the gimbal held the ball all through the shot (only then is it the ball's distance).
    pub on_target: bool,
}

/// The ball's 3-D position for a frame, and whether the laser gave its range.
#[derive(Debug, Clone, Copy)]
pub struct Position {
    /// Camera and body frames, with covariance.
    pub located: Located,
    /// True when the range is the laser's (else the baseline's guess from the apparent size).
    pub from_laser: bool,
}

/// Everything a frame's record is made of, by name.
#[derive(Debug, Clone, Copy)]
pub struct FrameFacts<'a> {
    /// The frame's index.
    pub frame: u64,
    /// Its capture time on the frames' clock, µs.
    pub t_us: i64,
    /// Now, on the run's clock, µs.
    pub mono_us: u64,
    /// What the tracker made of it.
    pub track: &'a TrackResult,
    /// The gimbal's angles after this frame's command, degrees.
    pub pan_deg: f64,
    /// The gimbal's angles after this frame's command, degrees.
    pub tilt_deg: f64,
    /// The pointing law's on-target flag.
    pub on_target: bool,
    /// The latest laser distance.
    pub laser: Option<LaserFix>,
    /// The ball in the mount frame from a fresh on-target laser distance, m.
    pub mount_m: Option<[f64; 3]>,
    /// Pixhawk time zero on the frames' clock, µs, once known.
    pub pixhawk_zero_us: Option<f64>,
    /// The ball's 3-D position.
    pub position: Option<Position>,
    /// The formation's cue in this frame: its fix, and where the camera should see it.
    pub cue: Option<(CueFix, CueView)>,
}

impl FrameRecord {
    /// The record of a frame.
    pub fn new(f: &FrameFacts) -> FrameRecord {
        let (res, pos) = (f.track, f.position);
        let v = VisionColumns::of(res, false);
        let cam = |i: usize| pos.map(|p| p.located.camera.mean[i]);
        let body = |i: usize| pos.map(|p| p.located.body.mean[i]);
        let cov = |i: usize, j: usize| pos.map(|p| p.located.body.cov[(i, j)]);
        FrameRecord {
            frame: f.frame,
            t_us: f.t_us,
            mono_us: f.mono_us,
            state: v.state,
            detected: v.detected,
            x: v.estimate.map(|e| e[0]),
            y: v.estimate.map(|e| e[1]),
            r: v.estimate.map(|e| e[2]),
            raw_x: v.raw.map(|c| c[0]),
            raw_y: v.raw.map(|c| c[1]),
            raw_r: v.raw.map(|c| c[2]),
            score: v.score,
            pan_deg: f.pan_deg,
            tilt_deg: f.tilt_deg,
            on_target: f.on_target as u8,
            distance_mm: f.laser.map(|l| l.distance_mm),
            distance_age_ms: f.laser.map(|l| l.age_ms),
            ball_mount_x_m: f.mount_m.map(|p| p[0]),
            ball_mount_y_m: f.mount_m.map(|p| p[1]),
            ball_mount_z_m: f.mount_m.map(|p| p[2]),
            pixhawk_us: f
                .pixhawk_zero_us
                .map(|z| (f.t_us as f64 - z).round() as i64),
            range_source: pos.map(|p| if p.from_laser { "laser" } else { "baseline" }),
            cam_x_m: cam(0),
            cam_y_m: cam(1),
            cam_z_m: cam(2),
            body_x_m: body(0),
            body_y_m: body(1),
            body_z_m: body(2),
            body_cov_xx: cov(0, 0),
            body_cov_xy: cov(0, 1),
            body_cov_xz: cov(0, 2),
            body_cov_yy: cov(1, 1),
            body_cov_yz: cov(1, 2),
            body_cov_zz: cov(2, 2),
            warm_cast: v.warm_cast,
            gain: v.gain,
            p_ball: v.p_ball,
            range_consistent: res.range_consistent.map(u8::from),
            cue_x: f.cue.map(|(_, c)| round2(c.x as f32)),
            cue_y: f.cue.map(|(_, c)| round2(c.y as f32)),
            cue_r: f.cue.and_then(|(_, c)| c.r).map(|r| round2(r as f32)),
            cue_sigma_px: f.cue.map(|(_, c)| round2(c.sigma_px as f32)),
            cue_source: f.cue.map(|(fix, _)| fix.source.name()),
            cue_age_ms: f.cue.map(|(fix, _)| fix.age_ms),
            pixhawk_source: None,
            link_pixhawk_us: None,
            link_uncertainty_us: None,
            led_minus_link_us: None,
            roll_deg: None,
            pitch_deg: None,
            yaw_deg: None,
            attitude_from: None,
            vehicle_n_m: None,
            vehicle_e_m: None,
            vehicle_d_m: None,
            north_m: None,
            east_m: None,
            down_m: None,
            position_from: None,
        }
    }
}

/// One line of `laser.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LaserRecord {
    /// When the reading was taken, on the run's clock, µs.
    pub t_us: u64,
    /// `distance`, `out_of_range`, `weak_signal` or `timeout`.
    pub kind: &'static str,
    /// The distance, mm.
    pub distance_mm: Option<u32>,
    /// The reading's index in rapid mode.
    pub index: Option<u16>,
    /// Pixhawk log time, µs, once the LED sync has been found.
    pub pixhawk_us: Option<i64>,
}

impl LaserRecord {
    /// The record of a reading; `pixhawk_us` maps the run's clock to Pixhawk time once it is known.
    pub fn new(r: &Reading, pixhawk_us: impl Fn(u64) -> Option<i64>) -> LaserRecord {
        let (t_us, kind, distance_mm, index) = match *r {
            Reading::Distance {
                t_us,
                distance_mm,
                index,
            } => (t_us, "distance", Some(distance_mm), index),
            Reading::OutOfRange { t_us } => (t_us, "out_of_range", None, None),
            Reading::WeakSignal { t_us } => (t_us, "weak_signal", None, None),
            Reading::Timeout { t_us } => (t_us, "timeout", None, None),
        };
        LaserRecord {
            t_us,
            kind,
            distance_mm,
            index,
            pixhawk_us: pixhawk_us(t_us),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::TrackRecord;
    use crate::tracking::TrackState;
    use crate::vision::circle::Circle;
    use crate::vision::filter::BallState;
    use crate::vision::image::Rect;
    use crate::vision::white::Correction;

    fn result() -> TrackResult {
        let c = Circle {
            x: 100.123,
            y: 50.987,
            r: 12.345,
            score: 0.87654,
            support: 0.9,
            coverage: 0.8,
            fill: 0.95,
            ring: 0.0,
            pinkness: 2.0,
            purity: 0.9,
            roundness: 0.8,
            p_ball: 0.98765,
        };
        TrackResult {
            state: TrackState::Track,
            raw: Some(c),
            filtered: Some(BallState {
                x: 101.456,
                y: 51.111,
                r: 12.5,
                vx: 1.0,
                vy: 0.0,
                vr: 0.0,
            }),
            searched: Rect {
                x: 0,
                y: 0,
                w: 640,
                h: 480,
            },
            correction: Correction { warm: 2, gain: 1 },
            p_ball: Some(0.98765),
            best: Some(c),
            range_consistent: None,
        }
    }

    #[test]
    fn every_column_locate_reads_is_a_column_of_frames_csv() {
        let res = result();
        let facts = FrameFacts {
            frame: 0,
            t_us: 0,
            mono_us: 0,
            track: &res,
            pan_deg: 0.0,
            tilt_deg: 0.0,
            on_target: false,
            laser: None,
            mount_m: None,
            pixhawk_zero_us: None,
            position: None,
            cue: None,
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(FrameRecord::new(&facts)).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        for c in LOCATE_COLUMNS {
            assert!(header.contains(&c), "{c} is not in {header:?}");
        }
    }

    #[test]
    fn track_and_run_log_a_frame_with_the_same_vision_columns() {
        let res = result();
        let t = TrackRecord::from_result(3, "f.jpg", 100, &res, false);
        let facts = FrameFacts {
            frame: 3,
            t_us: 100,
            mono_us: 7,
            track: &res,
            pan_deg: 0.0,
            tilt_deg: 0.0,
            on_target: false,
            laser: None,
            mount_m: None,
            pixhawk_zero_us: None,
            position: None,
            cue: None,
        };
        let f = FrameRecord::new(&facts);
        assert_eq!((t.x, t.y, t.r), (f.x, f.y, f.r));
        assert_eq!((t.raw_x, t.raw_y, t.raw_r), (f.raw_x, f.raw_y, f.raw_r));
        assert_eq!((t.score, t.p_ball, t.state), (f.score, f.p_ball, f.state));
        assert_eq!((t.warm_cast, t.gain), (Some(f.warm_cast), Some(f.gain)));
        assert_eq!(f.x, Some(101.46), "filtered, two decimals");
        assert_eq!(f.raw_r, Some(12.35));
        assert_eq!(f.score, Some(0.877), "three decimals");
        assert_eq!(f.p_ball, Some(0.988));
    }
}
