//! The start-up LED sync in the loop: the Pixhawk's power LED filmed over the first frames gives
//! Pixhawk log time zero; once found, the logger re-stamps what it wrote and the laser thread stamps
//! what it reads.

use super::logger::{LogMsg, LogQueue};
use crate::config::{CameraConfig, SyncConfig};
use crate::sync::{LedOutcome, LedWatcher, LED_SEARCH_BLOCK_PX};
use crate::vision::image::{Image, Rect};
use gimbal::clock::Timestamp;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// V4L2's absolute exposure counts in units of 100 µs.
const V4L2_EXPOSURE_UNIT_US: f64 = 100.0;
/// The exposure-mode control's value for a manual exposure (V4L2_EXPOSURE_MANUAL).
const V4L2_EXPOSURE_MANUAL: i64 = 1;

/// Each frame's exposure, µs, as configured: `camera.exposure_us`, else a manual exposure set by the
/// camera's controls (their names as the uvcvideo driver gives them, old and new kernels), else
/// `None` (the whole frame period: what auto-exposure gives in the dark of a start-up).
pub fn configured_exposure_us(camera: &CameraConfig) -> Option<f64> {
    if camera.exposure_us > 0 {
        return Some(camera.exposure_us as f64);
    }
    let control = |names: [&str; 2]| names.iter().find_map(|n| camera.controls.get(*n).copied());
    let manual = control(["Exposure, Auto", "Auto Exposure"]) == Some(V4L2_EXPOSURE_MANUAL);
    let absolute = control(["Exposure (Absolute)", "Exposure Time, Absolute"]);
    absolute
        .filter(|&v| manual && v > 0)
        .map(|v| v as f64 * V4L2_EXPOSURE_UNIT_US)
}

/// Pixhawk time zero on the run's clock, set once, when the sync is found; shared with the threads
/// that stamp readings.
#[derive(Debug, Clone, Default)]
pub struct PixhawkZero(Arc<OnceLock<i64>>);

impl PixhawkZero {
    /// Pixhawk log time of a moment on the run's clock (µs), once the sync is known.
    pub fn pixhawk_us(&self, mono_us: u64) -> Option<i64> {
        self.0.get().map(|z| mono_us as i64 - z)
    }

    fn set(&self, mono_zero_us: f64) {
        let _ = self.0.set(mono_zero_us.round() as i64);
    }
}

/// Watches the first frames for the LED and announces the sync.
pub struct LedSyncer {
    watcher: Option<LedWatcher>,
    frames: usize,
    run_dir: PathBuf,
    /// Pixhawk time zero on the frames' clock, µs, once found.
    zero_us: Option<f64>,
    /// The run's clock less the frames' clock, µs, at the last frame watched (the frames' clock is the
    /// run's for a camera, the recording's for a replay).
    frame_to_mono_us: f64,
    pixhawk: PixhawkZero,
}

impl LedSyncer {
    /// A syncer as configured (it watches nothing when the sync is off); `sync.json` goes to
    /// `run_dir`. The frame period is `camera.fps`'s unless the frames' timestamps say otherwise;
    /// the exposure is [`configured_exposure_us`].
    pub fn new(
        cfg: &SyncConfig,
        camera: &CameraConfig,
        run_dir: &Path,
        pixhawk: PixhawkZero,
    ) -> LedSyncer {
        let watcher = cfg.enabled.then(|| {
            let roi = cfg.led_roi.map(|[x, y, w, h]| Rect { x, y, w, h });
            LedWatcher::new(
                roi,
                LED_SEARCH_BLOCK_PX,
                cfg.frames,
                1e6 / camera.fps.max(1) as f64,
                configured_exposure_us(camera),
                cfg.delay_ms * 1000.0,
            )
        });
        LedSyncer {
            watcher,
            frames: cfg.frames,
            run_dir: run_dir.to_path_buf(),
            zero_us: None,
            frame_to_mono_us: 0.0,
            pixhawk,
        }
    }

