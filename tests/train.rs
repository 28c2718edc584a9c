//! Training the colour classifier: against scikit-learn, against the 2015 model, and mining.

mod common;

/// A colour model with the bundled confirming model beside it, as the candidate verifier was
/// trained with (its features include the confirming model's view): two colour models are
/// compared here under the verifier they would be used with.
fn paired(m: balltrack::vision::svm::SvmModel) -> Classifier {
    Classifier::new(m).with_confirm(Classifier::bundled_confirm())
}

use balltrack::training::mining::{self, LabelledFrame};
use balltrack::training::samples::{CircleLabelling, ColourSet};
use balltrack::training::{train, Agreement, TrainParams};
use balltrack::truth;
use balltrack::vision::detect::Classifier;
use balltrack::vision::svm::{default_model, SvmModel};
use std::path::{Path, PathBuf};

/// Every pixel of the images at a path, as RGB.
fn pixels(path: &Path) -> ColourSet {
    ColourSet::from_images(path).unwrap()
}

fn params_2015() -> TrainParams {
    TrainParams {
        c: 30.0,
        gamma: 4.0,
        balanced: false,
        folds: 0,
        ..TrainParams::default()
    }
}

/// Labelled frames of a source whose truth file names them.
fn labelled(dir: &Path, truth_file: &Path) -> Vec<LabelledFrame> {
    mining::labelled_frames(dir, &truth::load(truth_file).unwrap())
        .unwrap()
        .0
}

/// Trains from the truth circles of the frames, then mines on them for `rounds` rounds.
fn train_and_mine(frames: &[LabelledFrame], rounds: usize) -> (SvmModel, Vec<mining::Round>) {
    let labelling = CircleLabelling::default();
    let (mut ball, mut bg) = (ColourSet::new(), ColourSet::new());
    for f in frames {
        labelling.add_frame(&f.image, &f.truth, &mut ball, &mut bg);
    }
    let p = TrainParams {
        folds: 0,
        ..TrainParams::default()
    };
    let (model, _, log) = mining::mine(&ball, &bg, frames, &p, rounds, &labelling, |_| {}).unwrap();
    (model, log)
}

#[test]
fn train_reproduces_scikit_learn_on_the_same_pixels() {
    // tests/data/patches2015: the 2015 patches decoded once and stored losslessly, with the model
    // scikit-learn's SVC(C=30, gamma=4) fits to them (scripts/sklearn-reference.py).
    let dir = common::repo().join("tests/data/patches2015");
    let ball = pixels(&dir.join("ball"));
    let bg = pixels(&dir.join("background"));
    assert_eq!(ball.pixels() + bg.pixels(), 4497, "the 2015 training set");
    let (ours, report) = train(&ball, &bg, &params_2015()).unwrap();
    assert!(report.converged);
    assert_eq!(report.training_accuracy, 1.0);
    let sk = SvmModel::load(&dir.join("sklearn_model.json")).unwrap();
    // Decision values agree closely over a grid of colours, and labels on the sample's pixels.
    let mut worst: f64 = 0.0;
    let mut disagree = 0;
    for r in (0..256).step_by(8) {
        for g in (0..256).step_by(8) {
            for b in (0..256).step_by(8) {
                let c = [r as u8, g as u8, b as u8];
                let (a, s) = (ours.decision_u8(c), sk.decision_u8(c));
                worst = worst.max((a - s).abs());
                disagree += ((a > 0.0) != (s > 0.0)) as usize;
            }
        }
    }
    assert!(worst < 0.05, "largest decision difference {worst}");
    assert!(disagree <= 3, "{disagree} of 32768 grid colours differ");
    let mut ag = Agreement::default();
    ag.add(&ours, &sk, &pixels(&common::sample()));
    assert!(ag.rate() > 0.9999, "{ag:?}");
    assert!(ag.ball_iou() > 0.99, "{ag:?}");
}

