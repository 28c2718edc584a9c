//! The SVM compiled into colour lookup tables, so no pixel ever evaluates `exp()`.
//!
//! Each channel is quantised to 6 bits (64^3 bins); the SVM is evaluated once per bin centre. A table
//! holds both a bit per bin (the ball/not-ball class, 32 KiB, the hot per-pixel path) and a signed byte
//! per bin (the decision value times [`SCORE_SCALE`], used to check how pink a candidate is inside).
//! Tables exist per colour space, so RGB, JPEG YCbCr and V4L2 YUYV pixels are all classified by their
//! own bytes, with no per-pixel colour conversion.

use super::svm::SvmModel;
use super::white::Correction;

/// Bits kept per channel.
pub const BITS: u32 = 6;
/// Bins per channel.
pub const BINS: usize = 1 << BITS;
/// Number of bins in a table.
pub const ENTRIES: usize = BINS * BINS * BINS;
/// The decision value is stored as `round(f * SCORE_SCALE)`, clamped to `i8`.
pub const SCORE_SCALE: f64 = 32.0;

/// The colour space whose three 8-bit channels index a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ColourSpace {
    /// R, G, B.
    Rgb,
    /// Y, Cb, Cr, full range (JPEG).
    YCbCrFull,
    /// Y, Cb, Cr, video range BT.601 (UVC YUYV).
    YCbCrVideo,
}

impl ColourSpace {
    /// RGB (unclamped, 0..255 scale) from channel values of this space.
    pub fn rgb_from_channels(self, c: [f64; 3]) -> [f64; 3] {
        let clamp = |v: f64| v.clamp(0.0, 255.0);
        match self {
            ColourSpace::Rgb => c,
            ColourSpace::YCbCrFull => {
                let (y, cb, cr) = (c[0], c[1] - 128.0, c[2] - 128.0);
                [
                    clamp(y + 1.402 * cr),
                    clamp(y - 0.344_136 * cb - 0.714_136 * cr),
                    clamp(y + 1.772 * cb),
                ]
            }
            ColourSpace::YCbCrVideo => {
                let (y, cb, cr) = (
                    (c[0] - 16.0) * 255.0 / 219.0,
                    (c[1] - 128.0) * 255.0 / 224.0,
                    (c[2] - 128.0) * 255.0 / 224.0,
                );
                [
                    clamp(y + 1.402 * cr),
                    clamp(y - 0.344_136 * cb - 0.714_136 * cr),
                    clamp(y + 1.772 * cb),
                ]
            }
        }
    }

    /// True for a bright, nearly colourless pixel: a specular highlight or an overexposed patch, whose
    /// colour says nothing about the surface under it (full-range luma at least 210 of 255 and both
    /// chroma channels within 16 of neutral). Integer arithmetic, no table.
    #[inline]
    pub fn is_highlight(self, c: [u8; 3]) -> bool {
        let (y, cb, cr) = self.ycc(c);
        y >= HIGHLIGHT_LUMA && cb.abs() <= HIGHLIGHT_CHROMA && cr.abs() <= HIGHLIGHT_CHROMA
    }

    /// Full-range luma (0..255) and chroma (centred on 0) of channel values of this space, BT.601
    /// in 8.8 fixed point. Integer arithmetic, no table.
    #[inline]
    pub fn ycc(self, c: [u8; 3]) -> (i32, i32, i32) {
        match self {
            ColourSpace::Rgb => {
                let (r, g, b) = (c[0] as i32, c[1] as i32, c[2] as i32);
                (
                    (77 * r + 150 * g + 29 * b) >> 8,
                    (-43 * r - 85 * g + 128 * b) >> 8,
                    (128 * r - 107 * g - 21 * b) >> 8,
                )
            }
            ColourSpace::YCbCrFull => (c[0] as i32, c[1] as i32 - 128, c[2] as i32 - 128),
            // Video range: luma 16..235 and chroma 16..240 scaled to full range.
            ColourSpace::YCbCrVideo => (
                ((c[0] as i32 - 16) * 298) >> 8,
                ((c[1] as i32 - 128) * 291) >> 8,
                ((c[2] as i32 - 128) * 291) >> 8,
            ),
        }
    }

