//! The onboard loop as a library: frames → tracker → pointing law → servos, with the laser, the
//! logger, the colour-table compiler and the watchdog on threads of their own beside it.
//!
//! A [`Flight`] is built from its [`Parts`] (a frame source, the two servos, the rangefinder, the
//! clock) and the validated [`Config`]; each [`Flight::step`] processes one frame and returns its
//! record; [`Flight::finish`] parks the servos, stops the threads and flushes the logs. `balltrack
//! run` builds the real parts (V4L2 or a recording, sysfs PWM, the UT390B, the monotonic clock);
//! tests build fakes and a [`gimbal::clock::ManualClock`].
//!
//! A [`Flight`] is a composition of parts with one job each: the [`pacer::Pacer`] around the source
//! (the replays asked for, a recording's own pace, the frames it is too late for), the tracker, the
//! [`pointer::Pointer`] (the pointing law, the servos, the laser's aim), and the outputs, the
//! [`FrameSink`]s every processed frame goes to (the log first, then the web view). The LED sync
//! and the autopilot link are parts of their own rather than sinks: they take from each frame and
//! also give to its record (the Pixhawk time, the attitude).
//!
//! Data flow: the loop hands each [`FrameRecord`] to the [`logger`] through a bounded queue
//! (a slow disk never stalls it; a record that does not fit is counted), tells the
//! [`laser`] thread whether it is on target, and reads the latest distance from it without
//! waiting. The [`watchdog`] parks the servos through handles of its own when the loop stops beating.

pub mod autopilot;
pub mod ball_msg;
pub mod cue;
pub mod laser;
pub mod led;
pub mod logger;
pub mod pacer;
pub mod park;
pub mod pixhawk;
pub mod pointer;
pub mod tables;
pub mod watchdog;

#[cfg(test)]
mod pixhawk_tests;
#[cfg(test)]
mod tests;

use crate::config::{CameraConfig, Config, LaserMode};
use crate::control::PointingController;
use crate::frames::{DecodeRequest, Frame, FrameSource};
use crate::geometry::Intrinsics;
use crate::geometry::{ball_in_camera, ball_in_mount, locate};
use crate::record::health::{Health, HealthMeter};
use crate::record::sink::{FrameSink, Published};
use crate::record::{FrameFacts, FrameRecord, LaserFix, Position};
use crate::tracking::{CueGate, TrackResult, Tracker, TrackerConfig};
use crate::vision::detect::{Classifier, Detector, FullRes, NoProbe};
use crate::vision::filter::BallState;
use crate::vision::lut::ColourSpace;
use crate::vision::verifier::Verifier;
use gimbal::camera::{CameraFormat, CaptureStats};
use gimbal::clock::{Clock, Timestamp};
use gimbal::pwm::PwmChannel;
use gimbal::rangefinder::Ut390b;
use gimbal::servo::Servo;
use laser::{LaserLink, LaserThread};
use led::{LedSyncer, PixhawkZero};
use logger::{LogQueue, LogSettings};
use pacer::{Paced, PacedFrame, Pacer};
use park::{ParkOutput, ParkServos};
use pointer::Pointer;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use watchdog::{Heartbeat, Stage};
#[cfg(test)]
use {
    logger::LogMsg,
    pacer::{Pass, DEFAULT_FRAME_DT_S},
};

/// An error from a part, with its causes.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Opens the frame source again: the next replay of a recording, or the camera after its source
/// ended.
pub type SourceOpener = Box<dyn FnMut() -> Result<Box<dyn FrameSource>, BoxError>>;

/// The attitude is applied offline (`balltrack locate`): onboard the vehicle is taken as level...
const LEVEL_RPY_DEG: [f64; 3] = [0.0; 3];
/// ...and at the origin.
const ORIGIN_NED_M: [f64; 3] = [0.0; 3];

/// A failure of the flight loop.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    /// The frame source could not be opened again.
    #[error(transparent)]
    Source(BoxError),
    /// The colour-table thread could not be started.
    #[error("starting the colour-table thread")]
    TableThread(#[source] std::io::Error),
}

