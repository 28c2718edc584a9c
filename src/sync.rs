//! Pixhawk time from the power LED: the tracking camera films the Pixhawk's LED at start-up, and
//! Pixhawk log time zero is a fixed delay (about 340 ms; the 2015 code used 343.67 ms) after it lights.
//!
//! The LED is a small region whose brightness steps up and stays up. Its brightness is taken relative
//! to the frame's overall brightness (so auto-exposure and a lit scene move both together), the step
//! is found as the split that best separates "off" from "on", and the on-time is placed inside the first
//! lit frame's exposure from how lit that frame is: a frame exposed for T that is lit for a fraction f of
//! it (brightness a fraction f of the way from off to on) saw the LED come on at `t + (1 - f) T`.

pub mod startup;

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
    let sx = (r.w / 32).max(1);
    let sy = (r.h / 32).max(1);
    let (mut s, mut n) = (0.0, 0usize);
    for y in (r.y..(r.y + r.h).min(img.height)).step_by(sy) {
        for x in (r.x..(r.x + r.w).min(img.width)).step_by(sx) {
            s += luma(img, x, y);
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        s / n as f64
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
        .map(|((t, img), &scene)| LedSample {
            t_us: *t,
            led: mean_luma(img, roi),
            scene,
        })
        .collect()
}

/// One frame's measurements for the sync.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedSample {
    /// Frame time, µs (start of exposure).
    pub t_us: i64,
    /// Brightness of the LED region.
    pub led: f64,
    /// Brightness of the whole frame.
    pub scene: f64,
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
}

/// Finds the LED-on step in per-frame samples. `exposure_us` is the frame's exposure (the frame period
/// when unknown); `delay_us` the LED-to-log-zero delay. Returns `None` when no clear step is found
/// (fewer than 3 frames on each side, or contrast below 5 sigma).
pub fn find_led_on(samples: &[LedSample], exposure_us: f64, delay_us: f64) -> Option<LedSync> {
    let n = samples.len();
    if n < 6 {
        return None;
    }
    // Relative brightness: the LED region against the whole frame, as a ratio, so an exposure or gain
    // change (which scales both) cancels.
    let rel: Vec<f64> = samples
        .iter()
        .map(|s| 100.0 * s.led / s.scene.max(1.0))
        .collect();
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    // The split k (first "on" frame) that maximises the step between the medians before and after,
    // requiring the level to stay up (a flash is not a power LED).
    let mut best: Option<(f64, usize, f64, f64)> = None;
    for k in 3..n - 2 {
        let off = med(&mut rel[..k].to_vec());
        let on = med(&mut rel[k..].to_vec());
        let step = on - off;
        if best.is_none_or(|b| step > b.0) {
            best = Some((step, k, off, on));
        }
    }
    let (step, split, off, _) = best?;
    if step <= 0.0 {
        return None;
    }
    // Noise: the spread (median absolute deviation) on each side of the split, the larger of the two,
    // at least a quarter of a level. A power LED is steady off and steady on; a region something moves
    // through (a ball, an arm) is not.
    let on_level = med(&mut rel[split..].to_vec());
    let mut dev: Vec<f64> = rel[..split].iter().map(|v| (v - off).abs()).collect();
    let mut dev_on: Vec<f64> = rel[split..].iter().map(|v| (v - on_level).abs()).collect();
    let noise = (1.4826 * med(&mut dev).max(med(&mut dev_on))).max(0.25);
    let contrast = step / noise;
    // The first lit frame: clearly above the off level, and followed by frames that stay above the
    // middle (a flash or a passing reflection is not the power LED).
    let mid = off + 0.5 * step;
    let first = (1..n).find(|&i| {
        rel[i] > off + 3.0 * noise
            && rel[i..].iter().filter(|&&v| v > mid).count() * 10 >= (n - i) * 9
    })?;
    if contrast < 8.0 || first < 3 || n - first < 3 {
        return None;
    }
    let f = ((rel[first] - off) / step).clamp(0.0, 1.0);
    let t = samples[first].t_us as f64;
    let led_on_us = t + (1.0 - f) * exposure_us;
    // Uncertainty: the brightness noise mapped onto the exposure; a fully lit first frame only says the
    // LED came on between the previous frame's end and this frame's start.
    let gap = t - (samples[first - 1].t_us as f64 + exposure_us);
    let mut sigma_us = (noise / step * exposure_us).hypot(if f > 0.98 {
        gap.max(0.0) / 12f64.sqrt()
    } else {
        0.0
    });
    // A saturated LED region is no longer linear in how long it was lit: the sub-frame estimate then
    // only places the step within the frame.
    let on_level = samples[first..].iter().map(|s| s.led).fold(0.0, f64::max);
    if on_level >= 250.0 {
        sigma_us = sigma_us.max(exposure_us / 12f64.sqrt());
    }
    Some(LedSync {
        frame: first,
        led_on_us,
        sigma_us,
        pixhawk_zero_us: led_on_us + delay_us,
        contrast,
    })
}

