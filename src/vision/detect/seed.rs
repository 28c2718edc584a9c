//! The seeded fine pass: a whole-frame search's full-resolution pass (the far ball's radii) runs
//! only around the pixels a half-resolution classification finds ball-coloured.
//!
//! Why it loses nothing: the samples are the fine pass's own mask on the even rows and columns, and
//! every pixel's centre lies within √2 px of one of those: a ball of radius 2.5 px or more always
//! has a sample at least a pixel inside its edge, where its colour is its own, and a ball the fine
//! pass reports has most of its inside in that mask. Around every sample the fine pass sees
//! everything a ball of its largest radius needs ([`pass_reach`]); its peaks are chosen over all the
//! rectangles as over the whole (`tests/seeded_pass.rs` compares the two).

use super::bands::pass_reach;
use super::{Detector, Probe, Stage};
use crate::vision::circle::Search;
use crate::vision::classify::classify_into;
use crate::vision::hough::Peak;
use crate::vision::image::{Image, Rect};
use crate::vision::morphology::BitPlane;

/// The side of the blocks the seeds are gathered in, full-frame pixels: `SAMPLES` bits of a
/// half-resolution mask word span one block. Small blocks fit the squares to the seeds closely.
const BLOCK: usize = 8;
/// Half-resolution samples across a block.
const SAMPLES: usize = BLOCK / 2;
/// Blocks per mask word.
const PARTS: usize = 64 / SAMPLES;
/// One block's bits of a mask word.
const PART_MASK: u64 = (1 << SAMPLES) - 1;

/// The seed's buffers, kept so that nothing is allocated per frame once they have grown.
#[derive(Debug, Default)]
pub(super) struct SeedScratch {
    /// The fine pass's mask at half resolution.
    mask: BitPlane,
    /// The rectangle `mask` is of, when a step-2 pass lent it ([`SeedScratch::borrow_mask`]).
    lent: Option<Rect>,
    /// Per block of the search's rectangle: 1 where a sample seeds it.
    blocks: Vec<u8>,
    /// The block grid's width.
    bw: usize,
    /// The rectangles of the seeds' squares, in blocks ([`SeedScratch::squares`]).
    squares: Vec<[usize; 4]>,
    /// The rectangles the fine pass runs in.
    pub(super) rects: Vec<Rect>,
    /// The candidates of the rectangles' passes, before the strongest are kept.
    found: Vec<super::Candidate>,
    /// The rectangles' accumulator peaks, full-frame pixels, with their votes.
    peaks: Vec<(f32, f32, u32)>,
}

/// The pass of `searches` whose mask is the seeded pass `fine`'s half-resolution mask: a step-2
/// pass over the same rectangle, starting on an even column.
pub(super) fn mask_lender(searches: &[Search], fine: &Search) -> Option<usize> {
    searches
        .iter()
        .position(|s| !s.seeded && s.step == 2 && s.rect == fine.rect && s.rect.x % 2 == 0)
}

impl SeedScratch {
    /// Forgets a lent mask (a new frame).
    pub(super) fn forget_mask(&mut self) {
        self.lent = None;
    }

    /// Keeps `raw`, the mask the step-2 pass `search` just classified, as the seeds' mask.
    pub(super) fn borrow_mask(&mut self, raw: &BitPlane, search: &Search) {
        let r = search.rect;
        if (raw.w, raw.h) == (r.w.div_ceil(2), r.h.div_ceil(2)) {
            self.mask.clone_from(raw);
            self.lent = Some(r);
        }
    }

    /// Marks the blocks of `rect` holding a seed in `self.mask` (half-resolution samples of it).
    fn mark_blocks(&mut self, rect: Rect) {
        let (bw, bh) = (rect.w.div_ceil(BLOCK), rect.h.div_ceil(BLOCK));
        self.bw = bw;
        self.blocks.clear();
        self.blocks.resize(bw * bh, 0);
        let wpr = self.mask.wpr;
        for j in 0..self.mask.h {
            let row = &self.mask.data[j * wpr..(j + 1) * wpr];
            let brow = (j / SAMPLES) * bw;
            for (wi, &word) in row.iter().enumerate() {
                if word == 0 {
                    continue;
                }
                for part in 0..PARTS {
                    if (word >> (SAMPLES * part)) & PART_MASK != 0 {
                        let bx = wi * PARTS + part;
                        if bx < bw {
                            self.blocks[brow + bx] = 1;
                        }
                    }
                }
            }
        }
    }

