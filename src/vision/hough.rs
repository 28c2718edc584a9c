//! Gradient Hough circles on a blurred mask: Sobel edges with their gradient, votes along the gradient
//! towards the inside of the mask for every radius in range, centre peaks, then per centre a radius
//! from the histogram of distances of the edges that face it, and a least-squares fit for sub-pixel
//! centre and radius.
//!
//! The mask is 255 inside the ball and 0 outside, so its gradient always points inwards: unlike
//! OpenCV's HOUGH_GRADIENT, which does not know the sign of the contrast, we vote in one direction only.

use super::plane::Plane;

/// An edge pixel and its Sobel gradient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Column (working pixels).
    pub x: u16,
    /// Row.
    pub y: u16,
    /// Horizontal gradient.
    pub gx: i16,
    /// Vertical gradient.
    pub gy: i16,
}

/// Sobel plus non-maximum suppression along the gradient: thin edges with `|gx| + |gy| >= min_mag`.
///
/// `spans` gives, per row, the columns that may be non-zero (see [`super::blur::blur_bits_into`]);
/// an empty slice means every column. Only pixels strictly between 0 and 255 can be edges of a blurred mask (the middle of every blurred
/// step is), so flat pixels are skipped with one compare, and the neighbours' magnitudes for the
/// suppression are computed only where needed.
// `x` is the pixel's column in the flat index `y * w + x` of the Sobel window as well as the index
// into the row: the index loop is kept as it is (the kernel's Cortex-A8 instruction counts are
// measured on this form).
#[allow(clippy::needless_range_loop)]
pub fn edges_into(img: &Plane<u8>, spans: &[(usize, usize)], edges: &mut Vec<Edge>, min_mag: i16) {
    let (w, h) = (img.w, img.h);
    edges.clear();
    if w < 5 || h < 5 {
        return;
    }
    let d = &img.data;
    let sobel = |i: usize| -> (i16, i16) {
        let (a, b, c) = (d[i - w - 1] as i16, d[i - w] as i16, d[i - w + 1] as i16);
        let (l, r) = (d[i - 1] as i16, d[i + 1] as i16);
        let (g, hh, k) = (d[i + w - 1] as i16, d[i + w] as i16, d[i + w + 1] as i16);
        (
            (c + 2 * r + k) - (a + 2 * l + g),
            (g + 2 * hh + k) - (a + 2 * b + c),
        )
    };
    let mag = |i: usize| {
        let (gx, gy) = sobel(i);
        gx.abs() + gy.abs()
    };
    // Rows and columns 2..n-2, so the neighbours' Sobel windows stay inside.
    for y in 2..h - 2 {
        let row = &d[y * w..(y + 1) * w];
        let (lo, hi) = spans.get(y).copied().unwrap_or((0, w));
        for x in lo.max(2)..hi.min(w - 2) {
            let v = row[x];
            if v == 0 || v == 255 {
                continue;
            }
            let i = y * w + x;
            let (gx, gy) = sobel(i);
            let m = gx.abs() + gy.abs();
            if m < min_mag {
                continue;
            }
            let (ax, ay) = (gx.abs() as i32, gy.abs() as i32);
            // Neighbours along the gradient direction, quantised to 45 degrees (tan 22.5 ~ 106/256).
            let off: isize = if ay * 256 <= ax * 106 {
                1
            } else if ax * 256 <= ay * 106 {
                w as isize
            } else if (gx > 0) == (gy > 0) {
                w as isize + 1
            } else {
                w as isize - 1
            };
            let before = mag((i as isize - off) as usize);
            let after = mag((i as isize + off) as usize);
            if m > before && m >= after {
                edges.push(Edge {
                    x: x as u16,
                    y: y as u16,
                    gx,
                    gy,
                });
            }
        }
    }
}

/// Adds, for every edge and every radius in `r_min..=r_max`, one vote at the point `r` pixels along the
/// gradient. `acc` is cleared and sized to `w` x `h` first.
pub fn vote_into(
    edges: &[Edge],
    w: usize,
    h: usize,
    r_min: usize,
    r_max: usize,
    acc: &mut Plane<u16>,
) {
    acc.reset(w, h);
    let (wl, hl) = ((w as i32) << 10, (h as i32) << 10);
    for e in edges {
        let len = ((e.gx as f32).powi(2) + (e.gy as f32).powi(2)).sqrt();
        if len < 1.0 {
            continue;
        }
        let sx = (e.gx as f32 * 1024.0 / len).round() as i32;
        let sy = (e.gy as f32 * 1024.0 / len).round() as i32;
        let mut px = ((e.x as i32) << 10) + 512 + sx * r_min as i32;
        let mut py = ((e.y as i32) << 10) + 512 + sy * r_min as i32;
        for _ in r_min..=r_max {
            if px < 0 || py < 0 || px >= wl || py >= hl {
                break;
            }
            let i = (py >> 10) as usize * w + (px >> 10) as usize;
            acc.data[i] = acc.data[i].saturating_add(1);
            px += sx;
            py += sy;
        }
    }
}

