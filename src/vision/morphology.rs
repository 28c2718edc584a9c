//! Binary erosion and dilation by a `k` x `k` square, on masks packed 64 pixels to a word.
//!
//! Each operation is separable (a row pass, then a column pass) and each pass builds the k-wide run by
//! doubling (`run(2m) = run(m) op run(m) shifted by m`), so the cost is about 2 log2(k) word operations
//! per 64 pixels whatever the kernel. Borders follow OpenCV: outside the frame nothing dilates in and
//! nothing erodes away.

use super::plane::Plane;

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
            out.data[y as usize * src.w + x as usize] = if dilate {
                any_one as u8
            } else {
                (!any_zero) as u8
            };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn packed(src: &Plane<u8>) -> BitPlane {
        let mut b = BitPlane::default();
        b.pack_from(src);
        b
    }

    fn unpacked(b: &BitPlane) -> Plane<u8> {
        let mut u = Plane::new(0, 0);
        b.unpack_into(&mut u);
        u
    }

    proptest! {
        #[test]
        fn packed_morphology_equals_the_naive_definition(w in 1usize..150, h in 1usize..30, k in 0usize..6, seed in any::<u64>(), density in 0.05f64..0.95) {
            let k = 2 * k + 1;
            let mut rng = seed;
            let mut src = Plane::new(w, h);
            for v in src.data.iter_mut() {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *v = (((rng >> 33) as f64 / (1u64 << 31) as f64) < density) as u8;
            }
            let mut bs = BitScratch::default();
            for dil in [true, false] {
                let mut b = packed(&src);
                bit_morph(&mut b, k, dil, &mut bs);
                prop_assert_eq!(&unpacked(&b), &naive(&src, k, dil), "dilate = {}", dil);
            }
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
        let mut b = packed(&m);
        bit_close_open(&mut b, 5, 3, &mut BitScratch::default());
        let m = unpacked(&b);
        assert_eq!(m.at(15, 15), 1);
        assert_eq!(m.at(33, 5), 0);
        assert_eq!(m.at(8, 8), 1);
        assert_eq!(m.data.iter().filter(|&&v| v == 1).count(), 14 * 14);
    }
}

/// A binary mask packed 64 pixels to a word: bit `x % 64` of word `x / 64` of a row is pixel `x`.
/// Bits past the width are kept at zero.
#[derive(Debug, Default, PartialEq)]
pub struct BitPlane {
    /// Width in pixels.
    pub w: usize,
    /// Height in rows.
    pub h: usize,
    /// Words per row.
    pub wpr: usize,
    /// The bits, `h * wpr` words.
    pub data: Vec<u64>,
}

impl Clone for BitPlane {
    fn clone(&self) -> Self {
        BitPlane {
            data: self.data.clone(),
            ..*self
        }
    }

    /// Copies `source` into this plane's buffer (no allocation once it is large enough).
    fn clone_from(&mut self, source: &Self) {
        (self.w, self.h, self.wpr) = (source.w, source.h, source.wpr);
        self.data.clone_from(&source.data);
    }
}

impl BitPlane {
    /// Resizes to `w` x `h` and clears.
    pub fn reset(&mut self, w: usize, h: usize) {
        self.w = w;
        self.h = h;
        self.wpr = w.div_ceil(64).max(1);
        self.data.clear();
        self.data.resize(self.wpr * h, 0);
    }

    /// Pixel `(x, y)`.
    #[inline(always)]
    pub fn get(&self, x: usize, y: usize) -> bool {
        (self.data[y * self.wpr + x / 64] >> (x % 64)) & 1 == 1
    }

    /// Packs a 0/1 byte mask.
    pub fn pack_from(&mut self, m: &Plane<u8>) {
        self.reset(m.w, m.h);
        for y in 0..m.h {
            for (x, &v) in m.row(y).iter().enumerate() {
                self.data[y * self.wpr + x / 64] |= ((v & 1) as u64) << (x % 64);
            }
        }
    }

    /// Unpacks into a 0/1 byte mask.
    pub fn unpack_into(&self, m: &mut Plane<u8>) {
        m.reset(self.w, self.h);
        for y in 0..self.h {
            let words = &self.data[y * self.wpr..(y + 1) * self.wpr];
            for (x, o) in m.row_mut(y).iter_mut().enumerate() {
                *o = ((words[x / 64] >> (x % 64)) & 1) as u8;
            }
        }
    }

    fn tail_mask(&self) -> u64 {
        let rem = self.w % 64;
        if rem == 0 {
            u64::MAX
        } else {
            (1u64 << rem) - 1
        }
    }
}

/// Reusable row buffers for [`bit_morph`].
#[derive(Debug, Default, Clone)]
pub struct BitScratch {
    a: Vec<u64>,
    b: Vec<u64>,
    c: Vec<u64>,
}

