//! Hard negative mining: run the tracker with the current model over annotated frames, take the
//! pixels it calls ball where the truth says there is no ball, add them to the background and
//! retrain; repeat, reporting the false detections of every round.

use super::samples::{CircleLabelling, ColourSet, SamplesError};
use super::{train, TrainError, TrainParams, TrainReport};
use crate::frames::Frame;
use crate::tracking::{Tracker, TrackerConfig};
use crate::truth::{self, Detection, Score, TruthEntry};
use crate::vision::detect::{Classifier, Detector, DetectorConfig, NoProbe};
use crate::vision::image::Image;
use crate::vision::svm::SvmModel;
use serde::Serialize;

/// A decoded frame with its truth entry.
#[derive(Debug, Clone)]
pub struct LabelledFrame {
    /// Frame index in its source.
    pub index: u64,
    /// Its name (file name), matched against the truth.
    pub source: String,
    /// The pixels.
    pub image: Image,
    /// Its truth.
    pub truth: TruthEntry,
}

/// The frames of a source that have a truth entry (by file name, or by frame index for entries
/// that name no file), decoded as the tracker decodes them, and how many frames had none.
///
/// # Errors
/// [`SamplesError`]: the source's error, or the first frame that cannot be read, named.
pub fn labelled_frames(
    path: &std::path::Path,
    truth: &[TruthEntry],
) -> Result<(Vec<LabelledFrame>, usize), SamplesError> {
    let mut src = crate::frames::open(path, crate::frames::DecodeOptions::default())?;
    let mut out = Vec::new();
    let mut unlabelled = 0usize;
    while let Some(f) = src.next_frame(&crate::frames::DecodeRequest::WHOLE) {
        let f = f?;
        let t = truth
            .iter()
            .find(|t| t.file.as_deref() == Some(f.source.as_str()))
            .or_else(|| {
                truth
                    .iter()
                    .find(|t| t.file.is_none() && t.frame == Some(f.index))
            });
        match t {
            Some(t) => out.push(LabelledFrame {
                index: f.index,
                source: f.source,
                image: f.image,
                truth: t.clone(),
            }),
            None => unlabelled += 1,
        }
    }
    Ok((out, unlabelled))
}

/// Runs the tracker on every frame as a still (no state carried between frames) and scores it.
pub fn evaluate(classifier: &Classifier, frames: &[LabelledFrame]) -> Score {
    let det = Detector::new(DetectorConfig::default(), classifier.clone());
    let mut tracker = Tracker::new(det, TrackerConfig::default());
    let mut dets = Vec::with_capacity(frames.len());
    for f in frames {
        tracker.reset();
        let frame = Frame {
            index: f.index,
            source: f.source.clone(),
            t_us: 0,
            image: f.image.clone(),
            valid: None,
            scaled: None,
        };
        let r = tracker.step(&frame, None, &mut NoProbe);
        dets.push(Detection {
            frame: f.index,
            source: f.source.clone(),
            found: r.raw.map(|c| (c.x as f64, c.y as f64, c.r as f64)),
        });
    }
    let truth: Vec<TruthEntry> = frames.iter().map(|f| f.truth.clone()).collect();
    truth::score(&truth, &dets)
}

/// The pixels the model's compiled table calls ball in the labelled background of the frames (the
/// table, not the exact SVM: that is what the tracker runs).
pub fn false_positive_pixels(
    classifier: &Classifier,
    frames: &[LabelledFrame],
    labelling: &CircleLabelling,
) -> ColourSet {
    let mut out = ColourSet::new();
    for f in frames {
        let img = &f.image;
        let table = classifier.table(img.format.colour_space());
        let circle = match (f.truth.present, f.truth.x, f.truth.y, f.truth.r) {
            (true, Some(x), Some(y), Some(r)) => Some((x, y, r)),
            _ => None,
        };
        for py in 0..img.height {
            for px in 0..img.width {
                let c = img.channels(px, py);
                if !table.is_ball(c[0], c[1], c[2]) {
                    continue;
                }
                let background = match circle {
                    None => true,
                    Some((x, y, r)) => {
                        labelling.class_at(px as f64, py as f64, x, y, r) == Some(false)
                    }
                };
                if background {
                    out.add(img.rgb(px, py));
                }
            }
        }
    }
    out
}

/// Scores a model on the frames as one round of mining, with the false-positive pixels it leaves.
pub fn score_round(
    round: usize,
    model: &SvmModel,
    frames: &[LabelledFrame],
    labelling: &CircleLabelling,
) -> (Round, ColourSet) {
    let classifier = Classifier::new(model.clone());
    let score = evaluate(&classifier, frames);
    let fp = false_positive_pixels(&classifier, frames, labelling);
    let r = Round {
        round,
        frames: score.frames,
        present: score.present,
        true_detections: score.true_detections,
        false_detections: score.false_detections,
        false_positive_pixels: fp.pixels(),
        support_vectors: model.support_vectors.len(),
        err_p50: score.err_p50,
    };
    (r, fp)
}

/// One round of mining.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Round {
    /// 0 is the model before mining.
    pub round: usize,
    /// Frames scored.
    pub frames: usize,
    /// Frames with the ball present.
    pub present: usize,
    /// Correct detections.
    pub true_detections: usize,
    /// False detections.
    pub false_detections: usize,
    /// False-positive background pixels found with this round's model (mined for the next round).
    pub false_positive_pixels: u64,
    /// Support vectors of this round's model.
    pub support_vectors: usize,
    /// Median centre error of the correct detections, px.
    pub err_p50: Option<f64>,
}

/// Trains, then mines for up to `rounds` rounds; returns the final model, its training report and a
/// line per round (round 0 = before mining). Stops early when a round finds no false-positive pixel.
/// `progress` is called after every round.
///
/// # Errors
/// Whatever [`train`] refuses.
pub fn mine(
    ball: &ColourSet,
    background: &ColourSet,
    frames: &[LabelledFrame],
    params: &TrainParams,
    rounds: usize,
    labelling: &CircleLabelling,
    mut progress: impl FnMut(&Round),
) -> Result<(SvmModel, TrainReport, Vec<Round>), TrainError> {
    let mut bg = background.clone();
    // Cross-validate only the final model.
    let round_params = TrainParams {
        folds: 0,
        ..params.clone()
    };
    let (mut model, mut report) = train(ball, &bg, &round_params)?;
    let mut log = Vec::new();
    for round in 0..=rounds {
        let (r, fp) = score_round(round, &model, frames, labelling);
        progress(&r);
        log.push(r);
        if round == rounds || fp.is_empty() {
            break;
        }
        bg.merge(&fp);
        (model, report) = train(ball, &bg, &round_params)?;
    }
    if params.folds >= 2 {
        report.cross_validation = Some(super::cross_validation(ball, &bg, params));
    }
    Ok((model, report, log))
}
