//! Full-resolution radial refinement of a candidate circle.

use super::circle::Circle;
use super::image::Image;
use super::lut::{ColourTable, SCORE_SCALE};

/// Number of rays of the radial refinement.
const RAYS: usize = 48;

/// Where a ray leaves the ball, under one of two boundary hypotheses.
#[derive(Default)]
struct RayCrossing {
    /// Distance from the centre where the colour's decision value is interpolated to cross `level`.
    at: Option<f32>,
    /// Consecutive samples below `level` since then.
    run: u32,
}

impl RayCrossing {
    /// Feeds the sample `s` at distance `t` (the previous sample was `prev`); returns true once the
    /// ray has been below `level` for three samples.
    fn feed(&mut self, level: f32, t: f32, s: f32, prev: Option<(f32, f32)>) -> bool {
        if s > level {
            self.run = 0;
            self.at = None;
        } else {
            if self.run == 0 {
                self.at = Some(match prev {
                    Some((tp, sp)) if sp > level => tp + 0.5 * (sp - level) / (sp - s),
                    _ => t,
                });
            }
            self.run += 1;
        }
        self.run >= 3
    }

    /// The boundary, when the ray started inside and left for good.
    fn boundary(&self, t0: f32) -> Option<f32> {
        self.at.filter(|&t| self.run >= 3 && t > t0)
    }
}

/// Refines a circle at full resolution along rays: on each of [`RAYS`] rays from the centre, the
/// colour table's decision value is sampled every half pixel from 0.6 r to 1.4 r. Two boundaries are
/// found per ray: where the value crosses zero for good (the classifier's ball/background edge), and
/// where it falls below half the candidate's mean inside value (an edge against a neighbour that is
/// also classified ball but much less pink: a hand, a face, blossom). A robust least-squares circle is
/// fitted to each set; the half-level set is used only when more of its rays agree with its circle,
/// so a ball against plain background is fitted exactly as by the zero level alone, and the ball's
/// own shading (which makes the half-level boundary ragged) cannot pull the fit in.
/// Glare (highlights, [`ColourSpace::is_highlight`]) where a ray starts is skipped until it meets
/// colour, so an overexposed centre does not end the ray.
/// Returns `None` when too few rays find a boundary or the fit strays from the input.
pub fn refine_radial(img: &Image, table: &ColourTable, c: &Circle) -> Option<Refined> {
    let (mut zero_pts, mut half_pts) = (Points::default(), Points::default());
    // A weakly pink inside has no level to halve that stands clear of the noise.
    let half = (c.pinkness >= 1.0).then_some(0.5 * c.pinkness);
    let t0 = 0.6 * c.r;
    let n = ((0.8 * c.r) / 0.5).ceil() as usize + 1;
    let (w, h) = (img.width as f32, img.height as f32);
    let space = img.format.colour_space();
    // Ray directions by rotation: one sin/cos per call (they are slow library calls on the A8).
    let (sd, cd) = (std::f32::consts::TAU / RAYS as f32).sin_cos();
    let (mut dx, mut dy) = (1.0f32, 0.0f32);
    for _ in 0..RAYS {
        let (rdx, rdy) = (dx, dy);
        (dx, dy) = (rdx * cd - rdy * sd, rdx * sd + rdy * cd);
        let (dx, dy) = (rdx, rdy);
        let mut prev: Option<(f32, f32)> = None;
        let (mut zero, mut halfway) = (RayCrossing::default(), RayCrossing::default());
        // Glare at the centre of the ball is skipped until the ray first meets colour.
        let mut in_glare = true;
        for i in 0..n {
            let t = t0 + 0.5 * i as f32;
            let (x, y) = (c.x + t * dx, c.y + t * dy);
            if x < 0.0 || y < 0.0 || x > w - 1.0 || y > h - 1.0 {
                break;
            }
            // x, y >= 0 here, so adding a half and truncating rounds (roundf is a library call).
            let ch = img.channels((x + 0.5) as usize, (y + 0.5) as usize);
            in_glare = in_glare && space.is_highlight(ch);
            if in_glare {
                continue;
            }
            let s = table.score(ch[0], ch[1], ch[2]) as f32 * (1.0 / SCORE_SCALE as f32);
            if let Some(level) = half {
                halfway.feed(level, t, s, prev);
            }
            // Below zero is below half too, so the ray is done once it has left the ball for good.
            if zero.feed(0.0, t, s, prev) {
                break;
            }
            prev = Some((t, s));
        }
        // A ray that never saw the inside (starts outside) says nothing.
        let at = |t: f32| (c.x + t * dx, c.y + t * dy);
        zero_pts.extend(zero.boundary(t0).map(at));
        half_pts.extend(halfway.boundary(t0).map(at));
    }
    let by_zero = robust_circle(zero_pts, c);
    let by_half = robust_circle(half_pts, c);
    // The half level must win clearly: on a small or blurred ball the two boundaries are a pixel
    // apart and fit about equally well, and the zero level is the model's own edge.
    let (best, level) = match (by_zero, by_half) {
        (Some(z), Some(hf)) if hf.3 >= z.3 + RAYS / 8 => (hf, half),
        (None, Some(hf)) => (hf, half),
        (Some(z), _) => (z, None),
        (None, None) => return None,
    };
    let (x, y, r, kept, found) = best;
    ((x - c.x).hypot(y - c.y) <= 0.3 * c.r.max(2.0) && r >= 0.75 * c.r && r <= 1.25 * c.r)
        .then_some(Refined {
            x,
            y,
            r,
            roundness: kept as f32 / RAYS as f32,
            agreement: kept as f32 / found as f32,
            level,
        })
}