/// One of each for the two axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PanTilt<T> {
    /// The pan axis.
    pub pan: T,
    /// The tilt axis.
    pub tilt: T,
}

/// What a [`Flight`] is built from.
pub struct Parts<P: PwmChannel, L: Read + Write, C> {
    /// The frame source, already open (a camera or a file that is not there is an error before
    /// anything moves).
    pub source: Box<dyn FrameSource>,
    /// Opens it again when it ends and another replay is due.
    pub reopen: SourceOpener,
    /// The servos.
    pub servos: PanTilt<Servo<P>>,
    /// Second handles on the servos' PWM outputs, for the watchdog (none: no watchdog).
    pub watchdog_outputs: Option<PanTilt<P>>,
    /// The rangefinder (none: no laser).
    pub laser: Option<Ut390b<L>>,
    /// The colour classifier.
    pub classifier: Classifier,
    /// The candidate verifier (the bundled one unless the config names another).
    pub verifier: Verifier,
    /// The run's clock.
    pub clock: C,
    /// Set (by a signal handler) to stop the run.
    pub stop: Arc<AtomicBool>,
    /// The run's log directory.
    pub run_dir: PathBuf,
    /// The program's peak heap, for the health line.
    pub heap_bytes: fn() -> usize,
}

/// What one [`Flight::step`] did.
// The record is returned by value: boxing it would allocate once per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A frame was processed: its record (queued for the log as well).
    Frame(FrameRecord),
    /// The source had no frame this time (a timeout, the camera away, a frame that could not be
    /// decoded): counted as skipped.
    Skipped,
    /// A frame of a replay at the recording's pace (`camera.realtime`) came when the next one was
    /// already due: dropped unprocessed, counted as `late_dropped`, so the replay keeps its pace
    /// instead of falling ever later.
    Dropped,
    /// The source ended; the next step opens it again.
    Reopening,
    /// Every replay asked for (`camera.loops`) is done.
    Done,
    /// Stop was asked for.
    Stopped,
}

/// How the run went, printed as its last line.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Frames processed.
    pub frames: u64,
    /// Frames skipped.
    pub skipped: u64,
    /// Frames of a replay at the recording's pace dropped because the loop was behind.
    pub late_dropped: u64,
    /// Frames whose work took longer than one frame period ([`Health::over_period`]).
    pub over_period: u64,
    /// Frames with a detection.
    pub detected: u64,
    /// Laser distances read.
    pub distances: u64,
    /// Records that did not fit in the log queue.
    pub log_dropped: u64,
    /// Log writes that failed.
    pub log_errors: u64,
    /// Frames whose servo writes failed.
    pub pwm_errors: u64,
    /// Whether the final park worked.
    pub parked: bool,
    /// How often the watchdog parked the servos.
    pub watchdog_trips: u64,
    /// The camera's capture counters (none for files).
    pub camera: Option<CaptureStats>,
    /// The run's log directory.
    pub logs: PathBuf,
}

/// The colour space frames from this camera configuration arrive in.
pub fn colour_space(camera: &CameraConfig) -> ColourSpace {
    match (&camera.device, camera.format) {
        (Some(_), CameraFormat::Yuyv) => ColourSpace::YCbCrVideo,
        _ => ColourSpace::YCbCrFull,
    }
}

/// One frame period at `camera.fps`.
fn frame_period(camera: &CameraConfig) -> Duration {
    Duration::from_secs_f64(1.0 / f64::from(camera.fps.max(1)))
}

/// Blocks for `d` on `clock`, or until `stop` is set.
pub fn sleep_for<C: Clock + ?Sized>(clock: &C, d: Duration, stop: &AtomicBool) {
    sleep_until(clock, clock.now() + d, stop)
}

fn sleep_until<C: Clock + ?Sized>(clock: &C, due: Timestamp, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) && clock.now() < due {
        clock.sleep_until(due);
    }
}