    /// 8-bit RGB from channel values of this space in 8.8 fixed point (within 1 level of
    /// [`ColourSpace::rgb_from_channels`]), for frame statistics on the board.
    #[inline]
    pub fn rgb_u8(self, c: [u8; 3]) -> [u8; 3] {
        // Luma and chroma in 8.8 fixed point, then the BT.601 matrix in 8.8: 16.16, rounded.
        let (y, cb, cr) = match self {
            ColourSpace::Rgb => return c,
            ColourSpace::YCbCrFull => (
                (c[0] as i32) << 8,
                (c[1] as i32 - 128) << 8,
                (c[2] as i32 - 128) << 8,
            ),
            ColourSpace::YCbCrVideo => (
                (c[0] as i32 - 16) * 298,
                (c[1] as i32 - 128) * 291,
                (c[2] as i32 - 128) * 291,
            ),
        };
        let q = |v: i32| ((v + (1 << 15)) >> 16).clamp(0, 255) as u8;
        [
            q((y << 8) + 359 * cr),
            q((y << 8) - 88 * cb - 183 * cr),
            q((y << 8) + 454 * cb),
        ]
    }

    /// Channel values of this space from 8-bit RGB (used to build test frames and by the converters).
    pub fn channels_from_rgb(self, rgb: [u8; 3]) -> [u8; 3] {
        let (r, g, b) = (rgb[0] as f64, rgb[1] as f64, rgb[2] as f64);
        let y = 0.299 * r + 0.587 * g + 0.114 * b;
        let cb = -0.168_736 * r - 0.331_264 * g + 0.5 * b;
        let cr = 0.5 * r - 0.418_688 * g - 0.081_312 * b;
        let q = |v: f64| v.round().clamp(0.0, 255.0) as u8;
        match self {
            ColourSpace::Rgb => rgb,
            ColourSpace::YCbCrFull => [q(y), q(cb + 128.0), q(cr + 128.0)],
            ColourSpace::YCbCrVideo => [
                q(16.0 + y * 219.0 / 255.0),
                q(128.0 + cb * 224.0 / 255.0),
                q(128.0 + cr * 224.0 / 255.0),
            ],
        }
    }
}

/// Least full-range luma of a highlight ([`ColourSpace::is_highlight`]).
pub const HIGHLIGHT_LUMA: i32 = 210;
/// Largest distance of a highlight's chroma channels from neutral (full range).
pub const HIGHLIGHT_CHROMA: i32 = 16;

/// The channel value (0..255 scale) at the centre of bin `q`.
fn bin_centre(q: usize) -> f64 {
    (q << 2) as f64 + 1.5
}

/// The decision values of `model` at the centre of every RGB bin, indexed like [`index`]. The RBF
/// kernel factors per channel, `exp(-g |x - s|^2) = exp(-g dr^2) exp(-g dg^2) exp(-g db^2)`, so each
/// support vector costs 3 x 64 `exp` and then two multiply-adds per bin, instead of an `exp` per bin.
fn rgb_grid(model: &SvmModel) -> Vec<f64> {
    let mut grid = vec![model.intercept; ENTRIES];
    let mut e = [[0f64; BINS]; 3];
    for (sv, &a) in model.support_vectors.iter().zip(&model.dual_coef) {
        for (ch, e) in e.iter_mut().enumerate() {
            for (q, v) in e.iter_mut().enumerate() {
                let d = bin_centre(q) / 255.0 - sv[ch];
                *v = (-model.gamma * d * d).exp();
            }
        }
        for (i, &er) in e[0].iter().enumerate() {
            let ai = a * er;
            for (j, &eg) in e[1].iter().enumerate() {
                let aij = ai * eg;
                let row = &mut grid[(i << 12) | (j << 6)..][..BINS];
                for (v, &eb) in row.iter_mut().zip(&e[2]) {
                    *v += aij * eb;
                }
            }
        }
    }
    grid
}