/// Finds the LED automatically: on a grid of blocks, the one whose brightness (against the frame's)
/// shows the strongest lasting step. `frames` are (t_us, image) pairs of the start-up.
pub fn find_led_roi(frames: &[(i64, Image)], block: usize) -> Option<Rect> {
    let (w, h) = (frames.first()?.1.width, frames.first()?.1.height);
    let block = block.max(2);
    // The whole-frame brightness is the same for every block: once per frame.
    let scene = scene_luma(frames);
    let mut best: Option<(f64, Rect)> = None;
    for by in (0..h.saturating_sub(block - 1)).step_by(block) {
        for bx in (0..w.saturating_sub(block - 1)).step_by(block) {
            let r = Rect {
                x: bx,
                y: by,
                w: block,
                h: block,
            };
            if let Some(sync) = find_led_on(&led_samples(frames, r, &scene), 33_333.0, 0.0) {
                if best.is_none_or(|b| sync.contrast > b.0) {
                    best = Some((sync.contrast, r));
                }
            }
        }
    }
    let coarse = best?.1;
    // Tighten to the pixels that brightened most, around the best block.
    let (first, last) = (&frames[0].1, &frames[frames.len() - 1].1);
    let x0 = coarse.x.saturating_sub(block);
    let y0 = coarse.y.saturating_sub(block);
    let x1 = (coarse.x + 2 * block).min(w);
    let y1 = (coarse.y + 2 * block).min(h);
    let ratio =
        mean_luma(last, Rect::full(w, h)).max(1.0) / mean_luma(first, Rect::full(w, h)).max(1.0);
    let gain: Vec<(usize, usize, f64)> = (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| (x, y)))
        .map(|(x, y)| (x, y, luma(last, x, y) - ratio * luma(first, x, y)))
        .collect();
    let top = gain.iter().map(|g| g.2).fold(f64::MIN, f64::max);
    let lit: Vec<&(usize, usize, f64)> = gain.iter().filter(|g| g.2 >= 0.5 * top).collect();
    let (lx0, ly0) = (
        lit.iter().map(|g| g.0).min()?,
        lit.iter().map(|g| g.1).min()?,
    );
    let (lx1, ly1) = (
        lit.iter().map(|g| g.0).max()?,
        lit.iter().map(|g| g.1).max()?,
    );
    Some(Rect {
        x: lx0,
        y: ly0,
        w: lx1 - lx0 + 1,
        h: ly1 - ly0 + 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames of a scene with a 6x6 LED that comes on at `on_us`; exposure = the frame period; the
    /// scene brightness drifts (auto-exposure) and carries noise.
    fn frames(on_us: f64, drift: f64, bright: f64, noise: f64) -> Vec<(i64, Image)> {
        let (w, h, period) = (64usize, 48usize, 33_333.0);
        let mut rng = 7u64;
        let mut rnd = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        (0..40)
            .map(|k| {
                let t = k as f64 * period;
                let lit = ((t + period - on_us) / period).clamp(0.0, 1.0);
                let gain = 1.0 + drift * (k as f64 / 40.0);
                let mut data = vec![0u8; w * h * 3];
                for y in 0..h {
                    for x in 0..w {
                        let base = bright + 30.0 * ((x + y) % 7) as f64 / 7.0;
                        // The LED adds up to 70 grey levels: bright, but below saturation even on a bright scene.
                        let led = if (40..46).contains(&x) && (10..16).contains(&y) {
                            70.0 * lit
                        } else {
                            0.0
                        };
                        let v = ((base + led) * gain + noise * rnd()).clamp(0.0, 255.0) as u8;
                        data[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[v, v, v]);
                    }
                }
                (
                    t as i64,
                    Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap(),
                )
            })
            .collect()
    }

    fn sync(fr: &[(i64, Image)], roi: Rect) -> LedSync {
        find_led_on(&led_samples(fr, roi, &scene_luma(fr)), 33_333.0, 343_670.0).expect("a step")
    }

    #[test]
    fn the_on_time_is_found_to_within_5_ms_at_30_fps() {
        let roi = Rect {
            x: 40,
            y: 10,
            w: 6,
            h: 6,
        };
        for (on, drift, bright, noise) in [
            (351_000.0, 0.0, 60.0, 2.0),
            (366_666.0, 0.15, 60.0, 3.0),
            (372_500.0, -0.2, 150.0, 3.0),
            (400_010.0, 0.1, 110.0, 6.0),
        ] {
            let fr = frames(on, drift, bright, noise);
            let s = sync(&fr, roi);
            assert!((s.led_on_us - on).abs() <= 5_000.0, "on {on}: got {s:?}");
            assert!((s.pixhawk_zero_us - s.led_on_us - 343_670.0).abs() < 1e-6);
            assert!(
                s.sigma_us < 5_000.0 || (s.led_on_us - on).abs() <= s.sigma_us * 3.0,
                "{s:?}"
            );
        }
    }

    #[test]
    fn the_led_is_found_without_a_roi_even_in_a_bright_drifting_scene() {
        let fr = frames(380_000.0, 0.15, 140.0, 3.0);
        let roi = find_led_roi(&fr, 6).unwrap();
        assert_eq!(
            roi,
            Rect {
                x: 40,
                y: 10,
                w: 6,
                h: 6
            }
        );
        let s = sync(&fr, roi);
        assert!((s.led_on_us - 380_000.0).abs() <= 5_000.0, "{s:?}");
    }

    #[test]
    fn a_saturated_led_says_its_estimate_is_coarse() {
        let t: Vec<f64> = (0..12).map(|k| k as f64 * 33_333.0).collect();
        let s: Vec<LedSample> = t
            .iter()
            .enumerate()
            .map(|(k, &t)| LedSample {
                t_us: t as i64,
                led: if k >= 6 { 255.0 } else { 40.0 },
                scene: 40.0,
            })
            .collect();
        let r = find_led_on(&s, 33_333.0, 0.0).unwrap();
        assert_eq!(r.frame, 6);
        assert!(r.sigma_us >= 33_333.0 / 12f64.sqrt() - 1.0, "{r:?}");
    }

    #[test]
    fn no_led_no_answer() {
        let fr = frames(1e12, 0.2, 100.0, 3.0);
        let s = led_samples(
            &fr,
            Rect {
                x: 40,
                y: 10,
                w: 6,
                h: 6,
            },
            &scene_luma(&fr),
        );
        assert_eq!(find_led_on(&s, 33_333.0, 0.0), None);
    }
}

/// What the LED watcher decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LedOutcome {
    /// The LED came on in `roi`.
    Found {
        /// The region it was seen in.
        roi: Rect,
        /// When it came on, and Pixhawk time zero.
        sync: LedSync,
    },
    /// No clear LED-on step in the frames watched.
    NotFound,
}

