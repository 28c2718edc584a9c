//! The colour and level of a frame's light, read from its white patch, so the colour tables can be
//! corrected for it: the 2015 colour model was trained on sunlit, well-exposed frames, and a pink ball
//! under warm light (tungsten, a late sun, a camera whose white balance lags) turns orange-red, and
//! in an underexposed frame (manual exposure under cloud) dark purple, both of which it calls
//! background.
//!
//! The estimate is the classic white-patch one, restricted to grey: among a sparse grid of pixels
//! (about [`SAMPLES`]), those that are nearly colourless (max - min channel at most
//! [`GREY_SPREAD_PERCENT`] of max), neither dark nor clipped, are ranked by luma, and the brightest
//! [`WHITE_PERCENT`] of them are taken as white: the log of their red-to-blue ratio is the warm cast,
//! and their luma the exposure. Saturated colours (the ball itself, a red jacket, the sky's blue)
//! never enter, so a large pink ball does not read as warm light.
//!
//! A frame is corrected in steps ([`Correction`]), each with its own tables: only a warm cast beyond
//! [`DEAD_ZONE`] (on well-balanced daylight frames the estimate stays within about -0.2..0.02; the
//! brightest grey is often a slightly blue sky, and correcting that towards warm would turn grey
//! pink), and only a white patch darker than [`WHITE_LUMA`].

use super::image::Image;

/// About this many pixels are sampled, on a regular grid, whatever the frame size.
pub const SAMPLES: usize = 1536;
/// A sample is grey when its channels spread at most this percentage of its largest channel.
pub const GREY_SPREAD_PERCENT: u32 = 40;
/// The brightest percentage of the grey samples taken as the white patch.
pub const WHITE_PERCENT: u32 = 5;
/// Fewer white samples than this: no estimate.
pub const MIN_WHITE: u32 = 8;
/// Warm casts up to this (natural log of red over blue) are left alone: above the daylight frames'
/// estimates (at most 0.02 on the shared ones), and a correction one step too strong is harmless
/// (the tracker loses nothing on frames shifted 0.24 towards cool).
pub const DEAD_ZONE: f32 = 0.05;
/// Warm corrections come in steps of this many log units...
pub const WARM_STEP: f32 = 0.1;
/// ... at most this many (0.4: red against blue raised by half).
pub const MAX_WARM: u8 = 4;
/// A white patch at least this bright (full-range luma) is well exposed; a darker one is brightened
/// to it.
pub const WHITE_LUMA: f32 = 200.0;
/// Gains come in steps of this many log units (x1.16)...
pub const GAIN_STEP: f32 = 0.15;
/// ... at most this many (x1.57: a frame without anything white in it is not brightened beyond).
pub const MAX_GAIN: u8 = 3;

/// What the white patch says about the light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhitePatch {
    /// `ln(R / B)` of the white patch (mean red over mean blue): positive when the light is warm.
    pub warm: f32,
    /// Its mean full-range luma, 0..255.
    pub luma: f32,
}

/// The white patch of a frame ([`WhitePatch`]), or `None` when it has too few usable grey pixels.
/// About [`SAMPLES`] pixel reads and no allocation.
pub fn white_patch(img: &Image) -> Option<WhitePatch> {
    if img.width == 0 || img.height == 0 {
        return None;
    }
    let space = img.format.colour_space();
    let step = ((img.width * img.height) as f64 / SAMPLES as f64)
        .sqrt()
        .ceil()
        .max(1.0) as usize;
    // The grey samples, packed luma << 16 | red << 8 | blue.
    let mut grey = [0u32; 2 * SAMPLES];
    let mut n = 0usize;
    let mut hist = [0u32; 256];
    for y in (step / 2..img.height).step_by(step) {
        for x in (step / 2..img.width).step_by(step) {
            let [r, g, b] = space.rgb_u8(img.channels(x, y)).map(u32::from);
            let (mx, mn) = (r.max(g).max(b), r.min(g).min(b));
            let luma = (77 * r + 150 * g + 29 * b) >> 8;
            if mx < 250
                && luma > 30
                && 100 * (mx - mn) <= GREY_SPREAD_PERCENT * mx
                && n < grey.len()
            {
                grey[n] = luma << 16 | r << 8 | b;
                hist[luma as usize] += 1;
                n += 1;
            }
        }
    }
    // The luma at and above which the brightest WHITE_PERCENT of the grey samples lie.
    let want = (n as u32 * WHITE_PERCENT).div_ceil(100).max(1);
    let (mut above, mut cut) = (0u32, 255usize);
    while cut > 0 && above + hist[cut] < want {
        above += hist[cut];
        cut -= 1;
    }
    let (mut sl, mut sr, mut sb, mut k) = (0u32, 0u32, 0u32, 0u32);
    for &p in grey[..n].iter().filter(|&&p| (p >> 16) as usize >= cut) {
        sl += p >> 16;
        sr += (p >> 8) & 255;
        sb += p & 255;
        k += 1;
    }
    (k >= MIN_WHITE && sr > 0 && sb > 0).then(|| WhitePatch {
        warm: (sr as f32 / sb as f32).ln(),
        luma: sl as f32 / k as f32,
    })
}