/// Closing by `close`, then opening by `open`, of a packed mask, in place.
pub fn bit_close_open(m: &mut BitPlane, close: usize, open: usize, s: &mut BitScratch) {
    if close > 1 {
        bit_morph(m, close, true, s);
        bit_morph(m, close, false, s);
    }
    if open > 1 {
        bit_morph(m, open, false, s);
        bit_morph(m, open, true, s);
    }
}

/// `out[x] = in[x + s]` along one packed row, with `fill` (all-zero or all-one word) beyond its ends.
/// `s` may be negative. Works for any shift.
fn shift_row(src: &[u64], dst: &mut [u64], s: isize, fill: u64) {
    let n = src.len() as isize;
    let (ws, bs) = (s.div_euclid(64), s.rem_euclid(64) as u32);
    let word = |j: isize| {
        if j >= 0 && j < n {
            src[j as usize]
        } else {
            fill
        }
    };
    for (j, d) in dst.iter_mut().enumerate() {
        let j = j as isize + ws;
        *d = if bs == 0 {
            word(j)
        } else {
            (word(j) >> bs) | (word(j + 1) << (64 - bs))
        };
    }
}

/// Dilation (`dilate`) or erosion of a packed mask by a `k` x `k` square, in place, by doubling runs:
/// about 2 log2(k) word operations per 64 pixels in each direction.
pub fn bit_morph(m: &mut BitPlane, k: usize, dilate: bool, scratch: &mut BitScratch) {
    let BitScratch {
        a: tmp,
        b: tmp2,
        c: shifted,
    } = scratch;
    if k <= 1 || m.w == 0 || m.h == 0 {
        return;
    }
    let r = (k / 2) as isize;
    let wpr = m.wpr;
    let fill = if dilate { 0 } else { u64::MAX };
    let tail = m.tail_mask();
    let comb = |a: u64, b: u64| if dilate { a | b } else { a & b };
    tmp.resize(wpr, 0);
    tmp2.resize(wpr, 0);
    // Rows: shift by -r first (pixels left of the frame are `fill`), so that the doubled run over
    // [x, x + k - 1] of the shifted row is the centred window [x - r, x + r] of the original.
    for y in 0..m.h {
        let row = &mut m.data[y * wpr..(y + 1) * wpr];
        if !dilate {
            row[wpr - 1] |= !tail; // outside the frame never erodes
        }
        // Bits past the width go beyond the last word when shifted; keep a spare word for them.
        tmp2.clear();
        tmp2.extend_from_slice(row);
        tmp2.push(fill);
        let mut cur = std::mem::take(tmp2);
        shifted.resize(wpr + 1, 0);
        shift_row(&cur, shifted, -r, fill);
        cur.copy_from_slice(shifted);
        let mut len = 1usize;
        tmp.resize(wpr + 1, 0);
        while len * 2 <= k {
            shift_row(&cur, tmp, len as isize, fill);
            for (a, &b) in cur.iter_mut().zip(tmp.iter()) {
                *a = comb(*a, b);
            }
            len *= 2;
        }
        if len < k {
            shift_row(&cur, tmp, (k - len) as isize, fill);
            for (a, &b) in cur.iter_mut().zip(tmp.iter()) {
                *a = comb(*a, b);
            }
        }
        row.copy_from_slice(&cur[..wpr]);
        row[wpr - 1] &= tail;
        *tmp2 = cur;
    }
    // Columns: the same doubling over whole rows, on a copy with r rows of `fill` above the frame, so
    // row y of the result covers frame rows [y - r, y + r]. Rows below the frame are `fill` too.
    let h = m.h;
    let r = r as usize;
    let edge_fill = |j: usize| fill & tail_or_full(j, wpr, tail);
    let ext = tmp;
    ext.clear();
    for _ in 0..r {
        ext.extend((0..wpr).map(edge_fill));
    }
    ext.extend_from_slice(&m.data);
    let rows = h + r;
    let combine = |ext: &mut Vec<u64>, off: usize| {
        for y in 0..rows {
            for j in 0..wpr {
                let b = if y + off < rows {
                    ext[(y + off) * wpr + j]
                } else {
                    edge_fill(j)
                };
                ext[y * wpr + j] = comb(ext[y * wpr + j], b);
            }
        }
    };
    let mut len = 1usize;
    while len * 2 <= k {
        combine(ext, len);
        len *= 2;
    }
    if len < k {
        combine(ext, k - len);
    }
    m.data.copy_from_slice(&ext[..h * wpr]);
    for y in 0..h {
        m.data[y * wpr + wpr - 1] &= tail;
    }
}

fn tail_or_full(j: usize, wpr: usize, tail: u64) -> u64 {
    if j == wpr - 1 {
        tail
    } else {
        u64::MAX
    }
}
