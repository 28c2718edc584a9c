//! Synthetic start-up recordings for the LED sync: real background frames, a Pixhawk-like power LED
//! that comes on at a known sub-frame time (each frame integrates it over its own exposure), sensor
//! noise, an auto-exposure drift and, optionally, a textured blob walking through the scene (a person).
//! Deterministic: the same settings and seed give the same pixels on every machine.

use crate::training::variants::SplitMix;
use crate::vision::image::{Image, PixelFormat};

/// The grey of the Pixhawk's case.
const CASE_GREY: f64 = 45.0;

/// The seeded draws of a start-up (SplitMix64; `stream` separates the sequences of one seed).
#[derive(Debug, Clone)]
pub struct StartupRng(SplitMix);

impl StartupRng {
    /// A sequence from `seed` and `stream`.
    pub fn new(seed: u64, stream: u64) -> Self {
        StartupRng(SplitMix::new(
            seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03),
        ))
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-12);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// The LED: a small disc with a soft glow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartupLed {
    /// Centre, px.
    pub centre_px: [f64; 2],
    /// Radius of the fully bright core, px.
    pub radius_px: f64,
    /// Luma added at the core when lit for the whole exposure, before clipping at 255 (above ~200
    /// on a dark background the core saturates, as a real LED filmed at a daylight exposure does).
    pub peak_luma: f64,
    /// When it comes on, µs on the frames' clock.
    pub on_us: f64,
}

/// Something person-sized crossing the scene: an ellipse of real texture.
#[derive(Debug, Clone, PartialEq)]
pub struct Walker {
    /// The texture (RGB), tiled over the ellipse.
    pub texture: Image,
    /// The ellipse's width and height, px.
    pub size_px: [f64; 2],
    /// Its centre in frame 0, px (may be outside the frame).
    pub start_px: [f64; 2],
    /// Its motion, px per frame.
    pub velocity_px: [f64; 2],
    /// It stands still from this frame on.
    pub stop_frame: usize,
}

/// A start-up recording's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Startup {
    /// Time between frames, µs.
    pub period_us: f64,
    /// Each frame integrates light over `[t, t + exposure_us]`, µs (at most the period).
    pub exposure_us: f64,
    /// The LED.
    pub led: StartupLed,
    /// An optional walker.
    pub walker: Option<Walker>,
    /// The Pixhawk's case around the LED, [x, y, w, h] px: a dark grey rectangle that stays put in
    /// the frame (the Pixhawk is fixed to the vehicle, as the camera is), whatever the background does.
    pub case_px: Option<[f64; 4]>,
    /// Sensor noise, grey levels (one sigma, per pixel and channel).
    pub noise: f64,
    /// Auto-exposure drift: frame k is scaled by `1 + gain_drift * k / 30`.
    pub gain_drift: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Startup {
    /// Frame `k`'s time (start of its exposure), µs.
    pub fn frame_time_us(&self, k: usize) -> i64 {
        (k as f64 * self.period_us).round() as i64
    }

    /// The fraction of frame `k`'s exposure the LED was on for.
    pub fn lit_fraction(&self, k: usize) -> f64 {
        let t0 = self.frame_time_us(k) as f64;
        let e = self.exposure_us.max(1.0);
        ((t0 + e - self.led.on_us) / e).clamp(0.0, 1.0)
    }

    /// Frame `k` drawn over `background` (any format; the result is RGB).
    pub fn render(&self, background: &Image, k: usize) -> Image {
        let mut img = background.to_rgb();
        let gain = 1.0 + self.gain_drift * k as f64 / 30.0;
        let walker = self.walker.as_ref().map(|w| {
            let steps = k.min(w.stop_frame) as f64;
            let c = [
                w.start_px[0] + steps * w.velocity_px[0],
                w.start_px[1] + steps * w.velocity_px[1],
            ];
            (w, c)
        });
        let lit = self.lit_fraction(k);
        let mut rng = StartupRng::new(self.seed, k as u64);
        let width = img.width;
        for (i, px) in img.data.chunks_exact_mut(3).enumerate() {
            let (x, y) = ((i % width) as f64, (i / width) as f64);
            let mut rgb = [px[0] as f64, px[1] as f64, px[2] as f64];
            if let Some([cx, cy, cw, ch]) = self.case_px {
                if x >= cx && x < cx + cw && y >= cy && y < cy + ch {
                    rgb = [CASE_GREY; 3];
                }
            }
            if let Some((w, c)) = walker {
                if let Some(t) = walker_pixel(w, c, x, y) {
                    rgb = t;
                }
            }
            // Sensor noise: one draw per pixel (the sync reads luma).
            // The camera's gain scales the LED's light as it does the scene's.
            let led = self.led_luma(x, y) * lit;
            let noise = self.noise * rng.normal();
            for (ch, v) in px.iter_mut().zip(rgb) {
                *ch = ((v + led) * gain + noise).round().clamp(0.0, 255.0) as u8;
            }
        }
        img
    }

    /// The LED's added luma at (x, y) when fully lit: the core, then a glow falling off over about
    /// one radius.
    fn led_luma(&self, x: f64, y: f64) -> f64 {
        let l = &self.led;
        let reach = 4.0 * l.radius_px.max(0.5);
        let (dx, dy) = (x - l.centre_px[0], y - l.centre_px[1]);
        if dx.abs() > reach || dy.abs() > reach {
            return 0.0;
        }
        let r = dx.hypot(dy);
        if r <= l.radius_px {
            l.peak_luma
        } else {
            let d = (r - l.radius_px) / l.radius_px.max(0.5);
            if d > 3.0 {
                0.0
            } else {
                l.peak_luma * (-2.0 * d * d).exp()
            }
        }
    }
}

