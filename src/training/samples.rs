//! Training colours: gathered from patch images or from annotated frames, deduplicated with their
//! multiplicity, and capped to a size the solver handles on the board.

use crate::truth::TruthEntry;
use crate::vision::image::Image;
use std::collections::HashMap;

/// The most distinct colours a set holds before merging into lookup-table cells (about 40 MB).
pub const MAX_DISTINCT: usize = 1 << 20;

/// Why the colours of a set of images could not be gathered.
#[derive(Debug, thiserror::Error)]
pub enum SamplesError {
    /// The images cannot be opened as a frame source.
    #[error(transparent)]
    Source(#[from] crate::frames::SourceError),
    /// A frame cannot be read or decoded.
    #[error(transparent)]
    Frame(#[from] crate::frames::FrameError),
}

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

    /// Adds a colour seen `n` times. Past [`MAX_DISTINCT`] distinct colours (noisy footage can
    /// approach all 16.7 M), the set is merged into the cells of the 64^3 lookup table, which the
    /// tracker cannot see inside anyway, so memory stays bounded on the board.
    pub fn add_n(&mut self, rgb: [u8; 3], n: u64) {
        if n > 0 {
            *self.counts.entry(rgb).or_insert(0) += n;
            if self.counts.len() > MAX_DISTINCT {
                self.counts = self.merged(2).counts;
            }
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

    /// Every pixel of the images at `path` (an image, a directory of them, a stream or a recording).
    ///
    /// # Errors
    /// [`SamplesError`]: the source's error, or the first frame that cannot be read, named.
    pub fn from_images(path: &std::path::Path) -> Result<ColourSet, SamplesError> {
        let opts = crate::frames::DecodeOptions {
            format: crate::vision::image::PixelFormat::Rgb24,
            ..crate::frames::DecodeOptions::default()
        };
        let mut src = crate::frames::open(path, opts)?;
        let mut set = ColourSet::new();
        while let Some(f) = src.next_frame(&crate::frames::DecodeRequest::WHOLE) {
            set.add_image(&f?.image);
        }
        Ok(set)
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

    /// Colours merged into cells of `256 >> shift` levels per channel, each keeping its
    /// pixel-weighted mean colour and its total count.
    fn merged(&self, shift: u8) -> ColourSet {
        let mut cells: HashMap<[u8; 3], ([u64; 3], u64)> = HashMap::new();
        for (&c, &n) in &self.counts {
            let e = cells
                .entry([c[0] >> shift, c[1] >> shift, c[2] >> shift])
                .or_default();
            for (sum, &v) in e.0.iter_mut().zip(&c) {
                *sum += v as u64 * n;
            }
            e.1 += n;
        }
        let mut out = ColourSet::new();
        for (s, n) in cells.into_values() {
            let m = |k: usize| ((s[k] + n / 2) / n).min(255) as u8;
            out.add_n([m(0), m(1), m(2)], n);
        }
        out
    }
}

/// Both classes reduced to at most `max` colours each: the exact colours if they fit, else the 64^3
/// cells of the lookup table (lossless for the deployed classifier, which sees only those cells).
/// If the background still does not fit, the background cells nearest to a ball colour (the hard
/// ones, where the boundary is drawn) stay at that resolution and the far ones are merged into
/// coarse cells: an RBF machine calls a colour far from every support vector by the sign of its
/// bias alone, so far colours need only be represented, not resolved. Merging keeps every pixel's
/// count. Returns the sets and, when it merged, what it did, for the user.
pub fn cap_both(
    ball: &ColourSet,
    background: &ColourSet,
    max: usize,
) -> (ColourSet, ColourSet, Option<String>) {
    if ball.distinct() <= max && background.distinct() <= max {
        return (ball.clone(), background.clone(), None);
    }
    let mut ball_shift = 2u8;
    let mut b = ball.merged(ball_shift);
    while b.distinct() > max && ball_shift < 7 {
        ball_shift += 1;
        b = ball.merged(ball_shift);
    }
    let g64 = background.merged(2);
    let mut note = format!(
        "{} ball colours merged into {} cells of a {}^3 grid; ",
        ball.distinct(),
        b.distinct(),
        256 >> ball_shift
    );
    if g64.distinct() <= max {
        note.push_str(&format!(
            "{} background colours into {} cells of the 64^3 grid",
            background.distinct(),
            g64.distinct()
        ));
        return (b, g64, Some(note));
    }
    // Background cells by distance to the nearest ball colour.
    let ball_colours: Vec<[f32; 3]> = b
        .entries()
        .iter()
        .map(|(c, _)| c.map(|v| v as f32))
        .collect();
    let mut cells: Vec<(f32, [u8; 3], u64)> = g64
        .entries()
        .into_iter()
        .map(|(c, n)| {
            let x = c.map(|v| v as f32);
            let d = ball_colours
                .iter()
                .map(|p| (p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2) + (p[2] - x[2]).powi(2))
                .fold(f32::INFINITY, f32::min);
            (d, c, n)
        })
        .collect();
    cells.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for coarse_shift in 4..=7u8 {
        let mut keep = max.min(cells.len());
        loop {
            let mut far = ColourSet::new();
            for &(_, c, n) in &cells[keep..] {
                far.add_n(c, n);
            }
            let far = far.merged(coarse_shift);
            if keep + far.distinct() <= max || keep == 0 {
                if keep + far.distinct() > max && coarse_shift < 7 {
                    break;
                }
                let mut g = far;
                for &(_, c, n) in &cells[..keep] {
                    g.add_n(c, n);
                }
                note.push_str(&format!(
                    "{} background colours into {} cells: the {keep} nearest to a ball colour at 64^3, the rest on a {}^3 grid (limit --max-colours {max})",
                    background.distinct(),
                    g.distinct(),
                    256 >> coarse_shift
                ));
                return (b, g, Some(note));
            }
            keep = max.saturating_sub(far.distinct()).min(keep - 1);
        }
    }
    unreachable!("a 2^3 grid always fits")
}

/// Which pixels of an annotated frame belong to which class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleLabelling {
    /// Ball pixels lie within this fraction of the truth radius: the rim blends with the background
    /// (blur, and JPEG's half-resolution chroma bleeds a pixel or two across it).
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
            ball_inside: 0.7,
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
    fn a_set_of_every_colour_stays_bounded_and_keeps_every_pixel() {
        let mut s = ColourSet::new();
        for r in 0..=255u8 {
            for g in 0..=255u8 {
                for b in (0..=255u8).step_by(8) {
                    s.add([r, g, b]);
                }
            }
        }
        assert!(s.distinct() <= MAX_DISTINCT, "{}", s.distinct());
        assert_eq!(s.pixels(), 256 * 256 * 32);
    }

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
    fn capping_merges_both_classes_on_one_grid_keeping_every_pixel() {
        let mut s = ColourSet::new();
        // Four colours in one table cell, two in another, one in a third seen often.
        for c in [[0, 0, 0], [1, 0, 0], [2, 1, 3], [3, 3, 3]] {
            s.add(c);
        }
        s.add_n([100, 100, 100], 2);
        s.add([101, 101, 101]);
        s.add_n([200, 0, 0], 10);
        let mut other = ColourSet::new();
        other.add([250, 250, 250]);
        other.add([251, 250, 250]);
        let (m, o, note) = cap_both(&s, &other, 3);
        assert_eq!(m.distinct(), 3);
        assert_eq!(m.pixels(), s.pixels());
        assert_eq!(m.count([200, 0, 0]), 10);
        assert_eq!(m.count([2, 1, 2]), 4, "{m:?}");
        assert_eq!(o.distinct(), 1, "merged on the table's grid too");
        assert!(note.unwrap().contains("64^3"));
        // Two cells need a grid where 0..3 and 100 share a cell but 200 does not.
        let (k, _, note) = cap_both(&s, &other, 2);
        assert_eq!(k.distinct(), 2);
        assert_eq!(k.pixels(), s.pixels());
        assert!(note.unwrap().contains("2^3"), "{k:?}");
        // A background too big: the cells near the ball stay fine, the far ones are merged.
        let mut ball = ColourSet::new();
        ball.add([220, 40, 140]);
        let mut bg = ColourSet::new();
        for k in 0..8u8 {
            bg.add([200 + 4 * k, 60, 150]); // near the ball, in distinct table cells
            bg.add([2 * k, 200, 8]); // far, in four table cells but one 16^3 cell
        }
        let (_, g, note) = cap_both(&ball, &bg, 9);
        assert!(g.distinct() <= 9);
        assert_eq!(g.pixels(), bg.pixels());
        for k in 0..8u8 {
            assert_eq!(g.count([200 + 4 * k, 60, 150]), 1, "near cells kept: {g:?}");
        }
        assert!(note.unwrap().contains("nearest"));
        let (same, o2, none) = cap_both(&s, &other, 100);
        assert_eq!(o2, other);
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
                data.extend_from_slice(if d < 6.0 {
                    &[250, 50, 150]
                } else {
                    &[40, 90, 200]
                });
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
        assert!(
            ball.pixels() > 40 && bg.pixels() > 700,
            "{} {}",
            ball.pixels(),
            bg.pixels()
        );
    }
}
