//! Made-up frames for training the candidate verifier: each labelled frame re-made under other light,
//! size, blur, noise and compression, with its ball painted out, and with distractors pasted into it
//! (patches of the 2015 background, and red, orange and pink shapes that are not the ball).
//!
//! Everything works on RGB images and is deterministic: the random choices come from a
//! [`SplitMix`] stream seeded by the caller (its sequence is fixed by its definition, unlike a
//! library generator's, which may change between versions; the verifier must be rebuilt to the byte).

use crate::vision::image::{Image, PixelFormat};

/// A small, fixed pseudo-random stream (SplitMix64).
#[derive(Debug, Clone)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A stream from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix(seed)
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in `0..n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// About normal, mean 0, sd 1 (sum of four uniforms).
    pub fn normal(&mut self) -> f32 {
        ((0..4).map(|_| self.unit()).sum::<f32>() - 2.0) * 1.732
    }
}

fn clamp8(v: f32) -> u8 {
    v.clamp(0.0, 255.0).round() as u8
}

fn map_rgb(img: &Image, mut f: impl FnMut([f32; 3]) -> [f32; 3]) -> Image {
    let data = img
        .data
        .chunks_exact(3)
        .flat_map(|p| f([p[0] as f32, p[1] as f32, p[2] as f32]).map(clamp8))
        .collect();
    Image {
        data,
        ..img.clone()
    }
}

/// A photometric or geometric re-make of a frame, with the factor its coordinates scale by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variant {
    /// The frame as it is.
    Original,
    /// Every channel times a gain (R, G, B).
    Gains([f32; 3]),
    /// A light grey veil over this fraction of every pixel (haze).
    Veil(f32),
    /// Resized by this factor (area average).
    Scale(f32),
    /// A horizontal box blur of this many pixels (motion).
    Motion(usize),
    /// Gaussian-like noise of this standard deviation.
    Noise(f32),
    /// Re-compressed as JPEG at this quality.
    Jpeg(u8),
}

/// The variants the verifier is trained on, by name: the stress conditions (`scripts/stress-eval.py`).
pub fn training_variants() -> Vec<(&'static str, Variant)> {
    use Variant::*;
    vec![
        ("original", Original),
        ("dark x0.55", Gains([0.55; 3])),
        ("dark x0.7", Gains([0.7; 3])),
        ("bright x1.3", Gains([1.3; 3])),
        ("cool", Gains([0.88, 1.0, 1.12])),
        ("warm", Gains([1.12, 1.0, 0.88])),
        ("tungsten", Gains([1.08, 0.95, 0.78])),
        ("dim warm", Gains([0.85, 0.78, 0.7])),
        ("haze", Veil(0.25)),
        ("haze strong", Veil(0.4)),
        ("half size", Scale(0.5)),
        ("third size", Scale(0.35)),
        ("motion blur 9px", Motion(9)),
        ("jpeg q30", Jpeg(30)),
        ("noise sd 8", Noise(8.0)),
    ]
}

impl Variant {
    /// The re-made RGB frame and the factor its coordinates scale by.
    pub fn apply(self, img: &Image, rng: &mut SplitMix) -> (Image, f32) {
        match self {
            Variant::Original => (img.clone(), 1.0),
            Variant::Gains(g) => (
                map_rgb(img, |p| [p[0] * g[0], p[1] * g[1], p[2] * g[2]]),
                1.0,
            ),
            Variant::Veil(f) => {
                let grey = [205.0, 215.0, 225.0];
                (
                    map_rgb(img, |p| [0, 1, 2].map(|k| p[k] * (1.0 - f) + f * grey[k])),
                    1.0,
                )
            }
            Variant::Scale(s) => (scale(img, s), s),
            Variant::Motion(n) => (motion(img, n), 1.0),
            Variant::Noise(sd) => (map_rgb(img, |p| p.map(|v| v + sd * rng.normal())), 1.0),
            Variant::Jpeg(q) => (recompress(img, q), 1.0),
        }
    }
}

/// Area-average resize by `s` (0 < s <= 1).
pub fn scale(img: &Image, s: f32) -> Image {
    let (w, h) = (
        ((img.width as f32 * s).round() as usize).max(1),
        ((img.height as f32 * s).round() as usize).max(1),
    );
    let mut data = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let (y0, y1) = span(y, h, img.height);
        for x in 0..w {
            let (x0, x1) = span(x, w, img.width);
            let mut acc = [0u32; 3];
            for yy in y0..y1 {
                for xx in x0..x1 {
                    let p = img.rgb(xx, yy);
                    (0..3).for_each(|k| acc[k] += p[k] as u32);
                }
            }
            let n = ((y1 - y0) * (x1 - x0)).max(1) as u32;
            data.extend(acc.map(|a| ((a + n / 2) / n) as u8));
        }
    }
    Image::from_raw(w, h, PixelFormat::Rgb24, data).expect("sizes match")
}

fn span(i: usize, n_out: usize, n_in: usize) -> (usize, usize) {
    let a = i * n_in / n_out;
    let b = ((i + 1) * n_in / n_out).max(a + 1).min(n_in);
    (a, b)
}

/// A horizontal box blur of `n` pixels.
pub fn motion(img: &Image, n: usize) -> Image {
    let (w, h) = (img.width, img.height);
    let half = n as isize / 2;
    let mut data = Vec::with_capacity(img.data.len());
    for y in 0..h {
        for x in 0..w as isize {
            let mut acc = [0u32; 3];
            for d in -half..=half {
                let p = img.rgb((x + d).clamp(0, w as isize - 1) as usize, y);
                (0..3).for_each(|k| acc[k] += p[k] as u32);
            }
            let m = (2 * half + 1) as u32;
            data.extend(acc.map(|a| ((a + m / 2) / m) as u8));
        }
    }
    Image {
        data,
        ..img.clone()
    }
}

/// Encoded as JPEG at quality `q` and decoded again.
pub fn recompress(img: &Image, q: u8) -> Image {
    let mut buf = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, q);
    let ok = image::ImageEncoder::write_image(
        enc,
        &img.data,
        img.width as u32,
        img.height as u32,
        image::ExtendedColorType::Rgb8,
    );
    match ok.ok().and_then(|_| image::load_from_memory(&buf).ok()) {
        Some(d) => {
            let rgb = d.to_rgb8();
            Image::from_raw(img.width, img.height, PixelFormat::Rgb24, rgb.into_raw())
                .unwrap_or_else(|| img.clone())
        }
        None => img.clone(),
    }
}

/// The pixel indices `lo..hi` within `half` (and a pixel) of `c`, clipped to `0..n`.
fn reach(c: f32, half: f32, n: usize) -> (usize, usize) {
    (
        (c - half - 1.0).max(0.0) as usize,
        ((c + half + 2.0).max(0.0) as usize).min(n),
    )
}

/// The frame with a disc of radius `r` around `(cx, cy)` painted out: filled from its border by
/// repeated averaging (a membrane), so no ball colour is left and no hard edge is made.
pub fn paint_out(img: &Image, cx: f32, cy: f32, r: f32) -> Image {
    let mut out = img.clone();
    let (x0, x1) = reach(cx, r, img.width);
    let (y0, y1) = reach(cy, r, img.height);
    let inside = |x: usize, y: usize| (x as f32 - cx).powi(2) + (y as f32 - cy).powi(2) <= r * r;
    let mut pts: Vec<(usize, usize)> = Vec::new();
    for y in y0..y1 {
        for x in x0..x1 {
            if inside(x, y) {
                pts.push((x, y));
            }
        }
    }
    // Coarse to fine: start from the mean of the border, then relax.
    let border: Vec<[u8; 3]> = (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| (x, y)))
        .filter(|&(x, y)| !inside(x, y))
        .map(|(x, y)| img.rgb(x, y))
        .collect();
    let mean = mean_rgb(&border);
    for &(x, y) in &pts {
        out.data[(y * img.width + x) * 3..][..3].copy_from_slice(&mean);
    }
    let iters = (2.0 * r).ceil() as usize + 10;
    for _ in 0..iters {
        for &(x, y) in &pts {
            let mut acc = [0u32; 3];
            let mut n = 0u32;
            for (dx, dy) in [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)] {
                let (xx, yy) = (x as isize + dx, y as isize + dy);
                if xx >= 0 && yy >= 0 && (xx as usize) < img.width && (yy as usize) < img.height {
                    let p = out.rgb(xx as usize, yy as usize);
                    (0..3).for_each(|k| acc[k] += p[k] as u32);
                    n += 1;
                }
            }
            let v = acc.map(|a| ((a + n / 2) / n.max(1)) as u8);
            out.data[(y * img.width + x) * 3..][..3].copy_from_slice(&v);
        }
    }
    out
}

fn mean_rgb(px: &[[u8; 3]]) -> [u8; 3] {
    let n = px.len().max(1) as u32;
    let mut acc = [0u32; 3];
    px.iter()
        .for_each(|p| (0..3).for_each(|k| acc[k] += p[k] as u32));
    acc.map(|a| (a / n) as u8)
}

/// A kind of distractor pasted into a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distractor {
    /// A disc cut from a background patch of the 2015 training set (skin, shirt, brick, ...).
    Patch,
    /// A shaded disc in a clutter colour (red, orange, coral, maroon, salmon).
    Disc,
    /// A flattened ellipse the shade of lips or a red sign.
    Ellipse,
    /// Fabric with pink or red dots.
    Dots,
    /// A red-and-light checkerboard.
    Checks,
    /// Rows of orange seats.
    Seats,
}

/// The distractor kinds, in the order they are drawn from.
pub const DISTRACTORS: [Distractor; 6] = [
    Distractor::Patch,
    Distractor::Disc,
    Distractor::Ellipse,
    Distractor::Dots,
    Distractor::Checks,
    Distractor::Seats,
];

/// Colours of things that are not the ball but that a colour model may take for it: red, orange,
/// coral, maroon, red-orange, skin. (A round, shaded disc of a pink or magenta shade is a ball of
/// another shade, not a distractor; those shades are used only for shapes no ball has.)
const CLUTTER: [[f32; 3]; 6] = [
    [200.0, 35.0, 40.0],
    [235.0, 120.0, 35.0],
    [250.0, 128.0, 100.0],
    [130.0, 20.0, 40.0],
    [225.0, 90.0, 70.0],
    [240.0, 160.0, 130.0],
];

/// Lip, sign and fabric shades nearer the ball's, for flattened ellipses, dots and checks.
const PINKISH: [[f32; 3]; 2] = [[185.0, 70.0, 90.0], [210.0, 60.0, 110.0]];

/// Pastes a distractor of size about `r` at `(cx, cy)` into an RGB frame. `patches` are the RGB
/// background patches drawn from for [`Distractor::Patch`]; without any, a patch is a disc.
pub fn paste(
    img: &mut Image,
    kind: Distractor,
    (cx, cy): (f32, f32),
    r: f32,
    patches: &[Image],
    rng: &mut SplitMix,
) {
    let kind = match kind {
        Distractor::Patch if patches.is_empty() => Distractor::Disc,
        k => k,
    };
    let pick = rng.below(CLUTTER.len() + PINKISH.len());
    let colour = match (kind, pick.checked_sub(CLUTTER.len())) {
        (Distractor::Ellipse | Distractor::Dots | Distractor::Checks, Some(k)) => PINKISH[k],
        _ => CLUTTER[pick % CLUTTER.len()],
    };
    let light = [245.0, 240.0, 235.0];
    let dark = colour.map(|v| v * 0.35);
    let patch = (!patches.is_empty()).then(|| &patches[rng.below(patches.len())]);
    let aspect = rng.range(1.8, 3.0);
    let cell = (r * rng.range(0.45, 0.9)).max(2.0);
    let phase = rng.range(0.0, 1.0);
    let (half_w, half_h) = match kind {
        Distractor::Patch | Distractor::Disc => (r, r),
        Distractor::Ellipse => (r * aspect.sqrt(), r / aspect.sqrt()),
        Distractor::Dots | Distractor::Checks | Distractor::Seats => (2.0 * r, 1.5 * r),
    };
    let (x0, x1) = reach(cx, half_w, img.width);
    let (y0, y1) = reach(cy, half_h, img.height);
    for y in y0..y1 {
        for x in x0..x1 {
            let (dx, dy) = (x as f32 - cx, y as f32 - cy);
            let (u, v) = (dx / half_w, dy / half_h);
            let ellipse = u * u + v * v;
            let rect = u.abs().max(v.abs());
            let px: Option<[f32; 3]> = match kind {
                Distractor::Patch => (ellipse <= 1.0).then(|| {
                    let p = patch.expect("patch kind drawn only with patches");
                    let (px, py) = (
                        ((x as f32 * 0.5) as usize) % p.width,
                        ((y as f32 * 0.5) as usize) % p.height,
                    );
                    p.rgb(px, py).map(|c| c as f32)
                }),
                Distractor::Disc => (ellipse <= 1.0).then(|| {
                    // Lit from the top left, like the ball, but not its colour.
                    let shade = 1.0 - 0.35 * (0.5 * (u + v) + 0.5).clamp(0.0, 1.0);
                    colour.map(|c| c * shade)
                }),
                Distractor::Ellipse => (ellipse <= 1.0).then(|| {
                    if v.abs() < 0.12 {
                        dark
                    } else {
                        colour.map(|c| c * (1.0 - 0.2 * u.abs()))
                    }
                }),
                Distractor::Dots => (rect <= 1.0).then(|| {
                    let (gx, gy) = (
                        (dx / cell + phase).rem_euclid(1.0),
                        (dy / cell).rem_euclid(1.0),
                    );
                    let d = (gx - 0.5).hypot(gy - 0.5);
                    if d < 0.3 {
                        colour
                    } else {
                        light.map(|c| c * 0.8)
                    }
                }),
                Distractor::Checks => (rect <= 1.0).then(|| {
                    let (i, j) = (
                        (dx / cell + phase).floor() as i32,
                        (dy / cell).floor() as i32,
                    );
                    if (i + j).rem_euclid(2) == 0 {
                        colour
                    } else {
                        light
                    }
                }),
                Distractor::Seats => (rect <= 1.0).then(|| {
                    let (gx, gy) = (
                        (dx / cell + phase).rem_euclid(1.0),
                        (dy / (0.7 * cell)).rem_euclid(1.0),
                    );
                    if gx < 0.8 && gy < 0.65 {
                        [235.0, 115.0, 30.0].map(|c| c * (0.85 + 0.15 * gy))
                    } else {
                        [60.0, 55.0, 50.0]
                    }
                }),
            };
            if let Some(p) = px {
                let noisy = p.map(|c| clamp8(c + 3.0 * rng.normal()));
                img.data[(y * img.width + x) * 3..][..3].copy_from_slice(&noisy);
            }
        }
    }
}

/// Pastes the ball of `src` (centre and radius `ball`), shrunk by `s` (area average, which blurs
/// it as distance does), into `dst` centred at `at`: the ball and a feathered rim of its own
/// surroundings (out to 1.3 r) over what was there. Returns the pasted ball's radius.
pub fn paste_ball(
    dst: &mut Image,
    src: &Image,
    ball: (f32, f32, f32),
    s: f32,
    at: (f32, f32),
) -> f32 {
    let (bx, by, br) = ball;
    let half = (1.4 * br).ceil() as usize + 1;
    let (x0, y0) = (
        (bx as isize - half as isize).max(0) as usize,
        (by as isize - half as isize).max(0) as usize,
    );
    let (x1, y1) = (
        ((bx as usize) + half).min(src.width),
        ((by as usize) + half).min(src.height),
    );
    if x1 <= x0 + 1 || y1 <= y0 + 1 {
        return 0.0;
    }
    let crop_data: Vec<u8> = (y0..y1)
        .flat_map(|y| (x0..x1).flat_map(move |x| src.rgb(x, y)))
        .collect();
    let crop =
        Image::from_raw(x1 - x0, y1 - y0, PixelFormat::Rgb24, crop_data).expect("sizes match");
    let small = scale(&crop, s);
    let (cx, cy) = ((bx - x0 as f32) * s, (by - y0 as f32) * s);
    let r = br * s;
    for y in 0..small.height {
        for x in 0..small.width {
            let d = (x as f32 + 0.5 - cx - 0.5 * s).hypot(y as f32 + 0.5 - cy - 0.5 * s);
            let alpha = ((1.3 * r - d) / (0.3 * r).max(0.5)).clamp(0.0, 1.0);
            let (tx, ty) = (at.0 + x as f32 - cx, at.1 + y as f32 - cy);
            if alpha <= 0.0 || tx < 0.0 || ty < 0.0 {
                continue;
            }
            let (tx, ty) = (tx.round() as usize, ty.round() as usize);
            if tx >= dst.width || ty >= dst.height {
                continue;
            }
            let (a, b) = (small.rgb(x, y), dst.rgb(tx, ty));
            let mix = [0, 1, 2].map(|k| clamp8(alpha * a[k] as f32 + (1.0 - alpha) * b[k] as f32));
            dst.data[(ty * dst.width + tx) * 3..][..3].copy_from_slice(&mix);
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: usize, h: usize, v: u8) -> Image {
        Image::from_raw(w, h, PixelFormat::Rgb24, vec![v; w * h * 3]).unwrap()
    }

    /// Without background patches (`train-verifier` given no `--patches`) a patch distractor is a
    /// disc, not a panic.
    #[test]
    fn a_patch_distractor_without_patches_is_a_disc() {
        let mut img = grey(64, 64, 128);
        paste(
            &mut img,
            Distractor::Patch,
            (32.0, 32.0),
            8.0,
            &[],
            &mut SplitMix::new(3),
        );
        let mut disc = grey(64, 64, 128);
        paste(
            &mut disc,
            Distractor::Disc,
            (32.0, 32.0),
            8.0,
            &[],
            &mut SplitMix::new(3),
        );
        assert_eq!(img.data, disc.data);
        assert_ne!(img.data, grey(64, 64, 128).data, "nothing pasted");
    }

    #[test]
    fn the_stream_is_fixed_by_its_seed() {
        let a: Vec<u64> = (0..4)
            .map({
                let mut s = SplitMix::new(7);
                move |_| s.next_u64()
            })
            .collect();
        let mut s = SplitMix::new(7);
        assert_eq!(a, (0..4).map(|_| s.next_u64()).collect::<Vec<_>>());
        assert_ne!(SplitMix::new(8).next_u64(), a[0]);
        let u = SplitMix::new(1).unit();
        assert!((0.0..1.0).contains(&u));
    }

    #[test]
    fn painting_out_leaves_no_colour_of_the_disc() {
        let mut img = grey(60, 60, 100);
        for y in 20..40 {
            for x in 20..40 {
                img.data[(y * 60 + x) * 3..][..3].copy_from_slice(&[250, 40, 160]);
            }
        }
        let out = paint_out(&img, 29.5, 29.5, 15.0);
        for y in 22..38 {
            for x in 22..38 {
                let p = out.rgb(x, y);
                assert!(p[0] < 160 && p[2] < 140, "{x},{y}: {p:?}");
            }
        }
    }

    #[test]
    fn scaling_halves_the_size_and_keeps_the_mean() {
        let img = grey(40, 30, 77);
        let s = scale(&img, 0.5);
        assert_eq!((s.width, s.height), (20, 15));
        assert!(s.data.iter().all(|&v| v == 77));
    }

    #[test]
    fn every_distractor_changes_pixels_inside_its_extent_only() {
        for kind in DISTRACTORS {
            let mut img = grey(120, 100, 128);
            let patches = [grey(5, 5, 20)];
            paste(
                &mut img,
                kind,
                (60.0, 50.0),
                10.0,
                &patches,
                &mut SplitMix::new(3),
            );
            let changed = |x: usize, y: usize| img.rgb(x, y) != [128, 128, 128];
            assert!(changed(60, 50) || changed(61, 51), "{kind:?}");
            assert!(!changed(5, 5) && !changed(115, 95), "{kind:?}");
        }
    }
}