/// The decision value at an RGB colour (0..255 scale), trilinearly interpolated in [`rgb_grid`]
/// (linearly extrapolated in the edge cells for the last 1.5 levels of each channel).
fn interpolate(grid: &[f64], rgb: [f64; 3]) -> f64 {
    let mut base = [0usize; 3];
    let mut t = [0f64; 3];
    for ch in 0..3 {
        let u = (rgb[ch] - 1.5) / 4.0;
        let q = u.floor().clamp(0.0, (BINS - 2) as f64);
        base[ch] = q as usize;
        t[ch] = u - q;
    }
    let mut f = 0.0;
    for corner in 0..8usize {
        let mut w = 1.0;
        let mut i = 0;
        for ch in 0..3 {
            let up = (corner >> ch) & 1;
            w *= if up == 1 { t[ch] } else { 1.0 - t[ch] };
            i |= (base[ch] + up) << (6 * (2 - ch));
        }
        f += w * grid[i];
    }
    f
}

/// The table index of a pixel's three channels.
#[inline(always)]
pub fn index(c0: u8, c1: u8, c2: u8) -> usize {
    ((c0 as usize >> 2) << 12) | ((c1 as usize >> 2) << 6) | (c2 as usize >> 2)
}

/// A compiled colour classifier for one colour space.
#[derive(Clone)]
pub struct ColourTable {
    space: ColourSpace,
    bits: Box<[u32; ENTRIES / 32]>,
    scores: Box<[i8; ENTRIES]>,
    model_fingerprint: u64,
}

impl std::fmt::Debug for ColourTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ColourTable({:?}, model {:016x})",
            self.space, self.model_fingerprint
        )
    }
}

impl ColourTable {
    /// Evaluates `model` at the centre of every bin of `space`: exactly (to rounding) for RGB,
    /// where the RBF kernel is separable per channel ([`rgb_grid`]), and for the YCbCr spaces by
    /// trilinear interpolation of that RGB grid at each bin centre's RGB colour (the decision function
    /// varies over a scale of `1/sqrt(gamma)`, some 30 bins at gamma 4, so the interpolation error
    /// stays within one score step: 0.012 for the 2015 model and 0.021 for the confirming one, against
    /// a step of 1/32, test `the_separable_build_matches_the_exact_svm_at_every_bin_centre`; the
    /// disagreement with the exact SVM on real pixels is measured by the accuracy tests).
    pub fn build(model: &SvmModel, space: ColourSpace) -> Self {
        Self::build_corrected(model, space, Correction::NONE)
    }

    /// [`ColourTable::build`] for several colour spaces, sharing the one RGB grid they all need.
    pub fn build_all(model: &SvmModel, spaces: &[ColourSpace]) -> Vec<Self> {
        let grid = rgb_grid(model);
        let fp = model.fingerprint();
        spaces
            .iter()
            .map(|&s| Self::from_grid(&grid, fp, s, Correction::NONE))
            .collect()
    }

    /// The table of `space` for pixels seen in light that `correction` corrects for
    /// ([`super::white`]): each bin is classified as the colour it would have under neutral,
    /// well-exposed light ([`Correction::apply`]). [`Correction::NONE`] is [`ColourTable::build`].
    /// The table keeps the model's fingerprint (it is never written to a table file).
    pub fn build_corrected(model: &SvmModel, space: ColourSpace, correction: Correction) -> Self {
        Self::from_grid(&rgb_grid(model), model.fingerprint(), space, correction)
    }

