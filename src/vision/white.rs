//! The colour cast of a frame's light, estimated from its white patch, so the colour tables can be
//! corrected for warm light (tungsten, sunset, a camera whose white balance lags): the 2015 colour
//! model was trained on daylight frames, and a pink ball under warm light turns orange-red, which it
//! calls background.
//!
//! The estimate is the classic white-patch one, restricted to grey: among a sparse grid of pixels
//! (about [`SAMPLES`]), those that are nearly colourless (max - min channel at most
//! [`GREY_SPREAD`] of max), neither dark nor clipped, are ranked by luma, and the brightest
//! [`WHITE_FRACTION`] of them are taken as white. Under neutral light they are white, so the log of
//! their red-to-blue ratio is the cast. Saturated colours (the ball itself, a red jacket, the sky's
//! blue) never enter, so a large pink ball does not read as warm light.

use super::image::Image;

/// About this many pixels are sampled, on a regular grid, whatever the frame size.
pub const SAMPLES: usize = 5000;
/// A sample is grey when its channels spread at most this fraction of its largest channel.
pub const GREY_SPREAD: f32 = 0.4;
/// The brightest fraction of the grey samples taken as the white patch.
pub const WHITE_FRACTION: f32 = 0.05;
/// Fewer white samples than this: no estimate (0).
pub const MIN_WHITE: u32 = 20;

/// Casts up to this are left alone: on well-balanced daylight frames the estimate stays within
/// about -0.2..0.02 (the brightest grey is often a slightly blue sky), and only a warm cast is
/// corrected (correcting towards warm turns sky-lit grey pink).
pub const DEAD_ZONE: f32 = 0.1;
/// Corrections come in steps of this many log units, each with its own colour tables.
pub const STEP: f32 = 0.1;
/// The largest correction, in steps (0.4: red against blue raised by half).
pub const MAX_STEPS: usize = 4;

/// The correction step for a frame whose light has this warm cast ([`warm_cast`]): the part of the
/// cast beyond [`DEAD_ZONE`], in [`STEP`]s, at most [`MAX_STEPS`]; 0 for none.
pub fn correction_step(cast: f32) -> usize {
    if !cast.is_finite() {
        return 0;
    }
    ((cast - DEAD_ZONE) / STEP)
        .round()
        .clamp(0.0, MAX_STEPS as f32) as usize
}

/// The warm cast that correction step `step` removes, in log units.
pub fn step_cast(step: usize) -> f64 {
    step as f64 * STEP as f64
}

/// The warm cast of a frame's light: `ln(R / B)` of its white patch (mean red over mean blue),
/// positive when the light is warm; 0 when the frame has too few usable grey pixels.
pub fn warm_cast(img: &Image) -> f32 {
    if img.width == 0 || img.height == 0 {
        return 0.0;
    }
    let space = img.format.colour_space();
    let step = (((img.width * img.height) as f32 / SAMPLES as f32).sqrt() as usize).max(1);
    // The grey samples' luma and red and blue, found once on the grid.
    let grey = |x: usize, y: usize| -> Option<(u8, u32, u32)> {
        let c = img.channels(x, y);
        let [r, g, b] = space.rgb_u8(c);
        let (mx, mn) = (r.max(g).max(b), r.min(g).min(b));
        let luma = ((77 * r as u32 + 150 * g as u32 + 29 * b as u32) >> 8) as u8;
        (mx < 250 && luma > 30 && ((mx - mn) as f32) <= GREY_SPREAD * mx as f32)
            .then_some((luma, r as u32, b as u32))
    };
    let grid = || {
        (step / 2..img.height)
            .step_by(step)
            .flat_map(move |y| (step / 2..img.width).step_by(step).map(move |x| (x, y)))
    };
    let mut hist = [0u32; 256];
    let mut n = 0u32;
    for (x, y) in grid() {
        if let Some((l, _, _)) = grey(x, y) {
            hist[l as usize] += 1;
            n += 1;
        }
    }
    // The luma above which the brightest WHITE_FRACTION of the grey samples lie.
    let want = ((n as f32 * WHITE_FRACTION).ceil() as u32).max(1);
    let (mut above, mut cut) = (0u32, 255usize);
    while cut > 0 && above + hist[cut] < want {
        above += hist[cut];
        cut -= 1;
    }
    let (mut sr, mut sb, mut k) = (0u64, 0u64, 0u32);
    for (x, y) in grid() {
        if let Some((_, r, b)) = grey(x, y).filter(|g| g.0 as usize >= cut) {
            sr += r as u64;
            sb += b as u64;
            k += 1;
        }
    }
    if k < MIN_WHITE || sr == 0 || sb == 0 {
        return 0.0;
    }
    (sr as f32 / sb as f32).ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::image::PixelFormat;

    /// A frame of grey steps (dark to light) with a pink disc in the middle, under light that
    /// multiplies red and blue by these gains, in `format`.
    fn scene(red: f32, blue: f32, format: PixelFormat) -> Image {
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
                for (ch, g) in c.iter().zip([red, 1.0, blue]) {
                    rgb.push((ch * g).round().clamp(0.0, 255.0) as u8);
                }
            }
        }
        let rgb = Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap();
        crate::frames::convert_rgb(&rgb, format)
    }

    #[test]
    fn the_cast_of_tinted_light_is_read_from_the_grey_pixels() {
        for format in [PixelFormat::Rgb24, PixelFormat::YCbCr24, PixelFormat::Yuyv] {
            let neutral = warm_cast(&scene(1.0, 1.0, format));
            assert!(
                neutral.abs() < 0.03,
                "{format:?}: neutral light read as {neutral}"
            );
            let warm = warm_cast(&scene(1.08, 0.8, format));
            let want = (1.08f32 / 0.8).ln();
            assert!(
                (warm - want).abs() < 0.04,
                "{format:?}: warm light {warm}, want {want}"
            );
            let cool = warm_cast(&scene(0.9, 1.1, format));
            assert!(cool < -0.1, "{format:?}: cool light read as {cool}");
        }
    }

    #[test]
    fn only_warm_casts_beyond_the_dead_zone_are_corrected() {
        assert_eq!(correction_step(-0.3), 0);
        assert_eq!(correction_step(DEAD_ZONE), 0);
        assert_eq!(correction_step(DEAD_ZONE + STEP), 1);
        assert_eq!(correction_step(DEAD_ZONE + 2.4 * STEP), 2);
        assert_eq!(correction_step(5.0), MAX_STEPS);
        assert_eq!(correction_step(f32::NAN), 0);
        assert_eq!(correction_step(f32::INFINITY), 0);
    }

    #[test]
    fn a_frame_without_grey_has_no_cast() {
        let rgb = [235u8, 110, 175].repeat(64 * 48);
        let img = Image::from_raw(64, 48, PixelFormat::Rgb24, rgb).unwrap();
        assert_eq!(warm_cast(&img), 0.0);
    }
}
