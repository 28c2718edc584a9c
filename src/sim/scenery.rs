//! The real pixels the virtual camera is made of: a ball-free frame mapped onto a dome around the
//! observer, and a palette of real ball pixels ordered from shadow to highlight.

use super::scenario::BackgroundSpec;
use std::path::{Path, PathBuf};

/// Entries of the ball palette (each the mean of a luma quantile of the real ball pixels).
const PALETTE_LEN: usize = 32;

/// The default background, built into the program (so an installed `balltrack sim` needs no
/// checkout): the sunny frame with the ball painted out, `tests/data/golden/no_ball.jpg`.
const BUNDLED_BACKGROUND: &[u8] = include_bytes!("../../tests/data/golden/no_ball.jpg");

/// The 2015 ball patches of `tests/data/patches2015/ball`, built in likewise.
const BUNDLED_BALL_PATCHES: [&[u8]; 5] = [
    include_bytes!("../../tests/data/patches2015/ball/ball_s_1.png"),
    include_bytes!("../../tests/data/patches2015/ball/ball_s_2.png"),
    include_bytes!("../../tests/data/patches2015/ball/ball_s_3.png"),
    include_bytes!("../../tests/data/patches2015/ball/ball_s_5.png"),
    include_bytes!("../../tests/data/patches2015/ball/ball_s_6.png"),
];

/// Why the scenery could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SceneryError {
    /// A background image that cannot be read or decoded.
    #[error("{}: {source}", .path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The decoder's or the OS's error.
        source: image::ImageError,
    },
    /// A built-in image that does not decode (a broken build).
    #[error("built-in image: {0}")]
    BuiltIn(#[source] image::ImageError),
    /// Built-in ball patches with too few pixels for a palette.
    #[error("no ball pixels in the built-in patches")]
    NoBallPixels,
}

/// Loads an image file as RGB.
fn load_rgb(path: &Path) -> Result<image::RgbImage, SceneryError> {
    image::open(path)
        .map(|i| i.to_rgb8())
        .map_err(|source| SceneryError::Image {
            path: path.into(),
            source,
        })
}

/// Decodes built-in image bytes as RGB.
fn decode_rgb(bytes: &[u8]) -> Result<image::RgbImage, SceneryError> {
    image::load_from_memory(bytes)
        .map(|i| i.to_rgb8())
        .map_err(SceneryError::BuiltIn)
}

/// A frame on the dome: azimuth and elevation map linearly onto its columns and rows at one
/// angular scale, mirrored where the image repeats.
#[derive(Debug, Clone)]
pub struct Dome {
    rgb: Vec<[u8; 3]>,
    width: usize,
    height: usize,
    /// Texels per degree.
    texels_per_deg: f64,
    /// The horizon's row.
    horizon_row: f64,
    /// Where things above the ground stand, m (0: none, open sky).
    pub backdrop_m: f64,
}

impl Dome {
    /// The dome of a background spec (the bundled ball-removed sunny frame when it names none).
    ///
    /// # Errors
    /// [`SceneryError`]: the image cannot be read.
    pub fn load(spec: &BackgroundSpec) -> Result<Dome, SceneryError> {
        let img = match &spec.image {
            Some(path) => load_rgb(path)?,
            None => decode_rgb(BUNDLED_BACKGROUND)?,
        };
        let (width, height) = (img.width() as usize, img.height() as usize);
        Ok(Dome {
            rgb: img.pixels().map(|p| p.0).collect(),
            width,
            height,
            texels_per_deg: width as f64 / spec.span_deg,
            horizon_row: spec.horizon * height as f64,
            backdrop_m: spec.backdrop_m,
        })
    }

    /// The texel coordinates of a direction (azimuth from north, elevation up), degrees.
    pub fn texel(&self, az_deg: f64, el_deg: f64) -> (f64, f64) {
        (
            self.width as f64 / 2.0 + az_deg * self.texels_per_deg,
            self.horizon_row - el_deg * self.texels_per_deg,
        )
    }

    /// The colour at texel coordinates (nearest texel, mirrored repeat).
    #[inline]
    pub fn at(&self, u: f64, v: f64) -> [u8; 3] {
        let x = mirror(u as i64, self.width);
        let y = mirror(v as i64, self.height);
        self.rgb[y * self.width + x]
    }
}

/// `i` folded into `0..n` by mirrored repetition.
#[inline]
fn mirror(i: i64, n: usize) -> usize {
    let n = n as i64;
    let m = i.rem_euclid(2 * n);
    (if m >= n { 2 * n - 1 - m } else { m }) as usize
}

/// Real ball pixels ordered by luma, shadow first.
#[derive(Debug, Clone)]
pub struct BallPalette {
    entries: Vec<[f32; 3]>,
}

impl BallPalette {
    /// The palette of the 2015 ball patches (built in).
    ///
    /// # Errors
    /// [`SceneryError`]: a patch cannot be decoded.
    pub fn bundled() -> Result<BallPalette, SceneryError> {
        let mut px = Vec::new();
        for bytes in BUNDLED_BALL_PATCHES {
            px.extend(decode_rgb(bytes)?.pixels().map(|p| p.0));
        }
        BallPalette::from_pixels(&px).ok_or(SceneryError::NoBallPixels)
    }

    /// A palette from ball pixels (none when there are fewer than the palette's entries).
    pub fn from_pixels(px: &[[u8; 3]]) -> Option<BallPalette> {
        if px.len() < PALETTE_LEN {
            return None;
        }
        let luma = |p: &[u8; 3]| 299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32;
        let mut sorted = px.to_vec();
        sorted.sort_by_key(luma);
        let entries = sorted
            .chunks(sorted.len().div_ceil(PALETTE_LEN))
            .map(|c| {
                let n = c.len() as f32;
                std::array::from_fn(|k| c.iter().map(|p| p[k] as f32).sum::<f32>() / n)
            })
            .collect();
        Some(BallPalette { entries })
    }

    /// The colour of a surface lit to `s` (0: deepest shadow, 1: brightest highlight).
    pub fn shade(&self, s: f32) -> [f32; 3] {
        let i = (s.clamp(0.0, 1.0) * (self.entries.len() - 1) as f32).round() as usize;
        self.entries[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palette_runs_from_dark_to_bright_pink_and_the_dome_mirrors() {
        let p = BallPalette::bundled().unwrap();
        let (lo, hi) = (p.shade(0.0), p.shade(1.0));
        assert!(lo.iter().sum::<f32>() < hi.iter().sum::<f32>());
        // Pink: red above green.
        assert!(
            hi[0] > hi[1] + 30.0 && p.shade(0.5)[0] > p.shade(0.5)[1] + 30.0,
            "{hi:?}"
        );
        assert_eq!(mirror(-1, 10), 0);
        assert_eq!(mirror(10, 10), 9);
        assert_eq!(mirror(23, 10), 3);
    }
}
