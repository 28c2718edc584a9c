//! What the cost examples share: the flight loop's parts on a desk (servos on in-memory PWM, no
//! laser, no watchdog, the bundled colour model and verifier), so that each example only chooses
//! its frame source and clock.

use balltrack::config::{Config, LaserMode};
use balltrack::flight::{PanTilt, Parts, SourceOpener};
use balltrack::frames::FrameSource;
use gimbal::pwm::MockPwm;
use gimbal::servo::Servo;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// No laser: the rangefinder type the parts are built with.
pub type NoLaser = Cursor<Vec<u8>>;

/// The parts of a flight over `source` on `clock`, logging to `run_dir`, with `cfg`'s servo
/// calibrations; a replay that ends is not opened again.
pub fn desk_parts<C>(
    cfg: &Config,
    source: Box<dyn FrameSource>,
    clock: C,
    run_dir: PathBuf,
) -> Parts<MockPwm, NoLaser, C> {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware/models/svm2015.json");
    Parts {
        source,
        reopen: Box::new(|| Err("one pass".into())) as SourceOpener,
        servos: PanTilt {
            pan: Servo::new(MockPwm::default(), cfg.pan_servo.clone()).expect("pan calibration"),
            tilt: Servo::new(MockPwm::default(), cfg.tilt_servo.clone()).expect("tilt calibration"),
        },
        watchdog_outputs: None,
        laser: None,
        classifier: balltrack::config::load_classifier(Some(&model), None).expect("bundled model"),
        verifier: balltrack::vision::verifier::Verifier::bundled(),
        clock,
        stop: Arc::new(AtomicBool::new(false)),
        run_dir,
        heap_bytes: || 0,
    }
}

/// The configuration the cost examples count with: one pass as fast as the loop goes, no laser, no
/// watchdog, no LED sync, and no light correction (the counts are of all threads: the colour-table
/// thread is left with nothing to do, so only the loop and its logger run during a step).
pub fn desk_config() -> Config {
    let mut cfg = Config::default();
    cfg.camera.realtime = false;
    cfg.camera.loops = 1;
    cfg.laser.mode = LaserMode::Off;
    cfg.pwm.watchdog_ms = 0;
    cfg.sync.enabled = false;
    cfg.detector.light_correction = false;
    cfg
}
