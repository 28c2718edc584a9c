//! `balltrack run --config FILE`: the onboard program. Frames → tracker → pointing loop → servos, with
//! the laser thread and the log writer beside it. Bounded queues: a slow laser or a slow disk never
//! stalls the vision loop, and a record that cannot be queued is counted, never silently lost.
//! SIGINT/SIGTERM park the servos, stop the laser, and flush and close the logs.

use anyhow::{bail, Context, Result};
use balltrack::config::{Config, LaserMode};
use balltrack::control::watchdog::Stage;
use balltrack::control::{Intrinsics, PointingController};
use balltrack::frames::{self, DecodeOptions, FrameSource};
use balltrack::geometry::ball_in_mount;
use balltrack::telemetry::{LogFormat, RotatingLog};
use balltrack::tracking::Tracker;
use balltrack::vision::detect::{Detector, NoProbe};
use balltrack::vision::lut::ColourSpace;
use clap::{Args, Subcommand};
use gimbal::clock::{Clock, MonotonicClock};
use gimbal::pwm::SysfsPwm;
use gimbal::rangefinder::protocol::Command as LaserCommand;
use gimbal::rangefinder::{open_port, Reading, Ut390b};
use gimbal::servo::Servo;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The configuration file (see firmware/balltrack.toml).
    #[arg(long)]
    pub config: PathBuf,
}

#[derive(Args, Debug)]
pub struct ConfigArgs {
    #[command(subcommand)]
    pub action: ConfigAction,
}

#[derive(Subcommand, Debug)]
pub enum ConfigAction {
    /// Validate a configuration file and report every problem with its key.
    Check {
        /// The file.
        file: PathBuf,
    },
}

pub fn config(args: &ConfigArgs) -> Result<ExitCode> {
    let ConfigAction::Check { file } = &args.action;
    let c = Config::load(file).map_err(anyhow::Error::msg)?;
    let p = c.problems();
    if p.is_empty() {
        println!("{}: ok", file.display());
        Ok(ExitCode::SUCCESS)
    } else {
        for line in &p {
            println!("{}: {line}", file.display());
        }
        Ok(ExitCode::from(1))
    }
}

/// One line of `frames.csv`.
#[derive(Debug, Serialize)]
struct FrameLog {
    frame: u64,
    t_us: i64,
    mono_us: u64,
    state: &'static str,
    detected: u8,
    x: Option<f32>,
    y: Option<f32>,
    r: Option<f32>,
    raw_x: Option<f32>,
    raw_y: Option<f32>,
    raw_r: Option<f32>,
    score: Option<f32>,
    pan_deg: f64,
    tilt_deg: f64,
    on_target: u8,
    distance_mm: Option<u32>,
    distance_age_ms: Option<u64>,
    ball_mount_x_m: Option<f64>,
    ball_mount_y_m: Option<f64>,
    ball_mount_z_m: Option<f64>,
    /// Pixhawk log time, µs, once the LED sync has been found.
    pixhawk_us: Option<i64>,
    /// What the 3-D position below rests on: `laser` (a fresh on-target reading) or `baseline`.
    range_source: Option<&'static str>,
    /// The ball in the camera frame (x right, y down, z forward), m.
    cam_x_m: Option<f64>,
    cam_y_m: Option<f64>,
    cam_z_m: Option<f64>,
    /// The ball in the body frame (x forward, y right, z down), m, and its covariance, m².
    body_x_m: Option<f64>,
    body_y_m: Option<f64>,
    body_z_m: Option<f64>,
    body_cov_xx: Option<f64>,
    body_cov_xy: Option<f64>,
    body_cov_xz: Option<f64>,
    body_cov_yy: Option<f64>,
    body_cov_yz: Option<f64>,
    body_cov_zz: Option<f64>,
    /// The light correction the frame was classified with: warm cast taken out (ln red/blue) and gain.
    warm_cast: f32,
    gain: f32,
}

/// One line of `laser.csv`.
#[derive(Debug, Serialize)]
struct LaserLog {
    t_us: u64,
    kind: &'static str,
    distance_mm: Option<u32>,
    index: Option<u16>,
    /// Pixhawk log time, µs, once the LED sync has been found.
    pixhawk_us: Option<i64>,
}