/// A correction of the colour tables for the light: `warm` steps of [`WARM_STEP`] of warm cast taken
/// out, and the colours brightened by `gain` steps of [`GAIN_STEP`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Correction {
    /// Warm steps, 0..=[`MAX_WARM`].
    pub warm: u8,
    /// Gain steps, 0..=[`MAX_GAIN`].
    pub gain: u8,
}

impl Correction {
    /// No correction: daylight, well exposed.
    pub const NONE: Correction = Correction { warm: 0, gain: 0 };
    /// The number of distinct corrections.
    pub const COUNT: usize = (MAX_WARM as usize + 1) * (MAX_GAIN as usize + 1);

    /// The correction for a frame with this white patch (none without one): the part of the warm cast
    /// beyond [`DEAD_ZONE`] and the gain that brings the patch to [`WHITE_LUMA`], each to the nearest
    /// step and at most the largest.
    pub fn for_patch(patch: Option<WhitePatch>) -> Correction {
        let Some(p) = patch.filter(|p| p.warm.is_finite() && p.luma.is_finite() && p.luma > 0.0)
        else {
            return Correction::NONE;
        };
        let steps = |v: f32, step: f32, max: u8| (v / step).round().clamp(0.0, max as f32) as u8;
        Correction {
            warm: steps(p.warm - DEAD_ZONE, WARM_STEP, MAX_WARM),
            gain: steps((WHITE_LUMA / p.luma).ln(), GAIN_STEP, MAX_GAIN),
        }
    }

    /// A dense index, 0 for [`Correction::NONE`], below [`Correction::COUNT`].
    pub fn index(self) -> usize {
        let (w, g) = (
            self.warm.min(MAX_WARM) as usize,
            self.gain.min(MAX_GAIN) as usize,
        );
        w * (MAX_GAIN as usize + 1) + g
    }

    /// The correction of a dense index ([`Correction::index`]).
    pub fn from_index(i: usize) -> Correction {
        let i = i % Correction::COUNT;
        Correction {
            warm: (i / (MAX_GAIN as usize + 1)) as u8,
            gain: (i % (MAX_GAIN as usize + 1)) as u8,
        }
    }

    /// The warm cast taken out, in log units of red over blue.
    pub fn warm_cast(self) -> f64 {
        self.warm.min(MAX_WARM) as f64 * WARM_STEP as f64
    }

    /// The factor the colours are brightened by.
    pub fn gain(self) -> f64 {
        (self.gain.min(MAX_GAIN) as f64 * GAIN_STEP as f64).exp()
    }

    /// The colour (RGB, 0..255 scale) an observed colour would have under neutral, well-exposed light.
    pub fn apply(self, rgb: [f64; 3]) -> [f64; 3] {
        if self == Correction::NONE {
            return rgb;
        }
        let (g, w) = (self.gain(), self.warm_cast());
        let (red, blue) = (g * (-0.5 * w).exp(), g * (0.5 * w).exp());
        [
            (rgb[0] * red).min(255.0),
            (rgb[1] * g).min(255.0),
            (rgb[2] * blue).min(255.0),
        ]
    }
}

/// A set of light corrections, one bit per [`Correction::index`]: a plain value, copied, never
/// shared between threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Corrections(u32);

const _: () = assert!(Correction::COUNT <= 32, "one bit per correction in a u32");

impl Corrections {
    /// The empty set.
    pub const EMPTY: Corrections = Corrections(0);

    /// Adds `c`.
    pub fn insert(&mut self, c: Correction) {
        self.0 |= 1 << c.index();
    }

    /// Whether `c` is in the set.
    pub fn contains(self, c: Correction) -> bool {
        self.0 & (1 << c.index()) != 0
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The corrections of this set that are not in `other`.
    pub fn without(self, other: Corrections) -> Corrections {
        Corrections(self.0 & !other.0)
    }

    /// This set and `other` together.
    pub fn union(self, other: Corrections) -> Corrections {
        Corrections(self.0 | other.0)
    }
}

impl IntoIterator for Corrections {
    type Item = Correction;
    type IntoIter = CorrectionsIter;

    fn into_iter(self) -> CorrectionsIter {
        CorrectionsIter {
            bits: self.0,
            at: 0,
        }
    }
}

/// The corrections of a [`Corrections`] set, in index order.
#[derive(Debug, Clone)]
pub struct CorrectionsIter {
    bits: u32,
    at: usize,
}

impl Iterator for CorrectionsIter {
    type Item = Correction;