#[test]
#[cfg_attr(
    all(shared_data_missing, not(target_arch = "arm")),
    ignore = "needs ../shared/data beside the checkout (not found when built)"
)]
#[cfg_attr(
    target_arch = "arm",
    ignore = "minutes of table compilation under qemu; runs natively"
)]
fn retrained_2015_model_agrees_with_the_2015_model_and_tracks_as_well() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let t = data.join("svm/train");
    let files = |names: &[&str]| -> ColourSet {
        let mut s = ColourSet::new();
        for n in names {
            s.merge(&pixels(&t.join(format!("{n}.jpg"))));
        }
        s
    };
    // The patches the 2015 train_svm.py used, with its parameters.
    let ball = files(&["ball_s_1", "ball_s_2", "ball_s_3", "ball_s_5", "ball_s_6"]);
    let bg = files(&["back_t_1", "back_t_2", "back_t_3", "back_t_4"]);
    let (ours, _) = train(&ball, &bg, &params_2015()).unwrap();
    // The same patches as decoded by libjpeg (OpenCV) and stored losslessly: isolates the decoder.
    let png = common::repo().join("tests/data/patches2015");
    let (ours_png, _) = train(
        &pixels(&png.join("ball")),
        &pixels(&png.join("background")),
        &params_2015(),
    )
    .unwrap();
    let old = default_model();

    let stills = data.join("stills");
    let rec = data.join("recordings/sunny_720x480");
    let mut ag = Agreement::default();
    ag.add(&ours, &old, &pixels(&stills));
    ag.add(&ours, &old, &pixels(&rec));
    assert!(ag.rate() >= 0.99, "pixel agreement {:.4}", ag.rate());

    for (dir, truth_file) in [
        (stills.clone(), stills.join("truth.json")),
        (rec.clone(), rec.join("truth.json")),
    ] {
        let frames = labelled(&dir, &truth_file);
        let a = mining::evaluate(&paired(ours.clone()), &frames);
        let b = mining::evaluate(&paired(old.clone()), &frames);
        let c = mining::evaluate(&paired(ours_png.clone()), &frames);
        let (da, db) = (a.detection_rate.unwrap(), b.detection_rate.unwrap());
        let (fa, fb) = (a.false_rate.unwrap(), b.false_rate.unwrap());
        eprintln!(
            "{}: retrained {da:.3}/{fa:.3}, from libjpeg pixels {:.3}/{:.3}, 2015 {db:.3}/{fb:.3}",
            dir.display(),
            c.detection_rate.unwrap(),
            c.false_rate.unwrap()
        );
        // zune-jpeg and libjpeg decode the tiny patches a level or two apart; that may move one
        // marginal frame (sunny_test_1, a ball held up to a face, both skin-coloured enough for the
        // model) between a find, a miss and a wrong find. On libjpeg's pixels the scores are the
        // 2015 model's exactly.
        let one_frame = 1.0 / frames.len() as f64 + 1e-3; // rates are rounded to 4 places
        let present = frames.iter().filter(|f| f.truth.present).count();
        assert!(
            (da - db).abs() <= 1.0 / present as f64 + 1e-3,
            "{}: detection {da} vs {db}",
            dir.display()
        );
        assert!(
            (fa - fb).abs() <= one_frame,
            "{}: false {fa} vs {fb}",
            dir.display()
        );
        // The verifier's p_ball of a marginal frame may sit at its operating point, so the
        // libjpeg-pixel model is held within one frame of the 2015 model too.
        assert!(
            (c.detection_rate.unwrap() - db).abs() <= 1.0 / present as f64 + 1e-3,
            "{}: {c:?} vs {b:?}",
            dir.display()
        );
        assert!(
            (c.false_rate.unwrap() - fb).abs() <= one_frame,
            "{}: {c:?} vs {b:?}",
            dir.display()
        );
    }
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "minutes of table compilation under qemu; runs natively"
)]
fn mining_on_annotated_frames_removes_false_positives_round_by_round() {
    // Train from the truth circles of the bundled sample and mine on it: every round must find fewer
    // false-positive pixels than the one before, and the result must track at least as well as the
    // 2015 model.
    let s = common::sample();
    let frames = labelled(&s, &s.join("truth.json"));
    assert!(frames.len() >= 5);
    let (model, rounds) = train_and_mine(&frames, 2);
    assert!(rounds.len() >= 2, "{rounds:?}");
    for w in rounds.windows(2) {
        assert!(
            w[1].false_positive_pixels < w[0].false_positive_pixels,
            "{rounds:?}"
        );
    }
    let old = mining::evaluate(&Classifier::new(default_model()), &frames);
    let new = mining::evaluate(&Classifier::new(model), &frames);
    assert!(
        new.detection_rate >= old.detection_rate,
        "{new:?} vs {old:?}"
    );
    assert!(new.false_rate <= old.false_rate, "{new:?} vs {old:?}");
}

