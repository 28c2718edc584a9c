//! The classify kernels: a frame's pixels through a colour table into a bit-packed mask.

use super::image::{Image, PixelFormat, Rect};
use super::lut::{index, ColourTable};
use super::morphology::BitPlane;

/// Packs the class bits of up to 64 pixels, given their table indices in order.
#[inline(always)]
fn pack64(bit: impl Fn(usize) -> u32, n: usize, mut indices: impl Iterator<Item = usize>) -> u64 {
    // Two 32-bit halves: variable u64 shifts take several instructions on a 32-bit core.
    let (mut lo, mut hi) = (0u32, 0u32);
    for (b, i) in (0..n.min(32)).zip(&mut indices) {
        lo |= bit(i) << b;
    }
    for (b, i) in (0..n.saturating_sub(32)).zip(&mut indices) {
        hi |= bit(i) << b;
    }
    lo as u64 | ((hi as u64) << 32)
}

/// [`pack64`] of the `n` pixels from pixel `first` on of a row's bytes `px`, pixel k starting at
/// byte `k * stride`, its channels at offsets `A`, `B` and `C` (`C` the largest). One bounds check
/// per pixel: the Cortex-A8 spends 29 instructions a working pixel on a 640x480 YUYV frame's
/// finest ACQUIRE pass here (the row set-up included), against 37 through a
/// `chunks_exact(..).step_by(..)` iterator (`scripts/arm-icount.sh`, stage `classify`).
#[inline(always)]
fn pack_strided<const A: usize, const B: usize, const C: usize>(
    bit: impl Fn(usize) -> u32,
    n: usize,
    (px, stride, first): (&[u8], usize, usize),
) -> u64 {
    let at = |k: usize| {
        let o = (first + k) * stride;
        let c = &px[o..o + C + 1];
        bit(index(c[A], c[B], c[C]))
    };
    let (mut lo, mut hi) = (0u32, 0u32);
    for b in 0..n.min(32) {
        lo |= at(b) << b;
    }
    for b in 32..n {
        hi |= at(b) << (b - 32);
    }
    lo as u64 | ((hi as u64) << 32)
}

/// Classifies every `step`-th pixel of `rect` into a packed mask (ball where the model says ball).
pub fn classify_into(
    img: &Image,
    rect: Rect,
    step: usize,
    table: &ColourTable,
    mask: &mut BitPlane,
) {
    classify_with(img, rect, step, move |i| table.bit(i), mask);
}

/// Like [`classify_into`], but a pixel is set only where the stored decision value exceeds `level`
/// (in [`SCORE_SCALE`] units; level 0 is the model's own boundary).
pub fn classify_above_into(
    img: &Image,
    rect: Rect,
    step: usize,
    table: &ColourTable,
    level: i8,
    mask: &mut BitPlane,
) {
    classify_with(
        img,
        rect,
        step,
        move |i| (table.score_index(i) > level) as u32,
        mask,
    );
}

#[inline(always)]
fn classify_with(
    img: &Image,
    rect: Rect,
    step: usize,
    bit: impl Fn(usize) -> u32 + Copy,
    mask: &mut BitPlane,
) {
    let (ww, wh) = (rect.w.div_ceil(step), rect.h.div_ceil(step));
    mask.reset(ww, wh);
    let row_bytes = img.format.row_bytes(img.width);
    let wpr = mask.wpr;
    for j in 0..wh {
        let y = rect.y + j * step;
        let row = &img.data[y * row_bytes..(y + 1) * row_bytes];
        let out = &mut mask.data[j * wpr..(j + 1) * wpr];
        match img.format {
            PixelFormat::Rgb24 | PixelFormat::YCbCr24 => {
                let px = &row[rect.x * 3..];
                for (wi, word) in out.iter_mut().enumerate() {
                    let n = (ww - wi * 64).min(64);
                    *word = pack_strided::<0, 1, 2>(bit, n, (px, 3 * step, wi * 64));
                }
            }
            PixelFormat::Yuyv if step.is_multiple_of(2) && rect.x.is_multiple_of(2) => {
                // One pixel per macropixel (its first Y).
                let px = &row[rect.x * 2..];
                for (wi, word) in out.iter_mut().enumerate() {
                    let n = (ww - wi * 64).min(64);
                    *word = pack_strided::<0, 1, 3>(bit, n, (px, 2 * step, wi * 64));
                }
            }
            PixelFormat::Yuyv if step == 1 && rect.x.is_multiple_of(2) => {
                // Both pixels of a macropixel share its chroma bits.
                let mut px = row[rect.x * 2..].chunks_exact(4).flat_map(|m| {
                    let uv = index(0, m[1], m[3]);
                    [
                        uv | ((m[0] as usize >> 2) << 12),
                        uv | ((m[2] as usize >> 2) << 12),
                    ]
                });
                for (wi, word) in out.iter_mut().enumerate() {
                    *word = pack64(bit, (ww - wi * 64).min(64), &mut px);
                }
            }
            PixelFormat::Yuyv => {
                let mut px = (0..ww).map(|i| {
                    let x = rect.x + i * step;
                    let m = (x & !1) * 2;
                    index(row[x * 2], row[m + 1], row[m + 3])
                });
                for (wi, word) in out.iter_mut().enumerate() {
                    *word = pack64(bit, (ww - wi * 64).min(64), &mut px);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::convert_rgb;
    use crate::vision::classifier::Classifier;
    use crate::vision::svm::default_model;

    #[test]
    fn every_format_and_step_classifies_like_the_table() {
        let c = Classifier::new(default_model());
        let (w, h) = (150, 20);
        let mut rgb = Vec::new();
        for y in 0..h {
            for x in 0..w {
                // A mix of pink, skin-like and background colours.
                rgb.extend_from_slice(&[
                    (x * 7 % 256) as u8,
                    ((x + y) * 3 % 200) as u8,
                    (100 + y * 5) as u8,
                ]);
            }
        }
        let rgb = Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap();
        let mut strong = 0;
        for format in [PixelFormat::Rgb24, PixelFormat::YCbCr24, PixelFormat::Yuyv] {
            let img = convert_rgb(&rgb, format);
            let table = c.table(format.colour_space());
            for step in 1..5 {
                for rect in [
                    Rect::full(w, h),
                    Rect {
                        x: 3,
                        y: 1,
                        w: 130,
                        h: 17,
                    },
                    Rect {
                        x: 4,
                        y: 2,
                        w: 70,
                        h: 9,
                    },
                ] {
                    let mut m = BitPlane::default();
                    classify_into(&img, rect, step, table, &mut m);
                    let mut above = BitPlane::default();
                    classify_above_into(&img, rect, step, table, 40, &mut above);
                    for j in 0..m.h {
                        for i in 0..m.w {
                            let ch = img.channels(rect.x + i * step, rect.y + j * step);
                            assert_eq!(
                                m.get(i, j),
                                table.is_ball(ch[0], ch[1], ch[2]),
                                "{format:?} step {step} {rect:?} at {i},{j}"
                            );
                            assert_eq!(
                                above.get(i, j),
                                table.score(ch[0], ch[1], ch[2]) > 40,
                                "level 40: {format:?} step {step} {rect:?} at {i},{j}"
                            );
                            strong += above.get(i, j) as usize;
                        }
                    }
                }
            }
        }
        assert!(
            strong > 0,
            "no pixel above level 40: the level test tests nothing"
        );
    }
}
