//! The inverse DCT of one 8x8 JPEG block, at full resolution or reduced to the means of its
//! 4x4, 2x2 or 1x1 parts, in 32-bit fixed point.
//!
//! A block's pixels are `f = B F Bᵀ + 128`, with `F` the dequantised coefficients (natural order)
//! and `B[x][u] = C(u)/2 · cos((2x+1)uπ/16)`, `C(0) = 1/√2`, `C(u>0) = 1`. The mean of a part of
//! `8/N` x `8/N` pixels is the same product with `B` replaced by `A_N`, whose row `q` is the mean of
//! `B`'s rows `q·8/N .. (q+1)·8/N`: so one routine gives the full decode (`N = 8`) and every reduced
//! scale (`N = 4, 2, 1`: the 1/2, 1/4 and 1/8 copies). Both passes are "a row of eight += a scalar
//! times a row of eight", which the compiler turns into NEON multiply-accumulates on the Cortex-A8;
//! rows of coefficients that are all zero (most of them after quantisation) are skipped.

/// Fractional bits of the basis matrices.
const BASIS_BITS: u32 = 10;
/// Bits dropped between the two passes (keeps the second pass inside 31 bits).
const MID_SHIFT: u32 = 6;
/// The dequantised coefficients are clamped to this magnitude (a baseline JPEG's range is ±2¹¹·…;
/// anything beyond it is a damaged stream, and the clamp keeps the arithmetic from overflowing).
const COEF_LIMIT: i32 = 4095;

/// The basis matrices `A_N` for N = 1, 2, 4, 8 (rows 0..N used), scaled by 2^[`BASIS_BITS`].
pub struct Basis {
    a: [[[i32; 8]; 8]; 4],
}

impl Default for Basis {
    fn default() -> Self {
        Self::new()
    }
}

impl Basis {
    /// Computes the four matrices (once, at start).
    pub fn new() -> Self {
        let mut a = [[[0i32; 8]; 8]; 4];
        for (level, m) in a.iter_mut().enumerate() {
            let n = 1usize << level;
            let part = 8 / n;
            for (q, row) in m.iter_mut().enumerate().take(n) {
                for (u, v) in row.iter_mut().enumerate() {
                    let c = if u == 0 {
                        std::f64::consts::FRAC_1_SQRT_2
                    } else {
                        1.0
                    };
                    let mean: f64 = (q * part..(q + 1) * part)
                        .map(|x| {
                            c / 2.0
                                * ((2 * x + 1) as f64 * u as f64 * std::f64::consts::PI / 16.0)
                                    .cos()
                        })
                        .sum::<f64>()
                        / part as f64;
                    *v = (mean * f64::from(1u32 << BASIS_BITS)).round() as i32;
                }
            }
        }
        Basis { a }
    }

    fn level(n: usize) -> usize {
        match n {
            1 => 0,
            2 => 1,
            4 => 2,
            _ => 3,
        }
    }

