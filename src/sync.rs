//! Pixhawk time from the power LED: the tracking camera films the Pixhawk's LED at start-up, and
//! Pixhawk log time zero is a fixed delay (about 340 ms; the 2015 code used 343.67 ms) after it lights.
//!
//! The LED is a small region whose brightness steps up and stays up. Its brightness is taken relative
//! to the frame's overall brightness (so auto-exposure and a lit scene move both together), and the
//! step is found as the split that best separates "off" from "on" ([`find_led_on`]). Each frame
//! integrates light over its exposure `[t, t + E]`, one frame period `P` apart: a frame lit for a
//! fraction f of its exposure is a fraction f of the way from off to on. The on-time is the posterior
//! over the frames around the step ([`timing`]): inside an exposure it is placed to within the
//! brightness noise; in the gap between exposures (`P - E`, when the exposure is shorter than the
//! period) nothing is seen, so the sigma says so. A saturated LED is no longer linear in how long it
//! was lit; its frames then only bound the on-time.
//!
//! Without a region the LED is searched for ([`search`]): a small, steady, saturating step — a block
//! dark and steady, then bright and steady, its brightest pixel near saturation, with no change around
//! it (not part of something large or moving). Anything else, or two such steps at different times, is
//! "not found": a wrong sync is worse than none.

mod search;
pub mod startup;
mod step;
mod timing;
mod watcher;

pub use search::LED_SEARCH_BLOCK_PX;
pub use timing::{frame_period_us, Exposure};
pub use watcher::{LedOutcome, LedWatcher};

use crate::vision::image::{Image, PixelFormat, Rect};
use serde::Serialize;
pub(crate) use step::{find_step, Step};

/// The luma of a pixel.
fn luma(img: &Image, x: usize, y: usize) -> f64 {
    let c = img.channels(x, y);
    match img.format {
        PixelFormat::Rgb24 => 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64,
        _ => c[0] as f64,
    }
}

/// Mean luma of a rectangle, sampled on a grid of at most ~32x32 points.
pub fn mean_luma(img: &Image, r: Rect) -> f64 {
    region_luma(img, r).0
}

/// Mean and brightest luma of a rectangle, sampled on a grid of at most ~32x32 points.
pub fn region_luma(img: &Image, r: Rect) -> (f64, f64) {
    let sx = (r.w / 32).max(1);
    let sy = (r.h / 32).max(1);
    let (mut s, mut n, mut peak) = (0.0, 0usize, 0.0f64);
    for y in (r.y..(r.y + r.h).min(img.height)).step_by(sy) {
        for x in (r.x..(r.x + r.w).min(img.width)).step_by(sx) {
            let v = luma(img, x, y);
            s += v;
            peak = peak.max(v);
            n += 1;
        }
    }
    if n == 0 {
        (0.0, 0.0)
    } else {
        (s / n as f64, peak)
    }
}

/// Each frame's overall brightness: what the LED's brightness is measured against.
pub fn scene_luma(frames: &[(i64, Image)]) -> Vec<f64> {
    frames
        .iter()
        .map(|(_, img)| mean_luma(img, Rect::full(img.width, img.height)))
        .collect()
}

/// The sync samples of `roi` over `frames`, given their [`scene_luma`].
pub fn led_samples(frames: &[(i64, Image)], roi: Rect, scene: &[f64]) -> Vec<LedSample> {
    frames
        .iter()
        .zip(scene)
        .map(|((t, img), &scene)| {
            let (led, peak) = region_luma(img, roi);
            LedSample {
                t_us: *t,
                led,
                scene,
                peak,
            }
        })
        .collect()
}

/// One frame's measurements for the sync.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedSample {
    /// Frame time, µs (start of exposure).
    pub t_us: i64,
    /// Brightness of the LED region (mean luma).
    pub led: f64,
    /// Brightness of the whole frame.
    pub scene: f64,
    /// The brightest luma in the LED region.
    pub peak: f64,
}

/// The result of a sync.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LedSync {
    /// Index (in the samples) of the first frame with the LED on.
    pub frame: usize,
    /// Estimated LED-on time, µs, in the frames' clock.
    pub led_on_us: f64,
    /// One-sigma uncertainty of `led_on_us`, µs.
    pub sigma_us: f64,
    /// Pixhawk log time zero in the frames' clock, µs (`led_on_us` + the configured delay).
    pub pixhawk_zero_us: f64,
    /// How clearly the step stands out: (on − off) / noise.
    pub contrast: f64,
    /// The frame period the estimate assumed, µs.
    pub period_us: f64,
    /// The exposure the estimate assumed, µs.
    pub exposure_us: f64,
}

/// The median of `v` (reordered); 0 when empty.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Relative brightness of each sample: the region against the whole frame, as a ratio, so an
/// exposure or gain change (which scales both) cancels.
pub(crate) fn relative(samples: &[LedSample]) -> Vec<f64> {
    samples
        .iter()
        .map(|s| 100.0 * s.led / s.scene.max(1.0))
        .collect()
}

/// Finds the LED-on step in per-frame samples of the LED's region. `exposure` is how the frames were
/// exposed; `delay_us` the LED-to-log-zero delay. Returns `None` when no clear step is found (fewer
/// than 3 frames on each side, or contrast below 8 sigma).
pub fn find_led_on(samples: &[LedSample], exposure: Exposure, delay_us: f64) -> Option<LedSync> {
    let step = find_step(samples)?;
    let (led_on_us, sigma_us) = timing::on_time(samples, &step, exposure);
    Some(LedSync {
        frame: step.first,
        led_on_us,
        sigma_us,
        pixhawk_zero_us: led_on_us + delay_us,
        contrast: step.contrast,
        period_us: exposure.period_us,
        exposure_us: exposure.exposure_us,
    })
}

#[cfg(test)]
mod tests;
