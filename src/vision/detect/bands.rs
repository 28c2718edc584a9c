//! Amortised ACQUIRE: when a whole-frame search costs more than a frame's budget
//! ([`super::DetectorConfig::acquire_budget_mi`]), consecutive frames search it a band of rows at a
//! time, each band's pass reaching far enough beyond its rows to see whole any ball centred in them.

use super::Detector;
use crate::vision::circle::Search;
use crate::vision::image::Rect;

/// Cortex-A8 instructions per working pixel of a whole-frame pass (classify, close and open, blur,
/// edges, votes, peaks and fits), from `scripts/arm-icount.sh` over the bundled sample's ACQUIRE
/// frames divided by their passes' working pixels (docs/performance.md).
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

/// Cortex-A8 instructions per pixel of a frame's rows down to the last one decoded, for the
/// entropy (Huffman) decoding no crop or scale avoids. Counted under qemu by
/// `scripts/decode-cost.sh` (docs/performance.md), as every constant here: recount them there when
/// the decoder changes.
const ENTROPY_PER_FRAME_PIXEL: f64 = 13.9;

/// Cortex-A8 instructions per pixel of a DCT-scaled copy at 1/`scale` (scaled inverse DCT,
/// upsampling and colour conversion), the decode stage less its entropy decoding
/// (`scripts/arm-icount.sh --format mjpeg`, docs/performance.md). A 1/4 copy pays a reduced inverse
/// DCT per block for a quarter of the pixels of a 1/2 one, so it costs more per pixel.
fn scaled_idct_per_copy_pixel(scale: usize) -> f64 {
    match scale {
        8.. => 160.0,
        4..=7 => 231.0,
        _ => 126.0,
    }
}

/// Cortex-A8 instructions per pixel of a full-resolution decode beyond its entropy decoding
/// (inverse DCT, upsampling and colour conversion), by `scripts/decode-cost.sh`.
const FULL_IDCT_PER_PIXEL: f64 = 73.9;

/// The share of ACQUIRE's budget a sweep keeps for decoding its candidates' regions at full
/// resolution (each region pays the entropy decoding of the rows above it again): the sweep's
/// frames are planned to the rest.
const REGION_SHARE: f64 = 0.15;

/// Bands at most for one pass.
const MAX_BANDS: usize = 16;

/// The estimated cost, millions of Cortex-A8 instructions, of decoding these regions of a frame
/// `width` pixels wide at full resolution, each in its own pass: its pixels, and the entropy
/// decoding of every row down to its last.
pub fn regions_cost_mi(regions: &[Rect], width: usize) -> f64 {
    regions
        .iter()
        .map(|r| {
            ENTROPY_PER_FRAME_PIXEL * (width * (r.y + r.h)) as f64
                + FULL_IDCT_PER_PIXEL * (r.w * r.h) as f64
        })
        .sum::<f64>()
        / 1e6
}

/// The part of a budget a frame's decode and searches are planned to ([`REGION_SHARE`]).
fn planned(budget_mi: f64) -> f64 {
    budget_mi * (1.0 - REGION_SHARE)
}

/// The estimated cost, millions of Cortex-A8 instructions, of a frame decoded with libjpeg-turbo at
/// a DCT scale ([`super::scaled`]) for these searches: the entropy decoding down to their last row,
/// the scaled inverse DCT of their rows and the searches (the candidates' regions, decoded at full
/// resolution when there are any, are not counted).
pub fn scaled_frame_cost_mi(searches: &[Search], width: usize) -> f64 {
    let scale = super::scaled::scale_for(searches).max(1);
    let y0 = searches.iter().map(|s| s.rect.y).min().unwrap_or(0);
    let y1 = searches
        .iter()
        .map(|s| s.rect.y + s.rect.h)
        .max()
        .unwrap_or(0);
    let copy_px = width.div_ceil(scale) * (y1.saturating_sub(y0)).div_ceil(scale);
    let decode = ENTROPY_PER_FRAME_PIXEL * (width * y1) as f64
        + scaled_idct_per_copy_pixel(scale) * copy_px as f64;
    decode / 1e6 + search_cost_mi(searches)
}

/// How far beyond a centre a pass must see to see whole any ball of its radii centred there, with
/// its ring and the blur's margin: 2.2 of its largest radius and two steps.
pub fn pass_reach(search: &Search) -> usize {
    (2.2 * search.r_max + 2.0 * search.step.max(1) as f32).ceil() as usize
}