    /// Pixhawk time zero on the frames' clock, µs, once found.
    pub fn zero_us(&self) -> Option<f64> {
        self.zero_us
    }

    /// Whether the watcher still wants frames (whole, not reduced-scale copies).
    pub fn watching(&self) -> bool {
        self.watcher.is_some()
    }

    /// Takes a frame (captured at `t_us` on the frames' clock, seen at `now`).
    pub fn push(&mut self, t_us: i64, image: &Image, now: Timestamp, log: &LogQueue) {
        let Some(w) = self.watcher.as_mut() else {
            return;
        };
        self.frame_to_mono_us = now.as_micros() as f64 - t_us as f64;
        if let Some(outcome) = w.push(t_us, image) {
            self.watcher = None;
            self.decided(outcome, log);
        }
    }

    /// The input ended: decides with the frames seen (when fewer than asked for).
    pub fn finish(&mut self, log: &LogQueue) {
        if let Some(outcome) = self.watcher.as_mut().and_then(|w| w.finish()) {
            self.decided(outcome, log);
        }
    }

    fn decided(&mut self, outcome: LedOutcome, log: &LogQueue) {
        self.zero_us = report(outcome, &self.run_dir, self.frames);
        if let Some(z) = self.zero_us {
            let mono = z + self.frame_to_mono_us;
            self.pixhawk.set(mono);
            // Blocking: this one message must not be dropped on a full queue.
            log.send_blocking(LogMsg::Sync {
                frame_zero_us: z,
                mono_zero_us: mono,
            });
        }
    }
}

/// Logs the LED sync (stderr and `sync.json`) and returns the Pixhawk zero when found.
fn report(outcome: LedOutcome, run_dir: &Path, frames: usize) -> Option<f64> {
    let (v, zero) = match outcome {
        LedOutcome::Found { roi: r, sync: s } => (
            serde_json::json!({"sync": {"led_roi": [r.x, r.y, r.w, r.h], "led_frame": s.frame, "led_on_us": s.led_on_us.round(), "sigma_us": s.sigma_us.round(), "pixhawk_zero_us": s.pixhawk_zero_us.round(), "period_us": s.period_us.round(), "exposure_us": s.exposure_us.round()}}),
            Some(s.pixhawk_zero_us),
        ),
        LedOutcome::NotFound { why } => (
            serde_json::json!({"sync": {"found": false, "frames": frames, "why": why}}),
            None,
        ),
    };
    eprintln!("{v}");
    let path = run_dir.join("sync.json");
    if std::fs::write(&path, format!("{v}\n")).is_err() {
        eprintln!("balltrack: cannot write {}", path.display());
    }
    zero
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exposure_comes_from_the_config_else_a_manual_exposure_control_else_the_period() {
        let mut cam = CameraConfig::default();
        assert_eq!(configured_exposure_us(&cam), None);
        cam.controls.insert("Exposure (Absolute)".into(), 150);
        assert_eq!(
            configured_exposure_us(&cam),
            None,
            "auto exposure: not fixed"
        );
        cam.controls.insert("Exposure, Auto".into(), 1);
        assert_eq!(configured_exposure_us(&cam), Some(15_000.0));
        cam.controls.clear();
        cam.controls.insert("Auto Exposure".into(), 1);
        cam.controls.insert("Exposure Time, Absolute".into(), 80);
        assert_eq!(configured_exposure_us(&cam), Some(8_000.0));
        cam.exposure_us = 5_000;
        assert_eq!(
            configured_exposure_us(&cam),
            Some(5_000.0),
            "the config wins"
        );
    }

    #[test]
    fn pixhawk_time_is_unknown_until_the_zero_is_set_once() {
        let z = PixhawkZero::default();
        assert_eq!(z.pixhawk_us(1_000), None);
        z.set(400.4);
        assert_eq!(z.pixhawk_us(1_000), Some(600));
        z.set(9_999.0);
        assert_eq!(z.pixhawk_us(1_000), Some(600), "set once");
    }
}