/// A centre candidate: an accumulator peak (3x3 sums) with its sub-pixel centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Centre column (working pixels, sub-pixel).
    pub x: f32,
    /// Centre row.
    pub y: f32,
    /// Votes in the 3x3 cells around it.
    pub votes: u32,
}

/// The `max_peaks` strongest local maxima of the 3x3-summed accumulator with at least `min_votes`,
/// no two closer than `min_sep` working pixels. The accumulator is sparse, so sums are computed only
/// around cells that hold votes.
// As in `edges_into`: `x` is also the column of the flat index of the 3x3 window.
#[allow(clippy::needless_range_loop)]
pub fn peaks(acc: &Plane<u16>, max_peaks: usize, min_votes: u32, min_sep: f32) -> Vec<Peak> {
    let (w, h) = (acc.w, acc.h);
    let mut out: Vec<Peak> = Vec::new();
    if w < 5 || h < 5 {
        return out;
    }
    let a = &acc.data;
    let sum3 = |i: usize| -> u32 {
        let (u, d) = (i - w, i + w);
        a[u - 1] as u32
            + a[u] as u32
            + a[u + 1] as u32
            + a[i - 1] as u32
            + a[i] as u32
            + a[i + 1] as u32
            + a[d - 1] as u32
            + a[d] as u32
            + a[d + 1] as u32
    };
    let min_votes = min_votes.max(1);
    let mut cands: Vec<(u32, usize, usize)> = Vec::new();
    for y in 2..h - 2 {
        let row = &a[y * w..(y + 1) * w];
        for x in 2..w - 2 {
            if row[x] == 0 {
                continue;
            }
            // (The row is mostly zero; this test is the whole cost there.)
            let i = y * w + x;
            let s = sum3(i);
            if s < min_votes {
                continue;
            }
            // Strict on one side, non-strict on the other, so a flat top yields one peak.
            if s > sum3(i - 1)
                && s >= sum3(i + 1)
                && s > sum3(i - w)
                && s >= sum3(i + w)
                && s > sum3(i - w - 1)
                && s >= sum3(i + w + 1)
                && s > sum3(i - w + 1)
                && s >= sum3(i + w - 1)
            {
                cands.push((s, x, y));
            }
        }
    }
    cands.sort_by(|a, b| b.0.cmp(&a.0).then(a.2.cmp(&b.2)).then(a.1.cmp(&b.1)));
    for (s, x, y) in cands {
        if out.len() >= max_peaks {
            break;
        }
        let (mut cx, mut cy, mut tot) = (0.0f32, 0.0f32, 0.0f32);
        for yy in y - 1..=y + 1 {
            for xx in x - 1..=x + 1 {
                let v = a[yy * w + xx] as f32;
                cx += v * xx as f32;
                cy += v * yy as f32;
                tot += v;
            }
        }
        let (px, py) = if tot > 0.0 {
            (cx / tot, cy / tot)
        } else {
            (x as f32, y as f32)
        };
        if out.iter().all(|p| (p.x - px).hypot(p.y - py) >= min_sep) {
            out.push(Peak {
                x: px,
                y: py,
                votes: s,
            });
        }
    }
    out
}

/// A circle supported by edges, in working pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleFit {
    /// Centre column.
    pub x: f32,
    /// Centre row.
    pub y: f32,
    /// Radius.
    pub r: f32,
    /// Supporting edges divided by the circumference (about 0.9 for a whole, clean circle).
    pub support: f32,
    /// Fraction of the 24 angular sectors that hold a supporting edge.
    pub coverage: f32,
    /// Number of supporting edges.
    pub n: usize,
}

/// Minimum cosine between an edge's gradient and the direction to the centre for it to support the circle.
const MIN_COS: f32 = 0.92;
const SECTORS: usize = 24;

