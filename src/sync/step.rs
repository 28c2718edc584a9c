//! A region's brightness step: where "off" ends and "on" begins, the levels either side of it as
//! they are at the step (auto-exposure drifts them, and a clipped LED drifts against the scene), and
//! the noise about those levels.

use super::{median, relative, LedSample};

/// The least contrast (step over noise) a step must have.
pub(crate) const MIN_CONTRAST: f64 = 8.0;
/// The levels either side of the step are fitted over at most this many frames next to it.
const LEVEL_FRAMES: usize = 8;
/// The least noise (relative units): brightness is quantised.
const MIN_NOISE: f64 = 0.25;

/// A straight line through a side's brightness, frame index to relative brightness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Level {
    /// Brightness at frame 0.
    pub at0: f64,
    /// Change per frame.
    pub slope: f64,
}

impl Level {
    /// A constant level.
    pub fn flat(v: f64) -> Level {
        Level { at0: v, slope: 0.0 }
    }

    /// The level at frame `j`.
    pub fn at(&self, j: usize) -> f64 {
        self.at0 + self.slope * j as f64
    }

    /// The robust (Theil-Sen) line through `rel[range]`; flat (the median) for fewer than 3 frames.
    fn fit(rel: &[f64], range: std::ops::Range<usize>) -> Level {
        let pts: Vec<(f64, f64)> = range.map(|j| (j as f64, rel[j])).collect();
        if pts.len() < 3 {
            return Level::flat(median(&mut pts.iter().map(|p| p.1).collect::<Vec<_>>()));
        }
        let mut slopes: Vec<f64> = pts
            .iter()
            .enumerate()
            .flat_map(|(a, p)| pts[a + 1..].iter().map(move |q| (q.1 - p.1) / (q.0 - p.0)))
            .collect();
        let slope = median(&mut slopes);
        let at0 = median(&mut pts.iter().map(|p| p.1 - slope * p.0).collect::<Vec<_>>());
        Level { at0, slope }
    }
}

/// A region's brightness step: where it is and how clear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    /// The first frame with any light: `split - 1` when that frame is lit partly, else `split`.
    pub first: usize,
    /// The first frame nearer the on level than the off level.
    pub split: usize,
    /// The off level (relative brightness, median before the split).
    pub off: f64,
    /// On level less off level (medians).
    pub step: f64,
    /// The off level near the step, as a line.
    pub off_line: Level,
    /// The on level near the step, as a line.
    pub on_line: Level,
    /// Brightness noise about the levels near the step (one sigma, same units).
    pub noise: f64,
    /// The step at the split over the noise.
    pub contrast: f64,
    /// Frames (other than the two around the split) further than a quarter step from their side's
    /// level, as a fraction of all: 0 for a power LED, large for something moving through.
    pub unsteady: f64,
    /// The region's brightest luma before (median) and after (median) the step.
    pub peak_off: f64,
    /// See `peak_off`.
    pub peak_on: f64,
}

impl Step {
    /// How lit frame `j` looks: 0 at the off level, 1 at the on level (the levels near the step).
    pub fn lit(&self, rel: &[f64], j: usize) -> f64 {
        let (off, on) = (self.off_line.at(j), self.on_line.at(j));
        (rel[j] - off) / (on - off).max(f64::EPSILON)
    }
}

/// Sum of absolute deviations of `v` from its median.
fn spread(v: &[f64]) -> f64 {
    let m = median(&mut v.to_vec());
    v.iter().map(|x| (x - m).abs()).sum()
}