enum LogMsg {
    Frame(FrameLog),
    Laser(LaserLog),
    /// The LED sync was found: Pixhawk time zero on the frames' clock and on the run's clock. The
    /// records already written get their Pixhawk time.
    Sync {
        frame_zero_us: f64,
        mono_zero_us: f64,
    },
}

/// Pixhawk time zero on the run's clock, µs, shared with the laser thread; `i64::MIN` until known.
static PIXHAWK_ZERO_MONO_US: std::sync::atomic::AtomicI64 =
    std::sync::atomic::AtomicI64::new(i64::MIN);

fn pixhawk_from_mono(t_us: u64) -> Option<i64> {
    let z = PIXHAWK_ZERO_MONO_US.load(Ordering::Relaxed);
    (z != i64::MIN).then(|| t_us as i64 - z)
}

/// Counters, shared by the threads.
#[derive(Default)]
struct Health {
    frames: AtomicU64,
    skipped: AtomicU64,
    detected: AtomicU64,
    distances: AtomicU64,
    laser_errors: AtomicU64,
    log_dropped: AtomicU64,
    pwm_errors: AtomicU64,
    log_errors: AtomicU64,
    /// Set by the watchdog when it parked the servos, cleared by the loop when it takes over again.
    watchdog_parked: AtomicBool,
}

/// The watchdog's own handles on the PWM outputs: parking must not wait for the stuck loop.
struct ParkServos {
    outputs: Vec<(SysfsPwm, u64)>,
    health: Arc<Health>,
}

impl balltrack::control::watchdog::WatchdogActions for ParkServos {
    fn tripped(&mut self, stage: balltrack::control::watchdog::Stage, silent: Duration) {
        use gimbal::pwm::PwmChannel;
        let mut ok = true;
        for (pwm, park_ns) in &mut self.outputs {
            ok &= pwm.resync().is_ok() && pwm.set_duty_ns(*park_ns).is_ok();
        }
        self.health.watchdog_parked.store(true, Ordering::Relaxed);
        eprintln!(
            "balltrack: watchdog: no progress for {} ms in stage {}; servos parked{}",
            silent.as_millis(),
            stage.name(),
            if ok { "" } else { " (a PWM write failed)" }
        );
    }

    fn recovered(&mut self, stage: balltrack::control::watchdog::Stage) {
        eprintln!(
            "balltrack: watchdog: the loop is running again ({})",
            stage.name()
        );
    }
}

/// CPU time used by this process so far, seconds (utime + stime from /proc/self/stat).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name in parentheses; utime and stime are the 14th and 15th fields.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (u, s) = (
        f.get(11)?.parse::<f64>().ok()?,
        f.get(12)?.parse::<f64>().ok()?,
    );
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    Some((u + s) / hz)
}

fn next_run_dir(base: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(base)
        .with_context(|| format!("creating log directory {}", base.display()))?;
    for i in 1..100_000 {
        let d = base.join(format!("run-{i:04}"));
        if std::fs::create_dir(&d).is_ok() {
            return Ok(d);
        }
    }
    bail!("no free run directory under {}", base.display())
}

