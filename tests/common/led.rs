//! Synthetic start-up recordings for the LED sync tests: real backgrounds (the bundled sample, or the
//! shared stills and recording), a Pixhawk-like LED at a known sub-frame time, sensor noise, and
//! optionally a person-like blob of real texture walking through.

use balltrack::sync::startup::{crop_rgb, Startup, StartupLed, StartupRng, Walker};
use balltrack::vision::image::{Image, PixelFormat};
use std::path::Path;

/// An image file as an RGB image, scaled to `width` px wide (keeping its aspect) when it is wider.
pub fn load_rgb(path: &Path, width: u32) -> Image {
    let mut im = image::open(path).expect("decode").to_rgb8();
    if im.width() > width {
        let h = (im.height() as f64 * width as f64 / im.width() as f64).round() as u32;
        im = image::imageops::resize(&im, width, h, image::imageops::FilterType::Triangle);
    }
    let (w, h) = (im.width() as usize, im.height() as usize);
    Image::from_raw(w, h, PixelFormat::Rgb24, im.into_raw()).expect("rgb")
}

/// The bundled sample's first `n` frames (a real recording: the ball moves).
pub fn sample_backgrounds(n: usize) -> Vec<Image> {
    (0..n)
        .map(|k| load_rgb(&super::sample().join(format!("frame_{k:04}.jpg")), 720))
        .collect()
}

/// The shared stills, each scaled to `width` px wide.
pub fn shared_stills(shared: &Path, width: u32) -> Vec<Image> {
    let mut names: Vec<_> = std::fs::read_dir(shared.join("stills"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    names.sort();
    names.iter().map(|p| load_rgb(p, width)).collect()
}

/// A start-up's settings drawn from `rng`: frame rate 15 or 30, exposure from 2 ms to the full
/// period, the LED at a random place (its core away from the border) coming on between frames 8
/// and 20, a saturating LED, noise 1.5-4 grey levels, drift up to +-15 %.
pub fn random_startup(rng: &mut StartupRng, background: &Image, seed: u64) -> Startup {
    let (width, height) = (background.width, background.height);
    let period_us = if rng.uniform() < 0.5 {
        33_333.0
    } else {
        66_667.0
    };
    let exposure_us = match (rng.uniform() * 4.0) as u32 {
        0 => period_us,
        1 => period_us * 0.5,
        2 => period_us * 0.25,
        _ => 2_000.0 + rng.uniform() * 6_000.0,
    };
    let on_us = period_us * (8.0 + rng.uniform() * 12.0);
    let margin = 24.0;
    // Where the Pixhawk is: somewhere not brighter than a grey case (not the open sky).
    let mut centre_px = [width as f64 / 2.0, height as f64 / 2.0];
    for _ in 0..200 {
        let c = [
            margin + rng.uniform() * (width as f64 - 2.0 * margin),
            margin + rng.uniform() * (height as f64 - 2.0 * margin),
        ];
        centre_px = c;
        if local_luma(background, c[0] as usize, c[1] as usize) < 140.0 {
            break;
        }
    }
    Startup {
        period_us,
        exposure_us,
        led: StartupLed {
            centre_px,
            radius_px: 2.0 + rng.uniform() * 2.0,
            peak_luma: 230.0 + rng.uniform() * 150.0,
            on_us,
        },
        walker: None,
        case_px: None,
        noise: 1.5 + rng.uniform() * 2.5,
        gain_drift: (rng.uniform() - 0.5) * 0.3,
        seed,
    }
}

/// A person-sized ellipse of `texture` (a crop of a real frame) walking across the frame from one
/// side, entering the frame before the LED comes on and stopping (standing) at a random frame or
/// walking on; it never covers the LED.
pub fn walker_for(
    rng: &mut StartupRng,
    s: &Startup,
    texture: Image,
    width: usize,
    height: usize,
) -> Walker {
    let size_px = [width as f64 * 0.12, height as f64 * 0.55];
    let led = s.led.centre_px;
    // The walker keeps to the half of the frame the LED is not in (vertically), so it never hides it.
    let y = if led[1] > height as f64 / 2.0 {
        0.25 * height as f64
    } else {
        0.75 * height as f64
    };
    let size_px = [
        size_px[0],
        size_px[1].min((led[1] - y).abs() * 2.0 - 30.0).max(40.0),
    ];
    let from_left = rng.uniform() < 0.5;
    let speed = 4.0 + rng.uniform() * 12.0;
    let x0 = if from_left {
        -size_px[0]
    } else {
        width as f64 + size_px[0]
    };
    Walker {
        texture,
        size_px,
        start_px: [x0, y],
        velocity_px: [if from_left { speed } else { -speed }, 0.0],
        stop_frame: 10 + (rng.uniform() * 30.0) as usize,
    }
}

/// A texture for a walker: a crop of `img` around its middle, clothes-sized.
pub fn texture_from(img: &Image) -> Image {
    crop_rgb(
        img,
        img.width / 3,
        img.height / 4,
        img.width / 4,
        img.height / 2,
    )
}

/// The frames of a start-up: frame k over `backgrounds[k % len]`.
pub fn startup_frames(s: &Startup, backgrounds: &[Image], n: usize) -> Vec<(i64, Image)> {
    (0..n)
        .map(|k| {
            (
                s.frame_time_us(k),
                s.render(&backgrounds[k % backgrounds.len()], k),
            )
        })
        .collect()
}

/// Mean luma of the 9x9 pixels around (x, y).
fn local_luma(img: &Image, x: usize, y: usize) -> f64 {
    let mut sum = 0.0;
    for yy in y.saturating_sub(4)..(y + 5).min(img.height) {
        for xx in x.saturating_sub(4)..(x + 5).min(img.width) {
            let p = img.rgb(xx, yy);
            sum += 0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64;
        }
    }
    sum / 81.0
}
