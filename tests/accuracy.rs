//! Accuracy against hand-checked ground truth, with the thresholds of the vision-core issue, and the
//! colour table's disagreement with the exact SVM.

mod common;

use balltrack::frames::{self, DecodeOptions};
use balltrack::tracking::{Tracker, TrackerConfig};
use balltrack::truth::{self, Detection, Score};
use balltrack::vision::detect::{Classifier, Detector, DetectorConfig, NoProbe};
use balltrack::vision::image::PixelFormat;
use balltrack::vision::lut::{ColourSpace, Disagreement, ExactCache};
use balltrack::vision::svm::default_model;
use std::path::Path;

fn run(dir: &Path, stills: bool, format: PixelFormat) -> Vec<Detection> {
    // Stills are searched whole, as `track --stills` searches them: a budget would search each
    // one a band at a time, the first band only. A recording is tracked as this build's onboard
    // program tracks it (the board's budget in the board build).
    let cfg = if stills {
        DetectorConfig::default()
    } else {
        common::build_detector()
    };
    run_with(dir, stills, format, cfg, None)
}

/// [`run`] with these detector settings, and with every frame first re-lit by `light` (red, green
/// and blue gains) when given.
fn run_with(
    dir: &Path,
    stills: bool,
    format: PixelFormat,
    cfg: DetectorConfig,
    light: Option<[f32; 3]>,
) -> Vec<Detection> {
    let det = Detector::new(cfg, Classifier::bundled());
    let mut tracker = Tracker::new(det, TrackerConfig::default());
    let decode = match light {
        Some(_) => PixelFormat::Rgb24,
        None => format,
    };
    let mut src = frames::open(
        dir,
        DecodeOptions {
            format: decode,
            ..Default::default()
        },
    )
    .unwrap();
    let mut out = Vec::new();
    while let Some(f) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
        let mut f = f.unwrap();
        if let Some(light) = light {
            for px in f.image.data.chunks_exact_mut(3) {
                for (v, g) in px.iter_mut().zip(light) {
                    *v = (*v as f32 * g).round().min(255.0) as u8;
                }
            }
            f.image = frames::convert_rgb(&f.image, format);
        }
        if stills {
            tracker.reset();
        }
        let res = tracker.process(&f.image, &mut NoProbe);
        let found = if stills {
            res.raw.map(|c| (c.x as f64, c.y as f64, c.r as f64))
        } else {
            res.filtered.map(|s| (s.x as f64, s.y as f64, s.r as f64))
        };
        out.push(Detection {
            frame: f.index,
            source: f.source.clone(),
            found,
        });
    }
    out
}

fn check(name: &str, s: &Score, min_det: f64, max_false: f64, max_p50: f64, max_p90: f64) {
    for l in &s.lines {
        eprintln!("{name}: {l}");
    }
    eprintln!("{name}: {s:?}");
    assert!(
        s.detection_rate.unwrap() >= min_det,
        "{name}: detection {:?} < {min_det}",
        s.detection_rate
    );
    assert!(
        s.false_rate.unwrap() <= max_false,
        "{name}: false {:?} > {max_false}",
        s.false_rate
    );
    assert!(
        s.err_p50.unwrap() <= max_p50,
        "{name}: centre error p50 {:?} > {max_p50}",
        s.err_p50
    );
    assert!(
        s.err_p90.unwrap() <= max_p90,
        "{name}: centre error p90 {:?} > {max_p90}",
        s.err_p90
    );
}

/// The vision-core issue's targets: detection >= 97 %, false <= 2 %, centre error p50 <= 1.5 px, p90 <= 4 px.
fn meets_the_issue_targets(name: &str, s: &Score) {
    check(name, s, 0.97, 0.02, 1.5, 4.0);
}

#[test]
fn bundled_sample_is_tracked_within_the_targets() {
    let dir = common::sample();
    let t = truth::load(&dir.join("truth.json")).unwrap();
    for stills in [true, false] {
        let s = truth::score(&t, &run(&dir, stills, PixelFormat::YCbCr24));
        meets_the_issue_targets(
            if stills {
                "sample stills"
            } else {
                "sample tracked"
            },
            &s,
        );
    }
}