/// The threads beside the loop.
struct Threads {
    logger: JoinHandle<()>,
    watchdog: Option<JoinHandle<u64>>,
    laser: Option<JoinHandle<()>>,
}

/// The tracker and where the light corrections it wants go to be compiled.
struct Tracking {
    tracker: Tracker,
    tables: tables::TableRequests,
}

impl Tracking {
    fn new(
        cfg: &Config,
        classifier: Classifier,
        verifier: Verifier,
        tables: tables::TableRequests,
    ) -> Self {
        let tracker = Tracker::new(
            Detector::new(cfg.detector.clone(), classifier).with_verifier(verifier),
            TrackerConfig {
                ball: cfg.ball,
                ..cfg.tracker.clone()
            },
        );
        Tracking { tracker, tables }
    }

    /// One frame through the tracker, told the ball's distance when the laser has it and where the
    /// formation's cue puts it.
    fn step(
        &mut self,
        frame: &Frame,
        full: Option<&mut dyn FullRes>,
        range: Option<LaserFix>,
        cue: Option<CueGate>,
    ) -> TrackResult {
        // A fresh distance measured on target tells the tracker what radius the ball must have.
        self.tracker
            .observe_range(range.map(|f| f.distance_mm as f64 / 1000.0));
        self.tracker.observe_cue(cue);
        let res = self.tracker.step(frame, full, &mut NoProbe);
        self.tables
            .forward(self.tracker.detector().take_wanted_corrections());
        res
    }
}

/// The run's vital signs: its counters, the heartbeat the watchdog listens to and the periodic
/// health line.
struct Vitals {
    health: Arc<Health>,
    heartbeat: Arc<Heartbeat>,
    meter: HealthMeter,
    /// One frame period (`camera.fps`): work over it is counted in [`Health::over_period`].
    period: Duration,
}

impl Vitals {
    fn beat(&self, now: Timestamp, stage: Stage) {
        self.heartbeat.beat(now, stage);
    }

    /// Counts a processed frame whose work took longer than one frame period, and ticks the meter.
    fn frame_done(&mut self, work: Duration, now: Timestamp, state: &str) {
        if work > self.period {
            Health::count(&self.health.over_period);
        }
        self.meter.tick(now, &self.health, state);
    }
}

/// Where each processed frame goes: the log first, then the other [`FrameSink`]s; the log's queue
/// for the parts that log other things (the LED sync, the autopilot link).
struct Outputs {
    log: LogQueue,
    sinks: Vec<Box<dyn FrameSink>>,
    run_dir: PathBuf,
}

impl Outputs {
    /// The log as the first sink.
    fn new(log: LogQueue, run_dir: PathBuf) -> Self {
        Outputs {
            sinks: vec![Box::new(log.clone())],
            log,
            run_dir,
        }
    }

    fn publish(&mut self, out: &Published<'_>) {
        for sink in &mut self.sinks {
            sink.on_frame(out);
        }
    }

    /// Lets go of the log's queue (the logger thread ends once every sender is gone); returns the
    /// run's log directory.
    fn close(self) -> PathBuf {
        drop(self.sinks);
        drop(self.log);
        self.run_dir
    }
}

/// What a frame's tracking and pointing gave, for its record.
struct Pointed {
    res: TrackResult,
    on_target: bool,
    intr: Intrinsics,
    cue: Option<cue::FrameCue>,
}

/// The onboard loop: the paced source, the tracker, the pointer and the outputs, with the LED sync
/// and the autopilot link (which both feed the record as well as take from the frame).
pub struct Flight<P: PwmChannel, C: Clock> {
    cfg: Config,
    clock: C,
    stop: Arc<AtomicBool>,
    feed: Pacer<C>,
    tracking: Tracking,
    pointer: Pointer<P>,
    led: LedSyncer,
    /// The autopilot link, when `[mavlink]` is on ([`Flight::with_autopilot`]).
    pixhawk: Option<pixhawk::PixhawkLink>,
    /// The formation's cue (`[cue]`).
    cueing: cue::Cueing,
    outputs: Outputs,
    vitals: Vitals,
    threads: Threads,
}