    /// The table of `space` from the RGB grid of decision values ([`rgb_grid`]), for light that
    /// `correction` corrects for ([`ColourTable::build_corrected`]).
    fn from_grid(
        grid: &[f64],
        model_fingerprint: u64,
        space: ColourSpace,
        correction: Correction,
    ) -> Self {
        // Fixed-size arrays: an index() is provably in range, so lookups carry no bounds check.
        let mut bits: Box<[u32; ENTRIES / 32]> = vec![0u32; ENTRIES / 32]
            .into_boxed_slice()
            .try_into()
            .unwrap_or_else(|_| unreachable!());
        let mut scores: Box<[i8; ENTRIES]> = vec![0i8; ENTRIES]
            .into_boxed_slice()
            .try_into()
            .unwrap_or_else(|_| unreachable!());
        let exact = correction == Correction::NONE;
        for i in 0..ENTRIES {
            let f = match space {
                ColourSpace::Rgb if exact => grid[i],
                _ => {
                    let c = [i >> 12, (i >> 6) & 63, i & 63].map(bin_centre);
                    interpolate(grid, correction.apply(space.rgb_from_channels(c)))
                }
            };
            let s = (f * SCORE_SCALE).round().clamp(-127.0, 127.0) as i8;
            if f > 0.0 {
                bits[i >> 5] |= 1 << (i & 31);
                scores[i] = s.max(1);
            } else {
                scores[i] = s.min(0);
            }
        }
        ColourTable {
            space,
            bits,
            scores,
            model_fingerprint,
        }
    }

    /// This table with every bin that `other` (of the same colour space) scores at or below `below`
    /// (in [`SCORE_SCALE`] units) made background.
    pub fn without(&self, other: &ColourTable, below: i8) -> ColourTable {
        debug_assert_eq!(self.space, other.space);
        let mut t = self.clone();
        for (i, &s) in other.scores.iter().enumerate() {
            if s <= below {
                t.bits[i >> 5] &= !(1 << (i & 31));
                t.scores[i] = t.scores[i].min(0);
            }
        }
        t
    }

    /// The colour space this table is indexed by.
    pub fn space(&self) -> ColourSpace {
        self.space
    }

    /// The fingerprint of the model it was built from ([`SvmModel::fingerprint`]).
    pub fn model_fingerprint(&self) -> u64 {
        self.model_fingerprint
    }

    /// True when the bin of these channels is ball.
    #[inline(always)]
    pub fn is_ball(&self, c0: u8, c1: u8, c2: u8) -> bool {
        let i = index(c0, c1, c2);
        (self.bits[i >> 5] >> (i & 31)) & 1 == 1
    }

    /// The class bit of a precomputed [`index`].
    #[inline(always)]
    pub fn is_ball_index(&self, i: usize) -> bool {
        (self.bits[i >> 5] >> (i & 31)) & 1 == 1
    }

    /// The stored decision value (times [`SCORE_SCALE`]) of these channels.
    #[inline(always)]
    pub fn score(&self, c0: u8, c1: u8, c2: u8) -> i8 {
        self.scores[index(c0, c1, c2)]
    }

    /// The stored decision value (times [`SCORE_SCALE`]) of a precomputed [`index`].
    #[inline(always)]
    pub fn score_index(&self, i: usize) -> i8 {
        self.scores[i]
    }

    /// The class bit of a precomputed [`index`], as 0 or 1.
    #[inline(always)]
    pub fn bit(&self, i: usize) -> u32 {
        // 32-bit words: one load and one shift on the Cortex-A8, where u64 shifts take several.
        (self.bits[i >> 5] >> (i & 31)) & 1
    }

    fn space_code(space: ColourSpace) -> u8 {
        match space {
            ColourSpace::Rgb => 0,
            ColourSpace::YCbCrFull => 1,
            ColourSpace::YCbCrVideo => 2,
        }
    }

    fn space_of(code: u8) -> Option<ColourSpace> {
        match code {
            0 => Some(ColourSpace::Rgb),
            1 => Some(ColourSpace::YCbCrFull),
            2 => Some(ColourSpace::YCbCrVideo),
            _ => None,
        }
    }
}

