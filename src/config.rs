//! The one configuration file of `balltrack run` (TOML), with documented defaults for everything.
//! `balltrack config check FILE` validates it and reports every problem with its key.

use crate::control::ControllerConfig;
use crate::geometry::Mounting;
use crate::tracking::TrackerConfig;
use crate::vision::detect::DetectorConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// A recording directory, image directory or MJPEG file to replay (V4L2 capture is not built yet).
    pub input: PathBuf,
    /// Replay at the recording's own pace (as a camera would deliver it) instead of as fast as possible.
    pub realtime: bool,
    /// Replay the input this many times (0 = forever, for soak runs).
    pub loops: u32,
    /// A V4L2 camera to capture from instead of `input` (e.g. `/dev/v4l/by-id/...-video-index0`).
    pub device: Option<PathBuf>,
    /// Capture format: `yuyv` or `mjpeg`.
    pub format: gimbal::camera::CameraFormat,
    /// Capture width, px.
    pub width: u32,
    /// Capture height, px.
    pub height: u32,
    /// Capture frame rate.
    pub fps: u32,
    /// Always process the newest frame, skipping queued older ones.
    pub newest: bool,
    /// Camera controls by their driver names (`v4l2-ctl -l`), set at every open, e.g.
    /// `{ "Exposure, Auto" = 1, "Exposure (Absolute)" = 100, "Focus, Auto" = 0 }`.
    pub controls: std::collections::BTreeMap<String, i64>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            input: PathBuf::from("tests/data/sunny_sample"),
            realtime: false,
            loops: 1,
            device: None,
            format: gimbal::camera::CameraFormat::Yuyv,
            width: 640,
            height: 480,
            fps: 30,
            newest: true,
            controls: Default::default(),
        }
    }
}

/// The servos' PWM outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PwmConfig {
    /// The sysfs root (`/sys` on the board).
    pub root: PathBuf,
    /// Device address of the pan servo's chip (EHRPWM1 for P9_14).
    pub pan_chip: String,
    /// Pan channel.
    pub pan_channel: u32,
    /// Device address of the tilt servo's chip (EHRPWM0 for P9_21).
    pub tilt_chip: String,
    /// Tilt channel.
    pub tilt_channel: u32,
    /// Park the servos when the run loop has not completed a stage for this long, ms (a stuck camera
    /// driver, decoder or write); 0 = no watchdog.
    pub watchdog_ms: u64,
}

impl Default for PwmConfig {
    fn default() -> Self {
        PwmConfig {
            root: PathBuf::from("/sys"),
            pan_chip: "48302200".into(),
            pan_channel: 0,
            tilt_chip: "48300200".into(),
            tilt_channel: 1,
            watchdog_ms: 1500,
        }
    }
}

/// How the laser is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaserMode {
    /// Not used.
    Off,
    /// Single shots, one after another, while on target.
    Single,
    /// Rapid fire.
    Rapid,
}

/// The rangefinder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserSection {
    /// Serial device (`/dev/ttyS1`, `/dev/bone/uart/1`) or pseudo-terminal; empty = no laser.
    pub port: String,
    /// How to use it.
    pub mode: LaserMode,
    /// A distance older than this (ms) is not used for the 3-D position.
    pub max_age_ms: u64,
    /// Driver settings.
    #[serde(flatten)]
    pub driver: gimbal::rangefinder::LaserConfig,
}

impl Default for LaserSection {
    fn default() -> Self {
        LaserSection {
            port: String::new(),
            mode: LaserMode::Single,
            max_age_ms: 1500,
            driver: Default::default(),
        }
    }
}

/// Logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LogConfig {
    /// Directory for the run directories (`run-0001`, ...).
    pub dir: PathBuf,
    /// Flush and fsync at least this often, ms.
    pub flush_ms: u64,
    /// Records that may wait for the writer before new ones are dropped (and counted).
    pub queue: usize,
    /// Start a new log file when one reaches this size, MB.
    pub rotate_mb: u64,
    /// Keep at most this many files per log (the oldest are deleted).
    pub keep_files: usize,
    /// Also write every record as JSON lines (`frames.jsonl`, `laser.jsonl`).
    pub json_lines: bool,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig {
            dir: PathBuf::from("logs"),
            flush_ms: 1000,
            queue: 4096,
            rotate_mb: 64,
            keep_files: 32,
            json_lines: false,
        }
    }
}

/// The Pixhawk LED sync at start-up. Off by default: in a busy scene, a region that brightens and stays
/// bright can pass for the LED, and a wrong sync is worse than none; give `led_roi` where the LED is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SyncConfig {
    /// Look for the LED in the first frames.
    pub enabled: bool,

    /// How many frames to watch.
    pub frames: usize,
    /// The LED's region [x, y, w, h], px (default: searched on a grid).
    pub led_roi: Option<[usize; 4]>,
    /// Pixhawk log time zero after the LED lights, ms.
    pub delay_ms: f64,
}

