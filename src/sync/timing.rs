//! When the LED came on, inside the frames around its step: the posterior of the on-time given how
//! lit each frame is, the frames' exposure windows and the brightness noise.

use super::{relative, LedSample, Step};
use serde::Serialize;

/// How the frames were exposed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Exposure {
    /// Time between frames, µs.
    pub period_us: f64,
    /// How long each frame integrates light, µs (at most the period).
    pub exposure_us: f64,
}

impl Exposure {
    /// Frames `period_us` apart, each exposed for `exposure_us` (`None` or 0: the whole period;
    /// never more than the period).
    pub fn new(period_us: f64, exposure_us: Option<f64>) -> Exposure {
        let period_us = if period_us.is_finite() && period_us > 0.0 {
            period_us
        } else {
            33_333.0
        };
        let exposure_us = exposure_us
            .filter(|e| e.is_finite() && *e > 0.0)
            .map_or(period_us, |e| e.min(period_us));
        Exposure {
            period_us,
            exposure_us,
        }
    }
}

/// The frames' period from their timestamps: the median of the positive gaps (`None` for fewer than
/// two frames).
pub fn frame_period_us(times: &[i64]) -> Option<f64> {
    let mut gaps: Vec<f64> = times
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64)
        .filter(|g| *g > 0.0)
        .collect();
    (!gaps.is_empty()).then(|| super::median(&mut gaps))
}

/// A region whose brightest pixel reaches this luma once on is saturated: its brightness no longer
/// grows in proportion to how long it was lit.
const SATURATED_LUMA: f64 = 250.0;
/// Brightness is not exactly linear in light (compression, rounding): the lit fraction is trusted to
/// this much at best, whatever the noise.
const MIN_FRACTION_SIGMA: f64 = 0.03;
/// Points of the on-time grid.
const GRID: usize = 8000;

/// The on-time (posterior mean, µs) and its one-sigma uncertainty (posterior spread, µs). The
/// frames from two before the split to the one after it each say how long they were lit, against
/// the levels either side as they are at the step; a saturated region's frames only bound it (lit
/// at least as soon as they look, and at all when brighter than off).
pub(crate) fn on_time(samples: &[LedSample], st: &Step, ex: Exposure) -> (f64, f64) {
    let e = ex.exposure_us;
    let rel = relative(samples);
    let sigma_f = (1.0 / st.contrast.max(f64::EPSILON)).max(MIN_FRACTION_SIGMA);
    let saturated = st.peak_on >= SATURATED_LUMA;
    let window = st.split.saturating_sub(2)..(st.split + 2).min(samples.len());
    let frames: Vec<(f64, f64)> = window
        .clone()
        .map(|j| (samples[j].t_us as f64, st.lit(&rel, j)))
        .collect();
    // From the start of the first of these frames to the end of the last one's exposure: the
    // likelihood itself rules out what the frames contradict.
    let lo = samples[window.start].t_us as f64;
    let hi = samples[window.end - 1].t_us as f64 + e;
    let dt = (hi - lo) / GRID as f64;
    let log_l: Vec<(f64, f64)> = (0..=GRID)
        .map(|i| {
            let t = lo + i as f64 * dt;
            let chi2: f64 = frames
                .iter()
                .map(|&(tj, m)| {
                    let f = ((tj + e - t) / e).clamp(0.0, 1.0);
                    // Saturated: a lit frame looks at least as lit as it was, never less.
                    let r = if saturated && f > 0.0 {
                        (m - f).min(0.0)
                    } else {
                        m - f
                    };
                    (r / sigma_f).powi(2)
                })
                .sum();
            (t, -0.5 * chi2)
        })
        .collect();
    posterior_moments(&log_l)
}