/// The walker's texture at (x, y) when the ellipse centred at `c` covers it.
fn walker_pixel(w: &Walker, c: [f64; 2], x: f64, y: f64) -> Option<[f64; 3]> {
    let dx = (x - c[0]) / (0.5 * w.size_px[0]);
    let dy = (y - c[1]) / (0.5 * w.size_px[1]);
    if dx * dx + dy * dy > 1.0 || w.texture.width == 0 || w.texture.height == 0 {
        return None;
    }
    let tx = ((x - c[0] + 0.5 * w.size_px[0]).max(0.0) as usize) % w.texture.width;
    let ty = ((y - c[1] + 0.5 * w.size_px[1]).max(0.0) as usize) % w.texture.height;
    let p = w.texture.rgb(tx, ty);
    Some([p[0] as f64, p[1] as f64, p[2] as f64])
}

/// A crop of `img` (RGB) as a texture; clipped to the image.
pub fn crop_rgb(img: &Image, x: usize, y: usize, w: usize, h: usize) -> Image {
    let x1 = (x + w).min(img.width);
    let y1 = (y + h).min(img.height);
    let (x, y) = (x.min(x1), y.min(y1));
    let mut data = Vec::with_capacity((x1 - x) * (y1 - y) * 3);
    for yy in y..y1 {
        for xx in x..x1 {
            data.extend_from_slice(&img.rgb(xx, yy));
        }
    }
    Image {
        width: x1 - x,
        height: y1 - y,
        format: PixelFormat::Rgb24,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: usize, h: usize, v: u8) -> Image {
        Image::from_raw(w, h, PixelFormat::Rgb24, vec![v; w * h * 3]).unwrap()
    }

    #[test]
    fn the_lit_fraction_follows_the_exposure_window() {
        let s = Startup {
            period_us: 40_000.0,
            exposure_us: 10_000.0,
            led: StartupLed {
                centre_px: [8.0, 8.0],
                radius_px: 2.0,
                peak_luma: 100.0,
                on_us: 125_000.0,
            },
            walker: None,
            case_px: None,
            noise: 0.0,
            gain_drift: 0.0,
            seed: 1,
        };
        // Frame 3 exposes 120..130 ms: lit for its last 5 ms; frame 2 (80..90) dark; frame 4 full.
        assert_eq!(s.lit_fraction(2), 0.0);
        assert!((s.lit_fraction(3) - 0.5).abs() < 1e-9);
        assert_eq!(s.lit_fraction(4), 1.0);
        let bg = grey(16, 16, 20);
        assert_eq!(s.render(&bg, 2).rgb(8, 8), [20, 20, 20]);
        assert_eq!(s.render(&bg, 3).rgb(8, 8), [70, 70, 70]);
        assert_eq!(s.render(&bg, 4).rgb(8, 8), [120, 120, 120]);
        assert_eq!(
            s.render(&bg, 4).rgb(0, 15),
            [20, 20, 20],
            "far from the LED"
        );
    }
}