/// Estimates the radius around `(cx, cy)` from the distance histogram of the edges that face the centre,
/// then refines centre and radius by an algebraic least-squares fit to the supporting edges.
pub fn fit_circle(edges: &[Edge], cx: f32, cy: f32, r_min: f32, r_max: f32) -> Option<CircleFit> {
    const BINS_PER_PX: f32 = 2.0;
    let lo = (r_min - 1.5).max(1.0);
    let hi = r_max + 1.5;
    // The fit may move the centre by up to a radius: keep the rows that can matter.
    let edges = rows_near(edges, cy, 2.0 * hi + 2.0);
    let nbins = ((hi - lo) * BINS_PER_PX).ceil() as usize + 1;
    let mut hist = vec![0u32; nbins];
    for e in edges {
        if let Some(d) = facing_distance(e, cx, cy, lo, hi) {
            hist[((d - lo) * BINS_PER_PX) as usize] += 1;
        }
    }
    // Best radius: the 1.5 px window with the most support per unit circumference.
    let win = 3usize;
    let mut best: Option<(f32, f32)> = None;
    for i in 0..nbins.saturating_sub(win - 1) {
        let c: u32 = hist[i..i + win].iter().sum();
        if c == 0 {
            continue;
        }
        let r = lo + (i as f32 + win as f32 / 2.0) / BINS_PER_PX;
        let density = c as f32 / r;
        if best.is_none_or(|(bd, _)| density > bd) {
            best = Some((density, r));
        }
    }
    let (_, mut r) = best?;
    let (mut x, mut y) = (cx, cy);
    let mut pts: Vec<(f32, f32)> = Vec::with_capacity(edges.len());
    // Two least-squares passes: a wide band around the histogram radius, then a tight one.
    for tol_frac in [0.15f32, 0.08] {
        let tol = (tol_frac * r).max(if tol_frac > 0.1 { 1.5 } else { 1.0 });
        pts.clear();
        pts.extend(edges.iter().filter_map(|e| {
            facing_distance(e, x, y, r - tol, r + tol).map(|_| (e.x as f32, e.y as f32))
        }));
        if pts.len() < 5 {
            break;
        }
        match kasa_fit(&pts, x, y) {
            Some((nx, ny, nr))
                if nr > 0.5 && (nx - x).hypot(ny - y) < r.max(2.0) && nr >= lo && nr <= hi =>
            {
                x = nx;
                y = ny;
                r = nr;
            }
            _ => break,
        }
    }
    // Support and coverage of the final circle, in one pass.
    let tol = (0.08 * r).max(1.0);
    let mut sectors = [false; SECTORS];
    let mut n = 0usize;
    for e in edges {
        if facing_distance(e, x, y, r - tol, r + tol).is_some() {
            n += 1;
            sectors[sector(e.x as f32 - x, e.y as f32 - y)] = true;
        }
    }
    if n < 5 {
        return None;
    }
    let coverage = sectors.iter().filter(|&&s| s).count() as f32 / SECTORS as f32;
    Some(CircleFit {
        x,
        y,
        r,
        support: n as f32 / (std::f32::consts::TAU * r),
        coverage,
        n,
    })
}

/// Of the edges within 1.6 r of the centre, the fraction that support the circle (lie within
/// max(1, 0.1 r) of it and face its centre). Letters, stripes and elongated blobs leave edges inside
/// or near a circle that do not belong to it; a lone ball leaves almost none. Edges for which
/// `ignore` is true are not counted at all (the caller's glare on the ball).
pub fn edge_purity(
    edges: &[Edge],
    cx: f32,
    cy: f32,
    r: f32,
    ignore: impl Fn(&Edge) -> bool,
) -> f32 {
    let tol = (0.1 * r).max(1.0);
    let reach = 1.6 * r;
    let edges = rows_near(edges, cy, reach + 1.0);
    let (mut near, mut on) = (0u32, 0u32);
    for e in edges {
        let (dx, dy) = (e.x as f32 - cx, e.y as f32 - cy);
        if dx.abs() > reach || dy.abs() > reach || dx * dx + dy * dy > reach * reach || ignore(e) {
            continue;
        }
        near += 1;
        on += facing_distance(e, cx, cy, r - tol, r + tol).is_some() as u32;
    }
    if near == 0 {
        0.0
    } else {
        on as f32 / near as f32
    }
}

/// The angular sector (0..SECTORS) of a direction, from its "diamond angle" (0..4 around the circle,
/// monotonic in the true angle, no trigonometry: atan2 is slow on the Cortex-A8's VFP).
#[inline]
fn sector(dx: f32, dy: f32) -> usize {
    let s = dx.abs() + dy.abs();
    if s == 0.0 {
        return 0;
    }
    let d = if dy >= 0.0 {
        if dx >= 0.0 {
            dy / s
        } else {
            1.0 - dx / s
        }
    } else if dx < 0.0 {
        2.0 - dy / s
    } else {
        3.0 + dx / s
    };
    ((d * (SECTORS as f32 / 4.0)) as usize).min(SECTORS - 1)
}

