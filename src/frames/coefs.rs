//! A JPEG frame held as its quantised DCT coefficients (one entropy decode, by libjpeg-turbo's
//! lossless transform: `frames::turbo`), and the pixels made from them on demand: the whole frame at
//! 1/2, 1/4 or 1/8 (the means of each block's parts, [`super::dct`]) and any region at full
//! resolution (the inverse DCT of that region's blocks only).
//!
//! The coefficients are stored per component as libjpeg hands them over (natural order, not
//! dequantised); the quantisation tables and sampling factors come from the frame's own DQT and
//! SOF segments, which [`Coefficients::parse_header`] reads. Chroma is upsampled as libjpeg's
//! default ("fancy") upsampling does it at full resolution (linear, 3:1 weights), and by nearest
//! sample in the reduced copies. Pixels are written as `Rgb24` (JFIF conversion) or `YCbCr24`.

use super::dct::Basis;
use super::jpeg::JpegError;
use crate::vision::image::{Image, PixelFormat, Rect};

/// One colour component: its sampling factors, quantisation table and coefficient blocks.
#[derive(Debug, Clone)]
pub struct Component {
    /// Horizontal and vertical sampling factors (1..=2 supported).
    pub h: usize,
    /// See `h`.
    pub v: usize,
    /// The quantisation table, natural order.
    pub quant: [u16; 64],
    /// Blocks per row and rows of blocks (libjpeg's `width_in_blocks`, `height_in_blocks`).
    pub blocks_w: usize,
    /// See `blocks_w`.
    pub blocks_h: usize,
    /// Samples per row and rows of this component's plane (before padding to blocks).
    pub width: usize,
    /// See `width`.
    pub height: usize,
    /// The blocks, row by row, 64 coefficients each.
    pub coefs: Vec<i16>,
    /// Scratch: this component's samples decoded for a region or a copy.
    plane: Vec<u8>,
}

impl Default for Component {
    fn default() -> Self {
        Component {
            h: 1,
            v: 1,
            quant: [1; 64],
            blocks_w: 0,
            blocks_h: 0,
            width: 0,
            height: 0,
            coefs: Vec::new(),
            plane: Vec::new(),
        }
    }
}

/// A frame's coefficients, reused from frame to frame (nothing is allocated once the buffers fit).
#[derive(Default)]
pub struct Coefficients {
    /// The frame's size in pixels.
    pub width: usize,
    /// See `width`.
    pub height: usize,
    /// The components (1 grey or 3 Y Cb Cr).
    pub comps: Vec<Component>,
    hmax: usize,
    vmax: usize,
    basis: Option<Basis>,
    rows: [Vec<u8>; 3],
}

/// The zigzag position's natural index (DQT tables are stored in zigzag order).
fn natural_of_zigzag() -> [usize; 64] {
    let mut out = [0usize; 64];
    let mut k = 0;
    for s in 0..15usize {
        let lo = s.saturating_sub(7);
        let hi = s.min(7);
        let mut idx: Vec<(usize, usize)> = (lo..=hi).map(|i| (i, s - i)).collect();
        // Even diagonals run up (row decreasing), odd ones down.
        if s % 2 == 0 {
            idx.reverse();
        }
        for (row, col) in idx {
            out[k] = row * 8 + col;
            k += 1;
        }
    }
    out
}

fn corrupt(msg: &str) -> JpegError {
    JpegError::Corrupt(msg.to_string())
}

impl Coefficients {
    /// Reads the frame's size, components and quantisation tables from its markers (up to the
    /// first SOS) and sizes the block stores for them.
    ///
    /// # Errors
    /// [`JpegError`] for missing or malformed SOF/DQT segments, more than 3 components, or
    /// sampling factors other than 1 and 2.
    pub fn parse_header(&mut self, data: &[u8]) -> Result<(), JpegError> {
        let mut tables = [[0u16; 64]; 4];
        let mut sof: Option<&[u8]> = None;
        let mut i = 2;
        while i + 4 <= data.len() {
            if data[i] != 0xFF {
                return Err(corrupt("marker expected"));
            }
            let m = data[i + 1];
            if m == 0xFF {
                i += 1;
                continue;
            }
            let len = usize::from(data[i + 2]) << 8 | usize::from(data[i + 3]);
            let body = data
                .get(i + 4..i + 2 + len)
                .ok_or(JpegError::Truncated("a marker segment runs past the end"))?;
            match m {
                0xDB => parse_dqt(body, &mut tables)?,
                0xC0..=0xC2 => sof = Some(body),
                0xDA => break,
                _ => {}
            }
            i += 2 + len;
        }
        let sof = sof.ok_or_else(|| corrupt("no SOF segment"))?;
        self.layout(sof, &tables)
    }