/// Bytes of one table in a table file: the space code, the class bits, the scores.
const TABLE_BYTES: usize = 1 + ENTRIES / 8 + ENTRIES;
/// The first bytes of a table file.
pub const TABLE_FILE_MAGIC: &[u8; 8] = b"BTLUT2\0\0";

/// Why a table file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableFileError {
    /// Not a table file, or one of another version.
    #[error("not a balltrack colour table file (expected it to start with BTLUT2; build one with `balltrack lut build`)")]
    Magic,
    /// Its length is not that of its header's table count.
    #[error("colour table file is {got} bytes, expected {expected}: truncated or corrupt")]
    Length {
        /// Bytes found.
        got: usize,
        /// Bytes its header implies.
        expected: usize,
    },
    /// The checksum does not match the contents.
    #[error("colour table file checksum mismatch: the file is corrupt; rebuild it with `balltrack lut build`")]
    Checksum,
    /// A table names an unknown colour space.
    #[error("colour table file holds an unknown colour space code {0}")]
    Space(u8),
    /// Built from another model.
    #[error("colour table file was built from model {table:016x}, but the model in use is {model:016x}: the table is stale; rebuild it with `balltrack lut build --model ...`")]
    Stale {
        /// Fingerprint stored in the file.
        table: u64,
        /// Fingerprint of the model in use.
        model: u64,
    },
}

/// FNV-1a, 64 bit.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

