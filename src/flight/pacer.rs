//! The frame source as the loop sees it: a decorator that opens it again for each replay asked for
//! (`camera.loops`), holds a replay to the recording's own pace (`camera.realtime`) and drops the
//! frames it is too late for (`camera.drop_late`), so that the loop itself knows nothing of passes,
//! replays or cameras.

use super::{sleep_until, FlightError, SourceOpener, Step};
use crate::config::CameraConfig;
use crate::frames::{DecodeRequest, Frame, FrameSource};
use crate::record::health::Health;
use crate::vision::detect::FullRes;
use crate::vision::image::Image;
use gimbal::camera::CaptureStats;
use gimbal::clock::{Clock, Timestamp};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The frame period assumed for the first frame of a replay and after a gap, s (30 fps).
pub(super) const DEFAULT_FRAME_DT_S: f64 = 1.0 / 30.0;
/// A frame interval this long or longer (a pause, a reconnection) is not a frame period, s.
const MAX_FRAME_DT_S: f64 = 1.0;

/// How the source is to be paced, from `[camera]`.
#[derive(Debug, Clone, Copy)]
struct Pace {
    realtime: bool,
    drop_late: bool,
    /// A camera delivers at its own pace, its driver dropping what the loop does not take.
    live: bool,
    /// Replays asked for (0: for ever).
    loops: u32,
}

/// A frame the loop is to process, with its timing.
#[derive(Debug)]
pub struct PacedFrame {
    /// The frame.
    pub frame: Frame,
    /// How long its decoding took, without the wait for the camera.
    pub fetched: Duration,
    /// When its processing starts (after any wait for its due time).
    pub started: Timestamp,
    /// The time since the previous frame of the pass, s (a default for the first and after a gap).
    pub dt_s: f64,
}

/// What the source gave this time.
// The frame is handed on by value: boxing it would allocate once per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Paced {
    /// A frame to process.
    Frame(PacedFrame),
    /// No frame: the step is this (skipped, dropped, reopening or done).
    NoFrame(Step),
}

/// The frame source with its replays and pace.
pub struct Pacer<C> {
    clock: C,
    stop: Arc<AtomicBool>,
    health: Arc<Health>,
    pace: Pace,
    source: Option<Box<dyn FrameSource>>,
    reopen: SourceOpener,
    pass: Option<Pass>,
    /// Once done or stopped, what every later step says.
    ended: Option<Step>,
    loops_done: u32,
    /// The camera's counters when its source was last closed.
    capture_stats: Option<CaptureStats>,
}

impl<C: Clock> Pacer<C> {
    /// Paces `source` (already open) as `camera` says on the run's clock, stop flag and counters;
    /// `reopen` opens it again for the next replay.
    pub fn new(
        source: Box<dyn FrameSource>,
        reopen: SourceOpener,
        camera: &CameraConfig,
        (clock, stop, health): (C, Arc<AtomicBool>, Arc<Health>),
    ) -> Self {
        Pacer {
            clock,
            stop,
            health,
            pace: Pace {
                realtime: camera.realtime,
                drop_late: camera.drop_late,
                live: camera.device.is_some(),
                loops: camera.loops,
            },
            source: Some(source),
            reopen,
            pass: None,
            ended: None,
            loops_done: 0,
            capture_stats: None,
        }
    }

    /// [`Step::Done`] or [`Step::Stopped`] once the run has ended.
    pub fn ended(&self) -> Option<Step> {
        self.ended.clone()
    }

    /// Begins a pass when none is under way, opening the source again if the last one ended, and
    /// calls `fresh` then (what keeps state from pass to pass starts afresh).
    ///
    /// # Errors
    /// [`FlightError::Source`] when the source cannot be opened again.
    pub fn begin_pass(&mut self, fresh: impl FnOnce()) -> Result<(), FlightError> {
        if self.pass.is_some() {
            return Ok(());
        }
        if self.source.is_none() {
            self.source = Some((self.reopen)().map_err(FlightError::Source)?);
        }
        fresh();
        self.pass = Some(Pass::new(self.clock.now()));
        Ok(())
    }

    /// Whether stop was asked for; the run then ends as [`Step::Stopped`].
    pub fn stopped(&mut self) -> bool {
        if !self.stop.load(Ordering::Relaxed) {
            return false;
        }
        if let Some(src) = &self.source {
            self.capture_stats = src.info().capture;
        }
        self.ended = Some(Step::Stopped);
        true
    }

