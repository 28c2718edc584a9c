//! The seeded fine pass (`detector.seed_fine_pass`, src/vision/detect/seed.rs) loses nothing: on
//! real frames, their stress variants and far balls pasted in at 2.5-5 px, in RGB and in the
//! camera's YUYV, every ball the exhaustive full-resolution pass reports, the seeded one reports
//! too, at the same place.

mod common;

use balltrack::frames::{convert_rgb, jpeg};
use balltrack::training::variants::{paint_out, paste_ball, training_variants, SplitMix};
use balltrack::vision::detect::{Circle, Classifier, Detector, DetectorConfig, NoProbe};
use balltrack::vision::image::{Image, PixelFormat};
use std::path::Path;

/// The exhaustive and the seeded detector, searching down to `floor` px.
fn detectors(floor: f32) -> [Detector; 2] {
    [false, true].map(|seed_fine_pass| {
        let cfg = DetectorConfig {
            min_radius_px: floor,
            seed_fine_pass,
            ..DetectorConfig::default()
        };
        Detector::new(cfg, Classifier::bundled())
    })
}

/// What the two passes found over a set of frames.
#[derive(Default, Debug)]
struct Tally {
    frames: usize,
    /// Frames where the exhaustive pass reported a ball.
    reported: usize,
    /// ... and the seeded pass did not, or elsewhere: the frame's name and both answers.
    lost: Vec<String>,
}

impl Tally {
    fn compare(&mut self, name: &str, img: &Image, dets: &mut [Detector; 2]) {
        self.frames += 1;
        for format in [PixelFormat::Rgb24, PixelFormat::Yuyv] {
            let frame = convert_rgb(img, format);
            let [exhaustive, seeded] = dets.each_mut().map(|d| d.detect(&frame, &mut NoProbe));
            let Some(e) = exhaustive else { continue };
            self.reported += 1;
            let same = |s: &Circle| {
                (s.x - e.x).hypot(s.y - e.y) <= (0.25 * e.r).max(1.0)
                    && (s.r - e.r).abs() <= 0.25 * e.r
            };
            if !seeded.as_ref().is_some_and(same) {
                self.lost
                    .push(format!("{name} {format:?}: {e:?} / {seeded:?}"));
            }
        }
    }

    fn assert_nothing_lost(&self, min_reported: usize) {
        eprintln!(
            "{} frames, the exhaustive pass reported {} balls (RGB and YUYV), the seeded one lost {}",
            self.frames,
            self.reported,
            self.lost.len()
        );
        assert!(self.lost.is_empty(), "lost: {:#?}", self.lost);
        assert!(
            self.reported >= min_reported,
            "only {} reports to compare: the check would prove nothing",
            self.reported
        );
    }
}

fn load(path: &Path) -> Image {
    jpeg::decode(&std::fs::read(path).unwrap(), PixelFormat::Rgb24).unwrap()
}

fn frames_of(dir: &Path, every: usize) -> Vec<(String, Image)> {
    common::jpg_files(dir)
        .iter()
        .step_by(every)
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                load(p),
            )
        })
        .collect()
}

#[test]
fn far_balls_pasted_at_2_5_to_5_px_are_found_by_the_seeded_pass_wherever_the_exhaustive_finds_them()
{
    let mut dets = detectors(2.5);
    let mut tally = Tally::default();
    let mut rng = SplitMix::new(32);
    let mut hits = 0;
    for (name, img) in frames_of(&common::sample(), 10) {
        let Some(b) = detectors(3.5)[1].detect(&img, &mut NoProbe) else {
            continue;
        };
        let clear = paint_out(&img, b.x, b.y, 1.5 * b.r + 3.0);
        for r in [2.5f32, 3.0, 3.5, 4.0, 4.5, 5.0] {
            let mut far = clear.clone();
            let at = (
                rng.range(20.0, img.width as f32 - 20.0),
                rng.range(20.0, img.height as f32 - 20.0),
            );
            let got = paste_ball(&mut far, &img, (b.x, b.y, b.r), r / b.r, at);
            let before = tally.reported;
            tally.compare(&format!("{name} r {r} at {at:?}"), &far, &mut dets);
            // The exhaustive pass's reports on the pasted ball itself, so the check bites there.
            let on_ball = |c: &Circle| (c.x - at.0).hypot(c.y - at.1) <= got.max(2.0);
            if tally.reported > before {
                let e = dets[0].detect(&far, &mut NoProbe);
                hits += e.as_ref().is_some_and(on_ball) as usize;
            }
        }
    }
    tally.assert_nothing_lost(10);
    eprintln!("the exhaustive pass found {hits} of the pasted far balls");
    assert!(
        hits >= 5,
        "the exhaustive pass found only {hits} of the pasted far balls"
    );
}

#[cfg_attr(
    target_arch = "arm",
    ignore = "the same code on both targets and a minute under qemu-arm: the far balls above run there"
)]
#[test]
fn the_bundled_sample_and_its_stress_variants_lose_nothing_to_the_seeded_pass() {
    let mut dets = detectors(3.5);
    let mut tally = Tally::default();
    let mut rng = SplitMix::new(7);
    for (name, img) in frames_of(&common::sample(), 8) {
        for (variant, v) in training_variants() {
            let (frame, _) = v.apply(&img, &mut rng);
            tally.compare(&format!("{name} {variant}"), &frame, &mut dets);
        }
    }
    tally.assert_nothing_lost(60);
}

/// On the host only: under qemu its large stills take minutes, and the seeded pass is the same
/// code on both targets (the far balls above run there too).
#[cfg_attr(
    any(shared_data_missing, target_arch = "arm"),
    ignore = "needs ../shared/data beside the checkout (not found when built); host only"
)]
#[test]
fn the_shared_stills_and_their_stress_variants_lose_nothing_to_the_seeded_pass() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let mut dets = detectors(3.5);
    let mut tally = Tally::default();
    let mut rng = SplitMix::new(11);
    for (name, img) in frames_of(&data.join("stills"), 1) {
        for (variant, v) in training_variants() {
            let (frame, _) = v.apply(&img, &mut rng);
            tally.compare(&format!("{name} {variant}"), &frame, &mut dets);
        }
    }
    tally.assert_nothing_lost(60);
}
