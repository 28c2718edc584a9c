//! Unit tests of the LED sync on small synthetic scenes.

use super::*;

/// Frames of a scene with a 6x6 LED that comes on at `on_us`; exposure = the frame period; the
/// scene brightness drifts (auto-exposure) and carries noise.
fn frames(on_us: f64, drift: f64, bright: f64, noise: f64) -> Vec<(i64, Image)> {
    let (w, h, period) = (64usize, 48usize, 33_333.0);
    let mut rng = 7u64;
    let mut rnd = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..40)
        .map(|k| {
            let t = k as f64 * period;
            let lit = ((t + period - on_us) / period).clamp(0.0, 1.0);
            let gain = 1.0 + drift * (k as f64 / 40.0);
            let mut data = vec![0u8; w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let base = bright + 30.0 * ((x + y) % 7) as f64 / 7.0;
                    // The LED adds up to 70 grey levels: bright, but below saturation even on a bright scene.
                    let led = if (40..46).contains(&x) && (10..16).contains(&y) {
                        70.0 * lit
                    } else {
                        0.0
                    };
                    let v = ((base + led) * gain + noise * rnd()).clamp(0.0, 255.0) as u8;
                    data[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[v, v, v]);
                }
            }
            (
                t as i64,
                Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap(),
            )
        })
        .collect()
}

fn sync(fr: &[(i64, Image)], roi: Rect) -> LedSync {
    find_led_on(
        &led_samples(fr, roi, &scene_luma(fr)),
        Exposure::new(33_333.0, None),
        343_670.0,
    )
    .expect("a step")
}

#[test]
fn the_on_time_is_found_to_within_5_ms_at_30_fps() {
    let roi = Rect {
        x: 40,
        y: 10,
        w: 6,
        h: 6,
    };
    for (on, drift, bright, noise) in [
        (351_000.0, 0.0, 60.0, 2.0),
        (366_666.0, 0.15, 60.0, 3.0),
        (372_500.0, -0.2, 150.0, 3.0),
        (400_010.0, 0.1, 110.0, 6.0),
    ] {
        let fr = frames(on, drift, bright, noise);
        let s = sync(&fr, roi);
        assert!((s.led_on_us - on).abs() <= 5_000.0, "on {on}: got {s:?}");
        assert!((s.pixhawk_zero_us - s.led_on_us - 343_670.0).abs() < 1e-6);
        assert!(
            s.sigma_us < 5_000.0 || (s.led_on_us - on).abs() <= s.sigma_us * 3.0,
            "{s:?}"
        );
    }
}

#[test]
fn the_led_is_found_without_a_roi_even_in_a_bright_drifting_scene() {
    let fr = frames(380_000.0, 0.15, 140.0, 3.0);
    let mut w = LedWatcher::new(None, 16, fr.len(), 33_333.0, None, 343_670.0);
    let out = fr.iter().find_map(|(t, img)| w.push(*t, img));
    let Some(LedOutcome::Found { roi, sync: s }) = out else {
        panic!("{out:?}")
    };
    assert_eq!(
        roi,
        Rect {
            x: 32,
            y: 0,
            w: 16,
            h: 16
        }
    );
    // The block's brightest pixels clip at 255: the estimate is bounded, not placed exactly.
    let err = (s.led_on_us - 380_000.0).abs();
    assert!(err <= 3.0 * s.sigma_us && s.sigma_us < 12_000.0, "{s:?}");
}

#[test]
fn a_saturated_led_says_its_estimate_is_coarse() {
    let t: Vec<f64> = (0..12).map(|k| k as f64 * 33_333.0).collect();
    let s: Vec<LedSample> = t
        .iter()
        .enumerate()
        .map(|(k, &t)| LedSample {
            t_us: t as i64,
            led: if k >= 6 { 255.0 } else { 40.0 },
            scene: 40.0,
            peak: if k >= 6 { 255.0 } else { 40.0 },
        })
        .collect();
    let r = find_led_on(&s, Exposure::new(33_333.0, None), 0.0).unwrap();
    assert_eq!(r.frame, 6);
    assert!(r.sigma_us >= 33_333.0 / 12f64.sqrt() - 1.0, "{r:?}");
}

#[test]
fn no_led_no_answer() {
    let fr = frames(1e12, 0.2, 100.0, 3.0);
    let s = led_samples(
        &fr,
        Rect {
            x: 40,
            y: 10,
            w: 6,
            h: 6,
        },
        &scene_luma(&fr),
    );
    assert_eq!(find_led_on(&s, Exposure::new(33_333.0, None), 0.0), None);
}

#[test]
fn the_watcher_finds_the_led_from_block_brightness_alone() {
    let (w, h) = (64usize, 48usize);
    let on_us = 12.0 * 33_333.0 + 10_000.0;
    let mut watch = LedWatcher::new(None, 8, 30, 33_333.0, None, 343_670.0);
    let mut out = None;
    for k in 0..30 {
        let t = k as f64 * 33_333.0;
        let lit = ((t + 33_333.0 - on_us) / 33_333.0).clamp(0.0, 1.0);
        let mut data = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let v = 80.0
                    + 20.0 * ((x * 7 + y * 3) % 5) as f64 / 5.0
                    + if (24..32).contains(&x) && (16..24).contains(&y) {
                        140.0 * lit
                    } else {
                        0.0
                    };
                data[(y * w + x) * 3..(y * w + x) * 3 + 3].fill(v as u8);
            }
        }
        let img = Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap();
        if let Some(r) = watch.push(t as i64, &img) {
            out = Some(r);
        }
    }
    let Some(LedOutcome::Found { roi, sync: s }) = out else {
        panic!("not found: {out:?}")
    };
    assert_eq!(
        roi,
        Rect {
            x: 24,
            y: 16,
            w: 8,
            h: 8
        }
    );
    assert!((s.led_on_us - on_us).abs() <= 5_000.0, "{s:?}");
}