    /// Rectangles (in blocks: x0, y0, x1, y1 exclusive) holding, each whole, the square of every
    /// seeded block and the `d` blocks around it: a block's square joins the rectangle it adds
    /// least to when that costs less than a pass of its own ([`PASS_OVERHEAD_PX`]).
    fn squares(&self, d: usize, out: &mut Vec<[usize; 4]>) {
        out.clear();
        let bw = self.bw;
        let bh = self.blocks.len() / bw.max(1);
        let cost =
            |b: &[usize; 4]| (b[2] - b[0]) * (b[3] - b[1]) * BLOCK * BLOCK + PASS_OVERHEAD_PX;
        let join = |a: &[usize; 4], b: &[usize; 4]| {
            [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[2].max(b[2]),
                a[3].max(b[3]),
            ]
        };
        for (i, _) in self.blocks.iter().enumerate().filter(|(_, &b)| b != 0) {
            let (bx, by) = (i % bw, i / bw);
            let sq = [
                bx.saturating_sub(d),
                by.saturating_sub(d),
                (bx + d + 1).min(bw),
                (by + d + 1).min(bh),
            ];
            let inside =
                |r: &[usize; 4]| r[0] <= sq[0] && r[1] <= sq[1] && r[2] >= sq[2] && r[3] >= sq[3];
            if out.iter().any(inside) {
                continue;
            }
            let best = out
                .iter()
                .enumerate()
                .map(|(k, r)| (cost(&join(r, &sq)) - cost(r), k))
                .min();
            match best {
                Some((added, k)) if added <= cost(&sq) => out[k] = join(&out[k], &sq),
                _ => out.push(sq),
            }
            if out.len() > MAX_RECTS {
                return;
            }
        }
    }
}

/// More rectangles than this and the pass runs over the whole of its search instead.
const MAX_RECTS: usize = 48;

/// The fixed cost of a pass, in pixels of its area: a rectangle is merged into another when their
/// union costs less than the two apart.
const PASS_OVERHEAD_PX: usize = 2048;

/// Merges rectangles while a union is cheaper than its two parts apart.
fn merge(rects: &mut Vec<Rect>) {
    let cost = |r: &Rect| r.w * r.h + PASS_OVERHEAD_PX;
    'again: loop {
        for i in 0..rects.len() {
            for j in i + 1..rects.len() {
                let u = rects[i].union(&rects[j]);
                if cost(&u) <= cost(&rects[i]) + cost(&rects[j]) {
                    rects[i] = u;
                    rects.swap_remove(j);
                    continue 'again;
                }
            }
        }
        break;
    }
    rects.sort_by_key(|r| (r.y, r.x));
}

impl Detector {
    /// The rectangles of `search` (a whole-frame or band pass at full resolution) that its fine
    /// pass runs in, into `self.seed.rects`: the blocks seeded by a half-resolution classification,
    /// widened by [`reach`] and merged.
    pub(super) fn seed_rects(&mut self, img: &Image, search: &Search) {
        // On the even columns, where a YUYV macropixel starts.
        let x = search.rect.x & !1;
        let rect = Rect {
            x,
            w: search.rect.w + (search.rect.x - x),
            ..search.rect
        };
        if self.seed.lent != Some(rect) {
            let space = img.format.colour_space();
            let mask = self.mask_table(space);
            let classifier = self.active();
            let table = mask.as_deref().unwrap_or(classifier.table(space));
            classify_into(img, rect, 2, table, &mut self.seed.mask);
        }
        let seed = &mut self.seed;
        seed.mark_blocks(rect);
        let mut squares = std::mem::take(&mut seed.squares);
        seed.squares(pass_reach(search).div_ceil(BLOCK), &mut squares);
        let mut rects = std::mem::take(&mut seed.rects);
        rects.clear();
        rects.extend(squares.iter().map(|&[x0, y0, x1, y1]| {
            let (x, y) = (rect.x + x0 * BLOCK, rect.y + y0 * BLOCK);
            Rect {
                x,
                y,
                w: (x1 * BLOCK).min(rect.w) + rect.x - x,
                h: (y1 * BLOCK).min(rect.h) + rect.y - y,
            }
        }));
        if squares.len() > MAX_RECTS {
            // Seeds scattered all over (noise, a speckled scene): one pass over the whole costs
            // less than so many.
            rects.clear();
            rects.push(search.rect);
        }
        seed.squares = squares;
        merge(&mut rects);
        seed.rects = rects;
    }