impl Default for SyncConfig {
    fn default() -> Self {
        SyncConfig {
            enabled: false,
            frames: 150,
            led_roi: None,
            delay_ms: 343.67,
        }
    }
}

/// Everything `balltrack run` needs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Frame source.
    pub camera: CameraConfig,
    /// The SVM colour model; empty = the bundled 2015 model.
    pub model: Option<PathBuf>,
    /// Colour tables compiled from `model` by `balltrack lut build` (start-up without compiling them;
    /// refused if built from another model). Empty = compile at start-up.
    pub lut: Option<PathBuf>,
    /// The candidate verifier (`balltrack train-verifier`); empty = the bundled one.
    pub verifier: Option<PathBuf>,
    /// The ball's diameter and the range band it is flown at (`[ball] diameter_m = 0.3,
    /// range_m = [5.0, 30.0]`): only the radii it can have are searched, and a laser distance
    /// that disagrees with a detection's radius lowers its `p_ball`. Empty = any size.
    pub ball: Option<crate::tracking::ball::BallSize>,
    /// Detector settings.
    pub detector: DetectorConfig,
    /// Tracker and filter settings.
    pub tracker: TrackerConfig,
    /// PWM outputs.
    pub pwm: PwmConfig,
    /// Pan servo calibration.
    pub pan_servo: gimbal::servo::ServoCalibration,
    /// Tilt servo calibration.
    pub tilt_servo: gimbal::servo::ServoCalibration,
    /// Pointing controller.
    pub controller: ControllerConfig,
    /// Rangefinder.
    pub laser: LaserSection,
    /// Laser and gimbal mounting.
    pub mounting: Mounting,
    /// How sure a located ball is (pixel error, laser and baseline ranges).
    pub locate: crate::geometry::LocateSettings,
    /// Logs.
    pub log: LogConfig,
    /// LED sync.
    pub sync: SyncConfig,
    /// The web view (`[live]`: off by default).
    pub live: crate::view::LiveViewConfig,
}

impl Config {
    /// Reads and parses a config file; relative paths in it are taken relative to the file.
    ///
    /// # Errors
    /// A message naming the file, and the key and line of a parse error.
    pub fn load(path: &Path) -> Result<Self, String> {
        let bytes = read_small_file(path, "config", 1)?;
        let text = String::from_utf8(bytes)
            .map_err(|e| format!("cannot read config {}: {e}", path.display()))?;
        let mut c: Config =
            toml::from_str(&text).map_err(|e| format!("config {}: {e}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let fix = |p: &mut PathBuf| {
            if p.is_relative() && !p.as_os_str().is_empty() {
                *p = base.join(&*p);
            }
        };
        fix(&mut c.camera.input);
        fix(&mut c.log.dir);
        if let Some(m) = c.model.as_mut() {
            fix(m);
        }
        if let Some(m) = c.lut.as_mut() {
            fix(m);
        }
        if let Some(m) = c.verifier.as_mut() {
            fix(m);
        }
        Ok(c)
    }

    /// Every problem, each with its key.
    pub fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        if let Err(e) = self.detector.validate() {
            p.push(e);
        }
        if let Some(Err(e)) = self.ball.map(|b| b.validate()) {
            p.push(e);
        }
        if let Some(Err(e)) = self
            .verifier
            .as_deref()
            .map(crate::vision::verifier::Verifier::load)
        {
            p.push(format!("verifier: {e}"));
        }
        if let Err(e) = self.tracker.filter.validate() {
            p.push(e);
        }
        if let Err(e) = self.controller.validate() {
            p.push(e);
        }
        for (k, c) in [
            ("pan_servo", &self.pan_servo),
            ("tilt_servo", &self.tilt_servo),
        ] {
            if let Err(e) = c.validate() {
                p.push(format!("{k}: {e}"));
            }
        }
        if self.camera.device.is_none() && !self.camera.input.exists() {
            p.push(format!(
                "camera.input: {} does not exist",
                self.camera.input.display()
            ));
        }
        match load_classifier(self.model.as_deref(), self.lut.as_deref()) {
            Err(e) if self.lut.is_some() => p.push(format!("model/lut: {e}")),
            Err(e) => p.push(format!("model: {e}")),
            Ok(_) => {}
        }
        let l = &self.locate;
        if ![
            l.sigma_px,
            l.sigma_laser_m,
            l.baseline_m,
            l.baseline_sigma_frac,
        ]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
        {
            p.push("locate: sigma_px, sigma_laser_m, baseline_m and baseline_sigma_frac must be positive numbers".into());
        }
        if self.pwm.watchdog_ms != 0 && !(200..=60_000).contains(&self.pwm.watchdog_ms) {
            p.push(format!(
                "pwm.watchdog_ms = {}: 0 (off) or 200 ..= 60000 (longer than the camera timeout of 500 ms plus a reopen)",
                self.pwm.watchdog_ms
            ));
        }
        if self.log.flush_ms == 0 || self.log.flush_ms > 10_000 {
            p.push(format!(
                "log.flush_ms must be 1..10000, got {}",
                self.log.flush_ms
            ));
        }
        if self.log.keep_files == 0 || self.log.rotate_mb == 0 {
            p.push("log.rotate_mb and log.keep_files must be >= 1".into());
        }
        if self.sync.enabled && (self.sync.frames < 6 || !self.sync.delay_ms.is_finite()) {
            p.push("sync.frames must be >= 6 and sync.delay_ms a number".into());
        }
        if self.log.queue == 0 {
            p.push("log.queue must be >= 1".into());
        }
        if self.laser.mode != LaserMode::Off && self.laser.port.is_empty() {
            p.push("laser.port is empty but laser.mode is not \"off\"".into());
        }
        if let Err(e) = self.live.validate() {
            p.push(e);
        }
        if self.laser.driver.shot_timeout_ms == 0 {
            p.push("laser.shot_timeout_ms must be > 0".into());
        }
        p
    }
}

