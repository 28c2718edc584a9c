//! The one configuration file of `balltrack run` (TOML), with documented defaults for everything.
//! `balltrack config check FILE` validates it and reports every problem with its key.

use crate::control::ControllerConfig;
use crate::geometry::Mounting;
use crate::tracking::TrackerConfig;
use crate::vision::detect::DetectorConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod check;
pub mod cue;
mod error;
mod keys;
mod lens;
mod paths;
pub mod view;
pub use check::mavlink_port_error;
pub use error::{chain, ConfigError, Problem};
pub use lens::{LensConfig, LensError};
pub use paths::PathSetting;

/// Where frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// A recording directory, image directory or MJPEG file to replay when `device` is not set;
    /// empty = none.
    pub input: PathBuf,
    /// Replay at the recording's own pace (as a camera would deliver it) instead of as fast as possible.
    /// A frame that comes when the next one is due already (the loop is behind) is dropped, and
    /// counted as `late_dropped`, except while the LED sync watches the start-up (see `drop_late`).
    pub realtime: bool,
    /// With `realtime`: drop the frames the loop is too late for (the default). `false` processes
    /// every frame however late, for tests that compare what was logged frame by frame.
    pub drop_late: bool,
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
    /// Each frame's exposure, µs, for the LED sync's sub-frame timing; 0 = taken from `controls`
    /// when they set a manual exposure ("Exposure (Absolute)" counts 100 µs), else the whole frame period.
    pub exposure_us: u32,
    /// The lens (focal lengths, principal point) for the pointing geometry; default the C920's.
    pub lens: LensConfig,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            input: PathBuf::new(),
            realtime: false,
            drop_late: true,
            loops: 1,
            device: None,
            format: gimbal::camera::CameraFormat::Yuyv,
            width: 640,
            height: 480,
            fps: 30,
            newest: true,
            controls: Default::default(),
            exposure_us: 0,
            lens: LensConfig::default(),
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

/// A config file as read: the configuration without its unknown keys, its paths, and the unknown
/// keys as problems.
#[derive(Debug)]
pub struct Loaded {
    /// The configuration, unknown keys left out.
    pub config: Config,
    /// Every path setting that is set, as it will be used.
    pub paths: Vec<PathSetting>,
    /// One problem per unknown key or section, with the keys its section takes.
    pub unknown: Vec<Problem>,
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
    /// The Pixhawk over MAVLink (`[mavlink] port = "/dev/ttyS4"`); no port = no link.
    pub mavlink: gimbal::mavlink::MavlinkConfig,
    /// The web view (`[view]`: off by default).
    #[serde(alias = "live")]
    pub view: view::ViewConfig,
    /// The formation's cue: where the ball must be before it is seen (`[cue]`: off by default).
    pub cue: cue::CueConfig,
}

