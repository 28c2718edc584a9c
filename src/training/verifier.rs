//! Training the candidate verifier ([`crate::vision::verifier`]) from labelled frames.
//!
//! 1. [`build_dataset`]: every labelled frame is re-made ([`super::variants`]: light, size, blur,
//!    noise, compression), once with its ball painted out, and as composites with distractors pasted
//!    in. The detector runs on each (a whole-frame search, and a window search where the ball is or
//!    was, as TRACK would look); every candidate it refines becomes a sample: its features, and
//!    whether it matches the truth (centre within max(3 px, r / 2), as [`crate::truth::score`] counts).
//! 2. [`cross_validate`]: grouped k-fold; all the variants and composites of one source frame are in
//!    the same fold, so each frame is judged by a model that never saw it.
//! 3. [`fit_logistic`]: L2-regularised logistic regression on standardised features, by Newton's
//!    method, classes weighed equally.
//! 4. The operating point is read off the out-of-fold predictions ([`choose_thresholds`]).

use super::variants::{self, Distractor, SplitMix, DISTRACTORS};
use crate::frames::convert_rgb;
use crate::vision::detect::{Detector, NoProbe};
use crate::vision::image::{Image, PixelFormat};
use crate::vision::verifier::{Bar, Features, Verifier, FEATURE_NAMES, LOG_R, N_FEATURES};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// A labelled frame: RGB pixels and the ball (x, y, r) when present.
pub struct LabelledFrame {
    /// A name for the frame (its set and file); the unit of cross-validation.
    pub group: String,
    /// The pixels, RGB.
    pub rgb: Image,
    /// The ball, full-frame pixels, when present.
    pub ball: Option<(f32, f32, f32)>,
}

/// How an instance was searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Search {
    /// The whole frame, as ACQUIRE and `--stills` search it.
    Whole,
    /// A window where the ball is or was, as TRACK searches it.
    Window,
}

/// One searched image.
#[derive(Debug, Clone, Serialize)]
pub struct Instance {
    /// Index into [`Dataset::groups`].
    pub group: usize,
    /// The variant's name (`original`, `dark x0.55`, ..., `ball removed`, `composite`, ...).
    pub variant: String,
    /// Whether the ball is in the image.
    pub present: bool,
    /// The ball's radius in the image, full-frame pixels, when it is there (for analysis).
    #[serde(skip)]
    pub truth_r: Option<f32>,
    /// How it was searched.
    pub search: Search,
    /// What was pasted into it (a composite's distractors: kind and circle x, y, r), for analysis.
    #[serde(skip)]
    pub pasted: Vec<(Distractor, (f32, f32, f32))>,
}

/// One candidate: its features and whether it is the ball.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Index into [`Dataset::instances`].
    pub instance: usize,
    /// Its features.
    pub features: Features,
    /// True when it matches the truth.
    pub label: bool,
    /// Its centre, full-frame pixels of the searched image.
    pub x: f32,
    /// Its centre row.
    pub y: f32,
}

/// Everything the verifier is trained and scored on.
#[derive(Debug, Default)]
pub struct Dataset {
    /// The source frames' names.
    pub groups: Vec<String>,
    /// The searched images.
    pub instances: Vec<Instance>,
    /// The candidates.
    pub samples: Vec<Sample>,
}

/// Composites made of each frame: this many with the ball left in, as many with it painted out.
const COMPOSITES_EACH: usize = 2;
/// Small-ball composites made of each frame with a ball.
const SMALL_BALLS_EACH: usize = 3;
/// Small-ball composites re-made under other light, blur, noise or compression, of each frame.
const SMALL_BALLS_REMADE: usize = 3;
/// Distractors pasted into each composite.
const DISTRACTORS_EACH: usize = 3;

