//! The renderer: what the camera sees during one exposure, as RGB. The background is looked up on
//! the dome through a coarse grid of directions (interpolated per pixel) and smeared along the
//! camera's motion during the exposure; the ball (a shaded sphere in real ball colours) and the
//! occluder are drawn at several instants of the exposure and averaged (motion blur, sub-pixel
//! edges); then the light's gain and the sensor's noise. Buffers are made once and reused.

use super::rng::SimRng;
use super::scenery::{BallPalette, Dome};
use crate::control::Intrinsics;
use nalgebra::{Rotation3, Vector3};

/// The background's directions are computed every this many pixels and interpolated between.
const GRID_PX: usize = 16;
/// The background is smeared over at most this many samples.
const MAX_SMEAR: usize = 8;
/// The spread of the noise source below (the sum of two bytes less 255), levels.
const TRIANGLE_SIGMA: f32 = 104.5;

/// The world at one instant of an exposure, as the camera sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instant {
    /// From north-east-down axes to the camera's (x right, y down, z forward).
    pub cam_from_ned: Rotation3<f64>,
    /// The ball's centre relative to the camera, NED, m.
    pub ball: Vector3<f64>,
    /// The occluder's, when out.
    pub occluder: Option<Vector3<f64>>,
}

/// What does not change from frame to frame.
#[derive(Debug, Clone)]
pub struct RenderSettings {
    /// Frame size and intrinsics.
    pub width: usize,
    /// See `width`.
    pub height: usize,
    /// The camera's intrinsics at that size.
    pub intr: Intrinsics,
    /// The ball's radius, m.
    pub ball_radius_m: f64,
    /// The occluder's radius, m, and colour.
    pub occluder_radius_m: f64,
    /// See `occluder_radius_m`.
    pub occluder_rgb: [u8; 3],
    /// Brightness scale.
    pub gain: f32,
    /// Sensor noise, levels.
    pub noise: f32,
    /// Unit vector towards the sun, NED.
    pub sun_ned: Vector3<f64>,
    /// Share of ambient light on the ball.
    pub ambient: f32,
}

/// A sphere or a disc drawn into a layer: where, how big, and how it is coloured.
#[derive(Debug, Clone, Copy)]
struct Disc {
    x: f64,
    y: f64,
    r: f64,
    /// The light direction in the camera frame (a sphere), or none (a flat disc).
    light: Option<Vector3<f64>>,
}

/// One object's coverage and colour, accumulated over an exposure's instants.
#[derive(Debug, Clone, Default)]
struct Layer {
    acc: Vec<[f32; 4]>,
    /// The region written since the last clear: x0, y0, x1, y1 (exclusive).
    dirty: Option<[usize; 4]>,
}

/// Renders frames into a reused RGB buffer.
pub struct Renderer {
    s: RenderSettings,
    dome: Dome,
    palette: BallPalette,
    grids: [Vec<(f64, f64)>; 2],
    rgb: Vec<u8>,
    layers: [Layer; 2],
    rng: SimRng,
}

impl Renderer {
    /// A renderer; `seed` seeds the sensor noise.
    pub fn new(s: RenderSettings, dome: Dome, palette: BallPalette, seed: u64) -> Renderer {
        let n = s.width * s.height;
        let nodes = (s.width / GRID_PX + 2) * (s.height / GRID_PX + 2);
        let layer = || Layer {
            acc: vec![[0.0; 4]; n],
            dirty: None,
        };
        Renderer {
            grids: [vec![(0.0, 0.0); nodes], vec![(0.0, 0.0); nodes]],
            rgb: vec![0; n * 3],
            layers: [layer(), layer()],
            rng: SimRng::new(seed, 2),
            s,
            dome,
            palette,
        }
    }

    /// Renders an exposure (its instants in time order, at least one); returns the RGB pixels.
    pub fn render(&mut self, exposure: &[Instant]) -> &[u8] {
        let (Some(first), Some(last)) = (exposure.first(), exposure.last()) else {
            return &self.rgb;
        };
        self.background(first, last);
        let k = exposure.len() as f32;
        let (rb, ro) = (self.s.ball_radius_m, self.s.occluder_radius_m);
        let sun = self.s.sun_ned;
        for inst in exposure {
            if let Some(d) = disc(inst.ball, rb, inst, &self.s.intr, Some(sun)) {
                self.draw_sphere(0, d, 1.0 / k);
            }
            let occ = inst
                .occluder
                .and_then(|o| disc(o, ro, inst, &self.s.intr, None));
            if let Some(d) = occ {
                self.draw_sphere(1, d, 1.0 / k);
            }
        }
        // The nearer object goes on top.
        let occluder_nearer = first.occluder.is_some_and(|o| o.norm() < first.ball.norm());
        let order = if occluder_nearer { [0, 1] } else { [1, 0] };
        for i in order {
            self.composite(i);
        }
        self.light_and_noise();
        &self.rgb
    }