impl<P, C> Flight<P, C>
where
    P: PwmChannel + Send + 'static,
    C: Clock + Clone + 'static,
{
    /// Starts the logger, compiles the colour tables for the camera's colour space (a big model takes
    /// a minute on the board, which must not happen inside the first frame, under the watchdog),
    /// starts the table thread, the watchdog and the laser thread.
    ///
    /// # Errors
    /// [`FlightError::TableThread`] when the OS refuses a thread.
    pub fn new<L: Read + Write + Send + 'static>(
        parts: Parts<P, L, C>,
        cfg: &Config,
    ) -> Result<Self, FlightError> {
        let (clock, stop) = (parts.clock, parts.stop);
        let health = Arc::new(Health::default());
        let settings = LogSettings::new(&cfg.log, &parts.run_dir);
        let (log, logger) = logger::spawn(settings, cfg.log.queue, health.clone(), clock.clone());
        let ctl = PointingController::new(cfg.controller.clone());
        let link = LaserLink::default();
        let pointer = Pointer::new(ctl, parts.servos, link.clone(), cfg.laser.max_age_ms);
        let (classifier, tables) = prepare_tables(parts.classifier, cfg, &stop)?;
        let heartbeat = Arc::new(Heartbeat::default());
        heartbeat.beat(clock.now(), Stage::Capture);
        let watchdog = parts
            .watchdog_outputs
            .filter(|_| cfg.pwm.watchdog_ms > 0)
            .map(|o| spawn_watchdog(o, cfg, &heartbeat, &clock, &stop, &health));
        let zero = PixhawkZero::default();
        let laser = parts
            .laser
            .filter(|_| cfg.laser.mode != LaserMode::Off)
            .map(|dev| {
                LaserThread {
                    mode: cfg.laser.mode,
                    clock: clock.clone(),
                    stop: stop.clone(),
                    link,
                    log: log.clone(),
                    pixhawk: zero.clone(),
                    health: health.clone(),
                }
                .spawn(dev)
            });
        let paced_by = (clock.clone(), stop.clone(), health.clone());
        Ok(Flight {
            feed: Pacer::new(parts.source, parts.reopen, &cfg.camera, paced_by),
            vitals: Vitals {
                meter: HealthMeter::new(clock.now(), parts.heap_bytes),
                period: frame_period(&cfg.camera),
                health,
                heartbeat,
            },
            led: LedSyncer::new(&cfg.sync, &cfg.camera, &parts.run_dir, zero),
            cfg: cfg.clone(),
            clock,
            stop,
            tracking: Tracking::new(cfg, classifier, parts.verifier, tables),
            cueing: cue::Cueing::new(cfg),
            pointer,
            outputs: Outputs::new(log, parts.run_dir),
            threads: Threads {
                logger,
                watchdog,
                laser,
            },
            pixhawk: None,
        })
    }

    /// Hands each frame's record and pixels to `sink` after the log (the web view's slot).
    pub fn with_sink(mut self, sink: impl FrameSink + 'static) -> Self {
        self.outputs.sinks.push(Box::new(sink));
        self
    }

    /// Talks to the autopilot through `dev` (`[mavlink]`): each frame's record gets the link's
    /// columns and the ball is sent back at `mavlink.send_hz`; `start` is the first line of
    /// `mavlink.jsonl`.
    pub fn with_autopilot(
        mut self,
        dev: Box<dyn autopilot::Autopilot>,
        start: serde_json::Value,
    ) -> Self {
        let on_run_clock = self.cfg.camera.device.is_some();
        let link = pixhawk::PixhawkLink::new(
            dev,
            &self.cfg.mavlink,
            on_run_clock,
            self.outputs.log.clone(),
            start,
        );
        self.pixhawk = Some(link);
        self
    }

    /// Takes the target aircraft's position for the formation's cue from `feed` (`[cue]` on).
    pub fn with_cue_feed(mut self, feed: Box<dyn cue::CueFeed>) -> Self {
        self.cueing.set_feed(feed);
        self
    }

    /// The link's counters in the loop, when there is a link.
    pub fn link_counts(&self) -> Option<pixhawk::LoopCounts> {
        self.pixhawk.as_ref().map(|p| p.counts())
    }

    /// The run's counters, shared (for the web view).
    pub fn shared_health(&self) -> Arc<Health> {
        self.vitals.health.clone()
    }

    /// The run's counters.
    pub fn health(&self) -> &Health {
        &self.vitals.health
    }

    /// The servos.
    pub fn servos(&self) -> &PanTilt<Servo<P>> {
        self.pointer.servos()
    }

    /// Steps until the source is done or stop is asked for.
    ///
    /// # Errors
    /// As [`Flight::step`].
    pub fn run(&mut self) -> Result<(), FlightError> {
        loop {
            if let Step::Done | Step::Stopped = self.step()? {
                return Ok(());
            }
        }
    }

    /// Processes the next frame (opening the source again first when the last replay ended). Once
    /// [`Step::Done`] or [`Step::Stopped`], every later step says so again.
    ///
    /// # Errors
    /// [`FlightError::Source`] when the source cannot be opened again.
    pub fn step(&mut self) -> Result<Step, FlightError> {
        if let Some(end) = self.feed.ended() {
            return Ok(end);
        }
        let (tracker, pixhawk) = (&mut self.tracking.tracker, &mut self.pixhawk);
        self.feed.begin_pass(|| {
            tracker.reset();
            if let Some(p) = pixhawk.as_mut() {
                p.new_pass();
            }
        })?;
        if self.feed.stopped() {
            return Ok(Step::Stopped);
        }
        self.vitals.beat(self.clock.now(), Stage::Capture);
        // ACQUIRE may decode at a reduced scale, and TRACK only its window, once the LED watcher no
        // longer needs whole frames: the LED is anywhere, and what the tracker's window is at a
        // given frame depends on when the laser answered, which makes the sync depend on the pace.
        // For the same reason no frame is dropped for being late while it watches.
        let watching = self.led.watching();
        let req = match watching {
            true => DecodeRequest::WHOLE,
            false => self.tracking.tracker.request(true),
        };
        match self.feed.next(&req, watching) {
            Paced::Frame(f) => Ok(Step::Frame(self.process(f))),
            Paced::NoFrame(step) => Ok(step),
        }
    }

    /// One frame through the tracker, the pointing law and the servos; its record to the log and
    /// the other sinks. Its decoding and processing together are counted in
    /// [`Health::over_period`] when over one frame period.
    fn process(&mut self, paced: PacedFrame) -> FrameRecord {
        let PacedFrame {
            frame,
            fetched,
            started,
            dt_s,
        } = paced;
        let pointed = self.track_and_point(&frame, dt_s);
        let rec = self.record(&frame, &pointed);
        self.vitals.beat(self.clock.now(), Stage::Log);
        let out = Published {
            record: &rec,
            image: &frame.image,
            valid: frame.valid,
            compressed: self.feed.compressed(),
            searched: pointed.res.searched,
            sync_zero_us: self.led.zero_us(),
        };
        self.outputs.publish(&out);
        self.feed.recycle(frame.image);
        let work = fetched + (self.clock.now() - started);
        self.vitals
            .frame_done(work, self.clock.now(), pointed.res.state.name());
        rec
    }

    /// The LED sync's look at the frame, the tracker and the pointing law with the servo writes.
    fn track_and_point(&mut self, frame: &Frame, dt_s: f64) -> Pointed {
        let (width, height) = frame
            .scaled
            .map_or((frame.image.width, frame.image.height), |s| {
                (s.width, s.height)
            });
        self.led.push(
            frame.t_us,
            &frame.image,
            self.clock.now(),
            &self.outputs.log,
        );
        self.vitals.beat(self.clock.now(), Stage::Track);
        let range = self.pointer.held_range(self.clock.now());
        let intr = self.cfg.camera.lens.at(width, height);
        let now_us = self.clock.now().as_micros();
        let cue = self.cueing.frame(now_us, self.pointer.angles(), &intr);
        let gate = self.cueing.gate(cue.as_ref());
        let res = self.tracking.step(frame, self.feed.full_res(), range, gate);
        self.vitals.beat(self.clock.now(), Stage::Control);
        let steer = pointer::Steer {
            dt_s,
            look_while_lost: self.cueing.aim(cue.as_ref(), self.pointer.lost_for_s()),
            hold_fire: self.cueing.contradicts(gate.as_ref(), &res),
        };
        let health = &self.vitals.health;
        let on_target = self.pointer.point(&res, &intr, steer, &self.clock, health);
        Health::count(&health.frames);
        if res.raw.is_some() {
            Health::count(&health.detected);
        }
        Pointed {
            res,
            on_target,
            intr,
            cue,
        }
    }

    /// The frame's record: the track, the angles, the laser, the 3-D position and, with the
    /// autopilot link, its columns (the ball is sent back then when a report is due).
    fn record(&mut self, frame: &Frame, p: &Pointed) -> FrameRecord {
        let now = self.clock.now();
        let (laser, usable) = self.pointer.ranges(now);
        let (pan_deg, tilt_deg) = self.pointer.angles();
        let link = self
            .pixhawk
            .as_mut()
            .map(|l| l.frame(frame.t_us, now.as_micros()));
        let pose = link.map_or((None, None), |l| (l.rpy_deg(), l.ned_m()));
        self.cueing.saw_link(pose.0, link.and_then(|l| l.target));
        let position = p
            .res
            .filtered
            .map(|b| self.position(b, usable, &p.intr, pose));
        let facts = FrameFacts {
            frame: frame.index,
            t_us: frame.t_us,
            mono_us: now.as_micros(),
            track: &p.res,
            pan_deg,
            tilt_deg,
            on_target: p.on_target,
            laser,
            mount_m: usable.map(|f| {
                let m = ball_in_mount(pan_deg, tilt_deg, f.distance_mm as f64, &self.cfg.mounting);
                [m.x, m.y, m.z]
            }),
            pixhawk_zero_us: self.led.zero_us(),
            position,
            cue: p.cue.and_then(|c| c.view.map(|v| (c.fix, v))),
        };
        let mut rec = FrameRecord::new(&facts);
        if let Some(link) = link {
            self.on_link(&mut rec, &link, (&p.res, position, usable), &p.intr);
        }
        rec
    }

    /// The ball with its uncertainty in the camera and body frames (and the vehicle and inertial
    /// ones at the attitude and vehicle position `(rpy_deg, ned_m)`, when the link gave them), on
    /// the laser's range when usable.
    fn position(
        &self,
        b: BallState,
        usable: Option<LaserFix>,
        intr: &Intrinsics,
        (rpy_deg, ned_m): (Option<[f64; 3]>, Option<[f64; 3]>),
    ) -> Position {
        let m = &self.cfg.mounting;
        let range_m = usable.map(|f| (f.distance_mm as f64 + m.range_offset_mm) / 1000.0);
        let cam = ball_in_camera(b.x as f64, b.y as f64, intr, range_m, &self.cfg.locate);
        let (pan, tilt) = self.pointer.angles();
        let rpy = rpy_deg.unwrap_or(LEVEL_RPY_DEG);
        Position {
            located: locate(cam, pan, tilt, m, rpy, ned_m.unwrap_or(ORIGIN_NED_M)),
            from_laser: range_m.is_some(),
        }
    }

    /// The link's columns of the record, and the ball sent back when a report is due.
    fn on_link(
        &mut self,
        rec: &mut FrameRecord,
        link: &pixhawk::FrameLink,
        (res, position, usable): (&TrackResult, Option<Position>, Option<LaserFix>),
        intr: &Intrinsics,
    ) {
        let Some(p) = self.pixhawk.as_mut() else {
            return;
        };
        let located = position.map(|q| q.located);
        p.fill(rec, link, self.led.zero_us(), located.as_ref());
        let m = &self.cfg.mounting;
        let laser_m = usable.map(|f| (f.distance_mm as f64 + m.range_offset_mm) / 1000.0);
        let level = link.attitude.is_some();
        let report = located
            .zip(res.filtered)
            .map(|(l, b)| ball_msg::BallReport::new(&l, b.r as f64, intr, laser_m, level));
        p.report(self.clock.now().as_micros(), link, report);
    }

    /// Ends the run: decides the LED sync if still open, parks the servos, then stops the laser and
    /// the watchdog, then flushes and closes the logs.
    pub fn finish(mut self) -> Summary {
        self.led.finish(&self.outputs.log);
        if let Some(mut p) = self.pixhawk.take() {
            // Its log queue must be gone before the logger can end; the device stops with it.
            p.finish();
        }
        let parked = self.pointer.park();
        self.stop.store(true, Ordering::Relaxed);
        let watchdog_trips = self
            .threads
            .watchdog
            .map(|w| w.join().unwrap_or(0))
            .unwrap_or(0);
        if let Some(t) = self.threads.laser {
            let _ = t.join();
        }
        let logs = self.outputs.close();
        let _ = self.threads.logger.join();
        let h = &self.vitals.health;
        let g = Health::get;
        Summary {
            frames: g(&h.frames),
            skipped: g(&h.skipped),
            late_dropped: g(&h.late_dropped),
            over_period: g(&h.over_period),
            detected: g(&h.detected),
            distances: g(&h.distances),
            log_dropped: g(&h.log_dropped),
            log_errors: g(&h.log_errors),
            pwm_errors: g(&h.pwm_errors),
            parked,
            watchdog_trips,
            camera: self.feed.capture_stats(),
            logs,
        }
    }
}