impl Dataset {
    fn add(
        &mut self,
        det: &mut Detector,
        group: usize,
        variant: &str,
        rgb: &Image,
        ball: Option<(f32, f32, f32)>,
        window_at: Option<(f32, f32, f32)>,
    ) {
        let img = convert_rgb(rgb, PixelFormat::YCbCr24);
        let whole = det.acquire_searches(img.width, img.height);
        self.collect(det, &img, &whole, group, variant, ball, Search::Whole);
        if let Some((x, y, r)) = window_at {
            let s = det.track_search(img.width, img.height, x, y, r, 0.5 * r);
            if let Some(s) = s {
                self.collect(det, &img, &[s], group, variant, ball, Search::Window);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn collect(
        &mut self,
        det: &mut Detector,
        img: &Image,
        searches: &[crate::vision::detect::Search],
        group: usize,
        variant: &str,
        ball: Option<(f32, f32, f32)>,
        search: Search,
    ) {
        let instance = self.instances.len();
        self.instances.push(Instance {
            group,
            variant: variant.to_string(),
            present: ball.is_some(),
            truth_r: ball.map(|b| b.2),
            search,
            pasted: Vec::new(),
        });
        for s in det.candidates(img, searches, &mut NoProbe) {
            let c = s.circle;
            let label = ball.is_some_and(|(x, y, r)| {
                ((c.x - x).hypot(c.y - y) as f64) <= (3.0f64).max(r as f64 / 2.0)
            });
            self.samples.push(Sample {
                instance,
                features: s.features,
                label,
                x: c.x,
                y: c.y,
            });
        }
    }
}

/// Builds the dataset from labelled frames and background patches (RGB), deterministically.
pub fn build_dataset(
    frames: &[LabelledFrame],
    patches: &[Image],
    det: &mut Detector,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Dataset {
    let mut ds = Dataset::default();
    for (g, f) in frames.iter().enumerate() {
        ds.groups.push(f.group.clone());
        let mut rng = SplitMix::new(seed ^ (g as u64).wrapping_mul(0x9e37_79b9));
        for (name, v) in variants::training_variants() {
            let (img, s) = v.apply(&f.rgb, &mut rng);
            let ball = f.ball.map(|(x, y, r)| (x * s, y * s, r * s));
            ds.add(det, g, name, &img, ball, ball);
        }
        let removed = match f.ball {
            Some((x, y, r)) => {
                let img = variants::paint_out(&f.rgb, x, y, 1.5 * r + 3.0);
                ds.add(det, g, "ball removed", &img, None, f.ball);
                img
            }
            None => f.rgb.clone(),
        };
        if let Some(ball) = f.ball {
            small_balls(&mut ds, det, g, &f.rgb, &removed, ball, &mut rng);
            // A stream of their own, so the other images stay as they were without them.
            let mut own = SplitMix::new(seed ^ (g as u64).wrapping_mul(0x9e37_79b9) ^ 0x5ba1_1000);
            small_balls_remade(&mut ds, det, g, &f.rgb, &removed, ball, &mut own);
        }
        for k in 0..2 * COMPOSITES_EACH {
            let (base, ball) = if k < COMPOSITES_EACH {
                (&f.rgb, f.ball)
            } else {
                (&removed, None)
            };
            let mut img = base.clone();
            let mut placed = Vec::new();
            let mut kinds = Vec::new();
            for _ in 0..DISTRACTORS_EACH {
                if let Some(at) = place(&img, f.ball, &placed, &mut rng) {
                    let kind = DISTRACTORS[rng.below(DISTRACTORS.len())];
                    variants::paste(&mut img, kind, (at.0, at.1), at.2, patches, &mut rng);
                    placed.push(at);
                    kinds.push((kind, at));
                }
            }
            let name = if ball.is_some() {
                "composite"
            } else {
                "composite, ball removed"
            };
            let first = ds.instances.len();
            ds.add(det, g, name, &img, ball, placed.first().copied().or(f.ball));
            for inst in &mut ds.instances[first..] {
                inst.pasted = kinds.clone();
            }
        }
        progress(g + 1);
    }
    ds
}

/// The frames as they are, each searched whole and no more: the candidates of a labelled set, to
/// look at (`train-verifier --as-shot --dump`), not to train on.
pub fn build_as_shot(frames: &[LabelledFrame], det: &mut Detector) -> Dataset {
    let mut ds = Dataset::default();
    for (g, f) in frames.iter().enumerate() {
        ds.groups.push(f.group.clone());
        ds.add(det, g, "original", &f.rgb, f.ball, None);
    }
    ds
}

/// Adds real footage in quantity, searched as it is (whole, and in a window where the ball is, as
/// TRACK would look), with no re-makes: the corpus's composites (variant `corpus, ball`) and its
/// ball-free frames (`corpus, no ball`). Frames of one group name (a photo's composites, a
/// video's frames) share a group, so cross-validation holds a source out whole.
pub fn add_as_shot(
    ds: &mut Dataset,
    frames: &[LabelledFrame],
    det: &mut Detector,
    mut progress: impl FnMut(usize),
) {
    let mut index: std::collections::HashMap<String, usize> = ds
        .groups
        .iter()
        .enumerate()
        .map(|(i, g)| (g.clone(), i))
        .collect();
    for (k, f) in frames.iter().enumerate() {
        let g = *index.entry(f.group.clone()).or_insert_with(|| {
            ds.groups.push(f.group.clone());
            ds.groups.len() - 1
        });
        let variant = if f.ball.is_some() {
            "corpus, ball"
        } else {
            "corpus, no ball"
        };
        ds.add(det, g, variant, &f.rgb, f.ball, f.ball);
        progress(k + 1);
    }
}

/// Small-ball composites: the frame's own ball shrunk to 3.5 .. 12 px of radius (as from
/// altitude) and pasted elsewhere into the frame with the ball painted out.
fn small_balls(
    ds: &mut Dataset,
    det: &mut Detector,
    g: usize,
    rgb: &Image,
    removed: &Image,
    ball: (f32, f32, f32),
    rng: &mut SplitMix,
) {
    for _ in 0..SMALL_BALLS_EACH {
        let target = (3.5f32.ln() + rng.unit() * (12.0f32.ln() - 3.5f32.ln())).exp();
        let at = place(removed, None, &[], rng);
        if ball.2 < target * 1.25 {
            continue;
        }
        let Some((x, y, _)) = at else { continue };
        let mut img = removed.clone();
        let r = variants::paste_ball(&mut img, rgb, ball, target / ball.2, (x, y));
        let b = Some((x, y, r));
        ds.add(det, g, "small ball", &img, b, b);
    }
}

/// Small-ball composites as [`small_balls`] makes them, then re-made under one of the light, blur,
/// noise or compression variants (drawn at random; not the size ones): a far ball is small and
/// seen through haze, a warm light or noise as often as a near one.
fn small_balls_remade(
    ds: &mut Dataset,
    det: &mut Detector,
    g: usize,
    rgb: &Image,
    removed: &Image,
    ball: (f32, f32, f32),
    rng: &mut SplitMix,
) {
    let remakes: Vec<variants::Variant> = variants::training_variants()
        .into_iter()
        .map(|(_, v)| v)
        .filter(|v| !matches!(v, variants::Variant::Original | variants::Variant::Scale(_)))
        .collect();
    for _ in 0..SMALL_BALLS_REMADE {
        let target = (3.5f32.ln() + rng.unit() * (12.0f32.ln() - 3.5f32.ln())).exp();
        let at = place(removed, None, &[], rng);
        let v = remakes[rng.below(remakes.len())];
        if ball.2 < target * 1.25 {
            continue;
        }
        let Some((x, y, _)) = at else { continue };
        let mut img = removed.clone();
        let r = variants::paste_ball(&mut img, rgb, ball, target / ball.2, (x, y));
        let (img, _) = v.apply(&img, rng);
        let b = Some((x, y, r));
        ds.add(det, g, "small ball, re-made", &img, b, b);
    }
}

/// A place and size for a distractor: away from the ball and from the others, inside the frame.
fn place(
    img: &Image,
    ball: Option<(f32, f32, f32)>,
    placed: &[(f32, f32, f32)],
    rng: &mut SplitMix,
) -> Option<(f32, f32, f32)> {
    let short = img.width.min(img.height) as f32;
    let (lo, hi) = (4.0f32, (0.12 * short).clamp(6.0, 60.0));
    for _ in 0..20 {
        let r = (lo.ln() + rng.unit() * (hi.ln() - lo.ln())).exp();
        let m = 2.2 * r;
        if img.width as f32 <= 2.0 * m || img.height as f32 <= 2.0 * m {
            continue;
        }
        let (x, y) = (
            rng.range(m, img.width as f32 - m),
            rng.range(m, img.height as f32 - m),
        );
        let clear = ball
            .iter()
            .chain(placed)
            .all(|&(bx, by, br)| (x - bx).hypot(y - by) > 2.0 * br + 2.5 * r);
        if clear {
            return Some((x, y, r));
        }
    }
    None
}

/// Standardisation of the features: means and scales (standard deviations with a floor).
fn standardise(samples: &[&Sample]) -> (Vec<f64>, Vec<f64>) {
    let n = samples.len().max(1) as f64;
    let mut mean = vec![0.0; N_FEATURES];
    let mut sq = vec![0.0; N_FEATURES];
    for s in samples {
        for (k, &v) in s.features.values.iter().enumerate() {
            let v = if v.is_finite() { v as f64 } else { 0.0 };
            mean[k] += v / n;
            sq[k] += v * v / n;
        }
    }
    let scale = mean
        .iter()
        .zip(&sq)
        .map(|(m, q)| (q - m * m).max(0.0).sqrt().max(1e-3))
        .collect();
    (mean, scale)
}

/// Fits an L2-regularised logistic regression (penalty `lambda` per unit of total sample weight,
/// on the standardised weights, not the bias), classes weighed equally, every sample alike.
pub fn fit_logistic(samples: &[&Sample], lambda: f64) -> Verifier {
    fit_logistic_weighted(samples, &vec![1.0; samples.len()], lambda)
}

/// [`fit_logistic`] with a weight for each sample: within its class, a sample counts in proportion
/// to its weight (each class's total is still one half).
pub fn fit_logistic_weighted(samples: &[&Sample], weights: &[f64], lambda: f64) -> Verifier {
    assert_eq!(samples.len(), weights.len(), "one weight per sample");
    let (mean, scale) = standardise(samples);
    let d = N_FEATURES + 1;
    let n = samples.len();
    let x = DMatrix::from_fn(n, d, |i, k| {
        if k == N_FEATURES {
            return 1.0;
        }
        let v = samples[i].features.values[k];
        let v = if v.is_finite() { v as f64 } else { mean[k] };
        (v - mean[k]) / scale[k]
    });
    let (pos, neg) = class_totals(samples.iter().copied(), weights);
    let wt: Vec<f64> = samples
        .iter()
        .zip(weights)
        .map(|(s, w)| {
            if s.label {
                0.5 * w / pos
            } else {
                0.5 * w / neg
            }
        })
        .collect();
    let mut beta = DVector::<f64>::zeros(d);
    for _ in 0..50 {
        let z = &x * &beta;
        let mut g = DVector::<f64>::zeros(d);
        let mut h = DMatrix::<f64>::zeros(d, d);
        for i in 0..n {
            let p = 1.0 / (1.0 + (-z[i].clamp(-40.0, 40.0)).exp());
            let y = samples[i].label as u8 as f64;
            let row = x.row(i);
            g += row.transpose() * (wt[i] * (p - y));
            h += row.transpose() * row * (wt[i] * p * (1.0 - p));
        }
        for k in 0..N_FEATURES {
            g[k] += lambda * beta[k];
            h[(k, k)] += lambda;
        }
        h[(N_FEATURES, N_FEATURES)] += 1e-9;
        let Some(step) = h.cholesky().map(|c| c.solve(&g)) else {
            break;
        };
        beta -= &step;
        if step.amax() < 1e-10 {
            break;
        }
    }
    Verifier {
        kind: "logistic".into(),
        features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        mean,
        scale,
        weights: beta.iter().take(N_FEATURES).copied().collect(),
        bias: beta[N_FEATURES],
        threshold: 0.5,
        weak_threshold: 0.5,
        tiny_radius_px: 0.0,
        tiny_threshold: 0.0,
        trained: serde_json::Value::Null,
    }
}

/// The fold of each group: the groups in name order, dealt round-robin after a seeded shuffle.
pub fn folds_of(groups: &[String], k: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..groups.len()).collect();
    order.sort_by(|&a, &b| groups[a].cmp(&groups[b]));
    let mut rng = SplitMix::new(seed);
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let mut fold = vec![0; groups.len()];
    for (i, &g) in order.iter().enumerate() {
        fold[g] = i % k.max(1);
    }
    fold
}

/// The total weight of each class, (ball, not the ball); a class without weight counts as 1.
pub fn class_totals<'a>(samples: impl Iterator<Item = &'a Sample>, weights: &[f64]) -> (f64, f64) {
    let (mut pos, mut neg) = (0.0, 0.0);
    for (s, w) in samples.zip(weights) {
        if s.label {
            pos += w;
        } else {
            neg += w;
        }
    }
    let floor = |t: f64| if t > 0.0 { t } else { 1.0 };
    (floor(pos), floor(neg))
}

/// How the samples of one class are weighed against each other in the fit (each class weighs one
/// half whatever is chosen here). The default weighs every sample alike.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Weighting {
    /// A source frame's (a group's) samples of one class count as this many at most, shared out
    /// equally among them: one long corpus video, searched frame by frame, then weighs no more
    /// than a few of its frames would.
    pub group_cap: Option<f64>,
    /// The fraction of each class's weight given to the shared labelled frames' samples (their
    /// re-makes and composites with them), the rest to the corpus's; otherwise their numbers decide.
    pub shared_share: Option<f64>,
}

impl Weighting {
    /// True when every sample is weighed alike.
    pub fn is_default(&self) -> bool {
        *self == Weighting::default()
    }
}

/// True for an image of the corpus (searched as shot, [`add_as_shot`]).
pub fn is_corpus(inst: &Instance) -> bool {
    inst.variant.starts_with("corpus")
}

/// Each sample's weight under `w` (all 1 by default), deterministically.
pub fn sample_weights(ds: &Dataset, w: Weighting) -> Vec<f64> {
    let mut out = vec![1.0; ds.samples.len()];
    let class = |s: &Sample| s.label as usize;
    if let Some(cap) = w.group_cap {
        let mut count = vec![[0usize; 2]; ds.groups.len()];
        for s in &ds.samples {
            count[ds.instances[s.instance].group][class(s)] += 1;
        }
        for (s, o) in ds.samples.iter().zip(&mut out) {
            let n = count[ds.instances[s.instance].group][class(s)] as f64;
            *o *= (cap / n).min(1.0);
        }
    }
    if let Some(share) = w.shared_share {
        // Per class: the corpus's total and the shared frames' total, then each side scaled to its share.
        let mut total = [[0.0f64; 2]; 2];
        for (s, o) in ds.samples.iter().zip(&out) {
            total[is_corpus(&ds.instances[s.instance]) as usize][class(s)] += o;
        }
        for (s, o) in ds.samples.iter().zip(&mut out) {
            let corpus = is_corpus(&ds.instances[s.instance]) as usize;
            let t = total[corpus][class(s)];
            let other = total[1 - corpus][class(s)];
            if other > 0.0 {
                let part = if corpus == 1 { 1.0 - share } else { share };
                *o *= part / t;
            }
        }
    }
    out
}

/// Out-of-fold `p_ball` of every sample: each predicted by a model fitted without its group's fold,
/// the samples weighed by `weights` (one per sample of `ds`).
pub fn cross_validate(ds: &Dataset, weights: &[f64], k: usize, seed: u64, lambda: f64) -> Vec<f32> {
    let fold = folds_of(&ds.groups, k, seed);
    let fold_of = |s: &Sample| fold[ds.instances[s.instance].group];
    let mut out = vec![0.0f32; ds.samples.len()];
    for f in 0..k {
        let (train, w): (Vec<&Sample>, Vec<f64>) = ds
            .samples
            .iter()
            .zip(weights)
            .filter(|(s, _)| fold_of(s) != f)
            .unzip();
        let m = fit_logistic_weighted(&train, &w, lambda);
        for (i, s) in ds.samples.iter().enumerate() {
            if fold_of(s) == f {
                out[i] = m.p_ball(&s.features);
            }
        }
    }
    out
}

/// Frame-level figures at one threshold: the detector reports the most likely candidate of an
/// image when its `p_ball` reaches the threshold.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct FrameFigures {
    /// Images counted.
    pub frames: usize,
    /// Images with the ball.
    pub present: usize,
    /// Images where the ball was reported.
    pub detected: usize,
    /// Images where something else was reported.
    pub false_detections: usize,
}

