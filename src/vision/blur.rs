//! Gaussian blur of a 0/1 mask into 0..255 grey, with the 5-tap binomial kernel [1 4 6 4 1]/16
//! (sigma about 1), in 16-bit integers. Borders replicate.

use super::plane::Plane;

/// Blurs a 0/1 `mask` into `dst` (0 = background, 255 = fully inside). `tmp` is scratch.
pub fn blur_mask_into(mask: &Plane<u8>, dst: &mut Plane<u8>, tmp: &mut Plane<u16>) {
    let (w, h) = (mask.w, mask.h);
    tmp.reset(w, h);
    dst.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    let clampx = |x: isize| x.clamp(0, w as isize - 1) as usize;
    for y in 0..h {
        let row = mask.row(y);
        let out = tmp.row_mut(y);
        if w >= 5 {
            for x in 2..w - 2 {
                out[x] = row[x - 2] as u16
                    + 4 * row[x - 1] as u16
                    + 6 * row[x] as u16
                    + 4 * row[x + 1] as u16
                    + row[x + 2] as u16;
            }
        }
        for x in (0..w.min(2)).chain(w.saturating_sub(2).max(2.min(w))..w) {
            let xi = x as isize;
            out[x] = row[clampx(xi - 2)] as u16
                + 4 * row[clampx(xi - 1)] as u16
                + 6 * row[x] as u16
                + 4 * row[clampx(xi + 1)] as u16
                + row[clampx(xi + 2)] as u16;
        }
    }
    let clampy = |y: isize| y.clamp(0, h as isize - 1) as usize;
    for y in 0..h {
        let yi = y as isize;
        let (a, b, c, d, e) = (
            clampy(yi - 2),
            clampy(yi - 1),
            y,
            clampy(yi + 1),
            clampy(yi + 2),
        );
        let (w0, w1) = (w * a, w * b);
        let (w2, w3, w4) = (w * c, w * d, w * e);
        let t = &tmp.data;
        let out = &mut dst.data[w * y..w * (y + 1)];
        for x in 0..w {
            let v = t[w0 + x] + 4 * t[w1 + x] + 6 * t[w2 + x] + 4 * t[w3 + x] + t[w4 + x];
            out[x] = v.min(255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_regions_stay_flat_and_edges_are_symmetric() {
        let mut m = Plane::new(20, 9);
        for y in 0..9 {
            for x in 10..20 {
                m.data[y * 20 + x] = 1;
            }
        }
        let mut out = Plane::new(0, 0);
        blur_mask_into(&m, &mut out, &mut Plane::new(0, 0));
        assert_eq!(out.at(0, 4), 0);
        assert_eq!(out.at(19, 4), 255);
        // The step between columns 9 and 10 blurs symmetrically: v(9) + v(10) = 256.
        assert_eq!(out.at(9, 4) as u16 + out.at(10, 4) as u16, 256);
        assert!(out.at(8, 0) < out.at(9, 0) && out.at(9, 0) < out.at(10, 0));
    }
}

/// The columns `[lo, hi)` of each row that may be non-zero; `(0, 0)` for an empty row.
pub type Spans = Vec<(usize, usize)>;

/// [`blur_mask_into`] for a packed mask, touching only the rows and columns near set pixels (most of
/// a whole-frame mask is empty). `spans` receives, per output row, the columns that may be non-zero.
// The row loops index the span vectors by `y`, which is also the row of the bit plane and of the
// output: iterating the span vector instead costs 3 % of this kernel on the Cortex-A8 (0.504 ->
// 0.521 M instructions per ACQUIRE frame, scripts/arm-icount.sh), so the index loops stay.
#[allow(clippy::needless_range_loop)]
pub fn blur_bits_into(
    bits: &super::morphology::BitPlane,
    dst: &mut Plane<u8>,
    tmp: &mut Plane<u16>,
    spans: &mut Spans,
) {
    let (w, h) = (bits.w, bits.h);
    tmp.reset(w, h);
    dst.reset(w, h);
    spans.clear();
    spans.resize(h, (0, 0));
    if w == 0 || h == 0 {
        return;
    }
    let wpr = bits.wpr;
    let bit = |y: usize, x: usize| ((bits.data[y * wpr + x / 64] >> (x % 64)) & 1) as u16;
    // Horizontal pass over the set span of each row, widened by the kernel's reach.
    let mut hspan = vec![(0usize, 0usize); h];
    for y in 0..h {
        let words = &bits.data[y * wpr..(y + 1) * wpr];
        let Some(first) = words.iter().position(|&v| v != 0) else {
            continue;
        };
        let last = words.iter().rposition(|&v| v != 0).unwrap_or(first);
        let lo = (first * 64 + words[first].trailing_zeros() as usize).saturating_sub(2);
        let hi = (last * 64 + 64 - words[last].leading_zeros() as usize + 2).min(w);
        hspan[y] = (lo, hi);
        let out = tmp.row_mut(y);
        for (x, o) in out.iter_mut().enumerate().take(hi).skip(lo) {
            let at = |d: isize| bit(y, (x as isize + d).clamp(0, w as isize - 1) as usize);
            *o = at(-2) + 4 * at(-1) + 6 * at(0) + 4 * at(1) + at(2);
        }
    }
    // Vertical pass where any of the five rows it reads has a span.
    for y in 0..h {
        let (mut lo, mut hi) = (usize::MAX, 0usize);
        for d in -2isize..=2 {
            let yy = (y as isize + d).clamp(0, h as isize - 1) as usize;
            let (a, b) = hspan[yy];
            if b > a {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
        if hi <= lo {
            continue;
        }
        let r = |d: isize| (y as isize + d).clamp(0, h as isize - 1) as usize * w;
        let (r0, r1, r2, r3, r4) = (r(-2), r(-1), r(0), r(1), r(2));
        let t = &tmp.data;
        let out = &mut dst.data[y * w..(y + 1) * w];
        for x in lo..hi {
            let v = t[r0 + x] + 4 * t[r1 + x] + 6 * t[r2 + x] + 4 * t[r3 + x] + t[r4 + x];
            out[x] = v.min(255) as u8;
        }
        spans[y] = (lo, hi);
    }
}

#[cfg(test)]
mod bits_tests {
    use super::*;
    use crate::vision::morphology::BitPlane;

    #[test]
    fn packed_blur_equals_the_byte_blur() {
        let mut rng = 7u64;
        for (w, h) in [(70, 9), (5, 5), (130, 40), (1, 3)] {
            let mut m = Plane::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    rng = rng
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    // Sparse blobs, like a mask.
                    m.data[y * w + x] =
                        ((rng >> 60) == 0 || (x > w / 2 && x < w / 2 + 5 && y > 2 && y < 6)) as u8;
                }
            }
            let mut a = Plane::new(0, 0);
            blur_mask_into(&m, &mut a, &mut Plane::new(0, 0));
            let mut b = BitPlane::default();
            b.pack_from(&m);
            let mut c = Plane::new(0, 0);
            let mut spans = Vec::new();
            blur_bits_into(&b, &mut c, &mut Plane::new(0, 0), &mut spans);
            assert_eq!(a, c, "{w}x{h}");
            for (y, &(lo, hi)) in spans.iter().enumerate() {
                assert!(c
                    .row(y)
                    .iter()
                    .enumerate()
                    .all(|(x, &v)| v == 0 || (x >= lo && x < hi)));
            }
        }
    }
}
