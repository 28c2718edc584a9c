//! The per-frame record written by `balltrack track` (CSV header starts `frame,source,t_us,detected,x,y,r,score`).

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

impl TrackRecord {
    /// The record of a processed frame. With `stills`, the raw detection is reported as the estimate.
    pub fn from_result(
        frame: u64,
        source: &str,
        t_us: i64,
        res: &TrackResult,
        stills: bool,
    ) -> Self {
        let raw = res.raw;
        let est = if stills {
            raw.map(|c| (c.x, c.y, c.r))
        } else {
            res.filtered.map(|s| (s.x, s.y, s.r))
        };
        TrackRecord {
            frame,
            source: source.to_string(),
            t_us,
            detected: raw.is_some() as u8,
            x: est.map(|e| round2(e.0)),
            y: est.map(|e| round2(e.1)),
            r: est.map(|e| round2(e.2)),
            score: raw.map(|c| (c.score * 1000.0).round() / 1000.0),
            p_ball: res.p_ball.map(|p| (p * 1000.0).round() / 1000.0),
            state: if stills { "still" } else { res.state.name() },
            raw_x: raw.map(|c| round2(c.x)),
            raw_y: raw.map(|c| round2(c.y)),
            raw_r: raw.map(|c| round2(c.r)),
            warm_cast: Some(round2(res.correction.warm_cast() as f32)),
            gain: Some(round2(res.correction.gain() as f32)),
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