impl Config {
    /// Reads and parses a config file. A relative path written in it is relative to the file's
    /// directory (see [`PathSetting`] for the rule).
    ///
    /// # Errors
    /// [`ConfigError`] naming the file; a parse error also names the key and line; unknown keys
    /// are [`ConfigError::Problems`], all of them.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::load_with_paths(path).map(|(c, _)| c)
    }

    /// [`Config::load`], and the configuration's [`Config::problems`]: the start-up check of a
    /// program that runs on it.
    ///
    /// # Errors
    /// As [`Config::load`], or [`ConfigError::Problems`] with every problem, unknown keys first.
    pub fn load_checked(path: &Path) -> Result<Self, ConfigError> {
        let loaded = Self::load_report(path)?;
        let mut problems = loaded.unknown;
        problems.extend(loaded.config.problems());
        if problems.is_empty() {
            Ok(loaded.config)
        } else {
            Err(ConfigError::Problems {
                path: path.into(),
                problems,
            })
        }
    }

    /// [`Config::load`], with every path setting that is set, as it will be used.
    ///
    /// # Errors
    /// As [`Config::load`].
    pub fn load_with_paths(path: &Path) -> Result<(Self, Vec<PathSetting>), ConfigError> {
        let loaded = Self::load_report(path)?;
        if !loaded.unknown.is_empty() {
            return Err(ConfigError::Problems {
                path: path.into(),
                problems: loaded.unknown,
            });
        }
        Ok((loaded.config, loaded.paths))
    }

    /// Reads and parses a config file, taking out every unknown key (each one a problem in
    /// [`Loaded::unknown`]) so that the rest can still be checked: `config check` reports them all
    /// in one run, with the value problems of what is left.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file when it cannot be read, is not TOML, or a value has the
    /// wrong type (with the key and line).
    pub fn load_report(path: &Path) -> Result<Loaded, ConfigError> {
        let bytes = read_small_file(path, "config", 1)?;
        let text = String::from_utf8(bytes).map_err(|source| ConfigError::NotText {
            path: path.into(),
            source,
        })?;
        let parse = |source| ConfigError::Parse {
            path: path.into(),
            source: Box::new(source),
        };
        let mut table: toml::Table = toml::from_str(&text).map_err(parse)?;
        let unknown = keys::take_unknown(&mut table);
        // Parsed from the text when it can be, so that a wrong value's error names its line.
        let mut c: Config = if unknown.is_empty() {
            toml::from_str(&text).map_err(parse)?
        } else {
            Config::deserialize(toml::Value::Table(table.clone())).map_err(parse)?
        };
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        // Absolute, so a path shown or used later does not depend on the working directory.
        let base = std::path::absolute(dir).map_err(|source| ConfigError::Read {
            what: "the directory of config",
            path: path.into(),
            source,
        })?;
        let paths = paths::resolve(&mut c, &table, &base);
        Ok(Loaded {
            config: c,
            paths,
            unknown,
        })
    }

    /// Every problem, each under its key.
    pub fn problems(&self) -> Vec<Problem> {
        let mut p: Vec<Problem> = Vec::new();
        if let Err(e) = self.detector.validate() {
            p.push(Problem::of(e));
        }
        if let Some(Err(e)) = self.ball.map(|b| b.validate()) {
            p.push(Problem::of(e));
        }
        if let Some(v) = self.verifier.as_deref() {
            if let Err(e) = crate::vision::verifier::Verifier::load(v) {
                p.push(Problem::new("verifier", "cannot be used").caused_by(e));
            }
        }
        if let Err(e) = self.tracker.filter.validate() {
            // The filter names its fields from its own section (`filter.a`): the key is tracker.filter.
            p.push(Problem::from(format!("tracker.{e}")).caused_by(e));
        }
        if let Err(e) = self.controller.validate() {
            p.push(Problem::of(e));
        }
        for (k, c) in [
            ("pan_servo", &self.pan_servo),
            ("tilt_servo", &self.tilt_servo),
        ] {
            if let Err(e) = c.validate() {
                p.push(Problem::new(k, e.to_string()));
            }
        }
        if let Err(e) = load_classifier(self.model.as_deref(), self.lut.as_deref()) {
            let key = if self.lut.is_some() {
                "model/lut"
            } else {
                "model"
            };
            p.push(Problem::new(key, "cannot be used").caused_by(e));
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
            p.push("locate: sigma_px, sigma_laser_m, baseline_m and baseline_sigma_frac must be positive numbers".to_string().into());
        }
        if self.pwm.watchdog_ms != 0 && !(200..=60_000).contains(&self.pwm.watchdog_ms) {
            p.push(format!(
                "pwm.watchdog_ms = {}: 0 (off) or 200 ..= 60000 (longer than the camera timeout of 500 ms plus a reopen)",
                self.pwm.watchdog_ms
            ).into());
        }
        if self.log.flush_ms == 0 || self.log.flush_ms > 10_000 {
            p.push(format!("log.flush_ms must be 1..10000, got {}", self.log.flush_ms).into());
        }
        if self.log.keep_files == 0 || self.log.rotate_mb == 0 {
            p.push(Problem::new(
                "log",
                "log.rotate_mb and log.keep_files must be >= 1",
            ));
        }
        if self.sync.enabled && (self.sync.frames < 6 || !self.sync.delay_ms.is_finite()) {
            p.push(Problem::new(
                "sync",
                "sync.frames must be >= 6 and sync.delay_ms a number",
            ));
        }
        if self.log.queue == 0 {
            p.push(Problem::new("log.queue", "must be >= 1"));
        }
        if let Err(e) = self.view.validate() {
            p.push(Problem::new("view", e.to_string()).caused_by(e));
        }
        if let Err(e) = self.cue.validate() {
            p.push(Problem::new("cue", e));
        }
        if self.laser.driver.shot_timeout_ms == 0 {
            p.push(Problem::new("laser.shot_timeout_ms", "must be > 0"));
        }
        check::more_problems(self, &mut p);
        if let Err(e) = self.link_config().validate() {
            p.push(Problem::new("mavlink", e.to_string()));
        }
        if self.cue.enabled && self.cue.system_id != 0 && self.mavlink.port.is_empty() {
            p.push(Problem::new(
                "cue.system_id",
                "the target's position comes over the [mavlink] link: set mavlink.port",
            ));
        }
        p
    }

    /// The MAVLink device's settings: `[mavlink]`, and the cue's aircraft when `[cue]` is on.
    pub fn link_config(&self) -> gimbal::mavlink::MavlinkConfig {
        let mut m = self.mavlink.clone();
        m.target_system_id = if self.cue.enabled {
            self.cue.system_id
        } else {
            0
        };
        m
    }

    /// The laser will be used: a mode other than `off` and a port (empty = no laser).
    pub fn laser_in_use(&self) -> bool {
        self.laser.mode != LaserMode::Off && !self.laser.port.is_empty()
    }
}

