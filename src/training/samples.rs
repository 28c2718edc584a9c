//! Training colours: gathered from patch images or from annotated frames, deduplicated with their
//! multiplicity, and capped to a size the solver handles on the board.

use crate::truth::TruthEntry;
use crate::vision::image::Image;
use std::collections::HashMap;

/// Distinct 8-bit colours of one class with how often each was seen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ColourSet {
    counts: HashMap<[u8; 3], u64>,
}

impl ColourSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one pixel.
    pub fn add(&mut self, rgb: [u8; 3]) {
        self.add_n(rgb, 1);
    }

    /// Adds a colour seen `n` times.
    pub fn add_n(&mut self, rgb: [u8; 3], n: u64) {
        if n > 0 {
            *self.counts.entry(rgb).or_insert(0) += n;
        }
    }

    /// Adds every pixel of an image.
    pub fn add_image(&mut self, img: &Image) {
        for y in 0..img.height {
            for x in 0..img.width {
                self.add(img.rgb(x, y));
            }
        }
    }

    /// Adds every colour of another set.
    pub fn merge(&mut self, other: &ColourSet) {
        for (&c, &n) in &other.counts {
            self.add_n(c, n);
        }
    }

    /// Distinct colours.
    pub fn distinct(&self) -> usize {
        self.counts.len()
    }

    /// Pixels, counting repeats.
    pub fn pixels(&self) -> u64 {
        self.counts.values().sum()
    }

    /// True when no pixel has been added.
    pub fn is_empty(&self) -> bool {
        self.counts.is_empty()
    }

    /// How often this colour was seen.
    pub fn count(&self, rgb: [u8; 3]) -> u64 {
        self.counts.get(&rgb).copied().unwrap_or(0)
    }

    /// The colours with their counts, sorted by colour (a deterministic order).
    pub fn entries(&self) -> Vec<([u8; 3], u64)> {
        let mut v: Vec<_> = self.counts.iter().map(|(&c, &n)| (c, n)).collect();
        v.sort_unstable();
        v
    }

    /// The set reduced to at most `max` colours: first by merging colours that share a cell of the
    /// 64^3 lookup table (lossless for the deployed classifier, which sees only those cells; the
    /// cell's pixel-weighted mean colour is kept), then, if still too many, by keeping the `max`
    /// most frequent cells. Returns the set and what was done, for the user.
    pub fn capped(&self, max: usize) -> (ColourSet, Option<String>) {
        if self.distinct() <= max {
            return (self.clone(), None);
        }
        let mut cells: HashMap<[u8; 3], ([u64; 3], u64)> = HashMap::new();
        for (&c, &n) in &self.counts {
            let e = cells.entry([c[0] >> 2, c[1] >> 2, c[2] >> 2]).or_default();
            for k in 0..3 {
                e.0[k] += c[k] as u64 * n;
            }
            e.1 += n;
        }
        let mut merged: Vec<([u8; 3], u64)> = cells
            .values()
            .map(|&(s, n)| {
                let m = |k: usize| ((s[k] + n / 2) / n).min(255) as u8;
                ([m(0), m(1), m(2)], n)
            })
            .collect();
        let cells_n = merged.len();
        let mut note = format!(
            "{} distinct colours merged into {} lookup-table cells",
            self.distinct(),
            cells_n
        );
        if cells_n > max {
            merged.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            let kept: u64 = merged[..max].iter().map(|e| e.1).sum();
            let total: u64 = merged.iter().map(|e| e.1).sum();
            merged.truncate(max);
            note.push_str(&format!(
                ", of which the {max} most frequent are kept ({:.1} % of the pixels; raise --max-colours to keep more)",
                100.0 * kept as f64 / total.max(1) as f64
            ));
        }
        let mut out = ColourSet::new();
        for (c, n) in merged {
            out.add_n(c, n);
        }
        (out, Some(note))
    }
}

/// Which pixels of an annotated frame belong to which class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleLabelling {
    /// Ball pixels lie within this fraction of the truth radius (the rim blends with the background).
    pub ball_inside: f64,
    /// Background pixels lie beyond this multiple of the radius plus [`margin_px`](Self::margin_px)
    /// (labels are hand-made and the ball casts a halo).
    pub background_outside: f64,
    /// Extra margin, px.
    pub margin_px: f64,
}