/// The edges of rows within `reach` of row `cy`. Edges are found row by row, so the list is sorted by row.
fn rows_near(edges: &[Edge], cy: f32, reach: f32) -> &[Edge] {
    let y0 = (cy - reach).floor().max(0.0) as u16;
    let y1 = (cy + reach).ceil().clamp(0.0, u16::MAX as f32) as u16;
    let a = edges.partition_point(|e| e.y < y0);
    let b = edges.partition_point(|e| e.y <= y1);
    &edges[a..b.max(a)]
}

/// The distance from `e` to `(cx, cy)` when it lies in `[lo, hi]` and the edge's gradient points at the centre.
#[inline]
fn facing_distance(e: &Edge, cx: f32, cy: f32, lo: f32, hi: f32) -> Option<f32> {
    let dx = cx - e.x as f32;
    let dy = cy - e.y as f32;
    let d2 = dx * dx + dy * dy;
    if d2 < lo * lo || d2 > hi * hi {
        return None;
    }
    let g2 = (e.gx as f32).powi(2) + (e.gy as f32).powi(2);
    let dot = dx * e.gx as f32 + dy * e.gy as f32;
    (dot > 0.0 && dot * dot >= MIN_COS * MIN_COS * d2 * g2).then(|| d2.sqrt())
}

/// Kåsa's algebraic circle fit `(x, y, r)` through points, in coordinates relative to `(ox, oy)` for conditioning.
pub fn kasa_fit(pts: &[(f32, f32)], ox: f32, oy: f32) -> Option<(f32, f32, f32)> {
    use nalgebra::{Matrix3, Vector3};
    let mut m = Matrix3::<f64>::zeros();
    let mut v = Vector3::<f64>::zeros();
    for &(px, py) in pts {
        let (x, y) = ((px - ox) as f64, (py - oy) as f64);
        let z = x * x + y * y;
        let row = Vector3::new(x, y, 1.0);
        m += row * row.transpose();
        v += row * -z;
    }
    let sol = m.lu().solve(&v)?;
    let (a, b, c) = (sol[0], sol[1], sol[2]);
    let (cx, cy) = (-a / 2.0, -b / 2.0);
    let r2 = cx * cx + cy * cy - c;
    (r2 > 0.0 && r2.is_finite()).then(|| {
        (
            (cx + ox as f64) as f32,
            (cy + oy as f64) as f32,
            r2.sqrt() as f32,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::blur::blur_mask_into;

    fn disc(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Plane<u8> {
        let mut m = Plane::new(w, h);
        for y in 0..h {
            for x in 0..w {
                m.data[y * w + x] = ((x as f32 - cx).hypot(y as f32 - cy) <= r) as u8;
            }
        }
        m
    }

    #[test]
    fn finds_a_disc_with_subpixel_accuracy() {
        for &(cx, cy, r) in &[
            (40.3f32, 31.7f32, 12.0f32),
            (25.5, 30.25, 6.5),
            (60.0, 45.0, 25.0),
        ] {
            let m = disc(100, 80, cx, cy, r);
            let mut b = Plane::new(0, 0);
            blur_mask_into(&m, &mut b, &mut Plane::new(0, 0));
            let mut edges = Vec::new();
            edges_into(&b, &[], &mut edges, 100);
            let mut acc = Plane::new(0, 0);
            vote_into(&edges, 100, 80, 3, 30, &mut acc);
            let pk = peaks(&acc, 3, 5, 3.0);
            assert!(!pk.is_empty());
            assert!(
                (pk[0].x - cx).hypot(pk[0].y - cy) < 1.5,
                "peak {:?} vs {cx},{cy}",
                pk[0]
            );
            let fit = fit_circle(&edges, pk[0].x, pk[0].y, 3.0, 30.0).unwrap();
            assert!(
                (fit.x - cx).hypot(fit.y - cy) < 0.35,
                "fit {fit:?} vs {cx},{cy},{r}"
            );
            assert!((fit.r - r).abs() < 0.8, "fit {fit:?} vs r {r}");
            assert!(fit.coverage > 0.95 && fit.support > 0.6, "{fit:?}");
        }
    }

    #[test]
    fn a_straight_edge_gives_no_circle_support() {
        let mut m = Plane::new(60, 60);
        for y in 0..60 {
            for x in 30..60 {
                m.data[y * 60 + x] = 1;
            }
        }
        let mut b = Plane::new(0, 0);
        blur_mask_into(&m, &mut b, &mut Plane::new(0, 0));
        let mut edges = Vec::new();
        edges_into(&b, &[], &mut edges, 100);
        if let Some(f) = fit_circle(&edges, 40.0, 30.0, 5.0, 20.0) {
            assert!(f.coverage < 0.2, "{f:?}");
        }
    }
}
