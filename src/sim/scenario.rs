//! The scenario file (TOML): what the virtual flight flies. Every field has a default, so a scenario
//! names only what it changes; unknown keys are errors. The same file and seed give the same flight.

use crate::control::ControllerConfig;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A virtual flight.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// A name for the figures.
    pub name: String,
    /// Seeds every random draw (gusts, wobble phases, sensor noise, laser errors).
    pub seed: u64,
    /// Length of the flight, s.
    pub duration_s: f64,
    /// The camera.
    pub camera: CameraSpec,
    /// The observer's attitude.
    pub observer: ObserverSpec,
    /// The ball's path relative to the observer.
    pub target: TargetSpec,
    /// Something that passes between the observer and the ball (none: nothing does).
    pub occluder: Option<OccluderSpec>,
    /// The light.
    pub light: LightSpec,
    /// The servos' mechanics.
    pub servo: ServoSpec,
    /// The rangefinder.
    pub laser: LaserSpec,
    /// The background.
    pub background: BackgroundSpec,
    /// The pointing law's settings (the configuration's `[controller]`; defaults as there).
    pub controller: ControllerConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "unnamed".into(),
            seed: 1,
            duration_s: 5.0,
            camera: CameraSpec::default(),
            observer: ObserverSpec::default(),
            target: TargetSpec::default(),
            occluder: None,
            light: LightSpec::default(),
            servo: ServoSpec::default(),
            laser: LaserSpec::default(),
            background: BackgroundSpec::default(),
            controller: ControllerConfig::default(),
        }
    }
}

/// How frames are delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VirtualFormat {
    /// Uncompressed 4:2:2 (video-range YCbCr), as the C920 sends at 640x480.
    Yuyv,
    /// JPEG-compressed frames, decoded as a recording's are.
    Mjpeg,
}

/// The camera: a C920 (its intrinsics scaled to the size) on the gimbal.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSpec {
    /// Frame width, px.
    pub width: usize,
    /// Frame height, px.
    pub height: usize,
    /// Frames per second.
    pub fps: f64,
    /// Payload format.
    pub format: VirtualFormat,
    /// From the middle of a frame's exposure to its delivery to the loop, ms.
    pub latency_ms: f64,
    /// Frames the camera drops (never delivered), as a fraction.
    pub drop_rate: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        CameraSpec {
            width: 640,
            height: 480,
            fps: 30.0,
            format: VirtualFormat::Yuyv,
            latency_ms: 40.0,
            drop_rate: 0.0,
        }
    }
}

/// The observer (the X8 carrying the gimbal): hovering, its attitude wobbling and drifting.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverSpec {
    /// Height above the ground, m (what the laser sees below the horizon).
    pub altitude_m: f64,
    /// Amplitudes of the roll, pitch and yaw wobble, degrees.
    pub wobble_deg: [f64; 3],
    /// The wobble's main frequency, Hz (each axis mixes it with two higher, seeded components).
    pub wobble_hz: f64,
    /// Steady roll, pitch and yaw rates, degrees per second.
    pub drift_deg_s: [f64; 3],
}

impl Default for ObserverSpec {
    fn default() -> Self {
        ObserverSpec {
            altitude_m: 30.0,
            wobble_deg: [1.0, 1.0, 0.5],
            wobble_hz: 0.5,
            drift_deg_s: [0.0; 3],
        }
    }
}

/// The ball's path: a baseline in a direction, a sinusoidal swing, gusts and manoeuvres.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetSpec {
    /// The ball's diameter, m.
    pub diameter_m: f64,
    /// Formation baseline (distance to the ball), m.
    pub range_m: f64,
    /// Direction of the ball from the observer's mean heading, degrees right.
    pub bearing_deg: f64,
    /// Degrees above the horizon.
    pub elevation_deg: f64,
    /// Amplitude of a side-to-side swing in bearing, degrees.
    pub swing_deg: f64,
    /// Its period, s (the peak rate is 2π·swing/period degrees per second).
    pub swing_period_s: f64,
    /// Amplitude of a slower up-and-down swing in elevation, degrees.
    pub bob_deg: f64,
    /// Its period, s.
    pub bob_period_s: f64,
    /// Gusts: smooth random displacement of the ball, standard deviation per axis, m.
    pub gust_m: f64,
    /// The gusts' fastest component, Hz.
    pub gust_hz: f64,
    /// Manoeuvres added on top, in order.
    pub manoeuvre: Vec<Manoeuvre>,
    /// The ball-carrying aircraft's GPS as the observer receives it (`[target.gps]`), for the
    /// formation's cue; none: the observer is not told where it is.
    pub gps: Option<GpsSpec>,
}