    /// [`Detector::pass_into`] for a seeded pass: the pass in each of its seeded rectangles, of
    /// whose accumulator peaks the `max_candidates` strongest are kept, as one pass over the whole
    /// would keep them (a peak seen by two overlapping rectangles counted once).
    pub(super) fn seeded_pass_into(
        &mut self,
        img: &Image,
        search: &Search,
        probe: &mut dyn Probe,
        out: &mut Vec<super::Candidate>,
    ) {
        probe.stage(Stage::Classify);
        self.seed_rects(img, search);
        let mut found = std::mem::take(&mut self.seed.found);
        let mut peaks = std::mem::take(&mut self.seed.peaks);
        found.clear();
        peaks.clear();
        for i in 0..self.seed.rects.len() {
            let rect = self.seed.rects[i];
            let local = Search {
                rect,
                seeded: false,
                ..*search
            };
            self.pass_into(img, &local, 0, probe, &mut found);
            let at = |p: &Peak| (rect.x as f32 + p.x, rect.y as f32 + p.y, p.votes);
            peaks.extend(self.scratch.peaks.iter().map(at));
        }
        let same_peak =
            |a: &(f32, f32, u32), b: &(f32, f32, u32)| (a.0 - b.0).hypot(a.1 - b.1) < 1.0;
        // As one pass orders its peaks (votes, then row, then column), allocating nothing.
        peaks.sort_unstable_by(|a, b| {
            b.2.cmp(&a.2)
                .then(a.1.total_cmp(&b.1))
                .then(a.0.total_cmp(&b.0))
        });
        keep_first(&mut peaks, same_peak);
        let weakest = peaks
            .get(search.max_candidates.saturating_sub(1))
            .map_or(0, |p| p.2);
        found.retain(|c| c.votes >= weakest);
        // Strongest first, as one pass lists them: the ranking keeps the first of equals.
        found.sort_unstable_by(|a, b| {
            let (p, q) = (a.circle, b.circle);
            b.votes
                .cmp(&a.votes)
                .then(p.y.total_cmp(&q.y))
                .then(p.x.total_cmp(&q.x))
        });
        keep_first(&mut found, |a, b| {
            let (a, b) = (a.circle, b.circle);
            (a.x - b.x).hypot(a.y - b.y) < 1.0 && (a.r - b.r).abs() < 1.0
        });
        out.append(&mut found);
        (self.seed.found, self.seed.peaks) = (found, peaks);
    }
}

/// Removes, in place and keeping the order, every item the same as an earlier one.
fn keep_first<T>(items: &mut Vec<T>, same: impl Fn(&T, &T) -> bool) {
    let mut k = 0;
    for i in 0..items.len() {
        if (0..k).all(|j| !same(&items[j], &items[i])) {
            items.swap(k, i);
            k += 1;
        }
    }
    items.truncate(k);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::detect::{Classifier, DetectorConfig};
    use crate::vision::image::PixelFormat;

    /// A grey frame with ball-coloured dots every `every` px.
    fn speckled(w: usize, h: usize, every: usize) -> Image {
        let mut data = vec![128u8; w * h * 3];
        for y in (4..h).step_by(every) {
            for x in (4..w).step_by(every) {
                for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let i = ((y + dy) * w + x + dx) * 3;
                    data[i..i + 3].copy_from_slice(&[176, 105, 140]);
                }
            }
        }
        Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap()
    }

    #[test]
    fn a_few_seeds_get_rectangles_and_seeds_scattered_everywhere_one_pass_over_the_whole() {
        let mut det = Detector::new(DetectorConfig::default(), Classifier::bundled());
        let search = Search {
            rect: Rect::full(640, 480),
            step: 1,
            r_min: 3.5,
            r_max: 11.0,
            max_candidates: 10,
            seeded: true,
        };
        det.seed_rects(&speckled(640, 480, 300), &search);
        let few = det.seed.rects.clone();
        assert_eq!(few.len(), 6, "one per dot: {few:?}");
        let area: usize = few.iter().map(|r| r.w * r.h).sum();
        assert!(area < 640 * 480 / 4, "{few:?}");
        // Dots 60 px apart: their squares merge into one rectangle.
        det.seed_rects(&speckled(640, 480, 60), &search);
        assert_eq!(det.seed.rects.len(), 1);
        // Over a 1080p frame, 110 px apart: too many rectangles, so one pass over the whole.
        let whole = Search {
            rect: Rect::full(1920, 1080),
            ..search
        };
        det.seed_rects(&speckled(1920, 1080, 110), &whole);
        assert_eq!(det.seed.rects, vec![whole.rect]);
    }

    #[test]
    fn every_seed_has_its_square_whole_in_one_rectangle_and_near_seeds_share_one() {
        let mut s = SeedScratch::default();
        // A 320x192 rectangle: samples at half resolution are 160x96, blocks of 8 px 40x24.
        s.mask.reset(160, 96);
        let mut set = |x: usize, y: usize| s.mask.data[y * s.mask.wpr + x / 64] |= 1 << (x % 64);
        set(4, 4); // block (1, 1)
        set(9, 4); // block (2, 1), beside it
        set(150, 90); // block (37, 22), far away
        s.mark_blocks(Rect::new(0, 0, 320, 192));
        assert_eq!(s.blocks.iter().filter(|&&b| b != 0).count(), 3);
        let mut got = Vec::new();
        s.squares(1, &mut got);
        got.sort();
        assert_eq!(got, vec![[0, 0, 4, 3], [36, 21, 39, 24]]);
    }

    #[test]
    fn rectangles_merge_only_when_the_union_is_cheaper() {
        let mut near = vec![Rect::new(0, 0, 64, 64), Rect::new(64, 0, 64, 64)];
        merge(&mut near);
        assert_eq!(near, vec![Rect::new(0, 0, 128, 64)]);
        let mut apart = vec![Rect::new(0, 0, 64, 64), Rect::new(400, 300, 64, 64)];
        merge(&mut apart);
        assert_eq!(apart.len(), 2);
    }
}