    /// The next frame as `req` asks for it, waited for until due in a replay at the recording's
    /// pace; one that comes when the next is due already is dropped unless `keep_all` (the LED
    /// sync wants every frame).
    pub fn next(&mut self, req: &DecodeRequest, keep_all: bool) -> Paced {
        let Some(src) = self.source.as_mut() else {
            return Paced::NoFrame(Step::Reopening);
        };
        let asked = self.clock.now();
        let item = src.next_frame(req);
        let info = src.info();
        let fetched = (self.clock.now() - asked).saturating_sub(info.waited);
        if let Some(c) = info.capture {
            self.health.camera_gaps.store(c.dropped, Ordering::Relaxed);
        }
        match item {
            None => Paced::NoFrame(self.end_pass()),
            Some(Err(e)) => {
                Health::count(&self.health.skipped);
                eprintln!("balltrack: skipped {e}");
                Paced::NoFrame(Step::Skipped)
            }
            Some(Ok(frame)) if !keep_all && self.behind(&frame) => {
                Health::count(&self.health.late_dropped);
                self.recycle(frame.image);
                Paced::NoFrame(Step::Dropped)
            }
            Some(Ok(frame)) => Paced::Frame(self.on_time(frame, fetched)),
        }
    }

    /// Waits until the frame is due (at the recording's pace) and times it.
    fn on_time(&mut self, frame: Frame, fetched: Duration) -> PacedFrame {
        let mut pass = self.pass.unwrap_or_else(|| Pass::new(self.clock.now()));
        if self.pace.realtime {
            sleep_until(&self.clock, pass.due(frame.t_us), &self.stop);
        }
        let started = self.clock.now();
        let dt_s = pass.frame_dt(frame.t_us);
        self.pass = Some(pass);
        PacedFrame {
            frame,
            fetched,
            started,
            dt_s,
        }
    }

    /// Whether to drop this frame, in a replay of `camera.input` at its own pace, because the loop
    /// is behind ([`Pass::behind`]). Never for a camera.
    fn behind(&mut self, frame: &Frame) -> bool {
        let p = self.pace;
        if !p.realtime || !p.drop_late || p.live {
            return false;
        }
        let now = self.clock.now();
        self.pass
            .as_mut()
            .is_some_and(|p| p.behind(frame.t_us, now))
    }

    fn end_pass(&mut self) -> Step {
        self.capture_stats = self.source.take().and_then(|s| s.info().capture);
        self.pass = None;
        self.loops_done += 1;
        let loops = self.pace.loops;
        if loops != 0 && self.loops_done >= loops {
            self.ended = Some(Step::Done);
            return Step::Done;
        }
        Step::Reopening
    }

    /// Hands a processed frame's buffer back to the source.
    pub fn recycle(&mut self, image: Image) {
        if let Some(src) = self.source.as_mut() {
            src.recycle(image);
        }
    }

    /// The full-resolution view of the last frame, when the source has one.
    pub fn full_res(&mut self) -> Option<&mut dyn FullRes> {
        self.source.as_deref_mut().and_then(|s| s.full_res())
    }

    /// The last frame's bytes as they arrived, when the source has them.
    pub fn compressed(&self) -> Option<&[u8]> {
        self.source.as_ref().and_then(|s| s.compressed())
    }

    /// The camera's counters when its source was last closed (none for files).
    pub fn capture_stats(&self) -> Option<CaptureStats> {
        self.capture_stats
    }
}

/// One pass through the source (one replay).
#[derive(Debug, Clone, Copy)]
pub(super) struct Pass {
    started: Timestamp,
    first_t_us: Option<i64>,
    /// The last frame processed.
    prev_t_us: Option<i64>,
    /// The last frame the source delivered, processed or dropped.
    seen_t_us: Option<i64>,
}

impl Pass {
    pub(super) fn new(started: Timestamp) -> Pass {
        Pass {
            started,
            first_t_us: None,
            prev_t_us: None,
            seen_t_us: None,
        }
    }

    /// Whether a frame captured at `t_us` and delivered at `now` is behind in a replay at the
    /// recording's own pace: later than its due time by more than the gap to the frame before it,
    /// so that the next frame is due already. The recording's timestamps say when a frame is due;
    /// the first frame of a pass never is behind.
    fn behind(&mut self, t_us: i64, now: Timestamp) -> bool {
        let due = self.due(t_us);
        let gap_us = self.seen_t_us.replace(t_us).map(|p| t_us - p);
        gap_us.is_some_and(|g| g > 0 && now > due + Duration::from_micros(g as u64))
    }

    /// When a frame captured at `t_us` is due in a replay at the recording's own pace.
    fn due(&mut self, t_us: i64) -> Timestamp {
        let t0 = *self.first_t_us.get_or_insert(t_us);
        self.started + Duration::from_micros((t_us - t0).max(0) as u64)
    }

    /// The time since the previous frame, s (a default for the first and after a gap).
    pub(super) fn frame_dt(&mut self, t_us: i64) -> f64 {
        let dt = self
            .prev_t_us
            .map(|p| (t_us - p) as f64 / 1e6)
            .filter(|d| *d > 0.0 && *d < MAX_FRAME_DT_S)
            .unwrap_or(DEFAULT_FRAME_DT_S);
        self.prev_t_us = Some(t_us);
        dt
    }
}
