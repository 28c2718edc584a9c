//! A virtual flight: the real [`Flight`] loop (tracker, verifier, pointing law, servos on the sysfs
//! PWM backend over a fake tree, the laser thread on the UT390B driver, the logger) built on the
//! virtual camera, the virtual rangefinder and a manual clock, stepped until the scenario ends.

use super::camera::{CameraParts, Readback, TruthLog, VirtualCamera};
use super::figures::{Figures, FlightRecord};
use super::laser::{LaserScene, VirtualUt390b};
use super::render::{RenderSettings, Renderer};
use super::scenario::{Scenario, ShotMode, VirtualFormat};
use super::scenery::{BallPalette, Dome};
use super::world::World;
use crate::config::{Config, LaserMode};
use crate::control::Intrinsics;
use crate::flight::{Flight, PanTilt, Parts, Step, Summary};
use crate::record::FrameRecord;
use crate::tracking::ball::BallSize;
use crate::vision::detect::Classifier;
use crate::vision::lut::ColourSpace;
use crate::vision::verifier::Verifier;
use gimbal::clock::{Clock, ManualClock, MonotonicClock};
use gimbal::pwm::{fake, SysfsPwm};
use gimbal::rangefinder::Ut390b;
use gimbal::servo::Servo;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long to wait for a fake PWM channel (it is there at once).
const PWM_WAIT: Duration = Duration::from_millis(100);

mod error;
pub use error::FlyError;

/// What a virtual flight gives back.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The figures.
    pub figures: Figures,
    /// The loop's own summary.
    pub summary: Summary,
}

/// The loop's configuration for a scenario: `base` (the defaults, or a config file) with the
/// scenario's controller and ball, the fake PWM tree, the laser's mode, no real-time pacing, no
/// LED sync and no watchdog (on the manual clock nothing stalls), and no light correction (its
/// tables are compiled on a thread, which would make the run depend on thread timing).
pub fn flight_config(s: &Scenario, base: &Config, run_dir: &Path) -> Config {
    let mut cfg = base.clone();
    cfg.camera.realtime = false;
    cfg.camera.loops = 1;
    cfg.sync.enabled = false;
    cfg.pwm.watchdog_ms = 0;
    cfg.pwm.root = run_dir.join("pwm");
    cfg.detector.light_correction = false;
    cfg.controller = s.controller.clone();
    let r = s.target.range_m;
    cfg.ball = Some(BallSize {
        diameter_m: s.target.diameter_m,
        range_m: [r * 0.5, r * 2.0 + 10.0],
    });
    cfg.laser.mode = match s.laser.mode {
        ShotMode::Single => LaserMode::Single,
        ShotMode::Rapid => LaserMode::Rapid,
    };
    cfg.log.dir = run_dir.to_path_buf();
    if let Some(gps) = &s.target.gps {
        // The formation's nominal geometry stands in while the target's fixes are late.
        cfg.cue.enabled = true;
        cfg.cue.gps_sigma_m = gps.gps_sigma_m();
        cfg.cue.formation = Some(crate::config::cue::FormationConfig {
            bearing_deg: s.target.bearing_deg,
            elevation_deg: s.target.elevation_deg,
            range_m: s.target.range_m,
            sigma_deg: (s.target.swing_deg + s.target.bob_deg).max(2.0),
        });
    }
    cfg
}

/// Flies `s` with the loop configured by `cfg` (see [`flight_config`]), logging into `run_dir`.
///
/// # Errors
/// [`FlyError`] when a part cannot be built or the loop fails.
pub fn fly(s: &Scenario, cfg: &Config, run_dir: &Path) -> Result<Outcome, FlyError> {
    fly_with(s, cfg, run_dir, 0)
}

