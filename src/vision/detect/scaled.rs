//! The whole-frame search on a frame decoded at a reduced scale (libjpeg-turbo's scaled inverse
//! DCT): each pass classifies the small copy at its step divided by the scale, so it works on the
//! same grid of working pixels as on the whole frame; only the regions its circles need are then
//! decoded at full resolution, and the circles are checked, refined and given their features there,
//! on the same kind of pixels as a whole-frame decode gives them.

use super::bands::{regions_cost_mi, scaled_frame_cost_mi};
use super::{fill_and_ring, Candidate, Detector, Probe, Scored, Stage};
use crate::vision::circle::{Circle, Search};
use crate::vision::hough::{CircleFit, Edge};
use crate::vision::image::{Image, Rect};
use crate::vision::morphology::BitPlane;

/// The current frame at full resolution, decoded a region at a time on request.
pub trait FullRes {
    /// The full-resolution frame: its size is the frame's, and only the regions decoded so far
    /// hold its pixels.
    fn full(&self) -> &Image;
    /// Decodes these regions (full-frame pixels) of the current frame into [`FullRes::full`].
    ///
    /// # Errors
    /// [`RegionDecodeError`]: why the frame could not be decoded.
    fn decode_regions(&mut self, regions: &[Rect]) -> Result<(), RegionDecodeError>;
}

/// Why regions of the current frame could not be decoded at full resolution.
#[derive(Debug, thiserror::Error)]
pub enum RegionDecodeError {
    /// The frame was decoded whole, not at a reduced scale: there is nothing to decode from.
    #[error("the last frame was not decoded at a reduced scale")]
    NotScaled,
    /// The decoder refused the frame's data (its own error, kept).
    #[error("decoding a region of the frame: {0}")]
    Decoder(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// What a pass on the small copy leaves for the checks at full resolution.
#[derive(Default)]
pub(super) struct KeptPass {
    raw: BitPlane,
    edges: Vec<Edge>,
    fits: Vec<CircleFit>,
    /// Which fits are checked at full resolution ([`Detector::choose`]).
    chosen: Vec<bool>,
    search: Option<Search>,
}

/// A fit of a pass on the copy, with its rank there.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pick {
    rank: f32,
    pass: usize,
    fit: usize,
}

fn decode_cost(r: &Rect, frame_width: usize) -> f64 {
    regions_cost_mi(std::slice::from_ref(r), frame_width)
}

/// Merges regions while decoding two as one costs less than decoding them apart (overlapping
/// regions always merge), so the entropy decoding is repeated as little as it pays.
pub(super) fn merge_regions(regions: &mut Vec<Rect>, frame_width: usize) {
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for i in 0..regions.len() {
            for j in i + 1..regions.len() {
                let (a, b) = (&regions[i], &regions[j]);
                let saving = decode_cost(a, frame_width) + decode_cost(b, frame_width)
                    - decode_cost(&a.union(b), frame_width);
                if saving > 0.0 && best.is_none_or(|(s, _, _)| saving > s) {
                    best = Some((saving, i, j));
                }
            }
        }
        let Some((_, i, j)) = best else { break };
        regions[i] = regions[i].union(&regions[j]);
        regions.swap_remove(j);
    }
    regions.sort_by_key(|r| (r.y, r.x));
}

/// `regions` merged ([`merge_regions`]) into `out`.
fn merged_into(out: &mut Vec<Rect>, regions: &[Rect], frame_width: usize) {
    out.clear();
    out.extend_from_slice(regions);
    merge_regions(out, frame_width);
}

/// The largest scale of 1, 2, 4 and 8 that divides the step and the origin of every search.
pub fn scale_for(searches: &[Search]) -> usize {
    [8, 4, 2]
        .into_iter()
        .find(|&k| {
            searches.iter().all(|s| {
                s.step.is_multiple_of(k) && s.rect.x.is_multiple_of(k) && s.rect.y.is_multiple_of(k)
            })
        })
        .unwrap_or(1)
}

/// `search` on the copy reduced by `scale`: the same working grid, in the copy's pixels.
fn on_copy(search: &Search, scale: usize, copy: &Image) -> Search {
    let r = search.rect;
    let (x, y) = (r.x / scale, r.y / scale);
    Search {
        rect: Rect {
            x,
            y,
            w: r.w.div_ceil(scale).min(copy.width.saturating_sub(x)),
            h: r.h.div_ceil(scale).min(copy.height.saturating_sub(y)),
        },
        step: search.step / scale,
        r_min: search.r_min / scale as f32,
        r_max: search.r_max / scale as f32,
        ..*search
    }
}

impl Detector {
    /// The scale a frame may be decoded at for these searches ([`scale_for`]).
    pub fn scale_for(searches: &[Search]) -> usize {
        scale_for(searches)
    }