/// Watches the first frames of a run for the LED, keeping only block brightnesses (not the frames).
#[derive(Debug, Clone)]
pub struct LedWatcher {
    roi: Option<Rect>,
    block: usize,
    max_frames: usize,
    exposure_us: f64,
    delay_us: f64,
    times: Vec<i64>,
    scene: Vec<f64>,
    blocks: Vec<Vec<f64>>,
    grid: Vec<Rect>,
    result: Option<LedOutcome>,
}

impl LedWatcher {
    /// Watches `max_frames` frames; the LED in `roi`, or searched on a grid of `block`-pixel blocks.
    pub fn new(
        roi: Option<Rect>,
        block: usize,
        max_frames: usize,
        exposure_us: f64,
        delay_us: f64,
    ) -> Self {
        LedWatcher {
            roi,
            block: block.max(4),
            max_frames,
            exposure_us,
            delay_us,
            times: Vec::new(),
            scene: Vec::new(),
            blocks: Vec::new(),
            grid: Vec::new(),
            result: None,
        }
    }

    /// Takes one frame; returns the sync once, when the watched frames are all in.
    pub fn push(&mut self, t_us: i64, img: &Image) -> Option<LedOutcome> {
        if self.result.is_some() {
            return None;
        }
        if self.grid.is_empty() {
            self.grid = match self.roi {
                Some(r) => vec![r],
                None => (0..img.height / self.block)
                    .flat_map(|j| (0..img.width / self.block).map(move |i| (i, j)))
                    .map(|(i, j)| Rect {
                        x: i * self.block,
                        y: j * self.block,
                        w: self.block,
                        h: self.block,
                    })
                    .collect(),
            };
            self.blocks = vec![Vec::with_capacity(self.max_frames); self.grid.len()];
        }
        self.times.push(t_us);
        self.scene
            .push(mean_luma(img, Rect::full(img.width, img.height)));
        for (k, r) in self.grid.iter().enumerate() {
            self.blocks[k].push(mean_luma(img, *r));
        }
        if self.times.len() < self.max_frames {
            return None;
        }
        self.finish()
    }