/// As [`fly`], writing an overlay of every `overlay_every`th frame into `run_dir/overlays`
/// (0: none).
///
/// # Errors
/// As [`fly`]; an overlay that cannot be written is an error too.
pub fn fly_with(
    s: &Scenario,
    cfg: &Config,
    run_dir: &Path,
    overlay_every: u64,
) -> Result<Outcome, FlyError> {
    make_dir(run_dir)?;
    let (servos, readback) = gimbal_outputs(cfg)?;
    let (clock, time) = ManualClock::new();
    let scene = Arc::new(Mutex::new(LaserScene::default()));
    let truth: TruthLog = Arc::default();
    let overlays = (overlay_every > 0)
        .then(|| Overlays::start(run_dir, &truth, overlay_every, s))
        .transpose()?;
    let start = [servos.pan.angle(), servos.tilt.angle()];
    let camera = VirtualCamera::new(CameraParts {
        scenario: s.clone(),
        world: World::new(s, &cfg.mounting, start),
        renderer: renderer(s)?,
        readback,
        time,
        laser_poll: (cfg.laser.mode != LaserMode::Off).then_some(crate::flight::laser::POLL_PERIOD),
        laser: scene.clone(),
        truth: truth.clone(),
    });
    let port = VirtualUt390b::new(clock.clone(), &s.laser, scene.clone(), s.seed);
    let parts = Parts {
        source: Box::new(camera),
        reopen: Box::new(|| Err("the virtual camera is flown once".into())),
        servos,
        watchdog_outputs: None,
        laser: Some(Ut390b::new(port, cfg.laser.driver.clone())),
        classifier: classifier(cfg, s.camera.format)?,
        verifier: verifier(cfg)?,
        clock,
        stop: Arc::new(AtomicBool::new(false)),
        run_dir: run_dir.to_path_buf(),
        heap_bytes: || 0,
    };
    let mut flight = Flight::new(parts, cfg)?;
    if let Some(gps) = super::gps::SimGps::of(s) {
        flight = flight.with_cue_feed(Box::new(gps));
    }
    let wall = MonotonicClock::default();
    let t0 = wall.now();
    let records = step_to_the_end(&mut flight, overlays.as_ref())?;
    let wall_s = (wall.now() - t0).as_secs_f64();
    let summary = flight.finish();
    let log = std::mem::take(&mut *truth.lock().unwrap_or_else(|e| e.into_inner()));
    let scene = scene.lock().unwrap_or_else(|e| e.into_inner());
    write_truth(&run_dir.join("truth.csv"), &log.truth)?;
    let figures = Figures::new(&FlightRecord {
        scenario: s,
        records: &records,
        truth: &log.truth,
        sent: &scene.sent,
        failed_shots: scene.failed,
        max_age_ms: cfg.laser.max_age_ms,
        wall_s,
        render_ms: log.render_ms,
    });
    Ok(Outcome { figures, summary })
}

/// The camera's handles on the two outputs.
type Readbacks = PanTilt<Readback<SysfsPwm>>;

/// The servos on the sysfs backend over a fake BeagleBone tree under `cfg.pwm.root`, and second
/// handles on the same outputs for the camera to read the pulses back.
fn gimbal_outputs(cfg: &Config) -> Result<(PanTilt<Servo<SysfsPwm>>, Readbacks), FlyError> {
    fake::beaglebone(&cfg.pwm.root, fake::Naming::Beagle).map_err(FlyError::FakePwm)?;
    let open = |chip: &str, ch: u32| SysfsPwm::open(&cfg.pwm.root, chip, ch, PWM_WAIT);
    let p = &cfg.pwm;
    let servos = PanTilt {
        pan: Servo::new(open(&p.pan_chip, p.pan_channel)?, cfg.pan_servo.clone())?,
        tilt: Servo::new(open(&p.tilt_chip, p.tilt_channel)?, cfg.tilt_servo.clone())?,
    };
    let readback = PanTilt {
        pan: Readback {
            pwm: open(&p.pan_chip, p.pan_channel)?,
            cal: cfg.pan_servo.clone(),
        },
        tilt: Readback {
            pwm: open(&p.tilt_chip, p.tilt_channel)?,
            cal: cfg.tilt_servo.clone(),
        },
    };
    Ok((servos, readback))
}

/// Where overlays go, and what they are drawn from.
struct Overlays {
    dir: PathBuf,
    log: TruthLog,
    size: [usize; 2],
    beam_deg: [f64; 2],
}

impl Overlays {
    fn start(run_dir: &Path, log: &TruthLog, every: u64, s: &Scenario) -> Result<Self, FlyError> {
        let dir = run_dir.join("overlays");
        make_dir(&dir)?;
        if let Ok(mut l) = log.lock() {
            l.keep_every = every;
        }
        Ok(Overlays {
            dir,
            log: log.clone(),
            size: [s.camera.width, s.camera.height],
            beam_deg: s.laser.boresight_deg,
        })
    }

    /// Writes the overlay of the frame just processed, if its pixels were kept.
    fn frame(&self, rec: &FrameRecord) -> Result<(), FlyError> {
        let Ok(mut log) = self.log.lock() else {
            return Ok(());
        };
        while log.kept.front().is_some_and(|(k, _)| *k < rec.frame) {
            log.kept.pop_front();
        }
        if log.kept.front().is_none_or(|(k, _)| *k != rec.frame) {
            return Ok(());
        }
        let Some((_, rgb)) = log.kept.pop_front() else {
            return Ok(());
        };
        let Some(truth) = log
            .truth
            .iter()
            .rev()
            .find(|t| t.frame == rec.frame)
            .copied()
        else {
            return Ok(());
        };
        drop(log);
        Ok(super::overlay::write(
            &self.dir,
            rgb,
            self.size,
            rec,
            &truth,
            self.beam_deg,
        )?)
    }
}