/// Writes records (CSV, and JSON lines too when `json_lines`), flushing and syncing at least every
/// `flush`; returns when the channel closes.
fn logger(
    dir: PathBuf,
    rx: Receiver<LogMsg>,
    flush: Duration,
    rotate: (u64, usize),
    json_lines: bool,
    health: Arc<Health>,
    clock: Arc<MonotonicClock>,
) {
    let mut formats = vec![LogFormat::Csv];
    if json_lines {
        formats.push(LogFormat::JsonLines);
    }
    let open = |stem: &str| -> Result<Vec<RotatingLog>, String> {
        formats
            .iter()
            .map(|&f| RotatingLog::create_as(f, &dir, stem, rotate.0, rotate.1))
            .collect()
    };
    let (mut frames, mut laser) = match (open("frames"), open("laser")) {
        (Ok(f), Ok(l)) => (f, l),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("balltrack: {e}");
            health.log_errors.fetch_add(1, Ordering::Relaxed);
            for _ in rx {}
            return;
        }
    };
    let count = |r: Result<(), String>| {
        if r.is_err() {
            // A full disk: count it and keep going; what was synced stays readable.
            health.log_errors.fetch_add(1, Ordering::Relaxed);
        }
    };
    let sync_all = |frames: &mut [RotatingLog], laser: &mut [RotatingLog]| {
        for w in frames.iter_mut().chain(laser.iter_mut()) {
            count(w.sync().map_err(|e| e.to_string()));
        }
    };
    let mut last_sync = clock.now();
    loop {
        match rx.recv_timeout(flush) {
            Ok(LogMsg::Frame(f)) => frames.iter_mut().for_each(|w| count(w.write(&f))),
            Ok(LogMsg::Laser(l)) => laser.iter_mut().for_each(|w| count(w.write(&l))),
            Ok(LogMsg::Sync {
                frame_zero_us,
                mono_zero_us,
            }) => {
                // Records written before the sync get their Pixhawk time now; none is dropped.
                let (mut nf, mut nl) = (0, 0);
                for w in &mut frames {
                    match w.restamp("t_us", "pixhawk_us", frame_zero_us) {
                        Ok(n) => nf = n,
                        Err(e) => count(Err(e)),
                    }
                }
                for w in &mut laser {
                    match w.restamp("t_us", "pixhawk_us", mono_zero_us) {
                        Ok(n) => nl = n,
                        Err(e) => count(Err(e)),
                    }
                }
                eprintln!(
                    "balltrack: {nf} frame and {nl} laser records re-stamped with Pixhawk time"
                );
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if clock.now() - last_sync >= flush {
            sync_all(&mut frames, &mut laser);
            last_sync = clock.now();
        }
    }
    sync_all(&mut frames, &mut laser);
}

/// Tells the laser thread and the logger that Pixhawk time is known (`zero` on the frames' clock).
fn announce_sync(
    zero: Option<f64>,
    frame_to_mono_us: f64,
    tx: &SyncSender<LogMsg>,
    health: &Health,
) {
    if let Some(z) = zero {
        let mono = z + frame_to_mono_us;
        PIXHAWK_ZERO_MONO_US.store(mono.round() as i64, Ordering::Relaxed);
        // Blocking: this one message must not be dropped on a full queue.
        if tx
            .send(LogMsg::Sync {
                frame_zero_us: z,
                mono_zero_us: mono,
            })
            .is_err()
        {
            health.log_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

fn send(tx: &SyncSender<LogMsg>, m: LogMsg, health: &Health) {
    if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = tx.try_send(m) {
        health.log_dropped.fetch_add(1, Ordering::Relaxed);
    }
}

fn open_camera(cfg: &Config, clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    match &cfg.camera.device {
        Some(dev) if balltrack::recording::is_recording(dev) => replay_device(dev, clock),
        Some(dev) => live_source(dev, cfg, clock),
        None => frames::open(&cfg.camera.input, DecodeOptions::default())
            .with_context(|| format!("opening camera.input {}", cfg.camera.input.display())),
    }
}

/// A recording directory named as `camera.device`: played as a camera (the fake device), through the
/// same capture, reconnection and counters as V4L2.
fn replay_device(dir: &Path, clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    use gimbal::camera::Capture;
    let mode = balltrack::live::ReplayOpener::mode_of(dir)
        .with_context(|| format!("opening camera.device {}", dir.display()))?;
    let opener = balltrack::live::ReplayOpener::new(dir.to_path_buf(), clock.clone());
    let cap = Capture::open(opener, mode, Duration::from_millis(500), 4)
        .with_context(|| format!("opening camera.device {}", dir.display()))?;
    Ok(Box::new(balltrack::live::CameraSource::new(
        cap,
        clock.clone(),
    )))
}

#[cfg(feature = "v4l2")]
fn live_source(dev: &Path, cfg: &Config, clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    use gimbal::camera::{Capture, Mode};
    let c = &cfg.camera;
    let mode = Mode {
        format: c.format,
        width: c.width,
        height: c.height,
        fps: c.fps as f64,
    };
    let opener = gimbal::camera::v4l2::V4lOpener {
        path: dev.to_path_buf(),
        newest: c.newest,
        controls: c.controls.iter().map(|(k, v)| (k.clone(), *v)).collect(),
    };
    let cap = Capture::open(opener, mode, Duration::from_millis(500), 4)
        .with_context(|| format!("opening camera.device {}", dev.display()))?;
    Ok(Box::new(balltrack::live::CameraSource::new(
        cap,
        clock.clone(),
    )))
}

#[cfg(not(feature = "v4l2"))]
fn live_source(dev: &Path, _cfg: &Config, _clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    bail!(
        "camera.device {} is set but this build has no V4L2 support (build with the v4l2 feature)",
        dev.display()
    )
}

/// Logs the LED sync (stderr and `sync.json`) and returns the Pixhawk zero when found.
fn report_sync(
    found: Option<(balltrack::vision::image::Rect, balltrack::sync::LedSync)>,
    run_dir: &Path,
    frames: usize,
) -> Option<f64> {
    let (v, zero) = match found {
        Some((r, s)) => (
            serde_json::json!({"sync": {"led_roi": [r.x, r.y, r.w, r.h], "led_frame": s.frame, "led_on_us": s.led_on_us.round(), "sigma_us": s.sigma_us.round(), "pixhawk_zero_us": s.pixhawk_zero_us.round()}}),
            Some(s.pixhawk_zero_us),
        ),
        None => (
            serde_json::json!({"sync": {"found": false, "frames": frames}}),
            None,
        ),
    };
    eprintln!("{v}");
    if std::fs::write(run_dir.join("sync.json"), format!("{v}\n")).is_err() {
        eprintln!(
            "balltrack: cannot write {}",
            run_dir.join("sync.json").display()
        );
    }
    zero
}

pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let cfg = Config::load(&args.config).map_err(anyhow::Error::msg)?;
    let problems = cfg.problems();
    if !problems.is_empty() {
        bail!(
            "{} has problems:\n  {}",
            args.config.display(),
            problems.join("\n  ")
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handlers")?;
    }
    let clock = Arc::new(MonotonicClock::default());
    let health = Arc::new(Health::default());
    let run_dir = next_run_dir(&cfg.log.dir)?;
    eprintln!("balltrack: logging to {}", run_dir.display());
    let (tx, rx) = sync_channel::<LogMsg>(cfg.log.queue);
    let flush = Duration::from_millis(cfg.log.flush_ms);
    let logger_thread = {
        let (d, h, c) = (run_dir.clone(), health.clone(), clock.clone());
        let rotate = (cfg.log.rotate_mb.max(1) * 1_000_000, cfg.log.keep_files);
        let json = cfg.log.json_lines;
        std::thread::spawn(move || logger(d, rx, flush, rotate, json, h, c))
    };

    // The camera first, then the servos: a camera or a gimbal that is not there is a hard error before
    // anything moves.
    let mut first_source = Some(open_camera(&cfg, &clock)?);
    let open =
        |chip: &str, ch: u32| SysfsPwm::open(&cfg.pwm.root, chip, ch, Duration::from_secs(2));
    let mut pan = Servo::new(
        open(&cfg.pwm.pan_chip, cfg.pwm.pan_channel)?,
        cfg.pan_servo.clone(),
    )
    .context("pan servo")?;
    let mut tilt = Servo::new(
        open(&cfg.pwm.tilt_chip, cfg.pwm.tilt_channel)?,
        cfg.tilt_servo.clone(),
    )
    .context("tilt servo")?;
    let mut ctl = PointingController::new(cfg.controller.clone());
    ctl.set_command(pan.angle(), tilt.angle());

    // The colour tables, compiled now for the camera's colour space (unless a table file has them):
    // a model with thousands of support vectors takes a minute on the board, which must not happen
    // inside the first frame, under the watchdog.
    let mut classifier =
        balltrack::config::load_classifier(cfg.model.as_deref(), cfg.lut.as_deref())
            .map_err(anyhow::Error::msg)?;
    let space = match (&cfg.camera.device, cfg.camera.format) {
        (Some(_), gimbal::camera::CameraFormat::Yuyv) => ColourSpace::YCbCrVideo,
        _ => ColourSpace::YCbCrFull,
    };
    classifier.table(space);
    let confirm = classifier.defer_confirm();
    // Tables corrected for the light (warm, dim) as the tracker asks for them, a second or two each on
    // the board: until one is ready, frames are classified as if in daylight.
    let corrections = cfg
        .detector
        .light_correction
        .then(|| classifier.defer_corrections());
    if confirm.is_some() || corrections.is_some() {
        let stop = stop.clone();
        // At the lowest priority: on the board's single core it must not take frames from the tracker.
        std::thread::Builder::new()
            .name("colour-tables".into())
            .spawn(move || {
                // SAFETY: setpriority has no memory effects; on Linux `who` 0 is the calling thread.
                unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 19) };
                if let Some(k) = confirm {
                    k.table(space);
                }
                let Some(c) = corrections else { return };
                while !stop.load(Ordering::Relaxed) {
                    for want in c.take_requests() {
                        c.corrected(want).prepare(space);
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            })
            .context("starting the colour-table thread")?;
    }

    // The watchdog, with handles of its own on the two outputs.
    let heartbeat = Arc::new(balltrack::control::watchdog::Heartbeat::default());
    heartbeat.beat(clock.now(), Stage::Capture);
    let watchdog = if cfg.pwm.watchdog_ms > 0 {
        let outputs = vec![
            (
                open(&cfg.pwm.pan_chip, cfg.pwm.pan_channel)?,
                cfg.pan_servo.pulse_ns(cfg.pan_servo.park_deg),
            ),
            (
                open(&cfg.pwm.tilt_chip, cfg.pwm.tilt_channel)?,
                cfg.tilt_servo.pulse_ns(cfg.tilt_servo.park_deg),
            ),
        ];
        let clock: Arc<dyn gimbal::clock::Clock> = clock.clone();
        Some(balltrack::control::watchdog::spawn(
            heartbeat.clone(),
            clock,
            Duration::from_millis(cfg.pwm.watchdog_ms),
            stop.clone(),
            Box::new(ParkServos {
                outputs,
                health: health.clone(),
            }),
        ))
    } else {
        None
    };

    // The laser thread.
    let on_target = Arc::new(AtomicBool::new(false));
    let latest: Arc<Mutex<Option<(u64, u32)>>> = Arc::new(Mutex::new(None));
    let laser_thread = if cfg.laser.mode != LaserMode::Off {
        let port = open_port(&cfg.laser.port).map_err(anyhow::Error::msg)?;
        let mut dev = Ut390b::new(port, cfg.laser.driver.clone());
        let (stop, on, latest, tx, clock, health, mode) = (
            stop.clone(),
            on_target.clone(),
            latest.clone(),
            tx.clone(),
            clock.clone(),
            health.clone(),
            cfg.laser.mode,
        );
        Some(std::thread::spawn(move || {
            if mode == LaserMode::Rapid && dev.send(LaserCommand::RapidStart).is_err() {
                health.laser_errors.fetch_add(1, Ordering::Relaxed);
            }
            while !stop.load(Ordering::Relaxed) {
                let now = clock.now();
                if mode == LaserMode::Single
                    && dev.trigger_when(now, on.load(Ordering::Relaxed)).is_err()
                {
                    health.laser_errors.fetch_add(1, Ordering::Relaxed);
                }
                match dev.poll(now) {
                    Ok(rs) => {
                        for r in rs {
                            let log = match r {
                                Reading::Distance {
                                    t_us,
                                    distance_mm,
                                    index,
                                } => {
                                    health.distances.fetch_add(1, Ordering::Relaxed);
                                    if let Ok(mut l) = latest.lock() {
                                        *l = Some((t_us, distance_mm));
                                    }
                                    LaserLog {
                                        t_us,
                                        kind: "distance",
                                        distance_mm: Some(distance_mm),
                                        index,
                                        pixhawk_us: pixhawk_from_mono(t_us),
                                    }
                                }
                                Reading::OutOfRange { t_us } => LaserLog {
                                    t_us,
                                    kind: "out_of_range",
                                    distance_mm: None,
                                    index: None,
                                    pixhawk_us: pixhawk_from_mono(t_us),
                                },
                                Reading::WeakSignal { t_us } => LaserLog {
                                    t_us,
                                    kind: "weak_signal",
                                    distance_mm: None,
                                    index: None,
                                    pixhawk_us: pixhawk_from_mono(t_us),
                                },
                                Reading::Timeout { t_us } => LaserLog {
                                    t_us,
                                    kind: "timeout",
                                    distance_mm: None,
                                    index: None,
                                    pixhawk_us: pixhawk_from_mono(t_us),
                                },
                            };
                            send(&tx, LogMsg::Laser(log), &health);
                        }
                    }
                    Err(e) => {
                        // The port failed (unplugged, closed): count it, keep the vision running, retry slowly.
                        health.laser_errors.fetch_add(1, Ordering::Relaxed);
                        eprintln!("balltrack: laser: {e}");
                        std::thread::sleep(Duration::from_millis(500));
                    }
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = dev.send(if mode == LaserMode::Rapid {
                LaserCommand::RapidStop
            } else {
                LaserCommand::LaserOff
            });
        }))
    } else {
        None
    };

    let mut tracker = Tracker::new(
        Detector::new(cfg.detector.clone(), classifier),
        cfg.tracker.clone(),
    );
    let mut last_health = clock.now();
    let mut cpu_at_last = cpu_seconds().unwrap_or(0.0);
    let mut frames_at_last = 0u64;
    let mut loops_done = 0u32;
    let mut last_size = (0usize, 0usize);
    let mut led = cfg.sync.enabled.then(|| {
        let roi = cfg
            .sync
            .led_roi
            .map(|[x, y, w, h]| balltrack::vision::image::Rect { x, y, w, h });
        balltrack::sync::LedWatcher::new(
            roi,
            16,
            cfg.sync.frames,
            33_333.0,
            cfg.sync.delay_ms * 1000.0,
        )
    });
    let mut pixhawk_zero: Option<f64> = None;
    let mut frame_to_mono_us = 0.0;
    let mut capture_stats: Option<gimbal::camera::CaptureStats>;
    'outer: loop {
        let mut src: Box<dyn FrameSource> = match first_source.take() {
            Some(s) => s,
            None => open_camera(&cfg, &clock)?,
        };
        tracker.reset();
        let replay_start = clock.now();
        let mut first_t: Option<i64> = None;
        let mut prev_t: Option<i64> = None;
        loop {
            if stop.load(Ordering::Relaxed) {
                capture_stats = src.capture_stats();
                break 'outer;
            }
            heartbeat.beat(clock.now(), Stage::Capture);
            src.set_region_hint(tracker.next_region(last_size.0, last_size.1));
            let Some(item) = src.next_frame() else {
                capture_stats = src.capture_stats();
                break;
            };
            let frame = match item {
                Ok(f) => f,
                Err(e) => {
                    health.skipped.fetch_add(1, Ordering::Relaxed);
                    eprintln!("balltrack: skipped {e}");
                    continue;
                }
            };
            if cfg.camera.realtime {
                let t0 = *first_t.get_or_insert(frame.t_us);
                let due = replay_start + Duration::from_micros((frame.t_us - t0).max(0) as u64);
                let now = clock.now();
                if due > now {
                    std::thread::sleep(due - now);
                }
            }
            let dt = prev_t
                .map(|p| (frame.t_us - p) as f64 / 1e6)
                .filter(|d| *d > 0.0 && *d < 1.0)
                .unwrap_or(1.0 / 30.0);
            prev_t = Some(frame.t_us);
            last_size = (frame.image.width, frame.image.height);
            if let Some(w) = led.as_mut() {
                // The frames' clock is the run's for a camera, the recording's for a replay.
                frame_to_mono_us = clock.now().as_micros() as f64 - frame.t_us as f64;
                if let Some(found) = w.push(frame.t_us, &frame.image) {
                    pixhawk_zero = report_sync(found, &run_dir, cfg.sync.frames);
                    announce_sync(pixhawk_zero, frame_to_mono_us, &tx, &health);
                    led = None;
                }
            }
            heartbeat.beat(clock.now(), Stage::Track);
            let res = tracker.process_partial(&frame.image, frame.valid, &mut NoProbe);
            heartbeat.beat(clock.now(), Stage::Control);
            if health.watchdog_parked.swap(false, Ordering::Relaxed) {
                // The watchdog parked the servos behind our back: start again from there.
                let _ = pan.park().is_ok() & tilt.park().is_ok();
                ctl.set_command(pan.angle(), tilt.angle());
            }
            let intr = Intrinsics::c920(frame.image.width, frame.image.height);
            let meas = res.filtered.map(|s| (s.x as f64, s.y as f64, s.r as f64));
            let cmd = ctl.update(meas, &intr, dt);
            on_target.store(cmd.on_target, Ordering::Relaxed);
            let d = Duration::from_secs_f64(dt);
            if pan.command(cmd.pan_deg, d).is_err() | tilt.command(cmd.tilt_deg, d).is_err() {
                health.pwm_errors.fetch_add(1, Ordering::Relaxed);
            }
            health.frames.fetch_add(1, Ordering::Relaxed);
            health
                .detected
                .fetch_add(res.raw.is_some() as u64, Ordering::Relaxed);
            let now_us = clock.now().as_micros() as u64;
            let fresh = latest
                .lock()
                .ok()
                .and_then(|l| *l)
                .map(|(t, mm)| (mm, now_us.saturating_sub(t) / 1000));
            let usable = fresh.filter(|(_, age)| *age <= cfg.laser.max_age_ms && cmd.on_target);
            // The ball with its uncertainty in the camera and body frames (the attitude is applied
            // offline by `balltrack locate`).
            let located = res.filtered.map(|b| {
                let range =
                    usable.map(|(mm, _)| (mm as f64 + cfg.mounting.range_offset_mm) / 1000.0);
                let cam = balltrack::geometry::ball_in_camera(
                    b.x as f64,
                    b.y as f64,
                    &intr,
                    range,
                    &cfg.locate,
                );
                let l = balltrack::geometry::locate(
                    cam,
                    pan.angle(),
                    tilt.angle(),
                    &cfg.mounting,
                    [0.0; 3],
                    [0.0; 3],
                );
                (l, range.is_some())
            });
            let pos = usable
                .map(|(mm, _)| ball_in_mount(pan.angle(), tilt.angle(), mm as f64, &cfg.mounting));
            let r2 = |v: f32| (v * 100.0).round() / 100.0;
            heartbeat.beat(clock.now(), Stage::Log);
            send(
                &tx,
                LogMsg::Frame(FrameLog {
                    frame: frame.index,
                    t_us: frame.t_us,
                    mono_us: now_us,
                    state: res.state.name(),
                    detected: res.raw.is_some() as u8,
                    x: res.filtered.map(|s| r2(s.x)),
                    y: res.filtered.map(|s| r2(s.y)),
                    r: res.filtered.map(|s| r2(s.r)),
                    raw_x: res.raw.map(|c| r2(c.x)),
                    raw_y: res.raw.map(|c| r2(c.y)),
                    raw_r: res.raw.map(|c| r2(c.r)),
                    score: res.raw.map(|c| c.score),
                    pan_deg: pan.angle(),
                    tilt_deg: tilt.angle(),
                    on_target: cmd.on_target as u8,
                    distance_mm: fresh.map(|f| f.0),
                    distance_age_ms: fresh.map(|f| f.1),
                    ball_mount_x_m: pos.map(|p| p.x),
                    ball_mount_y_m: pos.map(|p| p.y),
                    ball_mount_z_m: pos.map(|p| p.z),
                    pixhawk_us: pixhawk_zero.map(|z| (frame.t_us as f64 - z).round() as i64),
                    range_source: located
                        .map(|(_, laser)| if laser { "laser" } else { "baseline" }),
                    cam_x_m: located.map(|(l, _)| l.camera.mean.x),
                    cam_y_m: located.map(|(l, _)| l.camera.mean.y),
                    cam_z_m: located.map(|(l, _)| l.camera.mean.z),
                    body_x_m: located.map(|(l, _)| l.body.mean.x),
                    body_y_m: located.map(|(l, _)| l.body.mean.y),
                    body_z_m: located.map(|(l, _)| l.body.mean.z),
                    body_cov_xx: located.map(|(l, _)| l.body.cov[(0, 0)]),
                    body_cov_xy: located.map(|(l, _)| l.body.cov[(0, 1)]),
                    body_cov_xz: located.map(|(l, _)| l.body.cov[(0, 2)]),
                    body_cov_yy: located.map(|(l, _)| l.body.cov[(1, 1)]),
                    body_cov_yz: located.map(|(l, _)| l.body.cov[(1, 2)]),
                    body_cov_zz: located.map(|(l, _)| l.body.cov[(2, 2)]),
                    warm_cast: r2(res.correction.warm_cast() as f32),
                    gain: r2(res.correction.gain() as f32),
                }),
                &health,
            );
            src.recycle(frame.image);
            let now = clock.now();
            if now - last_health >= Duration::from_secs(1) {
                let f = health.frames.load(Ordering::Relaxed);
                let span = (now - last_health).as_secs_f64();
                let fps = (f - frames_at_last) as f64 / span;
                let cpu = cpu_seconds().unwrap_or(cpu_at_last);
                let load = ((cpu - cpu_at_last) / span * 100.0).round();
                cpu_at_last = cpu;
                eprintln!(
                    "{}",
                    serde_json::json!({"health": {"fps": (fps * 10.0).round() / 10.0, "cpu_percent": load, "frames": f, "skipped": health.skipped.load(Ordering::Relaxed),
                        "detected": health.detected.load(Ordering::Relaxed), "state": res.state.name(), "distances": health.distances.load(Ordering::Relaxed),
                        "laser_errors": health.laser_errors.load(Ordering::Relaxed), "log_dropped": health.log_dropped.load(Ordering::Relaxed),
                        "pwm_errors": health.pwm_errors.load(Ordering::Relaxed), "heap_bytes": crate::peak_heap_bytes()}})
                );
                last_health = now;
                frames_at_last = f;
            }
        }
        loops_done += 1;
        if cfg.camera.loops != 0 && loops_done >= cfg.camera.loops {
            break;
        }
    }
    if let Some(found) = led.as_mut().and_then(|w| w.finish()) {
        let z = report_sync(found, &run_dir, cfg.sync.frames);
        announce_sync(z, frame_to_mono_us, &tx, &health);
    }
    // Stop: park the servos first, then the laser, then the logs.
    let parked = pan.park().is_ok() & tilt.park().is_ok();
    stop.store(true, Ordering::Relaxed);
    let watchdog_trips = watchdog.map(|w| w.join().unwrap_or(0)).unwrap_or(0);
    if let Some(t) = laser_thread {
        let _ = t.join();
    }
    drop(tx);
    let _ = logger_thread.join();
    let summary = serde_json::json!({"summary": {"frames": health.frames.load(Ordering::Relaxed), "skipped": health.skipped.load(Ordering::Relaxed),
        "detected": health.detected.load(Ordering::Relaxed), "distances": health.distances.load(Ordering::Relaxed),
        "log_dropped": health.log_dropped.load(Ordering::Relaxed), "log_errors": health.log_errors.load(Ordering::Relaxed),
        "pwm_errors": health.pwm_errors.load(Ordering::Relaxed), "parked": parked, "watchdog_trips": watchdog_trips, "camera": capture_stats, "logs": run_dir}});
    eprintln!("{summary}");
    let _ = std::io::stderr().flush();
    Ok(if parked {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