/// The bytes of a file that must be a regular file of at most `max_mib` MiB (a device such as
/// /dev/zero would never end, a huge file would fill the memory); `what` names it in errors.
fn read_small_file(path: &Path, what: &'static str, max_mib: u64) -> Result<Vec<u8>, ConfigError> {
    let read = |source| ConfigError::Read {
        what,
        path: path.into(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(read)?;
    if !meta.is_file() || meta.len() > max_mib << 20 {
        return Err(ConfigError::NotASmallFile {
            what,
            path: path.into(),
            max_mib,
        });
    }
    std::fs::read(path).map_err(read)
}

/// The colour classifier from a model file (or the bundled 2015 model) and, optionally, a table file
/// compiled from it (checked: a table built from another model is refused, never used).
///
/// # Errors
/// [`ConfigError`] naming the file, with what is wrong as its source.
pub fn load_classifier(
    model: Option<&Path>,
    lut: Option<&Path>,
) -> Result<crate::vision::detect::Classifier, ConfigError> {
    load_classifier_confirmed(model, lut, None)
}

/// [`load_classifier`], with `confirm` (a model file) as the confirming model instead of the
/// bundled one: given, it confirms whichever model is used, the bundled or `model`.
///
/// # Errors
/// [`ConfigError`] naming the file, with what is wrong as its source.
pub fn load_classifier_confirmed(
    model: Option<&Path>,
    lut: Option<&Path>,
    confirm: Option<&Path>,
) -> Result<crate::vision::detect::Classifier, ConfigError> {
    use crate::vision::{detect::Classifier, lut::tables_from_bytes, svm};
    let m = match model {
        Some(p) => svm::SvmModel::load(p).map_err(ConfigError::Model)?,
        None => svm::default_model(),
    };
    let c = match lut {
        None => Classifier::new(m),
        Some(path) => {
            let table = |source| ConfigError::Table {
                path: path.into(),
                source,
            };
            let bytes = read_small_file(path, "colour table file", 4)?;
            let tables = tables_from_bytes(&bytes, Some(&m)).map_err(table)?;
            Classifier::with_tables(m, tables).map_err(table)?
        }
    };
    // The bundled model comes with its bundled confirming model (see `Classifier::bundled`),
    // whatever table file it is read from; a model of the user's own is used alone, unless a
    // confirming model is named.
    Ok(match (confirm, model) {
        (Some(p), _) => {
            let k = svm::SvmModel::load(p).map_err(ConfigError::Model)?;
            c.with_confirm(Classifier::new(k))
        }
        (None, None) => c.with_confirm(Classifier::bundled_confirm()),
        (None, Some(_)) => c,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_named_confirming_model_confirms_the_bundled_model_or_ones_own() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware/models");
        let own = dir.join("svm2015.json");
        let confirm = dir.join("patches2015-all.json");
        assert!(load_classifier(Some(&own), None)
            .unwrap()
            .confirm()
            .is_none());
        let c = load_classifier_confirmed(Some(&own), None, Some(&confirm)).unwrap();
        assert_eq!(c.confirm().unwrap().model().support_vectors.len(), 445);
        let c = load_classifier_confirmed(None, None, Some(&own)).unwrap();
        assert_eq!(c.confirm().unwrap().model().support_vectors.len(), 26);
        let e = load_classifier_confirmed(None, None, Some(Path::new("/no/such/confirm.json")));
        assert!(e.is_err());
    }

    #[test]
    fn a_bad_ball_size_or_a_missing_verifier_is_a_problem_by_name() {
        let c: Config = toml::from_str(
            "verifier = \"/no/such/verifier.json\"\n[ball]\ndiameter_m = 0.3\nrange_m = [30.0, 5.0]\n",
        )
        .unwrap();
        let p = c.problems();
        assert!(p.iter().any(|m| m.key == "ball.range_m"), "{p:?}");
        let v = p.iter().find(|m| m.key == "verifier").expect("verifier");
        // The cause is kept: the verifier's own error, with the path.
        assert!(chain(v).contains("/no/such/verifier.json"), "{}", chain(v));
        let ok: Config =
            toml::from_str("[ball]\ndiameter_m = 0.3\nrange_m = [5.0, 30.0]\n").unwrap();
        assert!(!ok.problems().iter().any(|m| m.key.starts_with("ball")));
    }

    /// The cue's aircraft comes over the link: a cue id without a port, or the autopilot's own id,
    /// is refused; a good one reaches the device's settings only while the cue is on.
    #[test]
    fn the_cues_aircraft_needs_the_link_and_another_id_than_the_autopilots() {
        let keys = |t: &str| -> Vec<String> {
            let c: Config = toml::from_str(t).unwrap();
            c.problems().into_iter().map(|p| p.key).collect()
        };
        let on = "[cue]\nenabled = true\nsystem_id = 2\n";
        assert!(keys(on).contains(&"cue.system_id".to_string()));
        let linked = format!("{on}[mavlink]\nport = \"udpin:0.0.0.0:14550\"\n");
        let k = keys(&linked);
        assert!(
            !k.iter().any(|k| k.starts_with("cue") || k == "mavlink"),
            "{k:?}"
        );
        let c: Config = toml::from_str(&linked).unwrap();
        assert_eq!(c.link_config().target_system_id, 2);
        let own = linked.replace("system_id = 2", "system_id = 1");
        assert!(keys(&own).contains(&"mavlink".to_string()));
        let off = linked.replace("enabled = true", "enabled = false");
        let c: Config = toml::from_str(&off).unwrap();
        assert_eq!(c.link_config().target_system_id, 0);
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
            .filter(|p| p.key != "camera.input")
            .map(|p| p.key)
            .collect();
        // Its live camera is a problem of a build that cannot open one.
        let expected: &[&str] = if cfg!(feature = "v4l2") {
            &[]
        } else {
            &["camera.device"]
        };
        assert_eq!(problems, expected);
        assert_eq!(c.pwm.root, PathBuf::from("/sys"));
    }

    /// A config file holding `text`, in a directory that lives as long as the guard.
    fn config_file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("bad.toml");
        std::fs::write(&f, text).unwrap();
        (dir, f)
    }

    #[test]
    fn every_problem_is_reported_with_its_key() {
        let (_dir, f) = config_file("[pan_servo]\nmin_deg = 10.0\nmax_deg = -10.0\n[controller]\nlatency_s = -1.0\n[log]\nflush_ms = 0\n[laser]\nmode = \"single\"\n");
        let c = Config::load(&f).unwrap();
        let p: Vec<String> = c.problems().iter().map(|p| chain(p)).collect();
        let p = p.join("\n");
        for key in ["pan_servo", "controller", "log.flush_ms", "camera.input"] {
            assert!(p.contains(key), "{key} missing in {p}");
        }
        std::fs::write(&f, "[camera]\nrealtime = \"yes\"\n").unwrap();
        let e = chain(&Config::load(&f).unwrap_err());
        assert!(e.contains("realtime") && e.contains("line"), "{e}");
        std::fs::write(&f, "[camera]\nspeed = 3\n").unwrap();
        assert!(chain(&Config::load(&f).unwrap_err()).contains("speed"));
    }

    #[test]
    fn a_config_with_problems_is_refused_at_start_with_every_problem_one_a_line() {
        let (_dir, f) = config_file("[controller]\nlatency_s = -1.0\n[log]\nflush_ms = 0\n");
        let e = Config::load_checked(&f).unwrap_err();
        let ConfigError::Problems { problems, .. } = &e else {
            panic!("{e:?}")
        };
        assert!(
            problems.iter().any(|p| p.key == "log.flush_ms"),
            "{problems:?}"
        );
        let text = e.to_string();
        assert!(
            text.starts_with(&format!("{} has problems:\n  ", f.display())),
            "{text}"
        );
        assert!(text.contains("\n  controller: latency_s"), "{text}");
        // A section's own check is kept as the typed cause.
        let ctl = problems
            .iter()
            .find(|p| p.key == "controller")
            .expect("controller");
        let cause = ctl.source.as_deref().and_then(|c| c.downcast_ref());
        assert_eq!(
            cause,
            Some(&crate::control::ControllerConfigError::Negative)
        );
        std::fs::write(&f, "[log]\nflush_ms = 100\n").unwrap();
        let problems = match Config::load_checked(&f) {
            Err(ConfigError::Problems { problems, .. }) => problems,
            other => panic!("{other:?}"),
        };
        // Only camera.input (no input or device set) is left.
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(keys, ["camera.input"]);
    }

    /// The keys of a config's problems.
    fn keys(text: &str) -> Vec<String> {
        let mut c: Config = toml::from_str(text).unwrap();
        c.camera.input = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        c.problems().into_iter().map(|p| p.key).collect()
    }

    #[test]
    fn nonsensical_values_are_problems_under_their_keys() {
        for (text, key) in [
            ("[camera]\nwidth = 0\n", "camera.width"),
            ("[camera]\nheight = 100000\n", "camera.height"),
            ("[camera]\nfps = 0\n", "camera.fps"),
            ("[camera]\nwidth = 641\n", "camera.width"),
            (
                "[camera.lens]\nfocal_px = [0.0, 1.0]\n",
                "camera.lens.focal_px",
            ),
            ("[controller]\njerk_deg_s3 = nan\n", "controller"),
            (
                "[controller]\npan_limits_deg = [-60.0, 60.0]\n",
                "controller.pan_limits_deg",
            ),
            (
                "[controller]\ntilt_limits_deg = [10.0, -10.0]\n",
                "controller.tilt_limits_deg",
            ),
            ("[tilt_servo]\nmax_deg = 150.0\n", "tilt_servo"),
            ("[mounting]\nrange_offset_mm = inf\n", "mounting"),
            ("[sync]\nled_roi = [0, 0, 0, 16]\n", "sync.led_roi"),
            ("[tracker.filter]\na = 2.0\n", "tracker.filter.a"),
            ("[laser]\nbaud = 0\n", "laser.baud"),
            ("[laser]\nmax_age_ms = 0\n", "laser.max_age_ms"),
        ] {
            let k = keys(text);
            assert!(k.iter().any(|k| k == key), "{text}: {k:?}");
        }
        assert_eq!(keys(""), Vec::<String>::new());
    }

    #[test]
    fn an_empty_laser_port_means_no_laser_not_a_problem() {
        assert_eq!(
            keys("[laser]\nmode = \"single\"\nport = \"\"\n"),
            Vec::<String>::new()
        );
        let c: Config = toml::from_str("[laser]\nmode = \"single\"\n").unwrap();
        assert!(!c.laser_in_use());
        let c: Config = toml::from_str("[laser]\nport = \"/dev/ttyS1\"\n").unwrap();
        assert!(c.laser_in_use());
    }

    #[test]
    fn a_config_error_keeps_its_cause() {
        let e = Config::load(Path::new("/no/such/balltrack.toml")).unwrap_err();
        let ConfigError::Read { source, .. } = &e else {
            panic!("{e:?}")
        };
        assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        let e = load_classifier(Some(Path::new("/no/such/model.json")), None).unwrap_err();
        assert!(matches!(e, ConfigError::Model(_)), "{e:?}");
        assert!(chain(&e).contains("/no/such/model.json"), "{}", chain(&e));
    }
}