    fn next(&mut self) -> Option<Correction> {
        while self.at < Correction::COUNT {
            let i = self.at;
            self.at += 1;
            if self.bits & (1 << i) != 0 {
                return Some(Correction::from_index(i));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_corrections_set_holds_each_correction_once_in_index_order() {
        let mut set = Corrections::EMPTY;
        let (a, b) = (Correction::from_index(5), Correction::from_index(2));
        set.insert(a);
        set.insert(b);
        set.insert(a);
        assert!(set.contains(a) && set.contains(b) && !set.contains(Correction::NONE));
        assert_eq!(set.into_iter().collect::<Vec<_>>(), vec![b, a]);
        let mut only_b = Corrections::EMPTY;
        only_b.insert(b);
        assert_eq!(set.without(only_b).into_iter().collect::<Vec<_>>(), vec![a]);
        assert_eq!(only_b.union(set), set);
        let mut all = Corrections::EMPTY;
        (0..Correction::COUNT).for_each(|i| all.insert(Correction::from_index(i)));
        assert_eq!(all.into_iter().count(), Correction::COUNT);
    }
    use crate::vision::image::PixelFormat;

    /// A frame of grey steps (dark to light) with a pink disc in the middle, under light that
    /// multiplies red, green and blue by these gains, in `format`.
    fn scene(light: [f32; 3], format: PixelFormat) -> Image {
        let (w, h) = (160, 120);
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let v = 40.0 + 180.0 * x as f32 / w as f32;
                let (dx, dy) = (x as f32 - 80.0, y as f32 - 60.0);
                let c = if dx * dx + dy * dy < 900.0 {
                    [235.0, 110.0, 175.0]
                } else {
                    [v, v, v]
                };
                for (ch, g) in c.iter().zip(light) {
                    rgb.push((ch * g).round().clamp(0.0, 255.0) as u8);
                }
            }
        }
        let rgb = Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap();
        crate::frames::convert_rgb(&rgb, format)
    }

    #[test]
    fn the_light_is_read_from_the_grey_pixels() {
        for format in [PixelFormat::Rgb24, PixelFormat::YCbCr24, PixelFormat::Yuyv] {
            let neutral = white_patch(&scene([1.0; 3], format)).unwrap();
            assert!(
                neutral.warm.abs() < 0.03,
                "{format:?}: neutral light read as {neutral:?}"
            );
            assert!(
                (neutral.luma - 212.0).abs() < 8.0,
                "{format:?}: {neutral:?}"
            );
            let warm = white_patch(&scene([1.08, 1.0, 0.8], format)).unwrap();
            let want = (1.08f32 / 0.8).ln();
            assert!(
                (warm.warm - want).abs() < 0.04,
                "{format:?}: warm light {warm:?}, want {want}"
            );
            let cool = white_patch(&scene([0.9, 1.0, 1.1], format)).unwrap();
            assert!(cool.warm < -0.1, "{format:?}: cool light read as {cool:?}");
            let dark = white_patch(&scene([0.6; 3], format)).unwrap();
            assert!(
                (dark.luma / neutral.luma - 0.6).abs() < 0.03,
                "{format:?}: {dark:?}"
            );
        }
    }

    #[test]
    fn only_warm_casts_beyond_the_dead_zone_and_dim_white_are_corrected() {
        let c = |warm: f32, luma: f32| Correction::for_patch(Some(WhitePatch { warm, luma }));
        assert_eq!(c(-0.3, 230.0), Correction::NONE);
        assert_eq!(c(DEAD_ZONE, WHITE_LUMA), Correction::NONE);
        assert_eq!(
            c(DEAD_ZONE + WARM_STEP, 250.0),
            Correction { warm: 1, gain: 0 }
        );
        assert_eq!(c(DEAD_ZONE + 2.4 * WARM_STEP, 255.0).warm, 2);
        assert_eq!(
            c(5.0, 1.0),
            Correction {
                warm: MAX_WARM,
                gain: MAX_GAIN
            }
        );
        assert_eq!(c(0.0, WHITE_LUMA * (-2.0 * GAIN_STEP).exp()).gain, 2);
        assert_eq!(c(f32::NAN, 100.0), Correction::NONE);
        assert_eq!(c(0.5, f32::INFINITY), Correction::NONE);
        assert_eq!(Correction::for_patch(None), Correction::NONE);
        for i in 0..Correction::COUNT {
            assert_eq!(Correction::from_index(i).index(), i);
        }
        assert_eq!(Correction::NONE.index(), 0);
    }

    #[test]
    fn a_frame_without_grey_has_no_white_patch() {
        let rgb = [235u8, 110, 175].repeat(64 * 48);
        let img = Image::from_raw(64, 48, PixelFormat::Rgb24, rgb).unwrap();
        assert_eq!(white_patch(&img), None);
    }
}