/// The target aircraft's position as the observer receives it: the truth with a GPS's errors,
/// sampled at a rate, arriving late.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpsSpec {
    /// Noise of each fix, standard deviation per axis, m (both aircraft's receivers).
    pub noise_m: f64,
    /// A constant error, north, east, down, m.
    pub bias_m: [f64; 3],
    /// Fixes a second.
    pub rate_hz: f64,
    /// From a fix's time to its arrival, s.
    pub latency_s: f64,
}

impl Default for GpsSpec {
    fn default() -> Self {
        GpsSpec {
            noise_m: 1.5,
            bias_m: [0.0; 3],
            rate_hz: 5.0,
            latency_s: 0.2,
        }
    }
}

impl Default for TargetSpec {
    fn default() -> Self {
        TargetSpec {
            diameter_m: 0.24,
            range_m: 12.0,
            bearing_deg: 0.0,
            elevation_deg: 0.0,
            swing_deg: 0.0,
            swing_period_s: 6.0,
            bob_deg: 0.0,
            bob_period_s: 9.0,
            gust_m: 0.0,
            gust_hz: 1.0,
            manoeuvre: Vec::new(),
            gps: None,
        }
    }
}

/// A change of the ball's direction and range, ramped in and held, then ramped out.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Manoeuvre {
    /// When it starts, s.
    pub start_s: f64,
    /// How long it takes to reach its offsets (and to return), s.
    pub ramp_s: f64,
    /// How long the offsets are held, s.
    pub hold_s: f64,
    /// Bearing offset, degrees.
    pub bearing_deg: f64,
    /// Elevation offset, degrees.
    pub elevation_deg: f64,
    /// Range offset, m.
    pub range_m: f64,
}

impl Default for Manoeuvre {
    fn default() -> Self {
        Manoeuvre {
            start_s: 0.0,
            ramp_s: 1.0,
            hold_s: 0.0,
            bearing_deg: 0.0,
            elevation_deg: 0.0,
            range_m: 0.0,
        }
    }
}

/// A grey disc (another aircraft, a bird) crossing the line of sight.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OccluderSpec {
    /// When it is at `from_deg`, s.
    pub start_s: f64,
    /// When it is at `to_deg`, s.
    pub end_s: f64,
    /// Its distance, m.
    pub range_m: f64,
    /// Its radius, m.
    pub radius_m: f64,
    /// Bearing offset from the ball's, degrees, at the start and at the end.
    pub from_deg: f64,
    /// See `from_deg`.
    pub to_deg: f64,
    /// Its colour, RGB.
    pub rgb: [u8; 3],
}

impl Default for OccluderSpec {
    fn default() -> Self {
        OccluderSpec {
            start_s: 2.0,
            end_s: 3.0,
            range_m: 6.0,
            radius_m: 0.5,
            from_deg: -10.0,
            to_deg: 10.0,
            rgb: [70, 72, 78],
        }
    }
}

/// Light and sensor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightSpec {
    /// Brightness scale of the whole frame (exposure times light), 1 = as the footage was shot.
    pub gain: f64,
    /// Exposure time, ms (the motion blur).
    pub exposure_ms: f64,
    /// Sensor noise, standard deviation in 8-bit levels per channel.
    pub noise: f64,
    /// Where the sun is: azimuth from north and elevation, degrees (shades the ball).
    pub sun_deg: [f64; 2],
    /// Share of the ball's light that is ambient (0-1).
    pub ambient: f64,
}

impl Default for LightSpec {
    fn default() -> Self {
        LightSpec {
            gain: 1.0,
            exposure_ms: 8.0,
            noise: 2.0,
            sun_deg: [30.0, 50.0],
            ambient: 0.45,
        }
    }
}

/// The servos' mechanics: what the gimbal does with the pulse the loop writes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServoSpec {
    /// First-order lag towards the commanded angle, s.
    pub tau_s: f64,
    /// Fastest rate, degrees per second.
    pub slew_deg_s: f64,
    /// A change of command smaller than this is ignored, degrees.
    pub deadband_deg: f64,
    /// Play in the gears: the output lags the motor by up to this much, degrees.
    pub backlash_deg: f64,
}

impl Default for ServoSpec {
    fn default() -> Self {
        ServoSpec {
            tau_s: 0.04,
            slew_deg_s: 400.0,
            deadband_deg: 0.05,
            backlash_deg: 0.1,
        }
    }
}

/// How the laser is fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShotMode {
    /// One shot at a time, when on target (about 1 s each).
    Single,
    /// Rapid fire (about 3 per second).
    Rapid,
}

