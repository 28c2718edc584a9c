//! The onboard loop as a library: frames → tracker → pointing law → servos, with the laser, the
//! logger, the colour-table compiler and the watchdog on threads of their own beside it.
//!
//! A [`Flight`] is built from its [`Parts`] (a frame source, the two servos, the rangefinder, the
//! clock) and the validated [`Config`]; each [`Flight::step`] processes one frame and returns its
//! record; [`Flight::finish`] parks the servos, stops the threads and flushes the logs. `balltrack
//! run` builds the real parts (V4L2 or a recording, sysfs PWM, the UT390B, the monotonic clock);
//! tests build fakes and a [`gimbal::clock::ManualClock`].
//!
//! Data flow: the loop hands each [`FrameRecord`] to the [`logger`] through a bounded queue
//! (a slow disk never stalls it; a record that does not fit is counted), tells the
//! [`laser`] thread whether it is on target, and reads the latest distance from it without
//! waiting. The [`watchdog`] parks the servos through handles of its own when the loop stops beating.

pub mod autopilot;
pub mod ball_msg;
pub mod laser;
pub mod led;
pub mod logger;
pub mod park;
pub mod pixhawk;
pub mod tables;
pub mod watchdog;

#[cfg(test)]
mod pixhawk_tests;
#[cfg(test)]
mod tests;

use crate::config::{CameraConfig, Config, LaserMode};
use crate::control::{BallSighting, PointingController};
use crate::frames::{DecodeRequest, Frame, FrameSource};
use crate::geometry::Intrinsics;
use crate::geometry::{ball_in_camera, ball_in_mount, locate};
use crate::record::health::{Health, HealthMeter};
use crate::record::sink::{FrameSink, Published};
use crate::record::{FrameFacts, FrameRecord, LaserFix, Position};
use crate::tracking::{TrackResult, Tracker, TrackerConfig};
use crate::vision::detect::{Classifier, Detector, NoProbe};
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
use logger::{LogMsg, LogQueue, LogSettings};
use park::{park_both, ParkOutput, ParkServos};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use watchdog::{Heartbeat, Stage};

/// An error from a part, with its causes.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Opens the frame source again: the next replay of a recording, or the camera after its source
/// ended.
pub type SourceOpener = Box<dyn FnMut() -> Result<Box<dyn FrameSource>, BoxError>>;

/// The frame period assumed for the first frame of a replay and after a gap, s (30 fps).
const DEFAULT_FRAME_DT_S: f64 = 1.0 / 30.0;
/// A frame interval this long or longer (a pause, a reconnection) is not a frame period, s.
const MAX_FRAME_DT_S: f64 = 1.0;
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

/// Blocks for `d` on `clock`, or until `stop` is set.
pub fn sleep_for<C: Clock + ?Sized>(clock: &C, d: Duration, stop: &AtomicBool) {
    sleep_until(clock, clock.now() + d, stop)
}

fn sleep_until<C: Clock + ?Sized>(clock: &C, due: Timestamp, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) && clock.now() < due {
        clock.sleep_until(due);
    }
}

/// One pass through the source (one replay).
#[derive(Debug, Clone, Copy)]
struct Pass {
    started: Timestamp,
    first_t_us: Option<i64>,
    /// The last frame processed.
    prev_t_us: Option<i64>,
    /// The last frame the source delivered, processed or dropped.
    seen_t_us: Option<i64>,
}