/// Mean and standard deviation of a distribution given as (value, log weight) on an even grid.
fn posterior_moments(log_l: &[(f64, f64)]) -> (f64, f64) {
    let top = log_l.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    let (mut w, mut m1, mut m2) = (0.0, 0.0, 0.0);
    for &(t, l) in log_l {
        let p = (l - top).exp();
        w += p;
        m1 += p * t;
        m2 += p * t * t;
    }
    let mean = m1 / w;
    let var = (m2 / w - mean * mean).max(0.0);
    // The grid's own resolution is the least uncertainty.
    let step = log_l
        .get(1)
        .zip(log_l.first())
        .map_or(0.0, |(b, a)| b.0 - a.0);
    (mean, var.sqrt().max(step))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sync::step::Level;

    fn samples(levels: &[(f64, f64)], period: f64) -> Vec<LedSample> {
        levels
            .iter()
            .enumerate()
            .map(|(k, &(led, peak))| LedSample {
                t_us: (k as f64 * period) as i64,
                led,
                scene: 100.0,
                peak,
            })
            .collect()
    }

    fn step(first: usize) -> Step {
        Step {
            first,
            split: first,
            off: 20.0,
            step: 100.0,
            off_line: Level::flat(20.0),
            on_line: Level::flat(120.0),
            noise: 0.5,
            contrast: 200.0,
            unsteady: 0.0,
            peak_off: 30.0,
            peak_on: 200.0,
        }
    }

    #[test]
    fn a_half_lit_frame_places_the_led_in_the_middle_of_its_exposure() {
        // 10 ms exposures every 40 ms; frame 3 (120..130 ms) half lit: on at 125 ms.
        let lv: Vec<(f64, f64)> = [20.0, 20.0, 20.0, 70.0, 120.0, 120.0]
            .iter()
            .map(|&v| (v, v + 10.0))
            .collect();
        let s = samples(&lv, 40_000.0);
        let (t, sd) = on_time(&s, &step(3), Exposure::new(40_000.0, Some(10_000.0)));
        assert!((t - 125_000.0).abs() < 300.0, "{t}");
        assert!(sd < 500.0 && sd > 10.0, "{sd}");
    }

    #[test]
    fn a_fully_lit_first_frame_puts_the_led_in_the_gap_with_its_width_as_sigma() {
        // Frame 2 (80..90 ms) dark, frame 3 (120..130) fully lit: on in the 30 ms gap 90..120.
        let lv: Vec<(f64, f64)> = [20.0, 20.0, 20.0, 120.0, 120.0, 120.0]
            .iter()
            .map(|&v| (v, v + 10.0))
            .collect();
        let s = samples(&lv, 40_000.0);
        let (t, sd) = on_time(&s, &step(3), Exposure::new(40_000.0, Some(10_000.0)));
        assert!((t - 105_000.0).abs() < 1_500.0, "{t}");
        let flat = 30_000.0 / 12f64.sqrt();
        assert!((sd - flat).abs() < 0.15 * flat, "{sd} vs {flat}");
    }

    #[test]
    fn a_saturated_frame_only_bounds_the_on_time() {
        // Saturated: frame 3 at the on level may have been lit for any part of its exposure.
        let lv = [
            (20.0, 40.0),
            (20.0, 40.0),
            (20.0, 40.0),
            (120.0, 255.0),
            (120.0, 255.0),
            (120.0, 255.0),
        ];
        let s = samples(&lv, 33_333.0);
        let mut st = step(3);
        st.peak_on = 255.0;
        let (t, sd) = on_time(&s, &st, Exposure::new(33_333.0, None));
        // Anywhere in frame 3's exposure, 100..133 ms.
        assert!((t - 116_666.0).abs() < 2_000.0, "{t}");
        assert!(sd > 0.8 * 33_333.0 / 12f64.sqrt(), "{sd}");
    }

    #[test]
    fn the_exposure_is_never_longer_than_the_period_and_zero_means_all_of_it() {
        assert_eq!(Exposure::new(66_667.0, None).exposure_us, 66_667.0);
        assert_eq!(Exposure::new(66_667.0, Some(0.0)).exposure_us, 66_667.0);
        assert_eq!(
            Exposure::new(33_333.0, Some(50_000.0)).exposure_us,
            33_333.0
        );
        assert_eq!(
            Exposure::new(33_333.0, Some(15_000.0)).exposure_us,
            15_000.0
        );
        assert_eq!(
            frame_period_us(&[0, 66_667, 133_333, 200_000]),
            Some(66_667.0)
        );
        assert_eq!(frame_period_us(&[5]), None);
    }
}
