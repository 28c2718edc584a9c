//! Binary erosion and dilation by a `k` x `k` square, O(1) per pixel whatever `k`.
//!
//! Masks hold 0 or 1 per byte. Each operation is separable (a row pass, then a column pass) and each
//! pass keeps a running count of the pixels of interest in the window, so the cost does not grow with
//! the kernel. Borders follow OpenCV: outside the frame nothing dilates in and nothing erodes away.

use super::plane::Plane;

/// Reusable buffers for the morphology passes.
#[derive(Debug, Default, Clone)]
pub struct MorphScratch {
    tmp: Plane<u8>,
    counts: Vec<u16>,
}

/// Sets `dst` to 1 where the `k` x `k` window around a pixel holds any pixel equal to `want`
/// (`want_any`) or to 0 elsewhere; with `invert`, the result is flipped. Pixels outside the frame never count.
fn window_any(src: &Plane<u8>, dst: &mut Plane<u8>, k: usize, want: u8, invert: bool, s: &mut MorphScratch) {
    let (w, h) = (src.w, src.h);
    let r = k / 2;
    s.tmp.reset(w, h);
    // Row pass: tmp = 1 where the horizontal window holds `want`.
    for y in 0..h {
        let row = src.row(y);
        let out = s.tmp.row_mut(y);
        let mut count: u32 = 0;
        for &v in row.iter().take(r.min(w)) {
            count += (v == want) as u32;
        }
        for x in 0..w {
            if x + r < w {
                count += (row[x + r] == want) as u32;
            }
            out[x] = (count > 0) as u8;
            if x >= r {
                count -= (row[x - r] == want) as u32;
            }
        }
    }
    // Column pass over whole rows, so the inner loops run along memory.
    dst.reset(w, h);
    s.counts.clear();
    s.counts.resize(w, 0);
    for y in 0..r.min(h) {
        for (c, &v) in s.counts.iter_mut().zip(s.tmp.row(y)) {
            *c += v as u16;
        }
    }
    for y in 0..h {
        if y + r < h {
            for (c, &v) in s.counts.iter_mut().zip(s.tmp.row(y + r)) {
                *c += v as u16;
            }
        }
        let out = dst.row_mut(y);
        let flip = invert as u8;
        for (o, &c) in out.iter_mut().zip(&s.counts) {
            *o = ((c > 0) as u8) ^ flip;
        }
        if y >= r {
            for (c, &v) in s.counts.iter_mut().zip(s.tmp.row(y - r)) {
                *c -= v as u16;
            }
        }
    }
}

/// Dilation by a `k` x `k` square (`k` odd; 1 copies).
pub fn dilate_into(src: &Plane<u8>, dst: &mut Plane<u8>, k: usize, s: &mut MorphScratch) {
    window_any(src, dst, k.max(1), 1, false, s);
}

/// Erosion by a `k` x `k` square (`k` odd; 1 copies).
pub fn erode_into(src: &Plane<u8>, dst: &mut Plane<u8>, k: usize, s: &mut MorphScratch) {
    window_any(src, dst, k.max(1), 0, true, s);
}

/// Closing (dilate, then erode) by `close`, then opening (erode, then dilate) by `open`, in place.
/// `spare` is a second mask buffer of any size.
pub fn close_open(mask: &mut Plane<u8>, spare: &mut Plane<u8>, close: usize, open: usize, s: &mut MorphScratch) {
    if close > 1 {
        dilate_into(mask, spare, close, s);
        erode_into(spare, mask, close, s);
    }
    if open > 1 {
        erode_into(mask, spare, open, s);
        dilate_into(spare, mask, open, s);
    }
}

/// The obvious O(k^2) definition, for tests.
#[doc(hidden)]
pub fn naive(src: &Plane<u8>, k: usize, dilate: bool) -> Plane<u8> {
    let r = (k / 2) as isize;
    let mut out = Plane::new(src.w, src.h);
    for y in 0..src.h as isize {
        for x in 0..src.w as isize {
            let mut any_one = false;
            let mut any_zero = false;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (xx, yy) = (x + dx, y + dy);
                    if xx >= 0 && yy >= 0 && (xx as usize) < src.w && (yy as usize) < src.h {
                        if src.at(xx as usize, yy as usize) == 1 {
                            any_one = true;
                        } else {
                            any_zero = true;
                        }
                    }
                }
            }
            out.data[y as usize * src.w + x as usize] = if dilate { any_one as u8 } else { (!any_zero) as u8 };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn fast_equals_naive(w in 1usize..40, h in 1usize..30, k in 0usize..6, seed in any::<u64>(), density in 0.05f64..0.95) {
            let k = 2 * k + 1;
            let mut rng = seed;
            let mut src = Plane::new(w, h);
            for v in src.data.iter_mut() {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *v = (((rng >> 33) as f64 / (1u64 << 31) as f64) < density) as u8;
            }
            let mut s = MorphScratch::default();
            let mut d = Plane::new(0, 0);
            dilate_into(&src, &mut d, k, &mut s);
            prop_assert_eq!(&d, &naive(&src, k, true));
            erode_into(&src, &mut d, k, &mut s);
            prop_assert_eq!(&d, &naive(&src, k, false));
        }
    }

    #[test]
    fn close_fills_a_hole_and_open_removes_a_speck() {
        let mut m = Plane::new(40, 40);
        for y in 8..22 {
            for x in 8..22 {
                m.data[y * 40 + x] = 1;
            }
        }
        m.data[15 * 40 + 15] = 0; // hole
        m.data[5 * 40 + 33] = 1; // speck, away from the border (at the border OpenCV's rule keeps it)
        let mut spare = Plane::new(0, 0);
        close_open(&mut m, &mut spare, 5, 3, &mut MorphScratch::default());
        assert_eq!(m.at(15, 15), 1);
        assert_eq!(m.at(33, 5), 0);
        assert_eq!(m.at(8, 8), 1);
        assert_eq!(m.data.iter().filter(|&&v| v == 1).count(), 14 * 14);
    }
}
