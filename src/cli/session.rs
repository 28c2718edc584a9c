//! Building the tracker from the arguments, and running it over a frame source.

use super::InputArgs;
use anyhow::{Context, Result};
use balltrack::frames::{self, DecodeOptions, DecodeRequest, Frame, FrameSource};
use balltrack::output::TrackRecord;
use balltrack::tracking::ball::BallSize;
use balltrack::tracking::{TrackResult, TrackState, Tracker, TrackerConfig};
use balltrack::vision::detect::{Detector, DetectorConfig, NoProbe, Probe};
use balltrack::vision::verifier::Verifier;

/// The tracker built from the arguments.
pub struct Session {
    pub tracker: Tracker,
    pub stills: bool,
}

impl Session {
    pub fn new(args: &InputArgs) -> Result<Self> {
        let classifier = balltrack::config::load_classifier_confirmed(
            args.model.as_deref(),
            args.lut.as_deref(),
            args.confirm_model.as_deref(),
        )?;
        let defaults = DetectorConfig::default();
        let cfg = DetectorConfig {
            light_correction: !args.no_light_correction,
            min_radius_px: args.min_radius.unwrap_or(defaults.min_radius_px),
            seed_fine_pass: !args.exhaustive_fine_pass,
            // Stills are independent frames: each is searched whole, never a band at a time
            // (clap refuses a budget with --stills).
            acquire_budget_mi: args.acquire_budget.unwrap_or(defaults.acquire_budget_mi),
            ..defaults
        };
        let mut det = Detector::new(cfg, classifier);
        if let Some(path) = &args.verifier {
            let v =
                Verifier::load(path).with_context(|| format!("--verifier {}", path.display()))?;
            det = det.with_verifier(v);
        }
        let ball = match (args.ball_diameter, args.range.as_deref()) {
            (Some(d), Some(&[near, far])) => {
                let b = BallSize {
                    diameter_m: d,
                    range_m: [near, far],
                };
                b.validate()
                    .map_err(|m| anyhow::anyhow!("--ball-diameter/--range: {m}"))?;
                Some(b)
            }
            _ => None,
        };
        if let Some(f) = args.focal_px.filter(|f| !(f.is_finite() && *f > 0.0)) {
            anyhow::bail!("--focal-px must be > 0, got {f}");
        }
        let tracker_cfg = TrackerConfig {
            ball,
            focal_px: args.focal_px,
            ..TrackerConfig::default()
        };
        Ok(Session {
            tracker: Tracker::new(det, tracker_cfg),
            stills: args.stills,
        })
    }

    /// Tells the tracker the size of `src`'s frames when the source knows it before the first, so
    /// that the first frame is decoded as planned too, not whole.
    pub fn expect_frames_of(&mut self, src: &dyn FrameSource) {
        if let Some((w, h)) = src.info().frame_size {
            self.tracker.expect_frame_size(w, h);
        }
    }

    /// What the tracker wants decoded of the next frame ([`Tracker::request`]). Stills are
    /// independent frames: the tracker forgets the last one first, so each is a whole-frame search.
    pub fn request(&mut self) -> DecodeRequest {
        if self.stills {
            self.tracker.reset();
        }
        self.tracker.request(true)
    }

    /// Tracks one frame of `src`, decoded as [`Session::request`] asked ([`Tracker::step`]).
    pub fn step(
        &mut self,
        frame: &Frame,
        src: &mut dyn FrameSource,
        probe: &mut dyn Probe,
    ) -> TrackResult {
        self.tracker.step(frame, src.full_res(), probe)
    }
}

/// Opens the input named by the arguments.
pub fn open_source(args: &InputArgs) -> Result<Box<dyn FrameSource>> {
    frames::open(&args.input, DecodeOptions::default())
        .with_context(|| format!("opening --input {}", args.input.display()))
}

/// Says once, with the counts, that the input is a recording cut short; returns how it is cut.
pub fn warn_if_cut_short(
    src: &dyn FrameSource,
    args: &InputArgs,
) -> Option<balltrack::frames::CutShort> {
    let cut = src.info().cut_short;
    if let Some(c) = cut {
        eprintln!(
            "balltrack: warning: recording {} is {c}; the rest is missing",
            args.input.display()
        );
    }
    cut
}

/// Counts of what a run did.
#[derive(Debug, Default, Clone, Copy)]
pub struct RunStats {
    pub frames: u64,
    pub skipped: u64,
    pub detected: u64,
}

/// Runs the session over every frame of `src`, calling `each` with the frame (when it decoded) and its record.
pub fn run_frames(
    session: &mut Session,
    src: &mut dyn FrameSource,
    max_frames: Option<usize>,
    mut each: impl FnMut(Option<&Frame>, &TrackResult, &TrackRecord) -> Result<()>,
) -> Result<RunStats> {
    let mut stats = RunStats::default();
    session.expect_frames_of(src);
    let empty = TrackResult {
        state: TrackState::Acquire,
        raw: None,
        filtered: None,
        searched: balltrack::vision::image::Rect::full(0, 0),
        correction: Default::default(),
        p_ball: None,
        best: None,
        range_consistent: None,
    };
    loop {
        let req = session.request();
        let Some(item) = src.next_frame(&req) else {
            break;
        };
        if max_frames.is_some_and(|m| stats.frames as usize >= m) {
            break;
        }
        stats.frames += 1;
        match item {
            Ok(frame) => {
                let res = session.step(&frame, src, &mut NoProbe);
                let rec = TrackRecord::from_result(
                    frame.index,
                    &frame.source,
                    frame.t_us,
                    &res,
                    session.stills,
                );
                stats.detected += rec.detected as u64;
                each(Some(&frame), &res, &rec)?;
                src.recycle(frame.image);
            }
            Err(e) => {
                stats.skipped += 1;
                eprintln!("balltrack: skipped {e}");
                let rec = TrackRecord::skipped(
                    e.index,
                    &e.source_name,
                    e.index as i64 * frames::DEFAULT_FRAME_US,
                    &e.message,
                );
                each(None, &empty, &rec)?;
            }
        }
    }
    Ok(stats)
}
