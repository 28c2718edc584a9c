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
                out[x] = row[x - 2] as u16 + 4 * row[x - 1] as u16 + 6 * row[x] as u16 + 4 * row[x + 1] as u16 + row[x + 2] as u16;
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
        let (a, b, c, d, e) = (clampy(yi - 2), clampy(yi - 1), y, clampy(yi + 1), clampy(yi + 2));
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
