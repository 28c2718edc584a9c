//! The start-up LED sync in the loop: the Pixhawk's power LED filmed over the first frames gives
//! Pixhawk log time zero; once found, the logger re-stamps what it wrote and the laser thread stamps
//! what it reads.

use super::logger::{LogMsg, LogQueue};
use crate::config::SyncConfig;
use crate::sync::{LedOutcome, LedWatcher};
use crate::vision::image::{Image, Rect};
use gimbal::clock::Timestamp;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// Without an ROI the LED is searched for in blocks of this many pixels.
const LED_SEARCH_BLOCK_PX: usize = 16;
/// The camera's exposure time assumed by the sub-frame LED-on estimate, µs (a 30 fps frame).
const EXPOSURE_US: f64 = 33_333.0;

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
    /// A syncer as configured (it watches nothing when the sync is off); `sync.json` goes to `run_dir`.
    pub fn new(cfg: &SyncConfig, run_dir: &Path, pixhawk: PixhawkZero) -> LedSyncer {
        let watcher = cfg.enabled.then(|| {
            let roi = cfg.led_roi.map(|[x, y, w, h]| Rect { x, y, w, h });
            LedWatcher::new(
                roi,
                LED_SEARCH_BLOCK_PX,
                cfg.frames,
                EXPOSURE_US,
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
            serde_json::json!({"sync": {"led_roi": [r.x, r.y, r.w, r.h], "led_frame": s.frame, "led_on_us": s.led_on_us.round(), "sigma_us": s.sigma_us.round(), "pixhawk_zero_us": s.pixhawk_zero_us.round()}}),
            Some(s.pixhawk_zero_us),
        ),
        LedOutcome::NotFound => (
            serde_json::json!({"sync": {"found": false, "frames": frames}}),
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
    fn pixhawk_time_is_unknown_until_the_zero_is_set_once() {
        let z = PixhawkZero::default();
        assert_eq!(z.pixhawk_us(1_000), None);
        z.set(400.4);
        assert_eq!(z.pixhawk_us(1_000), Some(600));
        z.set(9_999.0);
        assert_eq!(z.pixhawk_us(1_000), Some(600), "set once");
    }
}