impl Default for CircleLabelling {
    fn default() -> Self {
        CircleLabelling {
            ball_inside: 0.85,
            background_outside: 1.3,
            margin_px: 3.0,
        }
    }
}

impl CircleLabelling {
    /// Adds a frame's pixels to the two sets according to its truth entry. Frames whose truth says
    /// the ball is absent give only background.
    pub fn add_frame(
        &self,
        img: &Image,
        truth: &TruthEntry,
        ball: &mut ColourSet,
        background: &mut ColourSet,
    ) {
        let circle = match (truth.present, truth.x, truth.y, truth.r) {
            (true, Some(x), Some(y), Some(r)) => Some((x, y, r)),
            _ => None,
        };
        for py in 0..img.height {
            for px in 0..img.width {
                let class = match circle {
                    None => Some(false),
                    Some((x, y, r)) => self.class_at(px as f64, py as f64, x, y, r),
                };
                match class {
                    Some(true) => ball.add(img.rgb(px, py)),
                    Some(false) => background.add(img.rgb(px, py)),
                    None => {}
                }
            }
        }
    }

    /// `Some(true)` inside the ball, `Some(false)` in the background, `None` in the unlabelled ring.
    pub fn class_at(&self, px: f64, py: f64, x: f64, y: f64, r: f64) -> Option<bool> {
        // Pixel centres are at +0.5.
        let d = (px + 0.5 - x).hypot(py + 0.5 - y);
        if d <= self.ball_inside * r {
            Some(true)
        } else if d > self.background_outside * r + self.margin_px {
            Some(false)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::image::PixelFormat;

    #[test]
    fn counts_repeats_once_per_colour() {
        let mut s = ColourSet::new();
        s.add([1, 2, 3]);
        s.add([1, 2, 3]);
        s.add([9, 9, 9]);
        assert_eq!(s.distinct(), 2);
        assert_eq!(s.pixels(), 3);
        assert_eq!(s.count([1, 2, 3]), 2);
    }

    #[test]
    fn capping_merges_table_cells_then_keeps_the_most_frequent() {
        let mut s = ColourSet::new();
        // Four colours in one cell, two in another, one in a third seen often.
        for c in [[0, 0, 0], [1, 0, 0], [2, 1, 3], [3, 3, 3]] {
            s.add(c);
        }
        s.add_n([100, 100, 100], 2);
        s.add([101, 101, 101]);
        s.add_n([200, 0, 0], 10);
        let (m, note) = s.capped(3);
        assert_eq!(m.distinct(), 3);
        assert_eq!(m.pixels(), s.pixels());
        assert!(note.unwrap().contains("merged"));
        let (k, note) = s.capped(2);
        assert_eq!(k.distinct(), 2);
        assert_eq!(k.count([200, 0, 0]), 10);
        assert!(note.unwrap().contains("most frequent"));
        let (same, none) = s.capped(100);
        assert_eq!(same, s);
        assert!(none.is_none());
    }

    #[test]
    fn circle_labelling_splits_a_synthetic_frame() {
        let (w, h) = (40usize, 30usize);
        let mut data = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let d = ((x as f64 + 0.5 - 20.0).powi(2) + (y as f64 + 0.5 - 15.0).powi(2)).sqrt();
                data.extend_from_slice(if d < 6.0 { &[250, 50, 150] } else { &[40, 90, 200] });
            }
        }
        let img = Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap();
        let t = TruthEntry {
            file: Some("f.png".into()),
            frame: None,
            present: true,
            x: Some(20.0),
            y: Some(15.0),
            r: Some(6.0),
            note: None,
        };
        let (mut ball, mut bg) = (ColourSet::new(), ColourSet::new());
        CircleLabelling::default().add_frame(&img, &t, &mut ball, &mut bg);
        assert_eq!(ball.entries().len(), 1);
        assert_eq!(ball.entries()[0].0, [250, 50, 150]);
        assert_eq!(bg.entries().len(), 1);
        assert_eq!(bg.entries()[0].0, [40, 90, 200]);
        assert!(ball.pixels() > 60 && bg.pixels() > 700, "{} {}", ball.pixels(), bg.pixels());
    }
}