    fn layout(&mut self, sof: &[u8], tables: &[[u16; 64]; 4]) -> Result<(), JpegError> {
        if sof.len() < 6 || sof[0] != 8 {
            return Err(corrupt("only 8-bit JPEG is supported"));
        }
        let height = usize::from(sof[1]) << 8 | usize::from(sof[2]);
        let width = usize::from(sof[3]) << 8 | usize::from(sof[4]);
        let n = usize::from(sof[5]);
        if width == 0 || height == 0 || !(n == 1 || n == 3) || sof.len() < 6 + 3 * n {
            return Err(corrupt("bad SOF segment"));
        }
        self.comps.resize_with(n, Component::default);
        for (c, d) in self.comps.iter_mut().zip(sof[6..].chunks_exact(3)) {
            c.h = usize::from(d[1] >> 4);
            c.v = usize::from(d[1] & 15);
            c.quant = *tables
                .get(usize::from(d[2]))
                .ok_or_else(|| corrupt("bad quantisation table index"))?;
            if !(1..=2).contains(&c.h) || !(1..=2).contains(&c.v) {
                return Err(corrupt("unsupported sampling factors"));
            }
        }
        self.hmax = self.comps.iter().map(|c| c.h).max().unwrap_or(1);
        self.vmax = self.comps.iter().map(|c| c.v).max().unwrap_or(1);
        self.width = width;
        self.height = height;
        for c in &mut self.comps {
            c.width = (width * c.h).div_ceil(self.hmax);
            c.height = (height * c.v).div_ceil(self.vmax);
            c.blocks_w = c.width.div_ceil(8);
            c.blocks_h = c.height.div_ceil(8);
            c.coefs.resize(c.blocks_w * c.blocks_h * 64, 0);
        }
        if self.basis.is_none() {
            self.basis = Some(Basis::new());
        }
        Ok(())
    }

    /// Stores one row of blocks of component `comp` (`blocks` holds `n · 64` coefficients) at
    /// block row `row`. Returns false when the row does not belong to the frame's layout.
    pub fn store_row(&mut self, comp: usize, row: usize, blocks: &[i16]) -> bool {
        let Some(c) = self.comps.get_mut(comp) else {
            return false;
        };
        if blocks.len() != c.blocks_w * 64 {
            return false;
        }
        if row < c.blocks_h {
            let o = row * c.blocks_w * 64;
            c.coefs[o..o + blocks.len()].copy_from_slice(blocks);
        }
        true
    }

    /// Writes the whole frame at 1/`scale` (2, 4 or 8) into `out` in `format` (`Rgb24` or
    /// `YCbCr24`): each pixel the mean of its `scale` x `scale` pixels, `ceil(w/scale)` x
    /// `ceil(h/scale)`.
    ///
    /// # Errors
    /// An unsupported scale, or a frame not yet parsed.
    pub fn copy_into(
        &mut self,
        scale: usize,
        format: PixelFormat,
        out: &mut Image,
    ) -> Result<(), JpegError> {
        let basis = self.basis.as_ref().ok_or_else(|| corrupt("no frame"))?;
        for c in &mut self.comps {
            match scale {
                2 => means_plane::<4>(basis, c),
                4 => means_plane::<2>(basis, c),
                8 => means_plane::<1>(basis, c),
                _ => return Err(corrupt("unsupported scale")),
            }
        }
        let (w, h) = (self.width.div_ceil(scale), self.height.div_ceil(scale));
        out.width = w;
        out.height = h;
        out.format = format;
        out.data.resize(w * h * 3, 0);
        let n = 8 / scale;
        for y in 0..h {
            for (ci, c) in self.comps.iter().enumerate() {
                let (fx, fy) = (self.hmax / c.h, self.vmax / c.v);
                let stride = c.blocks_w * n;
                let src = &c.plane[(y / fy) * stride..(y / fy + 1) * stride];
                let row = &mut self.rows[ci];
                row.resize(w, 0);
                for (x, d) in row.iter_mut().enumerate() {
                    *d = src[x / fx];
                }
            }
            let o = y * w * 3;
            write_pixels(
                &self.rows,
                self.comps.len(),
                format,
                &mut out.data[o..o + w * 3],
            );
        }
        Ok(())
    }