    /// The background smeared from the first instant's view to the last's.
    fn background(&mut self, first: &Instant, last: &Instant) {
        let gw = self.s.width / GRID_PX + 2;
        for (g, inst) in [first, last].into_iter().enumerate() {
            let mut grid = std::mem::take(&mut self.grids[g]);
            self.fill_grid(&mut grid, gw, inst);
            self.grids[g] = grid;
        }
        let (w, h) = (self.s.width, self.s.height);
        let centre = (w / GRID_PX / 2) + (h / GRID_PX / 2) * gw;
        let (a, b) = (self.grids[0][centre], self.grids[1][centre]);
        let smear = ((a.0 - b.0).hypot(a.1 - b.1).ceil() as usize).clamp(1, MAX_SMEAR);
        // Per row: the grid's columns interpolated to the row, start and end view side by side.
        let mut cols = vec![[0.0f32; 4]; gw];
        for y in 0..h {
            let (j, fy) = (y / GRID_PX, (y % GRID_PX) as f32 / GRID_PX as f32);
            for (i, c) in cols.iter_mut().enumerate() {
                let at = |g: &[(f64, f64)], jj: usize| g[i + jj * gw];
                let mix = |p: (f64, f64), q: (f64, f64)| {
                    let (p0, p1, q0, q1) = (p.0 as f32, p.1 as f32, q.0 as f32, q.1 as f32);
                    (p0 + (q0 - p0) * fy, p1 + (q1 - p1) * fy)
                };
                let s0 = mix(at(&self.grids[0], j), at(&self.grids[0], j + 1));
                let s1 = mix(at(&self.grids[1], j), at(&self.grids[1], j + 1));
                *c = [s0.0, s0.1, s1.0 - s0.0, s1.1 - s0.1];
            }
            let row = &mut self.rgb[y * w * 3..(y + 1) * w * 3];
            smear_row(row, &cols, &self.dome, smear);
        }
    }

    /// The dome's texel coordinates of the grid's directions from one instant's view.
    fn fill_grid(&self, grid: &mut [(f64, f64)], gw: usize, inst: &Instant) {
        let ned_from_cam = inst.cam_from_ned.inverse();
        let intr = &self.s.intr;
        let axis = ned_from_cam * Vector3::z();
        let az0 = axis.y.atan2(axis.x).to_degrees();
        for (k, node) in grid.iter_mut().enumerate() {
            let (x, y) = (((k % gw) * GRID_PX) as f64, ((k / gw) * GRID_PX) as f64);
            let ray = Vector3::new((x - intr.cx) / intr.fx, (y - intr.cy) / intr.fy, 1.0);
            let d = ned_from_cam * ray;
            let az = d.y.atan2(d.x).to_degrees();
            // Unwrapped about the view's axis, so no cell straddles the seam at its back.
            let az = az0 + (az - az0 + 540.0).rem_euclid(360.0) - 180.0;
            let el = (-d.z).atan2(d.x.hypot(d.y)).to_degrees();
            *node = self.dome.texel(az, el);
        }
    }