/// The split (first "on" frame, at least 3 frames each side) of the two-level fit with the least
/// absolute deviation.
fn best_split(rel: &[f64]) -> Option<usize> {
    (3..=rel.len().checked_sub(3)?)
        .map(|k| (k, spread(&rel[..k]) + spread(&rel[k..])))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// The lasting brightness step in `samples`, when there is a clear one: at least 3 frames each side,
/// contrast at least [`MIN_CONTRAST`], and the level staying up.
pub(crate) fn find_step(samples: &[LedSample]) -> Option<Step> {
    let n = samples.len();
    if n < 6 {
        return None;
    }
    let rel = relative(samples);
    let split = best_split(&rel)?;
    let off = median(&mut rel[..split].to_vec());
    let on = median(&mut rel[split..].to_vec());
    let step = on - off;
    if step <= 0.0 {
        return None;
    }
    // The levels near the step, from the frames beside it (not the two that may be partly lit).
    let off_range = split.saturating_sub(1 + LEVEL_FRAMES)..split - 1;
    let on_range = split + 1..(split + 1 + LEVEL_FRAMES).min(n);
    let off_line = Level::fit(&rel, off_range.clone());
    let on_line = Level::fit(&rel, on_range.clone());
    let mut residuals: Vec<f64> = off_range
        .map(|j| (rel[j] - off_line.at(j)).abs())
        .chain(on_range.map(|j| (rel[j] - on_line.at(j)).abs()))
        .collect();
    let noise = (1.4826 * median(&mut residuals)).max(MIN_NOISE);
    let local_step = on_line.at(split) - off_line.at(split);
    let contrast = local_step / noise;
    // The level must stay up: nine in ten frames from the split on above the middle.
    let mid = off + 0.5 * step;
    let stays = rel[split..].iter().filter(|&&v| v > mid).count() * 10 >= (n - split) * 9;
    if !stays || contrast < MIN_CONTRAST {
        return None;
    }
    let partly = rel[split - 1] - off_line.at(split - 1) > 3.0 * noise;
    let first = if partly { split - 1 } else { split };
    let level = |i: usize| if i < split { off } else { on };
    let wild = (0..n)
        .filter(|&i| i + 1 != split && i != split)
        .filter(|&i| (rel[i] - level(i)).abs() > 0.25 * step)
        .count();
    let peaks = |r: std::ops::Range<usize>| {
        median(&mut samples[r].iter().map(|s| s.peak).collect::<Vec<_>>())
    };
    Some(Step {
        first,
        split,
        off,
        step,
        off_line,
        on_line,
        noise,
        contrast,
        unsteady: wild as f64 / n as f64,
        peak_off: peaks(0..split - 1),
        peak_on: peaks(split + 1..n),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(rel: &[f64]) -> Vec<LedSample> {
        rel.iter()
            .enumerate()
            .map(|(k, &led)| LedSample {
                t_us: k as i64 * 33_333,
                led,
                scene: 100.0,
                peak: led + 20.0,
            })
            .collect()
    }

    #[test]
    fn a_drifting_off_level_does_not_pull_the_step_early() {
        // The off level creeps up (auto-exposure against a clipped region), then the LED steps.
        let mut rel: Vec<f64> = (0..19).map(|k| 67.1 + 0.08 * k as f64).collect();
        rel.extend(std::iter::repeat_n(114.1, 21));
        let st = find_step(&samples(&rel)).expect("a step");
        assert_eq!((st.split, st.first), (19, 19), "{st:?}");
        assert!(st.noise < 0.5, "{st:?}");
    }

    #[test]
    fn the_levels_at_the_step_follow_the_drift_of_each_side() {
        // The on level drifts up 0.3 a frame: the first lit frame is fully lit at the level then.
        let mut rel = vec![100.0; 10];
        rel.extend((10..40).map(|k| 140.0 + 0.3 * (k - 10) as f64));
        let s = samples(&rel);
        let st = find_step(&s).expect("a step");
        assert_eq!(st.first, 10);
        assert!((st.lit(&relative(&s), 10) - 1.0).abs() < 0.01, "{st:?}");
    }

    #[test]
    fn a_partly_lit_frame_is_the_first_and_the_level_must_stay_up() {
        let mut rel = vec![50.0; 10];
        rel.push(62.0);
        rel.extend(std::iter::repeat_n(100.0, 10));
        let st = find_step(&samples(&rel)).expect("a step");
        assert_eq!((st.split, st.first), (11, 10), "{st:?}");
        assert!((st.lit(&relative(&samples(&rel)), 10) - 0.24).abs() < 0.01);
        // Up for a while, then back down: a passing light, not the LED.
        rel.extend(std::iter::repeat_n(50.0, 6));
        assert_eq!(find_step(&samples(&rel)), None);
    }
}
