//! The per-frame record written by `balltrack track` (CSV header starts `frame,source,t_us,detected,x,y,r,score`),
//! and the vision columns it shares with the onboard loop's `frames.csv` ([`VisionColumns`]).

pub mod draw;

use crate::tracking::TrackResult;
use serde::Serialize;

/// One CSV row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackRecord {
    /// Frame index.
    pub frame: u64,
    /// Source name.
    pub source: String,
    /// Frame time, µs.
    pub t_us: i64,
    /// 1 when a ball was found, else 0.
    pub detected: u8,
    /// Best estimate of the centre column (filtered unless --stills), px.
    pub x: Option<f32>,
    /// Best estimate of the centre row, px.
    pub y: Option<f32>,
    /// Best estimate of the radius, px.
    pub r: Option<f32>,
    /// Detection confidence 0..1 (the detector's hand-made score).
    pub score: Option<f32>,
    /// The verifier's probability that the most likely candidate searched is the ball, reported
    /// or not (empty when nothing was found).
    pub p_ball: Option<f32>,
    /// Tracker state for the frame (`acquire`, `track`, `lost`, or `still`).
    pub state: &'static str,
    /// Unfiltered detection, column.
    pub raw_x: Option<f32>,
    /// Unfiltered detection, row.
    pub raw_y: Option<f32>,
    /// Unfiltered detection, radius.
    pub raw_r: Option<f32>,
    /// The warm cast (ln red/blue) the colour tables took out for this frame (light correction).
    pub warm_cast: Option<f32>,
    /// The gain the colour tables applied for this frame (light correction).
    pub gain: Option<f32>,
    /// Why the frame has no detection when it could not be processed (decode error), else empty.
    pub error: Option<String>,
}

/// Pixel values (and the light correction) are logged to two decimals: `track` and `run` alike.
pub fn round2(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

/// Scores and probabilities are logged to three decimals.
fn round3(v: f32) -> f32 {
    (v * 1000.0).round() / 1000.0
}

/// What the tracker made of a frame, as every per-frame log writes it (`track`'s CSV and `run`'s
/// frames.csv), rounded once here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionColumns {
    /// 1 when the detector reported the ball.
    pub detected: u8,
    /// The best estimate of the centre and radius (filtered; the raw detection for stills), px.
    pub estimate: Option<[f32; 3]>,
    /// The unfiltered detection, px.
    pub raw: Option<[f32; 3]>,
    /// The detector's hand-made confidence.
    pub score: Option<f32>,
    /// The verifier's probability.
    pub p_ball: Option<f32>,
    /// The tracker state (`still` for stills).
    pub state: &'static str,
    /// The light correction's warm cast.
    pub warm_cast: f32,
    /// The light correction's gain.
    pub gain: f32,
}

impl VisionColumns {
    /// The columns of a processed frame. With `stills`, the raw detection is the estimate.
    pub fn of(res: &TrackResult, stills: bool) -> Self {
        let raw = res.raw.map(|c| [c.x, c.y, c.r].map(round2));
        let filtered = res.filtered.map(|s| [s.x, s.y, s.r].map(round2));
        VisionColumns {
            detected: raw.is_some() as u8,
            estimate: if stills { raw } else { filtered },
            raw,
            score: res.raw.map(|c| round3(c.score)),
            p_ball: res.p_ball.map(round3),
            state: if stills { "still" } else { res.state.name() },
            warm_cast: round2(res.correction.warm_cast() as f32),
            gain: round2(res.correction.gain() as f32),
        }
    }
}

impl TrackRecord {
    /// The record of a processed frame. With `stills`, the raw detection is reported as the estimate.
    pub fn from_result(
        frame: u64,
        source: &str,
        t_us: i64,
        res: &TrackResult,
        stills: bool,
    ) -> Self {
        let v = VisionColumns::of(res, stills);
        TrackRecord {
            frame,
            source: source.to_string(),
            t_us,
            detected: v.detected,
            x: v.estimate.map(|e| e[0]),
            y: v.estimate.map(|e| e[1]),
            r: v.estimate.map(|e| e[2]),
            score: v.score,
            p_ball: v.p_ball,
            state: v.state,
            raw_x: v.raw.map(|c| c[0]),
            raw_y: v.raw.map(|c| c[1]),
            raw_r: v.raw.map(|c| c[2]),
            warm_cast: Some(v.warm_cast),
            gain: Some(v.gain),
            error: None,
        }
    }

    /// The record of a frame that was skipped because it could not be read or decoded.
    pub fn skipped(frame: u64, source: &str, t_us: i64, error: &str) -> Self {
        TrackRecord {
            frame,
            source: source.to_string(),
            t_us,
            detected: 0,
            x: None,
            y: None,
            r: None,
            score: None,
            p_ball: None,
            state: "skipped",
            raw_x: None,
            raw_y: None,
            raw_r: None,
            warm_cast: None,
            gain: None,
            error: Some(error.to_string()),
        }
    }
}