/// Steps the loop until the virtual camera's last frame; the records of the frames processed.
fn step_to_the_end<C: Clock + Clone + 'static>(
    flight: &mut Flight<SysfsPwm, C>,
    overlays: Option<&Overlays>,
) -> Result<Vec<FrameRecord>, FlyError> {
    let mut records = Vec::new();
    loop {
        match flight.step()? {
            Step::Frame(rec) => {
                if let Some(o) = overlays {
                    o.frame(&rec)?;
                }
                records.push(rec)
            }
            Step::Skipped | Step::Dropped => {}
            Step::Reopening | Step::Done | Step::Stopped => return Ok(records),
        }
    }
}

/// One row of truth.csv.
#[derive(serde::Serialize)]
struct TruthRow {
    frame: u64,
    t_us: i64,
    ball_x: Option<f64>,
    ball_y: Option<f64>,
    ball_r: Option<f64>,
    visible: u8,
    beam_on_ball: u8,
    beam_error_deg: f64,
    ball_radius_deg: f64,
    ball_range_m: f64,
    gimbal_pan_deg: f64,
    gimbal_tilt_deg: f64,
}

/// Writes the truth of every delivered frame beside the loop's frames.csv (same frame numbers).
fn write_truth(path: &Path, truth: &[super::world::FrameTruth]) -> Result<(), FlyError> {
    let err = |source| FlyError::Truth {
        path: path.into(),
        source,
    };
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    for t in truth {
        let px = |k: usize| t.ball_px.map(|p| p[k]);
        w.serialize(TruthRow {
            frame: t.frame,
            t_us: (t.t_s * 1e6).round() as i64,
            ball_x: px(0),
            ball_y: px(1),
            ball_r: px(2),
            visible: t.visible as u8,
            beam_on_ball: t.beam.on_ball as u8,
            beam_error_deg: t.beam.error_deg,
            ball_radius_deg: t.beam.ball_deg,
            ball_range_m: t.beam.ball_range_m,
            gimbal_pan_deg: t.gimbal_deg[0],
            gimbal_tilt_deg: t.gimbal_deg[1],
        })
        .map_err(err)?;
    }
    w.flush().map_err(|e| err(e.into()))
}

/// The renderer of a scenario: its scenery, the bundled ball colours, the C920 at its size.
fn renderer(s: &Scenario) -> Result<Renderer, FlyError> {
    let c = &s.camera;
    let (az, el) = (
        s.light.sun_deg[0].to_radians(),
        s.light.sun_deg[1].to_radians(),
    );
    let settings = RenderSettings {
        width: c.width,
        height: c.height,
        intr: Intrinsics::c920(c.width, c.height),
        ball_radius_m: s.target.diameter_m / 2.0,
        occluder_radius_m: s.occluder.as_ref().map_or(0.0, |o| o.radius_m),
        occluder_rgb: s.occluder.as_ref().map_or([0; 3], |o| o.rgb),
        gain: s.light.gain as f32,
        noise: s.light.noise as f32,
        sun_ned: nalgebra::Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), -el.sin()),
        ambient: s.light.ambient as f32,
    };
    let dome = Dome::load(&s.background)?;
    Ok(Renderer::new(
        settings,
        dome,
        BallPalette::bundled()?,
        s.seed,
    ))
}

/// The configured classifier with its tables for the virtual camera's colour spaces compiled now
/// (so that no frame waits on the table thread, and none depends on when it runs).
fn classifier(cfg: &Config, format: VirtualFormat) -> Result<Classifier, FlyError> {
    let k = crate::config::load_classifier(cfg.model.as_deref(), cfg.lut.as_deref())?;
    let space = match format {
        VirtualFormat::Yuyv => ColourSpace::YCbCrVideo,
        VirtualFormat::Mjpeg => ColourSpace::YCbCrFull,
    };
    k.prepare(space);
    if let Some(c) = k.confirm() {
        c.prepare(space);
    }
    Ok(k)
}

fn verifier(cfg: &Config) -> Result<Verifier, FlyError> {
    match &cfg.verifier {
        Some(p) => Verifier::load(p).map_err(|source| FlyError::Verifier {
            path: p.clone(),
            source,
        }),
        None => Ok(Verifier::bundled()),
    }
}

/// Makes `dir` and its parents.
fn make_dir(dir: &Path) -> Result<(), FlyError> {
    std::fs::create_dir_all(dir).map_err(|source| FlyError::Dir {
        path: dir.into(),
        source,
    })
}

/// The bundled scenarios' directory (`scenarios/` of the checkout).
pub fn bundled_scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}