/// Compiles the tables for the camera's colour space now and hands the rest (the confirming model's,
/// the light-corrected variants as the tracker wants them) to the low-priority table thread; returns
/// the classifier and where the tracker's wants go.
fn prepare_tables(
    mut classifier: Classifier,
    cfg: &Config,
    stop: &Arc<AtomicBool>,
) -> Result<(Classifier, tables::TableRequests), FlightError> {
    let space = colour_space(&cfg.camera);
    classifier.table(space);
    let (requests, wants) = tables::TableRequests::channel();
    let work = tables::TableWork {
        confirm: classifier.defer_confirm(),
        // Until a corrected table is ready, frames are classified as if in daylight.
        corrections: cfg
            .detector
            .light_correction
            .then(|| (classifier.defer_corrections(), wants)),
        space,
    };
    work.spawn(stop.clone()).map_err(FlightError::TableThread)?;
    Ok((classifier, requests))
}

fn spawn_watchdog<P: PwmChannel + Send + 'static, C: Clock + Clone + 'static>(
    outputs: PanTilt<P>,
    cfg: &Config,
    heartbeat: &Arc<Heartbeat>,
    clock: &C,
    stop: &Arc<AtomicBool>,
    health: &Arc<Health>,
) -> JoinHandle<u64> {
    let park = |pwm, cal: &gimbal::servo::ServoCalibration| ParkOutput {
        pwm,
        park_ns: cal.pulse_ns(cal.park_deg),
    };
    let actions = ParkServos {
        outputs: vec![
            park(outputs.pan, &cfg.pan_servo),
            park(outputs.tilt, &cfg.tilt_servo),
        ],
        health: health.clone(),
    };
    watchdog::spawn(
        heartbeat.clone(),
        Arc::new(clock.clone()),
        Duration::from_millis(cfg.pwm.watchdog_ms),
        stop.clone(),
        Box::new(actions),
    )
}