impl FrameFigures {
    /// Detected over present.
    pub fn detection_rate(&self) -> f64 {
        self.detected as f64 / self.present.max(1) as f64
    }

    /// False detections over frames.
    pub fn false_rate(&self) -> f64 {
        self.false_detections as f64 / self.frames.max(1) as f64
    }
}

/// The figures of the instances `keep` selects, with these per-sample probabilities: an image's
/// most likely candidate is reported when it reaches `bar` at its radius.
pub fn frame_figures(
    ds: &Dataset,
    p: &[f32],
    bar: Bar,
    keep: impl Fn(&Instance) -> bool,
) -> FrameFigures {
    let best = most_likely(ds, p);
    let mut f = FrameFigures::default();
    for (inst, b) in ds.instances.iter().zip(&best) {
        if !keep(inst) {
            continue;
        }
        f.frames += 1;
        f.present += inst.present as usize;
        match b {
            Some((q, s)) if *q as f64 >= bar.for_radius(radius_of(s)) => {
                if s.label {
                    f.detected += 1;
                } else {
                    f.false_detections += 1;
                }
            }
            _ => {}
        }
    }
    f
}

/// One point of the candidate-level precision-recall curve.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct PrPoint {
    /// The threshold.
    pub threshold: f64,
    /// Of the candidates at or above it, the fraction that are the ball.
    pub precision: f64,
    /// Of the ball candidates, the fraction at or above it.
    pub recall: f64,
}