    /// Decodes `region` (clipped to the frame) at full resolution into `out`, which must be the
    /// frame's size; pixels outside it are left as they were.
    ///
    /// # Errors
    /// A frame not yet parsed, or `out` of another size.
    pub fn region_into(&mut self, region: Rect, out: &mut Image) -> Result<(), JpegError> {
        if out.width != self.width || out.height != self.height {
            return Err(corrupt(
                "the full-resolution buffer is not the frame's size",
            ));
        }
        let basis = self.basis.as_ref().ok_or_else(|| corrupt("no frame"))?;
        let x1 = (region.x + region.w).min(self.width);
        let y1 = (region.y + region.h).min(self.height);
        if region.x >= x1 || region.y >= y1 {
            return Ok(());
        }
        let (hmax, vmax) = (self.hmax, self.vmax);
        let mut spans = [(0usize, 0usize, 0usize, 0usize); 3];
        for (c, span) in self.comps.iter_mut().zip(spans.iter_mut()) {
            *span = idct_plane(basis, c, (region.x, region.y, x1, y1), (hmax, vmax));
        }
        for y in region.y..y1 {
            for (ci, c) in self.comps.iter().enumerate() {
                let row = &mut self.rows[ci];
                row.resize(x1 - region.x, 0);
                upsample_row(c, spans[ci], (hmax / c.h, vmax / c.v), (region.x, y), row);
            }
            let o = (y * self.width + region.x) * 3;
            let format = out.format;
            let n = self.comps.len();
            write_pixels(
                &self.rows,
                n,
                format,
                &mut out.data[o..o + (x1 - region.x) * 3],
            );
        }
        Ok(())
    }
}

fn parse_dqt(mut body: &[u8], tables: &mut [[u16; 64]; 4]) -> Result<(), JpegError> {
    let zz = natural_of_zigzag();
    while let Some(&pq_tq) = body.first() {
        let (wide, id) = (pq_tq >> 4 != 0, usize::from(pq_tq & 15));
        let size = if wide { 128 } else { 64 };
        let vals = body
            .get(1..1 + size)
            .ok_or(JpegError::Truncated("a DQT segment is cut short"))?;
        let t = tables
            .get_mut(id)
            .ok_or_else(|| corrupt("bad quantisation table id"))?;
        for (k, &nat) in zz.iter().enumerate() {
            t[nat] = if wide {
                u16::from(vals[2 * k]) << 8 | u16::from(vals[2 * k + 1])
            } else {
                u16::from(vals[k])
            };
        }
        body = &body[1 + size..];
    }
    Ok(())
}

/// Every block of `c` reduced to `N` x `N` part means, into `c.plane` (`blocks_w · N` per row).
fn means_plane<const N: usize>(basis: &Basis, c: &mut Component) {
    let stride = c.blocks_w * N;
    c.plane.resize(stride * c.blocks_h * N, 0);
    for by in 0..c.blocks_h {
        for bx in 0..c.blocks_w {
            let k = (by * c.blocks_w + bx) * 64;
            let Ok(block) = <&[i16; 64]>::try_from(&c.coefs[k..k + 64]) else {
                continue;
            };
            let o = by * N * stride + bx * N;
            basis.block::<N>(block, &c.quant, &mut c.plane[o..], stride);
        }
    }
}

/// The inverse DCT of the blocks of `c` that the pixel rectangle `(x0, y0, x1, y1)` needs, with one
/// block more on each side of a subsampled component (for upsampling), into `c.plane`. Returns the
/// decoded block span `(bx0, by0, bx1, by1)`.
fn idct_plane(
    basis: &Basis,
    c: &mut Component,
    (x0, y0, x1, y1): (usize, usize, usize, usize),
    (hmax, vmax): (usize, usize),
) -> (usize, usize, usize, usize) {
    let (fx, fy) = (hmax / c.h, vmax / c.v);
    let (mx, my) = (usize::from(fx > 1), usize::from(fy > 1));
    let bx0 = (x0 / fx / 8).saturating_sub(mx);
    let by0 = (y0 / fy / 8).saturating_sub(my);
    let bx1 = ((x1 - 1) / fx / 8 + 1 + mx).min(c.blocks_w);
    let by1 = ((y1 - 1) / fy / 8 + 1 + my).min(c.blocks_h);
    let stride = (bx1 - bx0) * 8;
    c.plane.resize(stride * (by1 - by0) * 8, 0);
    for by in by0..by1 {
        for bx in bx0..bx1 {
            let k = (by * c.blocks_w + bx) * 64;
            let Ok(block) = <&[i16; 64]>::try_from(&c.coefs[k..k + 64]) else {
                continue;
            };
            let o = (by - by0) * 8 * stride + (bx - bx0) * 8;
            basis.block::<8>(block, &c.quant, &mut c.plane[o..], stride);
        }
    }
    (bx0, by0, bx1, by1)
}

