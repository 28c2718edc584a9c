//! Why a virtual flight could not be flown: a part that could not be built, a file of the run that
//! could not be written, or the loop's own failure. Each keeps its cause.

use std::path::PathBuf;

/// Why a virtual flight could not be flown.
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// The run directory (or its overlays directory) could not be made.
    #[error("building the virtual flight: {}: {source}", .path.display())]
    Dir {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The fake sysfs PWM tree could not be made.
    #[error("building the virtual flight: fake PWM tree: {0}")]
    FakePwm(#[source] std::io::Error),
    /// A PWM output of the fake tree could not be opened.
    #[error("building the virtual flight: {0}")]
    Pwm(#[from] gimbal::pwm::PwmError),
    /// A servo refused its calibration.
    #[error("building the virtual flight: {0}")]
    Servo(#[from] gimbal::servo::ServoError),
    /// The scenery (background, ball colours) could not be made.
    #[error("building the virtual flight: {0}")]
    Scenery(#[from] super::super::scenery::SceneryError),
    /// The configured colour classifier could not be loaded.
    #[error("building the virtual flight: {0}")]
    Classifier(#[from] crate::config::ConfigError),
    /// The configured verifier could not be loaded.
    #[error("building the virtual flight: verifier {}: {source}", .path.display())]
    Verifier {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: crate::vision::verifier::VerifierError,
    },
    /// An overlay could not be written.
    #[error("writing an overlay: {0}")]
    Overlay(#[from] super::super::overlay::OverlayError),
    /// truth.csv could not be written.
    #[error("writing {}: {source}", .path.display())]
    Truth {
        /// The file.
        path: PathBuf,
        /// The CSV writer's error.
        source: csv::Error,
    },
    /// The loop failed.
    #[error(transparent)]
    Flight(#[from] crate::flight::FlightError),
}