impl Pass {
    fn new(started: Timestamp) -> Pass {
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
    fn frame_dt(&mut self, t_us: i64) -> f64 {
        let dt = self
            .prev_t_us
            .map(|p| (t_us - p) as f64 / 1e6)
            .filter(|d| *d > 0.0 && *d < MAX_FRAME_DT_S)
            .unwrap_or(DEFAULT_FRAME_DT_S);
        self.prev_t_us = Some(t_us);
        dt
    }
}

/// The threads beside the loop.
struct Threads {
    logger: JoinHandle<()>,
    watchdog: Option<JoinHandle<u64>>,
    laser: Option<JoinHandle<()>>,
}

/// The onboard loop.
pub struct Flight<P: PwmChannel, C: Clock> {
    cfg: Config,
    clock: C,
    stop: Arc<AtomicBool>,
    health: Arc<Health>,
    source: Option<Box<dyn FrameSource>>,
    reopen: SourceOpener,
    pass: Option<Pass>,
    ended: Option<Step>,
    tracker: Tracker,
    /// Where the light corrections the tracker wants go to be compiled.
    tables: tables::TableRequests,
    ctl: PointingController,
    servos: PanTilt<Servo<P>>,
    heartbeat: Arc<Heartbeat>,
    log: LogQueue,
    laser: LaserLink,
    /// Whether the last frame's command pointed at the ball (a laser distance is then the ball's).
    on_target: bool,
    led: LedSyncer,
    meter: HealthMeter,
    loops_done: u32,
    capture_stats: Option<CaptureStats>,
    threads: Threads,
    run_dir: PathBuf,
    /// Who else takes each frame after the log (the web view when `[live]` is on: [`Flight::with_sink`]).
    sinks: Vec<Box<dyn FrameSink>>,
    /// The autopilot link, when `[mavlink]` is on ([`Flight::with_autopilot`]).
    pixhawk: Option<pixhawk::PixhawkLink>,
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
        let Parts {
            source,
            reopen,
            servos,
            watchdog_outputs,
            laser,
            classifier,
            verifier,
            clock,
            stop,
            run_dir,
            heap_bytes,
        } = parts;
        let health = Arc::new(Health::default());
        let settings = LogSettings::new(&cfg.log, &run_dir);
        let (log, logger) = logger::spawn(settings, cfg.log.queue, health.clone(), clock.clone());
        let mut ctl = PointingController::new(cfg.controller.clone());
        ctl.set_command(servos.pan.angle(), servos.tilt.angle());
        let (classifier, tables) = prepare_tables(classifier, cfg, &stop)?;
        let heartbeat = Arc::new(Heartbeat::default());
        heartbeat.beat(clock.now(), Stage::Capture);
        let watchdog = watchdog_outputs
            .filter(|_| cfg.pwm.watchdog_ms > 0)
            .map(|o| spawn_watchdog(o, cfg, &heartbeat, &clock, &stop, &health));
        let pixhawk = PixhawkZero::default();
        let link = LaserLink::default();
        let laser = laser
            .filter(|_| cfg.laser.mode != LaserMode::Off)
            .map(|dev| {
                LaserThread {
                    mode: cfg.laser.mode,
                    clock: clock.clone(),
                    stop: stop.clone(),
                    link: link.clone(),
                    log: log.clone(),
                    pixhawk: pixhawk.clone(),
                    health: health.clone(),
                }
                .spawn(dev)
            });
        let tracker = Tracker::new(
            Detector::new(cfg.detector.clone(), classifier).with_verifier(verifier),
            TrackerConfig {
                ball: cfg.ball,
                ..cfg.tracker.clone()
            },
        );
        Ok(Flight {
            meter: HealthMeter::new(clock.now(), heap_bytes),
            led: LedSyncer::new(&cfg.sync, &cfg.camera, &run_dir, pixhawk),
            cfg: cfg.clone(),
            clock,
            stop,
            health,
            source: Some(source),
            reopen,
            pass: None,
            ended: None,
            tracker,
            tables,
            ctl,
            servos,
            heartbeat,
            log,
            laser: link,
            on_target: false,
            loops_done: 0,
            capture_stats: None,
            threads: Threads {
                logger,
                watchdog,
                laser,
            },
            run_dir,
            sinks: Vec::new(),
            pixhawk: None,
        })
    }