/// Row `y` (frame pixels) of component `c` for the pixels `x0 ..` (as many as `row` holds), from
/// its decoded plane: linear upsampling with 3:1 weights where the component is subsampled, the
/// edge sample repeated at the component's borders.
fn upsample_row(
    c: &Component,
    (bx0, by0, bx1, by1): (usize, usize, usize, usize),
    (fx, fy): (usize, usize),
    (x0, y): (usize, usize),
    row: &mut [u8],
) {
    let stride = (bx1 - bx0) * 8;
    let (lo_x, hi_x) = (bx0 * 8, (bx1 * 8).min(c.width) - 1);
    let (lo_y, hi_y) = (by0 * 8, (by1 * 8).min(c.height) - 1);
    let at = |sx: usize, sy: usize| u32::from(c.plane[(sy - lo_y) * stride + (sx - lo_x)]);
    // The two source rows and their weights (out of 4).
    let (sy, sy2, wy) = if fy == 1 {
        (y, y, 4)
    } else {
        let s = y / 2;
        let other = if y % 2 == 0 {
            s.saturating_sub(1)
        } else {
            s + 1
        };
        (s, other.clamp(lo_y, hi_y), 3)
    };
    let sy = sy.clamp(lo_y, hi_y);
    for (i, d) in row.iter_mut().enumerate() {
        let x = x0 + i;
        let v = if fx == 1 {
            let sx = x.clamp(lo_x, hi_x);
            4 * (wy * at(sx, sy) + (4 - wy) * at(sx, sy2))
        } else {
            let s = x / 2;
            let other = if x % 2 == 0 {
                s.saturating_sub(1)
            } else {
                s + 1
            };
            let (s, o) = (s.clamp(lo_x, hi_x), other.clamp(lo_x, hi_x));
            3 * (wy * at(s, sy) + (4 - wy) * at(s, sy2)) + (wy * at(o, sy) + (4 - wy) * at(o, sy2))
        };
        *d = ((v + 8) >> 4) as u8;
    }
}

/// Interleaves the component rows into pixels of `format` (grey repeats Y; RGB by the JFIF
/// conversion in 16-bit fixed point).
fn write_pixels(rows: &[Vec<u8>; 3], n: usize, format: PixelFormat, out: &mut [u8]) {
    if n == 1 {
        for (px, &y) in out.chunks_exact_mut(3).zip(&rows[0]) {
            let c = if format == PixelFormat::Rgb24 { y } else { 128 };
            px.copy_from_slice(&[y, c, c]);
        }
        return;
    }
    let it = rows[0].iter().zip(&rows[1]).zip(&rows[2]);
    if format != PixelFormat::Rgb24 {
        for (px, ((&y, &cb), &cr)) in out.chunks_exact_mut(3).zip(it) {
            px.copy_from_slice(&[y, cb, cr]);
        }
        return;
    }
    for (px, ((&y, &cb), &cr)) in out.chunks_exact_mut(3).zip(it) {
        let (y, cb, cr) = (i32::from(y), i32::from(cb) - 128, i32::from(cr) - 128);
        let r = y + ((91_881 * cr + 32_768) >> 16);
        let g = y - ((22_554 * cb + 46_802 * cr - 32_768) >> 16);
        let b = y + ((116_130 * cb + 32_768) >> 16);
        px.copy_from_slice(&[
            r.clamp(0, 255) as u8,
            g.clamp(0, 255) as u8,
            b.clamp(0, 255) as u8,
        ]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zigzag_starts_and_ends_where_the_standard_says() {
        let z = natural_of_zigzag();
        assert_eq!(&z[..10], &[0, 1, 8, 16, 9, 2, 3, 10, 17, 24]);
        assert_eq!(z[63], 63);
        let mut seen = z.to_vec();
        seen.sort_unstable();
        assert_eq!(seen, (0..64).collect::<Vec<_>>());
    }

    #[test]
    fn a_header_without_sof_or_with_odd_sampling_is_an_error() {
        let mut c = Coefficients::default();
        assert!(c.parse_header(&[0xFF, 0xD8, 0xFF, 0xDA, 0, 2]).is_err());
        // SOF0 8-bit 16x16, 1 component, sampling 3x1.
        let sof = [
            0xFF, 0xD8, 0xFF, 0xC0, 0, 11, 8, 0, 16, 0, 16, 1, 1, 0x31, 0,
        ];
        assert!(c.parse_header(&sof).is_err());
        let ok = [
            0xFF, 0xD8, 0xFF, 0xC0, 0, 11, 8, 0, 16, 0, 24, 1, 1, 0x11, 0,
        ];
        c.parse_header(&ok).unwrap();
        assert_eq!((c.width, c.height, c.comps[0].blocks_w), (24, 16, 3));
    }
}