    /// Decides with the frames seen so far (when the input ends before `max_frames`); once only.
    pub fn finish(&mut self) -> Option<LedOutcome> {
        if self.result.is_some() {
            return None;
        }
        let mut best: Option<(Rect, LedSync)> = None;
        for (k, r) in self.grid.iter().enumerate() {
            let s: Vec<LedSample> = (0..self.times.len())
                .map(|i| LedSample {
                    t_us: self.times[i],
                    led: self.blocks[k][i],
                    scene: self.scene[i],
                })
                .collect();
            if let Some(sync) = find_led_on(&s, self.exposure_us, self.delay_us) {
                if best.is_none_or(|b| sync.contrast > b.1.contrast) {
                    best = Some((*r, sync));
                }
            }
        }
        self.blocks.clear();
        let outcome = match best {
            Some((roi, sync)) => LedOutcome::Found { roi, sync },
            None => LedOutcome::NotFound,
        };
        self.result = Some(outcome);
        Some(outcome)
    }
}

#[cfg(test)]
mod watcher_tests {
    use super::*;

    #[test]
    fn the_watcher_finds_the_led_from_block_brightness_alone() {
        let (w, h) = (64usize, 48usize);
        let on_us = 12.0 * 33_333.0 + 10_000.0;
        let mut watch = LedWatcher::new(None, 8, 30, 33_333.0, 343_670.0);
        let mut out = None;
        for k in 0..30 {
            let t = k as f64 * 33_333.0;
            let lit = ((t + 33_333.0 - on_us) / 33_333.0).clamp(0.0, 1.0);
            let mut data = vec![0u8; w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let v = 80.0
                        + 20.0 * ((x * 7 + y * 3) % 5) as f64 / 5.0
                        + if (24..32).contains(&x) && (16..24).contains(&y) {
                            90.0 * lit
                        } else {
                            0.0
                        };
                    data[(y * w + x) * 3..(y * w + x) * 3 + 3].fill(v as u8);
                }
            }
            let img = Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap();
            if let Some(r) = watch.push(t as i64, &img) {
                out = Some(r);
            }
        }
        let Some(LedOutcome::Found { roi, sync: s }) = out else {
            panic!("not found: {out:?}")
        };
        assert_eq!(
            roi,
            Rect {
                x: 24,
                y: 16,
                w: 8,
                h: 8
            }
        );
        assert!((s.led_on_us - on_us).abs() <= 5_000.0, "{s:?}");
    }
}