#[cfg_attr(
    shared_data_missing,
    ignore = "needs ../shared/data beside the checkout (not found when built)"
)]
#[test]
fn shared_recording_meets_the_targets_with_and_without_the_filter() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let dir = data.join("recordings/sunny_720x480");
    let t = truth::load(&dir.join("truth.json")).unwrap();
    for (stills, format) in [
        (true, PixelFormat::YCbCr24),
        (false, PixelFormat::YCbCr24),
        (false, PixelFormat::Rgb24),
    ] {
        let s = truth::score(&t, &run(&dir, stills, format));
        meets_the_issue_targets(&format!("sunny stills={stills} {format:?}"), &s);
    }
}

/// Under warm light (red x1.08, green x0.95, blue x0.78: tungsten-like) and in a dim exposure (x0.55)
/// the 2015 model calls (most of) the ball background; with the tables corrected for the light read from the
/// frames' white patch the bundled sample is still tracked nearly throughout, and with the correction
/// off it is found in fewer frames.
#[test]
fn the_bundled_sample_in_warm_or_dim_light_is_tracked_with_light_correction() {
    let dir = common::sample();
    let t = truth::load(&dir.join("truth.json")).unwrap();
    let cfg = DetectorConfig::default();
    let off = DetectorConfig {
        light_correction: false,
        ..cfg.clone()
    };
    for (name, light) in [("warm", [1.08, 0.95, 0.78]), ("dim", [0.55; 3])] {
        let run = |cfg: &DetectorConfig| {
            let found = run_with(&dir, false, PixelFormat::YCbCr24, cfg.clone(), Some(light));
            truth::score(&t, &found)
        };
        let corrected = run(&cfg);
        check(
            &format!("{name} light, corrected"),
            &corrected,
            0.9,
            0.05,
            1.5,
            4.0,
        );
        // The verifier accepts a ball less pink than the old fixed checks did, so some of these
        // balls are found uncorrected too; the correction must still find more of them.
        let without = run(&off);
        assert!(
            without.detection_rate.unwrap() < corrected.detection_rate.unwrap(),
            "{name} light without correction: the ball is found in {:?} of the frames, as many as with it, so this light does not test the correction",
            without.detection_rate
        );
    }
}

/// Pins what the stills reach so it cannot silently get worse. Since the verifier learns from the
/// ball-free corpus too (docs/corpus.md), it leans less on the 2015 colour model's confirmation,
/// which pink clutter passes as well: three of the eleven balls (sunny_test_1, ball_s_10,
/// ball_s_17) fall under the bar, where the verifier trained on these frames alone found them all,
/// for a fraction of the false reports on scenes it never saw. Detection here is 8 of 11.
#[cfg_attr(
    shared_data_missing,
    ignore = "needs ../shared/data beside the checkout (not found when built)"
)]
#[test]
fn shared_stills_do_not_regress() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let dir = data.join("stills");
    let t = truth::load(&dir.join("truth.json")).unwrap();
    let s = truth::score(&t, &run(&dir, true, PixelFormat::YCbCr24));
    check("stills", &s, 0.72, 0.0, 1.0, 5.0);
}

/// The compiled tables disagree with the exact SVM on at most 0.5 % of the pixels of the shared frames
/// (each table on the pixels as its own colour space delivers them).
#[test]
fn colour_tables_agree_with_the_exact_svm() {
    let dirs: Vec<std::path::PathBuf> = match common::shared_data() {
        Some(d) => vec![d.join("stills"), d.join("recordings/sunny_720x480")],
        None => vec![common::sample()],
    };
    let model = default_model();
    let classifier = Classifier::new(model.clone());
    let mut cache = ExactCache::default();
    for space in [
        ColourSpace::Rgb,
        ColourSpace::YCbCrFull,
        ColourSpace::YCbCrVideo,
    ] {
        let mut d = Disagreement::default();
        for dir in &dirs {
            let mut src = frames::open(
                dir,
                DecodeOptions {
                    format: PixelFormat::Rgb24,
                    ..Default::default()
                },
            )
            .unwrap();
            let mut i = 0;
            while let Some(f) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
                i += 1;
                if dir.ends_with("sunny_720x480") && i % 10 != 1 {
                    continue;
                }
                let f = f.unwrap();
                let px: Vec<[u8; 3]> = f
                    .image
                    .data
                    .chunks_exact(3)
                    .map(|p| [p[0], p[1], p[2]])
                    .collect();
                d.add_rgb_pixels(&model, classifier.table(space), &px, &mut cache);
            }
        }
        eprintln!("{space:?}: {d:?} rate {:.4} %", 100.0 * d.rate());
        assert!(d.pixels > 1_000_000);
        assert!(
            d.rate() <= 0.005,
            "{space:?} disagrees on {:.3} % of pixels",
            100.0 * d.rate()
        );
    }
}