    /// [`Detector::detect_in`] on a frame decoded at 1/`scale` (`copy`), its full resolution
    /// decoded where the candidates need it (`frame`).
    ///
    /// # Errors
    /// When a region could not be decoded.
    pub fn detect_in_scaled(
        &mut self,
        copy: &Image,
        scale: usize,
        frame: &mut dyn FullRes,
        searches: &[Search],
        probe: &mut dyn Probe,
    ) -> Result<Option<Circle>, RegionDecodeError> {
        let mut scored = std::mem::take(&mut self.scratch.scored);
        let done = self.candidates_scaled_into(copy, scale, frame, searches, probe, &mut scored);
        let bar = self.verifier.bar();
        let accepted = |c: &Circle| c.p_ball as f64 >= bar.for_radius(c.r);
        let best = super::most_likely(scored.iter().map(|s| s.circle), accepted);
        self.scratch.scored = scored;
        done.map(|_| best)
    }

    /// [`Detector::candidates_into`] on a frame decoded at 1/`scale` (`copy`): the passes run on
    /// the copy; the circles that pass the mask's own checks (coverage, ring) get their regions
    /// decoded at full resolution in `frame`, where the rest of the checks, the refinement and the
    /// features see them. A scale that does not divide every search's grid decodes the whole frame
    /// and searches it as [`Detector::candidates_into`] does.
    ///
    /// # Errors
    /// When a region could not be decoded.
    pub fn candidates_scaled_into(
        &mut self,
        copy: &Image,
        scale: usize,
        frame: &mut dyn FullRes,
        searches: &[Search],
        probe: &mut dyn Probe,
        out: &mut Vec<Scored>,
    ) -> Result<(), RegionDecodeError> {
        out.clear();
        let (width, height) = (frame.full().width, frame.full().height);
        if scale == 0 || !scale_for(searches).is_multiple_of(scale) {
            probe.stage(Stage::Decode);
            frame.decode_regions(&[Rect::full(width, height)])?;
            probe.end();
            self.candidates_into(frame.full(), searches, probe, out);
            return Ok(());
        }
        let whole = Rect::full(width, height);
        if self.cfg.light_correction && searches.iter().any(|s| s.rect == whole) {
            probe.stage(Stage::Classify);
            self.correct_light(copy);
        }
        let mut kept = std::mem::take(&mut self.scratch.kept);
        let mut regions = std::mem::take(&mut self.scratch.regions);
        let mut picks = std::mem::take(&mut self.scratch.picks);
        picks.clear();
        for (i, s) in searches.iter().enumerate() {
            if kept.len() <= i {
                kept.push(KeptPass::default());
            }
            self.keep_pass(copy, scale, (i, s), probe, &mut kept[i], &mut picks);
        }
        let mut chosen = std::mem::take(&mut self.scratch.chosen_regions);
        let allowance = self.regions_allowance_mi(searches, width);
        self.choose(
            &mut kept[..searches.len()],
            &mut picks,
            (width, height, allowance),
            (&mut regions, &mut chosen),
        );
        self.scratch.picks = picks;
        self.scratch.chosen_regions = chosen;
        probe.stage(Stage::Decode);
        let decoded = frame.decode_regions(&regions);
        probe.end();
        if decoded.is_ok() {
            self.check_kept(frame.full(), &mut kept[..searches.len()], probe, out);
        }
        self.scratch.kept = kept;
        self.scratch.regions = regions;
        probe.end();
        decoded
    }

    /// One pass of `search` on the copy: its mask, edges and the fits that pass the mask's checks
    /// are kept, each with its rank as the checks judge it on the copy ([`f32::MIN`] when it fails
    /// them there), in `picks`.
    fn keep_pass(
        &mut self,
        copy: &Image,
        scale: usize,
        (i, search): (usize, &Search),
        probe: &mut dyn Probe,
        keep: &mut KeptPass,
        picks: &mut Vec<Pick>,
    ) {
        keep.fits.clear();
        keep.search = Some(*search);
        let on = on_copy(search, scale, copy);
        if !self.fits_of(copy, &on, 0, probe) {
            return;
        }
        let classifier = self.active();
        let table = classifier.table(copy.format.colour_space());
        for f in &self.scratch.fits {
            if f.coverage < self.cfg.min_coverage * 0.8
                || fill_and_ring(&self.raw, f.x, f.y, f.r).1 > self.cfg.max_ring
            {
                continue;
            }
            let rank = self.check_fit(copy, table, &on, f).map_or(f32::MIN, |c| {
                self.rank(&Circle {
                    r: c.r * scale as f32,
                    ..c
                })
            });
            picks.push(Pick {
                rank,
                pass: i,
                fit: keep.fits.len(),
            });
            keep.fits.push(*f);
        }
        // The pass's buffers are kept by exchanging them with the ones kept last time.
        std::mem::swap(&mut keep.raw, &mut self.raw);
        std::mem::swap(&mut keep.edges, &mut self.edges);
        probe.end();
    }

    /// What the regions of a frame searched with `searches` may cost to decode, millions of
    /// Cortex-A8 instructions: what ACQUIRE's budget leaves after the frame's own decode and
    /// searches ([`scaled_frame_cost_mi`]); unlimited without a budget.
    fn regions_allowance_mi(&self, searches: &[Search], width: usize) -> f64 {
        let budget = f64::from(self.cfg.acquire_budget_mi);
        if !(budget.is_finite() && budget > 0.0) {
            return f64::INFINITY;
        }
        (budget - scaled_frame_cost_mi(searches, width)).max(0.0)
    }