/// The precision-recall curve of the candidates at thresholds 0.02, 0.04, ..., 0.98.
pub fn pr_curve(ds: &Dataset, p: &[f32]) -> Vec<PrPoint> {
    let positives = ds.samples.iter().filter(|s| s.label).count().max(1) as f64;
    (1..50)
        .map(|i| {
            let t = i as f64 / 50.0;
            let (mut tp, mut fp) = (0usize, 0usize);
            for (s, &pi) in ds.samples.iter().zip(p) {
                if pi as f64 >= t {
                    if s.label {
                        tp += 1;
                    } else {
                        fp += 1;
                    }
                }
            }
            PrPoint {
                threshold: t,
                precision: if tp + fp == 0 {
                    1.0
                } else {
                    tp as f64 / (tp + fp) as f64
                },
                recall: tp as f64 / positives,
            }
        })
        .collect()
}

/// The operating points, read off out-of-fold probabilities over a grid of 0.02 steps:
/// `threshold` (one frame alone, whole-frame searches) maximises detection minus four times the
/// false rate (a false lock costs a wrong distance and a lost ball, a miss only a frame);
/// `weak_threshold` (a window that follows a track, or a candidate confirmed over time) does the
/// the same over the window searches, kept between half of `threshold` and `threshold` (a window
/// is where clutter is met when the ball has left: its bar may be lower, not much lower).
pub fn choose_thresholds(ds: &Dataset, p: &[f32]) -> (f64, f64) {
    let best = |cost: f64, search: Search| {
        let mut arg = (f64::NEG_INFINITY, 0.5);
        for i in 1..50 {
            let t = i as f64 / 50.0;
            let f = frame_figures(ds, p, Bar::flat(t), |i| i.search == search);
            let v = f.detection_rate() - cost * f.false_rate();
            if v > arg.0 + 1e-12 {
                arg = (v, t);
            }
        }
        arg.1
    };
    let strong = best(4.0, Search::Whole);
    let weak = best(4.0, Search::Window).clamp(0.5 * strong, strong);
    (strong, weak)
}