    /// Dequantises `coefs` (natural order) with `quant` and writes the block's `N` x `N` part
    /// means (pixels when `N = 8`), rounded and clamped to 0..=255, to `out` rows of `stride`
    /// starting at `out[0]`. `N` is 1, 2, 4 or 8.
    ///
    /// # Panics
    /// Never for `out.len() >= (N - 1) * stride + N`; shorter `out` is an indexing panic, which
    /// callers rule out by sizing their planes from the block counts.
    // Index loops over the fixed 8-wide rows: the form the compiler vectorises.
    #[allow(clippy::needless_range_loop)]
    pub fn block<const N: usize>(
        &self,
        coefs: &[i16; 64],
        quant: &[u16; 64],
        out: &mut [u8],
        stride: usize,
    ) {
        let a = &self.a[Self::level(N)];
        let mut f = [[0i32; 8]; 8];
        let mut live = [false; 8];
        for v in 0..8 {
            let mut any = 0i32;
            for u in 0..8 {
                let k = v * 8 + u;
                let x = (i32::from(coefs[k]) * i32::from(quant[k])).clamp(-COEF_LIMIT, COEF_LIMIT);
                f[v][u] = x;
                any |= x;
            }
            live[v] = any != 0;
        }
        // Pass 1 (columns): t[q] = sum over v of A[q][v] · F[v].
        let mut t = [[0i32; 8]; N];
        for v in (0..8).filter(|&v| live[v]) {
            for (q, tq) in t.iter_mut().enumerate() {
                let s = a[q][v];
                for u in 0..8 {
                    tq[u] += s * f[v][u];
                }
            }
        }
        // Pass 2 (rows): o[q][p] = sum over u of t[q][u] · A[p][u].
        let round = 1i32 << (2 * BASIS_BITS - MID_SHIFT - 1);
        let shift = 2 * BASIS_BITS - MID_SHIFT;
        for (q, tq) in t.iter().enumerate() {
            let mut o = [round + (128 << shift); N];
            for (u, &tqu) in tq.iter().enumerate() {
                let s = tqu >> MID_SHIFT;
                for (p, op) in o.iter_mut().enumerate() {
                    *op += s * a[p][u];
                }
            }
            let row = &mut out[q * stride..q * stride + N];
            for (d, &o) in row.iter_mut().zip(&o) {
                *d = (o >> shift).clamp(0, 255) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook inverse DCT in floating point, for reference.
    fn reference(f: &[i32; 64]) -> [f64; 64] {
        let c = |u: usize| {
            if u == 0 {
                std::f64::consts::FRAC_1_SQRT_2
            } else {
                1.0
            }
        };
        let mut out = [0.0; 64];
        for y in 0..8 {
            for x in 0..8 {
                let mut s = 0.0;
                for v in 0..8 {
                    for u in 0..8 {
                        s += c(u) * c(v) / 4.0
                            * f[v * 8 + u] as f64
                            * ((2 * x + 1) as f64 * u as f64 * std::f64::consts::PI / 16.0).cos()
                            * ((2 * y + 1) as f64 * v as f64 * std::f64::consts::PI / 16.0).cos();
                    }
                }
                out[y * 8 + x] = s + 128.0;
            }
        }
        out
    }

    fn random_block(seed: &mut u64) -> [i16; 64] {
        let mut b = [0i16; 64];
        for (k, v) in b.iter_mut().enumerate() {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let r = ((*seed >> 33) % 41) as i16 - 20;
            // Low frequencies large, high ones mostly zero, as in a real JPEG.
            *v = if k == 0 {
                r * 10
            } else if k < 20 {
                r
            } else {
                r / 12
            };
        }
        b
    }

    #[test]
    fn the_full_block_matches_the_textbook_idct_within_one_level() {
        let basis = Basis::new();
        let quant = [3u16; 64];
        let mut seed = 7;
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let b = random_block(&mut seed);
            let f: [i32; 64] = std::array::from_fn(|k| b[k] as i32 * 3);
            let want = reference(&f);
            let mut got = [0u8; 64];
            basis.block::<8>(&b, &quant, &mut got, 8);
            for k in 0..64 {
                worst = worst.max((want[k].clamp(0.0, 255.0) - got[k] as f64).abs());
            }
        }
        assert!(worst <= 1.0, "worst difference {worst}");
    }

    #[test]
    fn reduced_blocks_are_the_means_of_the_full_block() {
        let basis = Basis::new();
        let quant = [2u16; 64];
        let mut seed = 99;
        for _ in 0..100 {
            let b = random_block(&mut seed);
            let f: [i32; 64] = std::array::from_fn(|k| b[k] as i32 * 2);
            let full = reference(&f);
            if full.iter().any(|&v| !(0.0..=255.0).contains(&v)) {
                continue; // clamping would make means and pixels disagree
            }
            let mean = |n: usize, q: usize, p: usize| {
                let part = 8 / n;
                let mut s = 0.0;
                for y in q * part..(q + 1) * part {
                    for x in p * part..(p + 1) * part {
                        s += full[y * 8 + x];
                    }
                }
                s / (part * part) as f64
            };
            let mut o1 = [0u8; 1];
            basis.block::<1>(&b, &quant, &mut o1, 1);
            assert!((o1[0] as f64 - mean(1, 0, 0)).abs() <= 1.0);
            let mut o2 = [0u8; 4];
            basis.block::<2>(&b, &quant, &mut o2, 2);
            let mut o4 = [0u8; 16];
            basis.block::<4>(&b, &quant, &mut o4, 4);
            for q in 0..2 {
                for p in 0..2 {
                    assert!((o2[q * 2 + p] as f64 - mean(2, q, p)).abs() <= 1.0);
                }
            }
            for q in 0..4 {
                for p in 0..4 {
                    assert!((o4[q * 4 + p] as f64 - mean(4, q, p)).abs() <= 1.0);
                }
            }
        }
    }

    #[test]
    fn damaged_coefficients_clamp_instead_of_overflowing() {
        let basis = Basis::new();
        let b = [i16::MAX; 64];
        let mut got = [0u8; 64];
        basis.block::<8>(&b, &[u16::MAX; 64], &mut got, 8);
        let _ = got; // any pixels, no panic
    }
}