    /// Keeps the fits worth checking at full resolution: of those that pass the checks on the copy,
    /// the `max_refine + 2` best ranked there, as many as the frame can decode within `allowance`
    /// (the best one always). A frame where none passes decodes nothing more. Their regions (what
    /// the checks, the refinement and the features read, out to 1.8 r of a refined radius up to
    /// 1.2 r, and two working pixels more) go to `chosen`, and merged, where one pass costs less
    /// than two ([`merge_regions`]), to `regions`: what the frame decodes.
    fn choose(
        &self,
        kept: &mut [KeptPass],
        picks: &mut [Pick],
        (width, height, allowance): (usize, usize, f64),
        (regions, chosen): (&mut Vec<Rect>, &mut Vec<Rect>),
    ) {
        picks.sort_unstable_by(|a, b| {
            b.rank
                .total_cmp(&a.rank)
                .then((a.pass, a.fit).cmp(&(b.pass, b.fit)))
        });
        for k in kept.iter_mut() {
            k.chosen.clear();
            k.chosen.resize(k.fits.len(), false);
        }
        chosen.clear();
        regions.clear();
        let passed = picks.iter().filter(|p| p.rank > f32::MIN);
        for p in passed.take(self.cfg.max_refine + 2) {
            let k = &mut kept[p.pass];
            let (Some(s), f) = (k.search, k.fits[p.fit]) else {
                continue;
            };
            let step = s.step.max(1) as f32;
            let (x, y, r) = (
                s.rect.x as f32 + f.x * step,
                s.rect.y as f32 + f.y * step,
                f.r * step,
            );
            let Some(reg) = Rect::around(x, y, 2.2 * r + 2.0 * step + 4.0, width, height) else {
                continue;
            };
            chosen.push(reg);
            merged_into(regions, chosen, width);
            if chosen.len() > 1 && regions_cost_mi(regions, width) > allowance {
                chosen.pop();
                merged_into(regions, chosen, width);
                continue;
            }
            k.chosen[p.fit] = true;
        }
    }

    /// The checks of the kept fits at full resolution, then the refinement and the verifier.
    fn check_kept(
        &mut self,
        img: &Image,
        kept: &mut [KeptPass],
        probe: &mut dyn Probe,
        out: &mut Vec<Scored>,
    ) {
        let mut coarse = std::mem::take(&mut self.scratch.coarse);
        coarse.clear();
        let classifier = self.active();
        let table = classifier.table(img.format.colour_space());
        probe.stage(Stage::Hough);
        for k in kept.iter_mut() {
            let Some(search) = k.search else { continue };
            // The checks read the pass's own mask and edges.
            std::mem::swap(&mut self.raw, &mut k.raw);
            std::mem::swap(&mut self.edges, &mut k.edges);
            for (fit, _) in k.fits.iter().zip(&k.chosen).filter(|(_, c)| **c) {
                if let Some(circle) = self.check_fit(img, table, &search, fit) {
                    coarse.push(Candidate {
                        circle,
                        search,
                        votes: 0,
                    });
                }
            }
            std::mem::swap(&mut self.raw, &mut k.raw);
            std::mem::swap(&mut self.edges, &mut k.edges);
        }
        probe.end();
        self.score_into(img, &mut coarse, probe, out);
        self.scratch.coarse = coarse;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlapping_regions_merge_and_distant_ones_stay_apart() {
        let mut r = vec![Rect::new(100, 100, 50, 50), Rect::new(120, 110, 50, 50)];
        merge_regions(&mut r, 1280);
        assert_eq!(r, vec![Rect::new(100, 100, 70, 60)]);
        // A small region at the top and one far away at the bottom: their union would decode far
        // more pixels than the top one's rows of entropy-coded data cost a second time.
        let mut r = vec![Rect::new(1200, 600, 40, 40), Rect::new(0, 0, 40, 40)];
        merge_regions(&mut r, 1280);
        assert_eq!(
            r,
            vec![Rect::new(0, 0, 40, 40), Rect::new(1200, 600, 40, 40)]
        );
        // One region right above another: merging saves the entropy decoding of the rows above.
        let mut r = vec![Rect::new(600, 100, 80, 80), Rect::new(600, 200, 80, 80)];
        merge_regions(&mut r, 1280);
        assert_eq!(r, vec![Rect::new(600, 100, 80, 180)]);
    }

    #[test]
    fn the_scale_divides_every_step_and_origin() {
        let s = |x: usize, step: usize| Search {
            rect: Rect::new(x, 0, 64, 64),
            step,
            r_min: 1.0,
            r_max: 4.0,
            max_candidates: 1,
            seeded: false,
        };
        assert_eq!(scale_for(&[s(0, 2), s(0, 4), s(0, 8)]), 2);
        assert_eq!(scale_for(&[s(0, 8), s(0, 16)]), 8);
        assert_eq!(scale_for(&[s(4, 8)]), 4);
        assert_eq!(scale_for(&[s(0, 3)]), 1);
    }
}