/// Candidates under this radius (full-frame pixels) are tiny ([`Verifier::tiny_radius_px`]): those
/// only the full-resolution pass finds (the half-resolution one starts at 5 px).
pub const TINY_RADIUS_PX: f64 = 5.0;

/// The bar of tiny candidates ([`Verifier::tiny_threshold`]), at least `strong`: on the grid, the one
/// that maximises detection minus four times the false rate over the whole-frame searches, as the
/// operating point does, with the bar of larger candidates held at `strong`. (The lowest bar above
/// every tiny thing that was not the ball lost the real far balls as soon as the footage held one
/// tiny pink thing that scored high.)
pub fn choose_tiny_threshold(ds: &Dataset, p: &[f32], strong: f64) -> f64 {
    let mut arg = (f64::NEG_INFINITY, 1.0);
    for i in 1..=50 {
        let t = i as f64 / 50.0;
        if t < strong {
            continue;
        }
        let bar = Bar {
            p: strong,
            tiny_radius_px: TINY_RADIUS_PX,
            tiny_p: t,
        };
        let f = frame_figures(ds, p, bar, |i| i.search == Search::Whole);
        let v = f.detection_rate() - 4.0 * f.false_rate();
        if v > arg.0 + 1e-12 {
            arg = (v, t);
        }
    }
    arg.1
}

