//! The real parts of `balltrack run`, built from the configuration: the camera (a V4L2 device, a
//! recording, or in test builds a recording played as a device) with its reopener, the servos on the
//! sysfs PWM outputs and the watchdog's own handles on them, the UT390B, the colour classifier and
//! the verifier. The camera is opened first, then the servos: a camera or a gimbal that is not there
//! is a hard error before anything moves.

#[cfg(not(feature = "v4l2"))]
use anyhow::bail;
use anyhow::{Context, Result};
use balltrack::config::Config;
use balltrack::flight::{PanTilt, Parts};
use balltrack::frames::{self, DecodeOptions, FrameSource};
use balltrack::vision::verifier::Verifier;
use gimbal::clock::MonotonicClock;
use gimbal::pwm::SysfsPwm;
use gimbal::rangefinder::{open_port, tty::Tty, Ut390b};
use gimbal::servo::Servo;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

/// A camera dequeue that takes longer than this is a timeout (counted, and the loop goes on).
#[cfg(any(feature = "testing", feature = "v4l2"))]
const CAMERA_TIMEOUT: Duration = Duration::from_millis(500);
/// While the camera is away, reopening it is tried every this many calls.
#[cfg(any(feature = "testing", feature = "v4l2"))]
const CAMERA_REOPEN_EVERY: u32 = 4;
/// How long to wait for a PWM channel to appear after exporting it.
const PWM_EXPORT_WAIT: Duration = Duration::from_secs(2);

/// The real parts, announced on stderr (which are real and which are replays or fakes).
pub(super) fn parts(
    cfg: &Config,
    stop: Arc<AtomicBool>,
    run_dir: PathBuf,
    clock: &MonotonicClock,
) -> Result<Parts<SysfsPwm, Tty, MonotonicClock>> {
    let (source, clock) = (open_camera(cfg, clock)?, clock.clone());
    for line in super::run_announce::announce(cfg, source.as_ref()) {
        eprintln!("balltrack: {line}");
    }
    let open = |chip: &str, ch: u32| SysfsPwm::open(&cfg.pwm.root, chip, ch, PWM_EXPORT_WAIT);
    let pan_pwm = open(&cfg.pwm.pan_chip, cfg.pwm.pan_channel)?;
    let pan = Servo::new(pan_pwm, cfg.pan_servo.clone()).context("pan servo")?;
    let tilt_pwm = open(&cfg.pwm.tilt_chip, cfg.pwm.tilt_channel)?;
    let tilt = Servo::new(tilt_pwm, cfg.tilt_servo.clone()).context("tilt servo")?;
    // The fields are built in this order: servos, colour tables, verifier, the watchdog's own
    // handles on the two outputs, the laser.
    Ok(Parts {
        servos: PanTilt { pan, tilt },
        classifier: balltrack::config::load_classifier(cfg.model.as_deref(), cfg.lut.as_deref())?,
        verifier: match &cfg.verifier {
            Some(p) => Verifier::load(p).with_context(|| format!("verifier {}", p.display()))?,
            None => Verifier::bundled(),
        },
        watchdog_outputs: match cfg.pwm.watchdog_ms {
            0 => None,
            _ => Some(PanTilt {
                pan: open(&cfg.pwm.pan_chip, cfg.pwm.pan_channel)?,
                tilt: open(&cfg.pwm.tilt_chip, cfg.pwm.tilt_channel)?,
            }),
        },
        laser: if cfg.laser_in_use() {
            Some(Ut390b::new(
                open_port(&cfg.laser.port)?,
                cfg.laser.driver.clone(),
            ))
        } else {
            None
        },
        reopen: {
            let (cfg, clock) = (cfg.clone(), clock.clone());
            Box::new(move || open_camera(&cfg, &clock).map_err(Into::into))
        },
        source,
        clock,
        stop,
        run_dir,
        heap_bytes: crate::peak_heap_bytes,
    })
}

fn open_camera(cfg: &Config, clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    match &cfg.camera.device {
        #[cfg(feature = "testing")]
        Some(dev) if balltrack::recording::is_recording(dev) => replay_device(dev, clock),
        Some(dev) => live_source(dev, cfg, clock),
        None => frames::open(&cfg.camera.input, DecodeOptions::default())
            .with_context(|| format!("opening camera.input {}", cfg.camera.input.display())),
    }
}

/// A recording directory named as `camera.device`: played as a camera (the fake device), through the
/// same capture, reconnection and counters as V4L2. Test builds only (feature `testing`).
#[cfg(feature = "testing")]
fn replay_device(dir: &Path, clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    use gimbal::camera::Capture;
    let mode = balltrack::capture::ReplayOpener::mode_of(dir)
        .with_context(|| format!("opening camera.device {}", dir.display()))?;
    let opener = balltrack::capture::ReplayOpener::new(dir.to_path_buf(), clock.clone());
    let cap = Capture::open(opener, mode, CAMERA_TIMEOUT, CAMERA_REOPEN_EVERY)
        .with_context(|| format!("opening camera.device {}", dir.display()))?;
    Ok(Box::new(balltrack::capture::CameraSource::new(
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
    let cap = Capture::open(opener, mode, CAMERA_TIMEOUT, CAMERA_REOPEN_EVERY)
        .with_context(|| format!("opening camera.device {}", dev.display()))?;
    Ok(Box::new(balltrack::capture::CameraSource::new(
        cap,
        clock.clone(),
    )))
}

#[cfg(not(feature = "v4l2"))]
fn live_source(dev: &Path, _cfg: &Config, _clock: &MonotonicClock) -> Result<Box<dyn FrameSource>> {
    bail!(
        "camera.device {} is set but this build has no V4L2 support (build with `--features board`)",
        dev.display()
    )
}