/// `search` (one pass of a whole-frame search) for the centres in rows `c0..c1`: the pass reaching
/// [`pass_reach`] beyond them, its rows starting on its own grid.
fn centre_band(search: &Search, height: usize, (c0, c1): (usize, usize)) -> Search {
    let step = search.step.max(1);
    let reach = pass_reach(search);
    let y0 = c0.saturating_sub(reach) / step * step;
    let y1 = (c1.min(height) + reach).min(height);
    Search {
        rect: Rect {
            x: search.rect.x,
            y: y0,
            w: search.rect.w,
            h: y1 - y0,
        },
        ..*search
    }
}

/// Band `b` of `n` equal bands of `search`: the centres in rows `b h / n .. (b + 1) h / n`.
fn band_of(search: &Search, height: usize, b: usize, n: usize) -> Search {
    let n = n.max(1);
    centre_band(search, height, (b * height / n, (b + 1) * height / n))
}

/// The end of the band of centres that starts at row `c0`: as far down as the band's frame
/// ([`scaled_frame_cost_mi`]) fits `budget_mi`, and at least `1 / MAX_BANDS` of the frame. A band
/// lower down pays for the entropy decoding of every row above it, so the bands grow thinner
/// towards the bottom.
fn band_end(search: &Search, (width, height): (usize, usize), budget_mi: f64, c0: usize) -> usize {
    let least = (c0 + height.div_ceil(MAX_BANDS).max(search.step)).min(height);
    let fits = |c1: usize| {
        scaled_frame_cost_mi(&[centre_band(search, height, (c0, c1))], width) <= budget_mi
    };
    if !fits(least) {
        return least;
    }
    let (mut lo, mut hi) = (least, height);
    while lo < hi {
        let mid = (lo + hi).div_ceil(2);
        if fits(mid) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    lo
}

/// The bands of centres of one pass ([`band_end`] from the top), `visit`ed in order as
/// (index, first row, one past the last) until it returns true; returns how many there are.
fn pass_bands(
    search: &Search,
    size: (usize, usize),
    budget_mi: f64,
    mut visit: impl FnMut(usize, (usize, usize)) -> bool,
) -> usize {
    let (mut c0, mut n) = (0, 0);
    while c0 < size.1 {
        let c1 = band_end(search, size, budget_mi, c0);
        if visit(n, (c0, c1)) {
            return n + 1;
        }
        n += 1;
        c0 = c1;
    }
    n
}

/// How a whole-frame search is swept over consecutive frames decoded at a DCT scale: the passes
/// from `coarse` on searched whole in one frame, then each finer pass in its own bands.
struct Sweep {
    coarse: usize,
    /// Bands of each pass before `coarse`.
    bands: [usize; 8],
    /// The budget the frames are planned to.
    budget_mi: f64,
}

impl Sweep {
    /// The frames are planned to the budget less the regions' share ([`REGION_SHARE`]). A band
    /// reaching the bottom row pays for the entropy decoding of the whole frame, which no crop
    /// avoids: where that floor leaves less than a third of the planned budget for the rest, the
    /// plan raises it to the floor and that third.
    fn plan(whole: &[Search], (width, height): (usize, usize), budget_mi: f64) -> Sweep {
        let floor = ENTROPY_PER_FRAME_PIXEL * (width * height) as f64 / 1e6;
        let budget_mi = planned(budget_mi);
        let budget_mi = budget_mi.max(floor + budget_mi / 3.0);
        let mut coarse = whole.len().saturating_sub(1);
        while coarse > 0 && scaled_frame_cost_mi(&whole[coarse - 1..], width) <= budget_mi {
            coarse -= 1;
        }
        // More fine passes than the plan holds (settings far from the defaults) go to the coarse frame.
        let coarse = coarse.min(8);
        let mut bands = [1; 8];
        for (i, s) in whole.iter().enumerate().take(coarse) {
            bands[i] = pass_bands(s, (width, height), budget_mi, |_, _| false);
        }
        Sweep {
            coarse,
            bands,
            budget_mi,
        }
    }

    fn frames(&self) -> usize {
        1 + self.bands[..self.coarse].iter().sum::<usize>()
    }
}

impl Detector {
    /// [`Detector::acquire_band_into`] for frames decoded at a DCT scale by libjpeg-turbo, where a
    /// frame's cost is mostly its decoding ([`scaled_frame_cost_mi`]): when the whole-frame search
    /// and its decoding exceed the budget, frame 0 of a sweep searches the coarsest passes whole
    /// (as many as fit the budget, on a copy at the largest scale their steps allow), and each
    /// following frame one finer pass in one band of rows, as many bands as that pass needs for
    /// each to fit, the coarser of the finer passes first. `frame` is taken modulo the sweep's
    /// length, which is returned; every search of a frame is at one scale
    /// ([`Detector::scale_for`]).
    pub fn acquire_sweep_into(
        &self,
        width: usize,
        height: usize,
        frame: usize,
        out: &mut Vec<Search>,
    ) -> usize {
        self.acquire_searches_into(width, height, out);
        let budget = self.cfg.acquire_budget_mi as f64;
        if !(budget.is_finite() && budget > 0.0)
            || scaled_frame_cost_mi(out, width) <= planned(budget)
        {
            return 1;
        }
        let sweep = Sweep::plan(out, (width, height), budget);
        let n = sweep.frames();
        let mut f = frame % n;
        if f == 0 {
            out.drain(..sweep.coarse);
            return n;
        }
        f -= 1;
        // The finer passes from the coarsest down: a ball big enough for a coarser pass is found
        // in fewer frames, and the finest pass's many bands come last.
        for (i, &bands) in sweep.bands[..sweep.coarse].iter().enumerate().rev() {
            if f < bands {
                let mut rows = (0, height);
                pass_bands(&out[i], (width, height), sweep.budget_mi, |b, r| {
                    rows = r;
                    b == f
                });
                let pass = centre_band(&out[i], height, rows);
                out.clear();
                out.push(pass);
                return n;
            }
            f -= bands;
        }
        n
    }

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
        for s in out.iter_mut() {
            *s = band_of(s, height, band % n, n);
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::detect::{Classifier, DetectorConfig};

    /// A detector with this budget and the board build's radius floor (in either build).
    fn detector(budget: f32) -> Detector {
        let cfg = DetectorConfig {
            acquire_budget_mi: budget,
            min_radius_px: 5.0,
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

    /// Every centre row of every pass of the whole-frame search is in some frame of the sweep, with
    /// the pass's full reach around it; each frame is at one scale; every frame's estimate fits the
    /// budget at 1280x720. At 1920x1080, where the entropy decoding of the whole frame alone is
    /// nearly the budget, the plan's budget is that floor and a third of the budget: the median
    /// frame fits it, and the thinnest bands at the bottom stay within 30 % over it.
    #[test]
    fn a_sweep_covers_every_pass_and_row_and_its_frames_fit_the_budget() {
        let d = detector(30.0);
        for (w, h, budget, over) in [(1280, 720, 30.0, 1.0), (1920, 1080, 28.9 + 10.0, 1.3)] {
            let mut whole = Vec::new();
            d.acquire_searches_into(w, h, &mut whole);
            assert!(scaled_frame_cost_mi(&whole, w) > 30.0);
            let mut out = Vec::new();
            let n = d.acquire_sweep_into(w, h, 0, &mut out);
            assert!(n >= 2, "{w}x{h}: {n}");
            let mut covered = vec![vec![false; h]; whole.len()];
            let mut costs = Vec::new();
            for f in 0..n {
                assert_eq!(d.acquire_sweep_into(w, h, f + n, &mut out), n);
                assert!(!out.is_empty());
                let cost = scaled_frame_cost_mi(&out, w);
                eprintln!("{w}x{h} frame {f} of {n}: {cost:.1} M, {out:?}");
                assert!(cost <= budget * over, "{w}x{h} frame {f}: {cost} M");
                costs.push(cost);
                let scale = super::super::scaled::scale_for(&out);
                assert!(scale >= 2, "{out:?}");
                for s in &out {
                    let i = whole
                        .iter()
                        .position(|p| (p.step, p.r_min, p.r_max) == (s.step, s.r_min, s.r_max))
                        .expect("a pass of the whole search");
                    let reach = (2.2 * s.r_max) as usize;
                    let (y0, y1) = (s.rect.y, s.rect.y + s.rect.h);
                    for (c, row) in covered[i].iter_mut().enumerate() {
                        let top_ok = y0 == 0 || c >= y0 + reach;
                        let bottom_ok = y1 == h || c + reach < y1;
                        *row |= top_ok && bottom_ok;
                    }
                }
            }
            costs.sort_by(f64::total_cmp);
            assert!(costs[n / 2] <= budget, "{w}x{h}: median {} M", costs[n / 2]);
            for (i, rows) in covered.iter().enumerate() {
                let missed = rows.iter().filter(|c| !**c).count();
                assert_eq!(missed, 0, "{w}x{h}: pass {i} misses {missed} rows");
            }
        }
        // Within the budget, or without one, the frame is searched whole.
        let mut out = Vec::new();
        assert_eq!(detector(0.0).acquire_sweep_into(1920, 1080, 5, &mut out), 1);
        assert_eq!(
            detector(400.0).acquire_sweep_into(1920, 1080, 5, &mut out),
            1
        );
        assert!(out.iter().all(|s| s.rect == Rect::full(1920, 1080)));
    }
}