/// The bytes of a file that must be a regular file of at most `max_mib` MiB (a device such as
/// /dev/zero would never end, a huge file would fill the memory); `what` names it in errors.
fn read_small_file(path: &Path, what: &str, max_mib: u64) -> Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path)
        .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
    if !meta.is_file() || meta.len() > max_mib << 20 {
        return Err(format!(
            "{what} {} is not a regular file of at most {max_mib} MiB",
            path.display()
        ));
    }
    std::fs::read(path).map_err(|e| format!("cannot read {what} {}: {e}", path.display()))
}

/// The colour classifier from a model file (or the bundled 2015 model) and, optionally, a table file
/// compiled from it (checked: a table built from another model is refused, never used).
///
/// # Errors
/// A message naming the file and what is wrong.
pub fn load_classifier(
    model: Option<&Path>,
    lut: Option<&Path>,
) -> Result<crate::vision::detect::Classifier, String> {
    use crate::vision::{detect::Classifier, lut::tables_from_bytes, svm};
    let m = match model {
        Some(p) => svm::SvmModel::load(p).map_err(|e| e.to_string())?,
        None => svm::default_model(),
    };
    let c = match lut {
        None => Classifier::new(m),
        Some(path) => {
            let bytes = read_small_file(path, "colour table file", 4)?;
            let tables = tables_from_bytes(&bytes, Some(&m))
                .map_err(|e| format!("{}: {e}", path.display()))?;
            Classifier::with_tables(m, tables).map_err(|e| format!("{}: {e}", path.display()))?
        }
    };
    // The bundled model comes with its bundled confirming model (see `Classifier::bundled`),
    // whatever table file it is read from; a model of the user's own is used alone.
    Ok(match model {
        None => c.with_confirm(Classifier::bundled_confirm()),
        Some(_) => c,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_ball_size_or_a_missing_verifier_is_a_problem_by_name() {
        let c: Config = toml::from_str(
            "verifier = \"/no/such/verifier.json\"\n[ball]\ndiameter_m = 0.3\nrange_m = [30.0, 5.0]\n",
        )
        .unwrap();
        let p = c.problems();
        assert!(p.iter().any(|m| m.starts_with("ball.range_m")), "{p:?}");
        assert!(p.iter().any(|m| m.starts_with("verifier:")), "{p:?}");
        let ok: Config =
            toml::from_str("[ball]\ndiameter_m = 0.3\nrange_m = [5.0, 30.0]\n").unwrap();
        assert!(!ok.problems().iter().any(|m| m.starts_with("ball")));
    }

    #[test]
    fn the_shipped_default_config_is_valid() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/firmware/balltrack.toml"
        ));
        let c = Config::load(path).unwrap();
        let problems: Vec<String> = c
            .problems()
            .into_iter()
            .filter(|p| !p.starts_with("camera.input"))
            .collect();
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(c.pwm.root, PathBuf::from("/sys"));
    }

    #[test]
    fn every_problem_is_reported_with_its_key() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("bad.toml");
        std::fs::write(&f, "[pan_servo]\nmin_deg = 10.0\nmax_deg = -10.0\n[controller]\nkp = -1.0\n[log]\nflush_ms = 0\n[laser]\nmode = \"single\"\n").unwrap();
        let c = Config::load(&f).unwrap();
        let p = c.problems().join("\n");
        for key in [
            "pan_servo",
            "controller",
            "log.flush_ms",
            "laser.port",
            "camera.input",
        ] {
            assert!(p.contains(key), "{key} missing in {p}");
        }
        std::fs::write(&f, "[camera]\nrealtime = \"yes\"\n").unwrap();
        let e = Config::load(&f).unwrap_err();
        assert!(e.contains("realtime") && e.contains("line"), "{e}");
        std::fs::write(&f, "[camera]\nspeed = 3\n").unwrap();
        assert!(Config::load(&f).unwrap_err().contains("speed"));
    }
}