/// A circle refined by [`refine_radial`], in full-frame pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// Centre column.
    pub x: f32,
    /// Centre row.
    pub y: f32,
    /// Radius.
    pub r: f32,
    /// Fraction of the rays whose boundary lies on the circle.
    pub roundness: f32,
    /// Fraction of the boundaries found that lie on the circle.
    pub agreement: f32,
    /// The decision value the boundary was found at, when it is not the model's zero (the ball
    /// touches a neighbour the model also calls ball, but much less pink).
    pub level: Option<f32>,
}

/// Up to one boundary point per ray, on the stack.
#[derive(Clone, Copy)]
struct Points {
    p: [(f32, f32); RAYS],
    n: usize,
}

impl Default for Points {
    fn default() -> Self {
        Points {
            p: [(0.0, 0.0); RAYS],
            n: 0,
        }
    }
}

impl Points {
    fn extend(&mut self, q: Option<(f32, f32)>) {
        if let Some(q) = q.filter(|_| self.n < RAYS) {
            self.p[self.n] = q;
            self.n += 1;
        }
    }

    fn as_slice(&self) -> &[(f32, f32)] {
        &self.p[..self.n]
    }
}

/// A least-squares circle through boundary points, refitted twice without the points that disagree
/// with it (a stick, a pink neighbour): centre, radius, the number of points kept and of points given.
fn robust_circle(mut pts: Points, c: &Circle) -> Option<(f32, f32, f32, usize, usize)> {
    let given = pts.n;
    if given < RAYS / 3 {
        return None;
    }
    let mut fit = kasa(pts.as_slice(), c.x, c.y)?;
    for _ in 0..2 {
        let mut res = [0.0f32; RAYS];
        for (r, p) in res.iter_mut().zip(pts.as_slice()) {
            *r = ((p.0 - fit.0).hypot(p.1 - fit.1) - fit.2).abs();
        }
        let mut sorted = res;
        let n = pts.n;
        // The median residual (the same value whatever the order of equal ones).
        let (_, &mut mad, _) = sorted[..n].select_nth_unstable_by(n / 2, f32::total_cmp);
        let tol = (2.5 * mad).max(0.75);
        let mut kept = Points::default();
        for (p, &r) in pts.as_slice().iter().zip(&res) {
            if r <= tol {
                kept.extend(Some(*p));
            }
        }
        if kept.n < RAYS / 3 {
            break;
        }
        pts = kept;
        fit = kasa(pts.as_slice(), fit.0, fit.1)?;
    }
    Some((fit.0, fit.1, fit.2, pts.n, given))
}

fn kasa(pts: &[(f32, f32)], ox: f32, oy: f32) -> Option<(f32, f32, f32)> {
    super::hough::kasa_fit(pts, ox, oy)
}