/// Each image's most likely candidate and its probability (the first of equals), if it has any.
fn most_likely<'a>(ds: &'a Dataset, p: &[f32]) -> Vec<Option<(f32, &'a Sample)>> {
    let mut best: Vec<Option<(f32, &Sample)>> = vec![None; ds.instances.len()];
    for (s, &pi) in ds.samples.iter().zip(p) {
        let b = &mut best[s.instance];
        if b.is_none_or(|(q, _)| pi > q) {
            *b = Some((pi, s));
        }
    }
    best
}

/// A candidate's radius, full-frame pixels, from its `log_r` feature.
fn radius_of(s: &Sample) -> f32 {
    s.features.values[LOG_R].exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(instance: usize, v: f32, label: bool) -> Sample {
        let mut features = Features::default();
        features.values[0] = v;
        features.values[1] = 0.3 * v * v;
        Sample {
            instance,
            features,
            label,
            x: 0.0,
            y: 0.0,
        }
    }

    #[test]
    fn logistic_regression_learns_a_separating_feature_and_is_deterministic() {
        let samples: Vec<Sample> = (0..200)
            .map(|i| {
                let v = (i as f32 / 200.0) * 4.0 - 2.0;
                sample(0, v, v + 0.3 * ((i * 7919) % 13) as f32 / 13.0 > 0.2)
            })
            .collect();
        let refs: Vec<&Sample> = samples.iter().collect();
        let m = fit_logistic(&refs, 1e-3);
        assert!(m.validate().is_ok());
        assert!(m.weights[0] > 1.0, "{:?}", m.weights);
        let hi = m.p_ball(&sample(0, 1.5, true).features);
        let lo = m.p_ball(&sample(0, -1.5, false).features);
        assert!(hi > 0.9 && lo < 0.1, "{hi} {lo}");
        assert_eq!(m, fit_logistic(&refs, 1e-3));
    }

    /// A shaded pink disc on a grey wall, RGB.
    fn ball_frame(w: usize, h: usize, (cx, cy, r): (f32, f32, f32)) -> Image {
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 - cx, y as f32 - cy);
                let c = if dx * dx + dy * dy <= r * r {
                    let shade = 1.0 - 0.25 * (0.5 * (dx + dy) / r + 0.5).clamp(0.0, 1.0);
                    [235.0 * shade, 60.0 * shade, 150.0 * shade].map(|v| v as u8)
                } else {
                    [128, 126, 120]
                };
                rgb.extend_from_slice(&c);
            }
        }
        Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap()
    }

    #[test]
    fn far_balls_are_also_pasted_re_made_and_the_dataset_is_deterministic() {
        use crate::vision::detect::{Classifier, DetectorConfig};
        let ball = (150.0, 110.0, 40.0);
        let frame = LabelledFrame {
            group: "synthetic/ball.png".into(),
            rgb: ball_frame(320, 240, ball),
            ball: Some(ball),
        };
        let patches = [ball_frame(40, 20, (-100.0, -100.0, 1.0))];
        let mut det = Detector::new(DetectorConfig::default(), Classifier::bundled());
        let ds = build_dataset(std::slice::from_ref(&frame), &patches, &mut det, 7, |_| {});
        let remade: Vec<usize> = (0..ds.instances.len())
            .filter(|&i| ds.instances[i].variant == "small ball, re-made")
            .collect();
        assert!(!remade.is_empty() && remade.len() <= 2 * SMALL_BALLS_REMADE);
        assert!(remade.iter().all(|&i| ds.instances[i].present));
        let found = ds
            .samples
            .iter()
            .filter(|s| s.label && remade.contains(&s.instance))
            .count();
        assert!(found > 0, "no re-made far ball was found in {remade:?}");
        let again = build_dataset(std::slice::from_ref(&frame), &patches, &mut det, 7, |_| {});
        assert_eq!(ds.samples.len(), again.samples.len());
        assert!(ds
            .samples
            .iter()
            .zip(&again.samples)
            .all(|(a, b)| a.features == b.features && a.label == b.label));
    }

    #[test]
    fn sample_weights_cap_a_group_and_share_out_the_shared_frames_and_the_corpus() {
        let mut ds = Dataset {
            groups: vec!["stills/a.jpg".into(), "corpus/video.mp4".into()],
            ..Dataset::default()
        };
        for (group, variant) in [(0, "original"), (1, "corpus, ball")] {
            ds.instances.push(Instance {
                group,
                variant: variant.into(),
                present: true,
                truth_r: Some(10.0),
                search: Search::Whole,
                pasted: Vec::new(),
            });
        }
        // The frame: 1 ball, 1 not; the video: 3 balls, 6 not.
        ds.samples = [(0, true), (0, false)]
            .into_iter()
            .chain([(1, true); 3])
            .chain([(1, false); 6])
            .map(|(i, l)| sample(i, 0.0, l))
            .collect();
        let w = sample_weights(&ds, Weighting::default());
        assert!(w.iter().all(|&x| x == 1.0));
        let capped = Weighting {
            group_cap: Some(2.0),
            shared_share: None,
        };
        let w = sample_weights(&ds, capped);
        assert_eq!(w[..2], [1.0, 1.0]);
        assert!(w[2..5].iter().all(|&x| (x - 2.0 / 3.0).abs() < 1e-12));
        assert!(w[5..].iter().all(|&x| (x - 1.0 / 3.0).abs() < 1e-12));
        let shared = Weighting {
            group_cap: None,
            shared_share: Some(0.75),
        };
        let w = sample_weights(&ds, shared);
        let (pos, neg) = class_totals(ds.samples.iter(), &w);
        assert!((pos - 1.0).abs() < 1e-12 && (neg - 1.0).abs() < 1e-12);
        assert!((w[1] - 0.75).abs() < 1e-12 && (w[5] - 0.25 / 6.0).abs() < 1e-12);
        // Weights of one are the unweighted fit, to the bit.
        let refs: Vec<&Sample> = ds.samples.iter().collect();
        let ones = vec![1.0; refs.len()];
        assert_eq!(
            fit_logistic(&refs, 1e-2),
            fit_logistic_weighted(&refs, &ones, 1e-2)
        );
    }

    #[test]
    fn every_group_lands_in_one_fold_and_folds_are_balanced() {
        let groups: Vec<String> = (0..10).map(|i| format!("g{i}")).collect();
        let f = folds_of(&groups, 5, 1);
        for k in 0..5 {
            assert_eq!(f.iter().filter(|&&x| x == k).count(), 2);
        }
        assert_eq!(f, folds_of(&groups, 5, 1));
    }

    #[test]
    fn frame_figures_count_the_most_likely_candidate_of_each_image() {
        let mut ds = Dataset {
            groups: vec!["a".into()],
            ..Dataset::default()
        };
        for present in [true, true, false] {
            ds.instances.push(Instance {
                group: 0,
                variant: "x".into(),
                present,
                truth_r: present.then_some(10.0),
                search: Search::Whole,
                pasted: Vec::new(),
            });
        }
        ds.samples = vec![
            sample(0, 0.0, true),
            sample(0, 0.0, false),
            sample(1, 0.0, false),
            sample(2, 0.0, false),
        ];
        let p = [0.9, 0.6, 0.7, 0.4];
        let f = frame_figures(&ds, &p, Bar::flat(0.5), |_| true);
        assert_eq!(
            (f.frames, f.present, f.detected, f.false_detections),
            (3, 2, 1, 1)
        );
        let f = frame_figures(&ds, &p, Bar::flat(0.8), |_| true);
        assert_eq!((f.detected, f.false_detections), (1, 0));
        let pr = pr_curve(&ds, &p);
        assert_eq!(pr[0].recall, 1.0);
        assert!(pr.iter().all(|q| (0.0..=1.0).contains(&q.precision)));
        // Radii: the ball 3 px (tiny), the two larger non-balls 20 px, the last one 3 px.
        for (s, r) in ds.samples.iter_mut().zip([3.0f32, 20.0, 20.0, 3.0]) {
            s.features.values[LOG_R] = r.ln();
        }
        let tiny = Bar {
            p: 0.3,
            tiny_radius_px: TINY_RADIUS_PX,
            tiny_p: 0.95,
        };
        let f = frame_figures(&ds, &p, tiny, |_| true);
        assert_eq!(
            (f.detected, f.false_detections),
            (0, 1),
            "the tiny ball under its bar"
        );
        // The tiny bar clears the one tiny non-ball (0.4), and is never under the operating point.
        assert_eq!(choose_tiny_threshold(&ds, &p, 0.3), 0.42);
        assert_eq!(choose_tiny_threshold(&ds, &p, 0.5), 0.5);
        // A tiny non-ball that its image's ball outranks (0.6 under 0.9) was never reported.
        ds.samples[1].features.values[LOG_R] = 3f32.ln();
        assert_eq!(choose_tiny_threshold(&ds, &p, 0.3), 0.42);
        ds.samples[3].features.values[LOG_R] = 20f32.ln();
        assert_eq!(
            choose_tiny_threshold(&ds, &p, 0.3),
            0.3,
            "no tiny non-ball: no higher bar"
        );
    }
}