#[test]
#[cfg_attr(
    all(shared_data_missing, not(target_arch = "arm")),
    ignore = "needs ../shared/data beside the checkout (not found when built)"
)]
#[cfg_attr(
    target_arch = "arm",
    ignore = "minutes of table compilation under qemu; runs natively"
)]
fn a_model_mined_on_the_recording_stays_within_a_frame_of_the_2015_model_on_the_unseen_stills() {
    // Held out: truth circles and mining on the sunny recording only, scored on the stills
    // (cloudy, indoor, tiny and blurred balls) against the 2015 model, trained on patches of them.
    let Some(data) = common::shared_data() else {
        return;
    };
    let rec = data.join("recordings/sunny_720x480");
    let frames = labelled(&rec, &rec.join("truth.json"));
    let (model, rounds) = train_and_mine(&frames, 2);
    let first = rounds.first().unwrap().false_positive_pixels;
    let last = rounds.last().unwrap().false_positive_pixels;
    assert!(last < first, "{rounds:?}");
    assert_eq!(rounds.last().unwrap().false_detections, 0, "{rounds:?}");
    let stills = data.join("stills");
    let held_out = labelled(&stills, &stills.join("truth.json"));
    let new = mining::evaluate(&paired(model), &held_out);
    let old = mining::evaluate(&paired(default_model()), &held_out);
    eprintln!("stills: trained {new:?}\n2015 {old:?}");
    let one_frame = 1.0 / held_out.len() as f64 + 1e-3;
    assert!(
        new.false_rate.unwrap() <= old.false_rate.unwrap() + one_frame,
        "{new:?} vs {old:?}"
    );
    // One frame of detection is one of the frames with the ball.
    let one_present = 1.0 / held_out.iter().filter(|f| f.truth.present).count() as f64 + 1e-3;
    assert!(
        new.detection_rate.unwrap() >= old.detection_rate.unwrap() - one_present,
        "{new:?} vs {old:?}"
    );
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn train_refuses_bad_input_with_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let patches = common::repo().join("tests/data/patches2015");
    let (ball, bg) = (patches.join("ball"), patches.join("background"));
    let out = d.path().join("m.json");
    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let junk = write(d.path(), "junk.jpg", b"not a jpeg at all");
    let sample = common::sample();
    let (ball_s, bg_s) = (common::s(&ball), common::s(&bg));
    let both = |extra: &[&'static str]| {
        let mut v = vec!["--ball", ball_s, "--background", bg_s];
        v.extend_from_slice(extra);
        v
    };
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--ball", common::s(&empty), "--background", bg_s],
            "no frames",
        ),
        (vec!["--ball", ball_s], "no background pixels"),
        (vec!["--background", bg_s], "no ball pixels"),
        (
            vec!["--ball", common::s(&junk), "--background", bg_s],
            "junk.jpg",
        ),
        (both(&["--c", "0"]), "--c"),
        (both(&["--gamma", "1e9"]), "--gamma"),
        (both(&["--gamma", "nan"]), "--gamma"),
        (vec!["--frames", common::s(&sample)], "--truth"),
        (vec![], "nothing to train on"),
    ];
    for (args, expect) in cases {
        let mut a = vec!["train"];
        a.extend(&args);
        a.extend(["--out", common::s(&out)]);
        let (code, _, err) = common::balltrack(&a);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(
            err.contains(expect),
            "{args:?}: expected {expect:?} in {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "{args:?} must not write a model");
    }
}