/// The UT390B in the loop.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserSpec {
    /// Single shots or rapid fire.
    pub mode: ShotMode,
    /// Full beam divergence, mrad.
    pub divergence_mrad: f64,
    /// Where the beam really points relative to the camera axis (pan, tilt), degrees.
    pub boresight_deg: [f64; 2],
    /// A single shot's time, s.
    pub single_s: f64,
    /// Rapid fire's period, s.
    pub rapid_s: f64,
    /// Ranging noise, standard deviation, mm.
    pub sigma_mm: f64,
    /// Shots that fail with a weak signal, as a fraction.
    pub weak_rate: f64,
    /// The farthest distance it measures, m (beyond: out of range).
    pub max_range_m: f64,
}

impl Default for LaserSpec {
    fn default() -> Self {
        LaserSpec {
            mode: ShotMode::Rapid,
            divergence_mrad: 1.0,
            boresight_deg: [0.0, 0.0],
            single_s: 1.0,
            rapid_s: 0.33,
            sigma_mm: 3.0,
            weak_rate: 0.03,
            max_range_m: 80.0,
        }
    }
}

/// The scenery around the observer.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackgroundSpec {
    /// A real, ball-free frame (JPEG or PNG) mapped onto the dome around the observer, mirrored
    /// where it repeats; relative to the scenario file. None: the built-in ball-removed sunny frame
    /// (`tests/data/golden/no_ball.jpg`).
    pub image: Option<PathBuf>,
    /// The image's horizontal field of view on the dome, degrees.
    pub span_deg: f64,
    /// The row of the image that lies on the horizon, as a fraction of its height from the top.
    pub horizon: f64,
    /// Distance of what stands above the ground (walls, trees) for the laser, m (0: open sky).
    pub backdrop_m: f64,
}

impl Default for BackgroundSpec {
    fn default() -> Self {
        BackgroundSpec {
            image: None,
            span_deg: 72.0,
            horizon: 0.6,
            backdrop_m: 45.0,
        }
    }
}

/// A scenario that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("reading scenario {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not valid TOML, or a key or value the scenario does not have.
    #[error("scenario {path}: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with the key, line and column.
        source: Box<toml::de::Error>,
    },
    /// A value out of its range.
    #[error("scenario {path}: {source}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: ScenarioProblem,
    },
}

/// A scenario value out of its range; the message names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioProblem {
    /// A figure of the scene, the camera or the laser (the message says which and the range).
    #[error("{0}")]
    Range(&'static str),
    /// The pointing law's settings.
    #[error(transparent)]
    Controller(#[from] crate::control::ControllerConfigError),
}

impl Scenario {
    /// Reads a scenario file; a relative background image is taken relative to it.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the file and the problem.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.into(),
            source,
        })?;
        let mut s: Scenario = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            path: path.into(),
            source: Box::new(e),
        })?;
        s.validate().map_err(|source| ScenarioError::Invalid {
            path: path.into(),
            source,
        })?;
        if let Some(img) = &s.background.image {
            if img.is_relative() {
                let dir = path.parent().unwrap_or(Path::new("."));
                s.background.image = Some(dir.join(img));
            }
        }
        Ok(s)
    }

    /// Checks the ranges; the message names the key.
    ///
    /// # Errors
    /// [`ScenarioProblem`], naming the bad key.
    pub fn validate(&self) -> Result<(), ScenarioProblem> {
        let c = &self.camera;
        let checks = [
            (self.duration_s > 0.0, "duration_s must be > 0"),
            (
                c.width >= 64 && c.height >= 48,
                "camera: width >= 64 and height >= 48",
            ),
            (
                c.fps > 0.0 && c.fps <= 120.0,
                "camera.fps must be in (0, 120]",
            ),
            (c.latency_ms >= 0.0, "camera.latency_ms must be >= 0"),
            (
                (0.0..1.0).contains(&c.drop_rate),
                "camera.drop_rate must be in [0, 1)",
            ),
            (
                self.target.diameter_m > 0.0,
                "target.diameter_m must be > 0",
            ),
            (self.target.range_m > 1.0, "target.range_m must be > 1"),
            (
                self.servo.tau_s >= 0.0 && self.servo.slew_deg_s > 0.0,
                "servo: tau_s >= 0, slew_deg_s > 0",
            ),
            (
                self.light.gain > 0.0 && self.light.exposure_ms >= 0.0,
                "light: gain > 0, exposure_ms >= 0",
            ),
            (
                self.laser.single_s > 0.0 && self.laser.rapid_s > 0.0,
                "laser: single_s and rapid_s > 0",
            ),
            (
                self.background.span_deg > 1.0,
                "background.span_deg must be > 1",
            ),
        ];
        if let Some((_, msg)) = checks.iter().find(|(ok, _)| !ok) {
            return Err(ScenarioProblem::Range(msg));
        }
        Ok(self.controller.validate()?)
    }
}