/// Tables compiled from one model, as written to and read from a table file: the magic, the model
/// fingerprint, the number of tables, each table, and a checksum of all that precedes it.
pub fn tables_to_bytes(tables: &[&ColourTable]) -> Vec<u8> {
    let fp = tables.first().map(|t| t.model_fingerprint).unwrap_or(0);
    let mut out = Vec::with_capacity(25 + tables.len() * TABLE_BYTES);
    out.extend_from_slice(TABLE_FILE_MAGIC);
    out.extend_from_slice(&fp.to_le_bytes());
    out.push(tables.len() as u8);
    for t in tables {
        out.push(ColourTable::space_code(t.space));
        for w in t.bits.iter() {
            out.extend_from_slice(&w.to_le_bytes());
        }
        out.extend(t.scores.iter().map(|&s| s as u8));
    }
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// Reads a table file, checking its checksum and, when `model` is given, that it was built from it.
///
/// # Errors
/// [`TableFileError`] saying what is wrong.
pub fn tables_from_bytes(
    bytes: &[u8],
    model: Option<&SvmModel>,
) -> Result<Vec<ColourTable>, TableFileError> {
    if bytes.len() < 17 || &bytes[..8] != TABLE_FILE_MAGIC {
        return Err(TableFileError::Magic);
    }
    let n = bytes[16] as usize;
    let expected = 17 + n * TABLE_BYTES + 8;
    if bytes.len() != expected {
        return Err(TableFileError::Length {
            got: bytes.len(),
            expected,
        });
    }
    let (body, sum) = bytes.split_at(expected - 8);
    if fnv1a(body) != u64::from_le_bytes(sum.try_into().unwrap_or_default()) {
        return Err(TableFileError::Checksum);
    }
    let fp = u64::from_le_bytes(bytes[8..16].try_into().unwrap_or_default());
    if let Some(m) = model {
        if m.fingerprint() != fp {
            return Err(TableFileError::Stale {
                table: fp,
                model: m.fingerprint(),
            });
        }
    }
    let mut out = Vec::with_capacity(n);
    for chunk in body[17..].chunks_exact(TABLE_BYTES) {
        let space = ColourTable::space_of(chunk[0]).ok_or(TableFileError::Space(chunk[0]))?;
        let mut bits: Box<[u32; ENTRIES / 32]> = vec![0u32; ENTRIES / 32]
            .into_boxed_slice()
            .try_into()
            .unwrap_or_else(|_| unreachable!());
        for (w, b) in bits
            .iter_mut()
            .zip(chunk[1..1 + ENTRIES / 8].chunks_exact(4))
        {
            *w = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        let mut scores: Box<[i8; ENTRIES]> = vec![0i8; ENTRIES]
            .into_boxed_slice()
            .try_into()
            .unwrap_or_else(|_| unreachable!());
        for (s, &b) in scores.iter_mut().zip(&chunk[1 + ENTRIES / 8..]) {
            *s = b as i8;
        }
        out.push(ColourTable {
            space,
            bits,
            scores,
            model_fingerprint: fp,
        });
    }
    Ok(out)
}

/// How often a table disagrees with the exact SVM over a set of pixels.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Disagreement {
    /// Pixels compared.
    pub pixels: u64,
    /// Pixels the exact SVM calls ball.
    pub exact_ball: u64,
    /// Ball by the SVM, not by the table.
    pub missed: u64,
    /// Ball by the table, not by the SVM.
    pub extra: u64,
}

impl Disagreement {
    /// The fraction of pixels where the two differ.
    pub fn rate(&self) -> f64 {
        if self.pixels == 0 {
            0.0
        } else {
            (self.missed + self.extra) as f64 / self.pixels as f64
        }
    }

    /// Adds one image's pixels (RGB) to the count; the exact SVM is evaluated once per distinct colour.
    pub fn add_rgb_pixels(
        &mut self,
        model: &SvmModel,
        table: &ColourTable,
        rgb: &[[u8; 3]],
        cache: &mut ExactCache,
    ) {
        for &p in rgb {
            let exact = cache.is_ball(model, p);
            let c = table.space.channels_from_rgb(p);
            let lut = table.is_ball(c[0], c[1], c[2]);
            self.pixels += 1;
            self.exact_ball += exact as u64;
            self.missed += (exact && !lut) as u64;
            self.extra += (!exact && lut) as u64;
        }
    }
}

/// Memoises the exact SVM per 24-bit colour (2 bits per colour: known, ball).
pub struct ExactCache {
    known: Vec<u64>,
    ball: Vec<u64>,
}

impl Default for ExactCache {
    fn default() -> Self {
        ExactCache {
            known: vec![0; (1 << 24) / 64],
            ball: vec![0; (1 << 24) / 64],
        }
    }
}

impl ExactCache {
    /// The exact class of an RGB colour.
    pub fn is_ball(&mut self, model: &SvmModel, p: [u8; 3]) -> bool {
        let i = ((p[0] as usize) << 16) | ((p[1] as usize) << 8) | p[2] as usize;
        let (w, b) = (i >> 6, 1u64 << (i & 63));
        if self.known[w] & b == 0 {
            self.known[w] |= b;
            if model.is_ball_u8(p) {
                self.ball[w] |= b;
            }
        }
        self.ball[w] & b != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::svm::default_model;

    #[test]
    fn table_agrees_with_svm_away_from_boundary() {
        let m = default_model();
        let t = ColourTable::build(&m, ColourSpace::Rgb);
        let mut checked = 0;
        for r in (0..256).step_by(7) {
            for g in (0..256).step_by(7) {
                for b in (0..256).step_by(7) {
                    let f = m.decision_u8([r as u8, g as u8, b as u8]);
                    if f.abs() > 0.6 {
                        assert_eq!(
                            t.is_ball(r as u8, g as u8, b as u8),
                            f > 0.0,
                            "rgb {r} {g} {b} f {f}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 25_000, "{checked}");
    }

    #[test]
    fn without_clears_exactly_the_bins_the_other_table_scores_at_or_below_the_level() {
        let t = ColourTable::build(&default_model(), ColourSpace::Rgb);
        // The table against itself, at a level inside the ball class: only its strongest bins stay.
        let strong = t.without(&t, 40);
        let (mut kept, mut cleared) = (0, 0);
        for i in 0..ENTRIES {
            let expect = t.is_ball_index(i) && t.score_index(i) > 40;
            assert_eq!(strong.is_ball_index(i), expect, "bin {i}");
            assert!(strong.score_index(i) <= t.score_index(i));
            kept += expect as usize;
            cleared += (t.is_ball_index(i) && !expect) as usize;
        }
        assert!(
            kept > 1000 && cleared > 1000,
            "{kept} kept, {cleared} cleared"
        );
        assert_eq!(
            t.without(&t, -128).bits[..],
            t.bits[..],
            "a level below every score clears nothing"
        );
    }

    #[test]
    fn highlights_are_bright_and_colourless_in_every_space() {
        let cases: [([u8; 3], bool); 6] = [
            ([255, 240, 255], true),  // an overexposed pink ball's centre
            ([235, 235, 235], true),  // white
            ([176, 105, 140], false), // the ball
            ([255, 150, 220], false), // a clipped but coloured pink
            ([200, 200, 200], false), // grey, not bright enough
            ([240, 240, 160], false), // bright yellow
        ];
        for space in [
            ColourSpace::Rgb,
            ColourSpace::YCbCrFull,
            ColourSpace::YCbCrVideo,
        ] {
            for (rgb, want) in cases {
                let c = space.channels_from_rgb(rgb);
                assert_eq!(space.is_highlight(c), want, "{space:?} {rgb:?} as {c:?}");
            }
        }
    }

    /// A table corrected for the light scores each bin centre as the exact model scores that colour
    /// with the cast taken out (red down, blue up, by half the cast each in log units) and brightened.
    #[test]
    fn a_corrected_table_scores_the_colour_under_neutral_light() {
        let model = default_model();
        let correction = Correction { warm: 3, gain: 2 };
        let (g, cast) = (correction.gain(), correction.warm_cast());
        let (red, blue) = (g * (-0.5 * cast).exp(), g * (0.5 * cast).exp());
        for space in [ColourSpace::Rgb, ColourSpace::YCbCrVideo] {
            let plain = ColourTable::build(&model, space);
            let warm = ColourTable::build_corrected(&model, space, correction);
            let mut changed = 0;
            for i in (0..ENTRIES).step_by(101) {
                let centre = [i >> 12, (i >> 6) & 63, i & 63].map(bin_centre);
                let c = centre.map(|v| v as u8);
                let rgb = space.rgb_from_channels(centre);
                let neutral = [
                    (rgb[0] * red).min(255.0),
                    (rgb[1] * g).min(255.0),
                    (rgb[2] * blue).min(255.0),
                ];
                let want = model.decision(neutral.map(|v| v / 255.0));
                let got = warm.score(c[0], c[1], c[2]) as f64 / SCORE_SCALE;
                let tol = 1.5 / SCORE_SCALE;
                assert!(
                    (got - want.clamp(-127.0 / SCORE_SCALE, 127.0 / SCORE_SCALE)).abs() <= tol,
                    "{space:?} bin {c:?}: corrected {got}, exact {want}"
                );
                changed +=
                    (warm.is_ball(c[0], c[1], c[2]) != plain.is_ball(c[0], c[1], c[2])) as u32;
            }
            assert!(changed > 0, "{space:?}: the correction changed no class");
        }
    }

    /// The fast build against the exact decision function at every seventh bin centre (the 2015 model
    /// and the 445-vector confirming model): RGB to rounding, the YCbCr spaces within a small fraction of a
    /// score step, and bins whose class differs only where the exact value is within that of zero.
    #[test]
    fn the_separable_build_matches_the_exact_svm_at_every_bin_centre() {
        for model in [default_model(), crate::vision::svm::confirm_model()] {
            let grid = rgb_grid(&model);
            for space in [
                ColourSpace::Rgb,
                ColourSpace::YCbCrFull,
                ColourSpace::YCbCrVideo,
            ] {
                let tol = match space {
                    ColourSpace::Rgb => 1e-9,
                    _ => 1.0 / SCORE_SCALE,
                };
                let (mut worst, mut flipped) = (0f64, 0);
                for i in (0..ENTRIES).step_by(7) {
                    let c = [
                        bin_centre(i >> 12),
                        bin_centre((i >> 6) & 63),
                        bin_centre(i & 63),
                    ];
                    let rgb = space.rgb_from_channels(c);
                    let exact = model.decision([rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0]);
                    let fast = match space {
                        ColourSpace::Rgb => grid[i],
                        _ => interpolate(&grid, rgb),
                    };
                    worst = worst.max((fast - exact).abs());
                    if (fast > 0.0) != (exact > 0.0) {
                        flipped += 1;
                        assert!(exact.abs() < tol, "{space:?} bin {i}: {fast} vs {exact}");
                    }
                }
                eprintln!("{space:?}: worst |error| {worst:.2e}, {flipped} bins flipped");
                assert!(worst < tol, "{space:?}: {worst}");
            }
        }
    }

    #[test]
    fn the_fixed_point_conversion_to_rgb_is_within_one_level() {
        for space in [ColourSpace::YCbCrFull, ColourSpace::YCbCrVideo] {
            for (a, b, c) in (0..=255u8).step_by(5).flat_map(|a| {
                (0..=255u8)
                    .step_by(15)
                    .flat_map(move |b| (0..=255u8).step_by(15).map(move |c| (a, b, c)))
            }) {
                let exact = space.rgb_from_channels([a as f64, b as f64, c as f64]);
                let fixed = space.rgb_u8([a, b, c]);
                for ch in 0..3 {
                    let d = (fixed[ch] as f64 - exact[ch].round()).abs();
                    assert!(
                        d <= 1.0,
                        "{space:?} {:?}: {fixed:?} vs {exact:?}",
                        [a, b, c]
                    );
                }
            }
        }
    }

    #[test]
    fn colour_space_round_trip_is_close() {
        for space in [ColourSpace::YCbCrFull, ColourSpace::YCbCrVideo] {
            for rgb in [
                [250u8, 60, 160],
                [10, 200, 30],
                [128, 128, 128],
                [200, 190, 20],
            ] {
                let c = space.channels_from_rgb(rgb);
                let back = space.rgb_from_channels([c[0] as f64, c[1] as f64, c[2] as f64]);
                for k in 0..3 {
                    assert!(
                        (back[k] - rgb[k] as f64).abs() < 2.5,
                        "{space:?} {rgb:?} -> {c:?} -> {back:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn table_files_round_trip_and_refuse_corruption_and_stale_models() {
        let m = default_model();
        let a = ColourTable::build(&m, ColourSpace::YCbCrFull);
        let b = ColourTable::build(&m, ColourSpace::Rgb);
        let bytes = tables_to_bytes(&[&a, &b]);
        let back = tables_from_bytes(&bytes, Some(&m)).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].space, ColourSpace::YCbCrFull);
        assert_eq!(back[1].space, ColourSpace::Rgb);
        assert!(back[0].bits == a.bits && back[0].scores == a.scores);
        assert!(back[1].bits == b.bits && back[1].scores == b.scores);
        let mut bad = bytes.clone();
        bad[5000] ^= 1;
        assert_eq!(
            tables_from_bytes(&bad, None).unwrap_err(),
            TableFileError::Checksum
        );
        assert!(matches!(
            tables_from_bytes(&bytes[..bytes.len() - 1], None),
            Err(TableFileError::Length { .. })
        ));
        assert_eq!(
            tables_from_bytes(b"hello", None).unwrap_err(),
            TableFileError::Magic
        );
        let mut other = m.clone();
        other.intercept += 0.01;
        assert!(matches!(
            tables_from_bytes(&bytes, Some(&other)),
            Err(TableFileError::Stale { .. })
        ));
    }

    #[test]
    fn scores_keep_the_class_sign() {
        let t = ColourTable::build(&default_model(), ColourSpace::YCbCrFull);
        for i in (0..ENTRIES).step_by(97) {
            assert_eq!(t.is_ball_index(i), t.scores[i] > 0);
        }
    }
}
