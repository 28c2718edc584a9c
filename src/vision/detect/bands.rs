//! Amortised ACQUIRE: when a whole-frame search costs more than a frame's budget
//! ([`super::DetectorConfig::acquire_budget_mi`]), consecutive frames search it a band of rows at a
//! time, each band's pass reaching far enough beyond its rows to see whole any ball centred in them.

use super::Detector;
use crate::vision::circle::Search;
use crate::vision::image::Rect;

/// Cortex-A8 instructions per working pixel of a whole-frame pass (classify, close and open, blur,
/// edges, votes, peaks and fits): 22.4 M over the 307 k working pixels of a 1280x720 frame's passes,
/// measured with `scripts/arm-icount.sh` (median of 41 frames, 8181297).
const INSTRUCTIONS_PER_WORKING_PIXEL: f64 = 73.0;

/// The estimated cost of these searches, millions of Cortex-A8 instructions.
pub fn search_cost_mi(searches: &[Search]) -> f64 {
    let px: usize = searches
        .iter()
        .map(|s| s.rect.w.div_ceil(s.step.max(1)) * s.rect.h.div_ceil(s.step.max(1)))
        .sum();
    px as f64 * INSTRUCTIONS_PER_WORKING_PIXEL / 1e6
}

/// The bands a search of cost `cost_mi` needs under `budget_mi` (one when there is no budget).
pub fn bands_for(cost_mi: f64, budget_mi: f32) -> usize {
    if !(budget_mi.is_finite() && budget_mi > 0.0) {
        return 1;
    }
    (cost_mi / budget_mi as f64).ceil().clamp(1.0, 16.0) as usize
}

impl Detector {
    /// The whole-frame search ([`Detector::acquire_searches_into`]), or, when it exceeds the
    /// budget, band `band` (taken modulo the number of bands) of it: band b holds the centres in
    /// rows `b h / n .. (b + 1) h / n`, and each pass reaches 2.2 of its largest radius (and two
    /// steps) beyond them, its rows starting on its own grid. Returns the number of bands.
    pub fn acquire_band_into(
        &self,
        width: usize,
        height: usize,
        band: usize,
        out: &mut Vec<Search>,
    ) -> usize {
        self.acquire_searches_into(width, height, out);
        let n = bands_for(search_cost_mi(out), self.cfg.acquire_budget_mi);
        if n <= 1 {
            return 1;
        }
        let b = band % n;
        let (c0, c1) = (b * height / n, ((b + 1) * height / n).min(height));
        for s in out.iter_mut() {
            let step = s.step.max(1);
            let reach = (2.2 * s.r_max + 2.0 * step as f32).ceil() as usize;
            let y0 = c0.saturating_sub(reach) / step * step;
            let y1 = (c1 + reach).min(height);
            s.rect = Rect {
                x: 0,
                y: y0,
                w: width,
                h: y1 - y0,
            };
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::detect::{Classifier, DetectorConfig};

    fn detector(budget: f32) -> Detector {
        let cfg = DetectorConfig {
            acquire_budget_mi: budget,
            ..DetectorConfig::default()
        };
        Detector::new(cfg, Classifier::bundled())
    }

    #[test]
    fn without_a_budget_or_within_it_the_frame_is_searched_whole() {
        let mut out = Vec::new();
        assert_eq!(detector(0.0).acquire_band_into(1920, 1080, 3, &mut out), 1);
        assert!(out.iter().all(|s| s.rect == Rect::full(1920, 1080)));
        assert_eq!(detector(30.0).acquire_band_into(640, 480, 1, &mut out), 1);
        assert!(out.iter().all(|s| s.rect == Rect::full(640, 480)));
    }

    #[test]
    fn bands_cover_every_centre_on_the_whole_frames_grid_and_each_fits_the_budget() {
        let d = detector(30.0);
        let mut whole = Vec::new();
        d.acquire_searches_into(1920, 1080, &mut whole);
        let mut out = Vec::new();
        let n = d.acquire_band_into(1920, 1080, 0, &mut out);
        assert!(n >= 2, "{n}");
        for b in 0..n {
            d.acquire_band_into(1920, 1080, b, &mut out);
            let (c0, c1) = (b * 1080 / n, (b + 1) * 1080 / n);
            for s in &out {
                let reach = (2.2 * s.r_max) as usize;
                assert!(s.rect.y <= c0.saturating_sub(reach), "band {b}: {s:?}");
                assert!(
                    s.rect.y + s.rect.h >= (c1 + reach).min(1080),
                    "band {b}: {s:?}"
                );
            }
        }
        for b in 0..n {
            d.acquire_band_into(1920, 1080, b, &mut out);
            for (s, w) in out.iter().zip(&whole) {
                assert_eq!((s.step, s.r_min, s.r_max), (w.step, w.r_min, w.r_max));
                assert!(s.rect.y.is_multiple_of(s.step), "{s:?}");
            }
            let cost = search_cost_mi(&out);
            assert!(cost <= 30.0 * 1.35, "band {b} of {n}: {cost} M");
        }
    }
}