    /// Adds one instant's sphere (or flat disc) to a layer, weighted by `weight`.
    fn draw_sphere(&mut self, layer: usize, d: Disc, weight: f32) {
        let (w, h) = (self.s.width as f64, self.s.height as f64);
        let x0 = (d.x - d.r - 1.0).floor().clamp(0.0, w) as usize;
        let x1 = (d.x + d.r + 2.0).ceil().clamp(0.0, w) as usize;
        let y0 = (d.y - d.r - 1.0).floor().clamp(0.0, h) as usize;
        let y1 = (d.y + d.r + 2.0).ceil().clamp(0.0, h) as usize;
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        let flat = self.s.occluder_rgb.map(f32::from);
        let ambient = self.s.ambient;
        let l = &mut self.layers[layer];
        l.dirty = Some(match l.dirty {
            None => [x0, y0, x1, y1],
            Some([a, b, c, e]) => [a.min(x0), b.min(y0), c.max(x1), e.max(y1)],
        });
        for y in y0..y1 {
            for x in x0..x1 {
                let (dx, dy) = ((x as f64 - d.x) / d.r, (y as f64 - d.y) / d.r);
                let dist = dx.hypot(dy);
                let cov = ((1.0 - dist) * d.r + 0.5).clamp(0.0, 1.0) as f32;
                if cov <= 0.0 {
                    continue;
                }
                let c = match d.light {
                    None => flat,
                    Some(light) => {
                        let nz = -(1.0 - (dx * dx + dy * dy).min(1.0)).sqrt();
                        let lambert = (dx * light.x + dy * light.y + nz * light.z).max(0.0) as f32;
                        self.palette.shade(ambient + (1.0 - ambient) * lambert)
                    }
                };
                let a = &mut l.acc[y * self.s.width + x];
                let wc = cov * weight;
                for k in 0..3 {
                    a[k] += c[k] * wc;
                }
                a[3] += wc;
            }
        }
    }

    /// Lays a layer over the frame and clears it.
    fn composite(&mut self, layer: usize) {
        let l = &mut self.layers[layer];
        let Some([x0, y0, x1, y1]) = l.dirty.take() else {
            return;
        };
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * self.s.width + x;
                let a = std::mem::take(&mut l.acc[i]);
                let keep = 1.0 - a[3].min(1.0);
                for (px, add) in self.rgb[i * 3..i * 3 + 3].iter_mut().zip(a) {
                    *px = (*px as f32 * keep + add).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }

    /// The light's gain and the sensor's noise, over the whole frame (fixed point, 8 fraction bits).
    fn light_and_noise(&mut self) {
        let gain: [i32; 256] =
            std::array::from_fn(|v| (v as f32 * self.s.gain * 256.0).round() as i32);
        let k = (self.s.noise / TRIANGLE_SIGMA * 256.0).round() as i32;
        let mut bits = 0u64;
        for (i, v) in self.rgb.iter_mut().enumerate() {
            if i % 4 == 0 {
                bits = self.rng.next_u64();
            }
            let pair = (bits >> ((i % 4) * 16)) as u16;
            let tri = (pair & 0xFF) as i32 + (pair >> 8) as i32 - 255;
            *v = ((gain[*v as usize] + tri * k + 128) >> 8).clamp(0, 255) as u8;
        }
    }
}

/// One row of the background: per pixel, `smear` samples from the start view's texel towards the
/// end view's (`cols`: per grid column, start texel and the move to the end texel).
fn smear_row(row: &mut [u8], cols: &[[f32; 4]], dome: &Dome, smear: usize) {
    let step = if smear == 1 {
        0.0
    } else {
        1.0 / (smear - 1) as f32
    };
    let offset = if smear == 1 { 0.5 } else { 0.0 };
    for (x, px) in row.chunks_exact_mut(3).enumerate() {
        let (i, fx) = (x / GRID_PX, (x % GRID_PX) as f32 / GRID_PX as f32);
        let (l, r) = (cols[i], cols[i + 1]);
        let v: [f32; 4] = std::array::from_fn(|k| l[k] + (r[k] - l[k]) * fx);
        let mut sum = [0u32; 3];
        for s in 0..smear {
            let f = offset + s as f32 * step;
            let c = dome.at((v[0] + v[2] * f) as f64, (v[1] + v[3] * f) as f64);
            for k in 0..3 {
                sum[k] += c[k] as u32;
            }
        }
        for k in 0..3 {
            px[k] = (sum[k] / smear as u32) as u8;
        }
    }
}

/// Where an object of radius `radius` m at `p` (NED, relative to the camera) appears, if in front.
fn disc(
    p: Vector3<f64>,
    radius: f64,
    inst: &Instant,
    intr: &Intrinsics,
    sun: Option<Vector3<f64>>,
) -> Option<Disc> {
    let c = inst.cam_from_ned * p;
    if c.z < radius.max(0.05) {
        return None;
    }
    Some(Disc {
        x: intr.cx + intr.fx * c.x / c.z,
        y: intr.cy + intr.fy * c.y / c.z,
        r: intr.fx * radius / c.z,
        light: sun.map(|s| inst.cam_from_ned * s),
    })
}
