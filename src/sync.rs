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
mod timing;
mod watcher;

pub use search::LED_SEARCH_BLOCK_PX;
pub use timing::{frame_period_us, Exposure};
pub use watcher::{LedOutcome, LedWatcher};

use crate::vision::image::{Image, PixelFormat, Rect};
use serde::Serialize;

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

/// A region's brightness step: where it is and how clear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    /// The first frame clearly lit.
    pub first: usize,
    /// The off level (relative brightness).
    pub off: f64,
    /// On level less off level.
    pub step: f64,
    /// Brightness noise (one sigma, same units).
    pub noise: f64,
    /// step / noise.
    pub contrast: f64,
    /// Frames (other than the two around the step) further than a quarter step from their side's
    /// level, as a fraction of all: 0 for a power LED, large for something moving through.
    pub unsteady: f64,
    /// The region's brightest luma before (median) and after (median) the step.
    pub peak_off: f64,
    /// See `peak_off`.
    pub peak_on: f64,
}

/// The least contrast (step over noise) a step must have.
pub(crate) const MIN_CONTRAST: f64 = 8.0;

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

/// The lasting brightness step in `samples`, when there is a clear one: at least 3 frames each side,
/// contrast at least [`MIN_CONTRAST`], and the level staying up.
pub(crate) fn find_step(samples: &[LedSample]) -> Option<Step> {
    let n = samples.len();
    if n < 6 {
        return None;
    }
    let rel = relative(samples);
    // The split k (first "on" frame) that maximises the step between the medians before and after.
    let mut best: Option<(f64, usize, f64, f64)> = None;
    for k in 3..n - 2 {
        let off = median(&mut rel[..k].to_vec());
        let on = median(&mut rel[k..].to_vec());
        if best.is_none_or(|b| on - off > b.0) {
            best = Some((on - off, k, off, on));
        }
    }
    let (step, split, off, on) = best?;
    if step <= 0.0 {
        return None;
    }
    // Noise: the spread (median absolute deviation) on each side of the split, the larger of the
    // two, at least a quarter of a level.
    let mut dev_off: Vec<f64> = rel[..split].iter().map(|v| (v - off).abs()).collect();
    let mut dev_on: Vec<f64> = rel[split..].iter().map(|v| (v - on).abs()).collect();
    let noise = (1.4826 * median(&mut dev_off).max(median(&mut dev_on))).max(0.25);
    let contrast = step / noise;
    // The first lit frame: clearly above the off level, and followed by frames that stay above the
    // middle (a flash or a passing reflection is not the power LED).
    let mid = off + 0.5 * step;
    let first = (1..n).find(|&i| {
        rel[i] > off + 3.0 * noise
            && rel[i..].iter().filter(|&&v| v > mid).count() * 10 >= (n - i) * 9
    })?;
    if contrast < MIN_CONTRAST || first < 3 || n - first < 3 {
        return None;
    }
    let level = |i: usize| if i < first { off } else { on };
    let wild = (0..n)
        .filter(|&i| i + 1 != first && i != first)
        .filter(|&i| (rel[i] - level(i)).abs() > 0.25 * step)
        .count();
    let peaks = |r: std::ops::Range<usize>| {
        median(&mut samples[r].iter().map(|s| s.peak).collect::<Vec<_>>())
    };
    Some(Step {
        first,
        off,
        step,
        noise,
        contrast,
        unsteady: wild as f64 / n as f64,
        peak_off: peaks(0..first - 1),
        peak_on: peaks(first + 1..n),
    })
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