#[test]
fn train_writes_a_model_and_its_tables_that_track_runs_with() {
    let d = tempfile::tempdir().unwrap();
    let patches = common::repo().join("tests/data/patches2015");
    let out = d.path().join("m.json");
    let (code, stdout, err) = common::balltrack(&[
        "train",
        "--ball",
        common::s(&patches.join("ball")),
        "--background",
        common::s(&patches.join("background")),
        "--folds",
        "3",
        "--out",
        common::s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("3-fold cross-validation"), "{stdout}");
    let lut = d.path().join("m.lut");
    assert!(lut.is_file());
    let m = SvmModel::load(&out).unwrap();
    assert!(m.support_vectors.len() >= 5);
    let (code, stdout, err) = common::balltrack(&[
        "lut",
        "check",
        "--model",
        common::s(&out),
        "--lut",
        common::s(&lut),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("ok, 3 tables"), "{stdout}");
    // The table is refused with another model: by `lut check`, and by `track`.
    let (code, _, err) = common::balltrack(&["lut", "check", "--lut", common::s(&lut)]);
    assert_eq!(code, 1);
    assert!(err.contains("stale"), "{err}");
    let (code, _, err) = common::balltrack(&[
        "track",
        "--input",
        common::s(&common::sample()),
        "--lut",
        common::s(&lut),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("stale"), "{err}");
    // And used with its own: the same rows as compiling the tables at start-up.
    let sample = common::sample();
    let run = |with_lut: bool| {
        let mut a = vec![
            "track",
            "--input",
            common::s(&sample),
            "--model",
            common::s(&out),
        ];
        if with_lut {
            a.extend(["--lut", common::s(&lut)]);
        }
        let (code, stdout, err) = common::balltrack(&a);
        assert_eq!(code, 0, "{err}");
        stdout
    };
    assert_eq!(run(true), run(false));
    // A corrupt table file is refused.
    let mut bytes = std::fs::read(&lut).unwrap();
    bytes[100] ^= 0xff;
    let bad = write(d.path(), "bad.lut", &bytes);
    let (code, _, err) = common::balltrack(&[
        "lut",
        "check",
        "--model",
        common::s(&out),
        "--lut",
        common::s(&bad),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("checksum"), "{err}");
}

/// The bundled `firmware/models/patches2015-all.json` is what `balltrack train` makes from every 2015
/// patch (all ball patches against all background ones, skin, jacket, shirt, sky... included) with the
/// 2015 parameters and balanced classes; on the shared frames it trades the tiniest balls for no false
/// detection on the stills.
#[test]
#[cfg_attr(
    all(shared_data_missing, not(target_arch = "arm")),
    ignore = "needs ../shared/data beside the checkout (not found when built)"
)]
#[cfg_attr(
    target_arch = "arm",
    ignore = "minutes of training and table compilation under qemu; runs natively"
)]
fn the_bundled_all_patches_model_is_reproducible_and_makes_no_false_detection_on_the_stills() {
    let Some(data) = common::shared_data() else {
        return;
    };
    let t = data.join("svm/train");
    let (mut ball, mut bg) = (ColourSet::new(), ColourSet::new());
    for e in std::fs::read_dir(&t).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with("ball") {
            ball.merge(&pixels(&p));
        } else {
            bg.merge(&pixels(&p));
        }
    }
    let params = TrainParams {
        c: 30.0,
        gamma: 4.0,
        balanced: true,
        folds: 0,
        ..TrainParams::default()
    };
    let (model, _) = train(&ball, &bg, &params).unwrap();
    let bundled =
        SvmModel::load(&common::repo().join("firmware/models/patches2015-all.json")).unwrap();
    assert_eq!(
        model.fingerprint(),
        bundled.fingerprint(),
        "retrain it with scripts/train-figures.sh"
    );

    let stills = data.join("stills");
    let s = mining::evaluate(
        &Classifier::new(bundled.clone()),
        &labelled(&stills, &stills.join("truth.json")),
    );
    assert_eq!(s.false_rate, Some(0.0), "{s:?}");
    // 7 of 11 behind the bundled verifier, which since it learns from the corpus's clutter leans
    // less on pinkness (tests/accuracy.rs: 8 of 11 with the 2015 model).
    assert!(s.detection_rate.unwrap() >= 0.63, "{s:?}");
    let rec = data.join("recordings/sunny_720x480");
    let s = mining::evaluate(
        &Classifier::new(bundled),
        &labelled(&rec, &rec.join("truth.json")),
    );
    assert!(
        s.detection_rate.unwrap() >= 0.95 && s.false_rate.unwrap() <= 0.04,
        "{s:?}"
    );
}