    /// Hands each frame's record and pixels to `sink` after the log (the web view's slot).
    pub fn with_sink(mut self, sink: impl FrameSink + 'static) -> Self {
        self.sinks.push(Box::new(sink));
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
            self.log.clone(),
            start,
        );
        self.pixhawk = Some(link);
        self
    }

    /// The link's counters in the loop, when there is a link.
    pub fn link_counts(&self) -> Option<pixhawk::LoopCounts> {
        self.pixhawk.as_ref().map(|p| p.counts())
    }

    /// The run's counters, shared (for the web view).
    pub fn shared_health(&self) -> Arc<Health> {
        self.health.clone()
    }

    /// The run's counters.
    pub fn health(&self) -> &Health {
        &self.health
    }

    /// The servos.
    pub fn servos(&self) -> &PanTilt<Servo<P>> {
        &self.servos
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
        if let Some(end) = &self.ended {
            return Ok(end.clone());
        }
        if self.pass.is_none() {
            self.begin_pass()?;
        }
        let Some(src) = self.source.as_mut() else {
            return Ok(Step::Reopening);
        };
        if self.stop.load(Ordering::Relaxed) {
            self.capture_stats = src.info().capture;
            self.ended = Some(Step::Stopped);
            return Ok(Step::Stopped);
        }
        self.heartbeat.beat(self.clock.now(), Stage::Capture);
        // ACQUIRE may decode at a reduced scale, and TRACK only its window, once the LED watcher no
        // longer needs whole frames: the LED is anywhere, and what the tracker's window is at a
        // given frame depends on when the laser answered, which makes the sync depend on the pace.
        let req = match self.led.watching() {
            true => DecodeRequest::WHOLE,
            false => self.tracker.request(true),
        };
        let asked = self.clock.now();
        let item = src.next_frame(&req);
        let info = src.info();
        // The frame's decoding, without the wait for the camera.
        let fetched = (self.clock.now() - asked).saturating_sub(info.waited);
        if let Some(c) = info.capture {
            self.health.camera_gaps.store(c.dropped, Ordering::Relaxed);
        }
        match item {
            None => Ok(self.end_pass()),
            Some(Err(e)) => {
                Health::count(&self.health.skipped);
                eprintln!("balltrack: skipped {e}");
                Ok(Step::Skipped)
            }
            Some(Ok(frame)) if self.behind(&frame) => {
                Health::count(&self.health.late_dropped);
                if let Some(src) = self.source.as_mut() {
                    src.recycle(frame.image);
                }
                Ok(Step::Dropped)
            }
            Some(Ok(frame)) => Ok(Step::Frame(self.process(frame, fetched))),
        }
    }

    /// Whether to drop this frame, in a replay of `camera.input` at its own pace, because the loop
    /// is behind ([`Pass::behind`]). Never while the LED sync watches the start-up (it wants every
    /// frame), nor for a camera (which delivers at its own pace, its driver dropping what the loop
    /// does not take).
    fn behind(&mut self, frame: &Frame) -> bool {
        let cam = &self.cfg.camera;
        if !cam.realtime || !cam.drop_late || cam.device.is_some() || self.led.watching() {
            return false;
        }
        let now = self.clock.now();
        self.pass
            .as_mut()
            .is_some_and(|p| p.behind(frame.t_us, now))
    }

    fn begin_pass(&mut self) -> Result<(), FlightError> {
        if self.source.is_none() {
            self.source = Some((self.reopen)().map_err(FlightError::Source)?);
        }
        self.tracker.reset();
        if let Some(p) = self.pixhawk.as_mut() {
            p.new_pass();
        }
        self.pass = Some(Pass::new(self.clock.now()));
        Ok(())
    }

    fn end_pass(&mut self) -> Step {
        self.capture_stats = self.source.take().and_then(|s| s.info().capture);
        self.pass = None;
        self.loops_done += 1;
        let loops = self.cfg.camera.loops;
        if loops != 0 && self.loops_done >= loops {
            self.ended = Some(Step::Done);
            return Step::Done;
        }
        Step::Reopening
    }

    /// One frame through the tracker, the pointing law and the servos; its record to the log.
    /// `fetched`: how long its decoding took; with the processing, counted in
    /// [`Health::over_period`] when over one frame period.
    fn process(&mut self, frame: Frame, fetched: Duration) -> FrameRecord {
        let mut pass = self.pass.unwrap_or_else(|| Pass::new(self.clock.now()));
        if self.cfg.camera.realtime {
            sleep_until(&self.clock, pass.due(frame.t_us), &self.stop);
        }
        let started = self.clock.now();
        let dt = pass.frame_dt(frame.t_us);
        self.pass = Some(pass);
        let (width, height) = frame
            .scaled
            .map_or((frame.image.width, frame.image.height), |s| {
                (s.width, s.height)
            });
        self.led
            .push(frame.t_us, &frame.image, self.clock.now(), &self.log);
        self.heartbeat.beat(self.clock.now(), Stage::Track);
        // A fresh distance measured on target tells the tracker what radius the ball must have.
        let fresh = self
            .laser
            .latest(self.clock.now())
            .filter(|f| f.age_ms <= self.cfg.laser.max_age_ms && f.on_target && self.on_target);
        self.tracker
            .observe_range(fresh.map(|f| f.distance_mm as f64 / 1000.0));
        let full = self.source.as_deref_mut().and_then(|s| s.full_res());
        let res = self.tracker.step(&frame, full, &mut NoProbe);
        self.tables
            .forward(self.tracker.detector().take_wanted_corrections());
        self.heartbeat.beat(self.clock.now(), Stage::Control);
        let intr = self.cfg.camera.lens.at(width, height);
        let on_target = self.point(&res, &intr, dt);
        self.on_target = on_target;
        Health::count(&self.health.frames);
        if res.raw.is_some() {
            Health::count(&self.health.detected);
        }
        let now = self.clock.now();
        let laser = self.laser.latest(now);
        let usable =
            laser.filter(|f| f.age_ms <= self.cfg.laser.max_age_ms && f.on_target && on_target);
        let (pan_deg, tilt_deg) = (self.servos.pan.angle(), self.servos.tilt.angle());
        let link = self
            .pixhawk
            .as_mut()
            .map(|p| p.frame(frame.t_us, now.as_micros()));
        let pose = link.map_or((None, None), |l| (l.rpy_deg(), l.ned_m()));
        let position = res.filtered.map(|b| self.position(b, usable, &intr, pose));
        let facts = FrameFacts {
            frame: frame.index,
            t_us: frame.t_us,
            mono_us: now.as_micros(),
            track: &res,
            pan_deg,
            tilt_deg,
            on_target,
            laser,
            mount_m: usable.map(|f| {
                let p = ball_in_mount(pan_deg, tilt_deg, f.distance_mm as f64, &self.cfg.mounting);
                [p.x, p.y, p.z]
            }),
            pixhawk_zero_us: self.led.zero_us(),
            position,
        };
        let mut rec = FrameRecord::new(&facts);
        if let Some(link) = link {
            self.on_link(&mut rec, &link, (&res, position, usable), &intr);
        }
        self.heartbeat.beat(self.clock.now(), Stage::Log);
        self.log.send(LogMsg::Frame(rec.clone()));
        if !self.sinks.is_empty() {
            let out = Published {
                record: &rec,
                image: &frame.image,
                valid: frame.valid,
                compressed: self.source.as_ref().and_then(|s| s.compressed()),
                searched: res.searched,
                sync_zero_us: self.led.zero_us(),
            };
            for sink in &mut self.sinks {
                sink.on_frame(&out);
            }
        }
        if let Some(src) = self.source.as_mut() {
            src.recycle(frame.image);
        }
        self.count_over_period(fetched + (self.clock.now() - started));
        self.meter
            .tick(self.clock.now(), &self.health, res.state.name());
        rec
    }

    /// Counts a frame whose work took longer than one frame period (`camera.fps`).
    fn count_over_period(&self, work: Duration) {
        let period = Duration::from_secs_f64(1.0 / f64::from(self.cfg.camera.fps.max(1)));
        if work > period {
            Health::count(&self.health.over_period);
        }
    }

    /// The pointing law and the servo writes; returns the on-target flag.
    fn point(&mut self, res: &TrackResult, intr: &Intrinsics, dt: f64) -> bool {
        let PanTilt { pan, tilt } = &mut self.servos;
        if self.health.watchdog_parked.swap(false, Ordering::Relaxed) {
            // The watchdog parked the servos behind our back: start again from there.
            let _ = park_both(pan, tilt);
            self.ctl.set_command(pan.angle(), tilt.angle());
        }
        let ball = res
            .filtered
            .map(|s| BallSighting::new(s.x as f64, s.y as f64, s.r as f64));
        let cmd = self.ctl.update(ball, intr, dt);
        self.laser.set_on_target(cmd.on_target, self.clock.now());
        let d = Duration::from_secs_f64(dt);
        if pan.command(cmd.pan_deg, d).is_err() | tilt.command(cmd.tilt_deg, d).is_err() {
            Health::count(&self.health.pwm_errors);
        }
        cmd.on_target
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
        let (pan, tilt) = (self.servos.pan.angle(), self.servos.tilt.angle());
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
        self.led.finish(&self.log);
        if let Some(mut p) = self.pixhawk.take() {
            // Its log queue must be gone before the logger can end; the device stops with it.
            p.finish();
        }
        let parked = park_both(&mut self.servos.pan, &mut self.servos.tilt);
        self.stop.store(true, Ordering::Relaxed);
        let watchdog_trips = self
            .threads
            .watchdog
            .map(|w| w.join().unwrap_or(0))
            .unwrap_or(0);
        if let Some(t) = self.threads.laser {
            let _ = t.join();
        }
        drop(self.log);
        let _ = self.threads.logger.join();
        let h = &self.health;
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
            camera: self.capture_stats,
            logs: self.run_dir,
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
