//! Training the colour classifier: an RBF SVM over RGB in `[0, 1]`, as the 2015 team trained it
//! with scikit-learn, but here, without Python, on the board or a laptop.
//!
//! * [`samples`]: ball and background colours from patch images or annotated frames, deduplicated.
//! * [`smo`]: the solver.
//! * [`mining`]: hard negative mining: run the tracker, take its false positives, retrain.
//!
//! Training works on distinct colours with their pixel counts; each colour's bound is `C` times its
//! count (so the result is that of training on every pixel) times its class weight (so both classes
//! weigh the same in total when balancing is on).

pub mod mining;
pub mod samples;
pub mod smo;
pub mod variants;
pub mod verifier;

use crate::vision::svm::SvmModel;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use samples::ColourSet;
use serde::Serialize;

/// Training settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainParams {
    /// Regularisation (2015: 30).
    pub c: f64,
    /// RBF width over RGB in `[0, 1]` (2015: 4).
    pub gamma: f64,
    /// Weigh both classes equally in total (scikit-learn's `class_weight="balanced"`).
    pub balanced: bool,
    /// At most this many distinct colours per class are trained on (see [`samples::cap_both`]).
    pub max_colours: usize,
    /// Folds of cross-validation; 0 or 1 skips it.
    pub folds: usize,
    /// Seed of the fold assignment.
    pub seed: u64,
    /// Solver settings other than gamma.
    pub eps: f64,
    /// Kernel cache, bytes.
    pub cache_bytes: usize,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            c: 30.0,
            gamma: 4.0,
            balanced: true,
            max_colours: 4000,
            folds: 5,
            seed: 2015,
            eps: 1e-3,
            cache_bytes: 64 << 20,
        }
    }
}

/// The largest `max_colours` accepted: beyond it the solver's time and memory grow past what the
/// board offers, and more colours than this add nothing that the 64^3 table could show.
pub const MAX_COLOURS_LIMIT: usize = 20_000;

/// Why a model could not be trained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// No ball pixels.
    #[error("no ball pixels: give ball patches (--ball) or frames with the ball in them (--frames with --truth)")]
    NoBall,
    /// No background pixels.
    #[error("no background pixels: give background patches (--background) or frames (--frames with --truth)")]
    NoBackground,
    /// A parameter is out of range.
    #[error("{name} = {value} is out of range: {why}")]
    Parameter {
        /// Its name as on the command line.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The accepted range and what it means.
        why: &'static str,
    },
}

/// Cross-validated accuracy, measured on held-out colours (a colour is never in both the training
/// and the test fold, which is stricter than splitting pixels), weighted by pixel counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CrossValidation {
    /// Number of folds.
    pub folds: usize,
    /// Correctly classified pixels over all.
    pub accuracy: f64,
    /// Ball pixels classified ball.
    pub ball_recall: f64,
    /// Background pixels classified background.
    pub background_recall: f64,
    /// Mean of the two recalls (what balancing optimises).
    pub balanced_accuracy: f64,
}

/// What training did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// Ball pixels given.
    pub ball_pixels: u64,
    /// Distinct ball colours trained on.
    pub ball_colours: usize,
    /// Background pixels given.
    pub background_pixels: u64,
    /// Distinct background colours trained on.
    pub background_colours: usize,
    /// Colours present in both classes (label noise; both are kept).
    pub conflicting_colours: usize,
    /// What was done to fit the limits.
    pub notes: Vec<String>,
    /// Support vectors of the model.
    pub support_vectors: usize,
    /// Solver iterations.
    pub iterations: usize,
    /// False when the solver hit its iteration limit.
    pub converged: bool,
    /// Accuracy on the training colours themselves, pixel-weighted.
    pub training_accuracy: f64,
    /// Cross-validation, when asked for.
    pub cross_validation: Option<CrossValidation>,
}

impl TrainParams {
    /// Checks the ranges; absurd values are errors, not warnings.
    ///
    /// # Errors
    /// [`TrainError::Parameter`] naming the first bad value.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |name, value, why| Err(TrainError::Parameter { name, value, why });
        if !(self.c.is_finite() && (1e-3..=1e6).contains(&self.c)) {
            return bad("--c", self.c, "C must be within 0.001 ..= 1e6 (2015: 30)");
        }
        if !(self.gamma.is_finite() && (1e-3..=1e4).contains(&self.gamma)) {
            return bad(
                "--gamma",
                self.gamma,
                "gamma must be within 0.001 ..= 1e4 over RGB in [0, 1] (2015: 4; 1e4 already spans less than 3 colour levels)",
            );
        }
        if self.max_colours < 2 || self.max_colours > MAX_COLOURS_LIMIT {
            return bad(
                "--max-colours",
                self.max_colours as f64,
                "between 2 and 20000 distinct colours per class",
            );
        }
        if self.folds > 20 {
            return bad("--folds", self.folds as f64, "0 (none) or 2 ..= 20");
        }
        Ok(())
    }
}

/// Pixels up to which C applies per pixel, as in scikit-learn; beyond, the weights are scaled as if
/// a random sample of this many pixels had been drawn, so that C keeps its meaning whatever the
/// amount of footage (otherwise a few annotated frames, millions of pixels, would train an almost
/// hard-margin machine).
pub const PIXEL_BUDGET: f64 = 20_000.0;

/// The samples for the solver. A colour's bound is C times its weight: its pixel count (so a colour
/// seen k times trains exactly as k copies of it would, the result scikit-learn gives on the raw
/// pixels), times its class weight when balancing (each class then weighs half, and the mean weight
/// per pixel stays 1), scaled down past [`PIXEL_BUDGET`] pixels.
fn solver_samples(ball: &ColourSet, background: &ColourSet, p: &TrainParams) -> Vec<smo::Sample> {
    let (nb, ng) = (ball.pixels() as f64, background.pixels() as f64);
    let total = nb + ng;
    let (wb, wg) = if p.balanced {
        (total / (2.0 * nb), total / (2.0 * ng))
    } else {
        (1.0, 1.0)
    };
    let scale = (PIXEL_BUDGET / total).min(1.0);
    let mut v = Vec::with_capacity(ball.distinct() + background.distinct());
    for (set, ball_class, w) in [(ball, true, wb), (background, false, wg)] {
        for (c, count) in set.entries() {
            v.push(smo::Sample {
                x: c.map(|v| v as f32 / 255.0),
                ball: ball_class,
                c: p.c * w * scale * count as f64,
            });
        }
    }
    v
}

/// Solves for a model from samples already weighted.
fn fit(samples: &[smo::Sample], p: &TrainParams) -> (SvmModel, smo::Solution) {
    let sol = smo::solve(
        samples,
        &smo::SolverOptions {
            gamma: p.gamma,
            eps: p.eps,
            max_iter: 10_000_000.max(100 * samples.len()),
            cache_bytes: p.cache_bytes,
        },
    );
    let mut support_vectors = Vec::new();
    let mut dual_coef = Vec::new();
    for (s, &a) in samples.iter().zip(&sol.alpha) {
        if a > 0.0 {
            // The exact 8-bit colour, not its f32 image.
            support_vectors.push(s.x.map(|v| (v * 255.0).round() as f64 / 255.0));
            dual_coef.push(if s.ball { a } else { -a });
        }
    }
    let model = SvmModel {
        kernel: "rbf".into(),
        gamma: p.gamma,
        support_vectors,
        dual_coef,
        intercept: -sol.rho,
        c: Some(p.c),
    };
    (model, sol)
}

/// Pixel-weighted confusion counts of a model over colour sets: (ball right, ball all, bg right, bg all).
fn confusion(model: &SvmModel, samples: &[(smo::Sample, u64)]) -> [f64; 4] {
    let mut k = [0.0; 4];
    for (s, n) in samples {
        let rgb = s.x.map(|v| (v * 255.0).round() as u8);
        let says_ball = model.is_ball_u8(rgb);
        let n = *n as f64;
        if s.ball {
            k[1] += n;
            if says_ball {
                k[0] += n;
            }
        } else {
            k[3] += n;
            if !says_ball {
                k[2] += n;
            }
        }
    }
    k
}

/// Trains a model on ball and background colours.
///
/// # Errors
/// [`TrainError`] for an empty class or a parameter out of range.
pub fn train(
    ball: &ColourSet,
    background: &ColourSet,
    p: &TrainParams,
) -> Result<(SvmModel, TrainReport), TrainError> {
    p.validate()?;
    if ball.is_empty() {
        return Err(TrainError::NoBall);
    }
    if background.is_empty() {
        return Err(TrainError::NoBackground);
    }
    let (ball_c, bg_c, note) = samples::cap_both(ball, background, p.max_colours);
    let mut notes: Vec<String> = note.into_iter().collect();
    let conflicting_colours = ball_c
        .entries()
        .iter()
        .filter(|(c, _)| bg_c.count(*c) > 0)
        .count();

    let samples = solver_samples(&ball_c, &bg_c, p);
    let (model, sol) = fit(&samples, p);
    if !sol.converged {
        notes.push(format!(
            "the solver stopped at its iteration limit ({}) before converging; the model may be poor",
            sol.iterations
        ));
    }
    let counted = counted_samples(&ball_c, &bg_c);
    let k = confusion(&model, &counted);
    let cross_validation = (p.folds >= 2).then(|| cross_validate(&ball_c, &bg_c, p));
    let report = TrainReport {
        ball_pixels: ball.pixels(),
        ball_colours: ball_c.distinct(),
        background_pixels: background.pixels(),
        background_colours: bg_c.distinct(),
        conflicting_colours,
        notes,
        support_vectors: model.support_vectors.len(),
        iterations: sol.iterations,
        converged: sol.converged,
        training_accuracy: (k[0] + k[2]) / (k[1] + k[3]),
        cross_validation,
    };
    Ok((model, report))
}

/// Samples with their pixel counts (unweighted), for scoring.
fn counted_samples(ball: &ColourSet, background: &ColourSet) -> Vec<(smo::Sample, u64)> {
    let mut v = Vec::new();
    for (set, is_ball) in [(ball, true), (background, false)] {
        for (c, n) in set.entries() {
            let s = smo::Sample {
                x: c.map(|v| v as f32 / 255.0),
                ball: is_ball,
                c: 0.0,
            };
            v.push((s, n));
        }
    }
    v
}

/// Cross-validation of the training that [`train`] would do on these sets (after the same capping).
pub fn cross_validation(
    ball: &ColourSet,
    background: &ColourSet,
    p: &TrainParams,
) -> CrossValidation {
    let (b, g, _) = samples::cap_both(ball, background, p.max_colours);
    cross_validate(&b, &g, p)
}

/// Stratified k-fold cross-validation over distinct colours.
fn cross_validate(ball: &ColourSet, background: &ColourSet, p: &TrainParams) -> CrossValidation {
    let mut rng = rand::rngs::SmallRng::seed_from_u64(p.seed);
    let mut folds_of = |set: &ColourSet| {
        let mut e = set.entries();
        e.shuffle(&mut rng);
        let mut parts = vec![ColourSet::new(); p.folds];
        for (i, (c, n)) in e.into_iter().enumerate() {
            parts[i % p.folds].add_n(c, n);
        }
        parts
    };
    let (bf, gf) = (folds_of(ball), folds_of(background));
    let mut k = [0.0; 4];
    for f in 0..p.folds {
        let (mut btrain, mut gtrain) = (ColourSet::new(), ColourSet::new());
        for g in (0..p.folds).filter(|&g| g != f) {
            btrain.merge(&bf[g]);
            gtrain.merge(&gf[g]);
        }
        if btrain.is_empty() || gtrain.is_empty() {
            continue;
        }
        let (m, _) = fit(&solver_samples(&btrain, &gtrain, p), p);
        let kf = confusion(&m, &counted_samples(&bf[f], &gf[f]));
        for i in 0..4 {
            k[i] += kf[i];
        }
    }
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    let (br, gr) = (ratio(k[0], k[1]), ratio(k[2], k[3]));
    CrossValidation {
        folds: p.folds,
        accuracy: ratio(k[0] + k[2], k[1] + k[3]),
        ball_recall: br,
        background_recall: gr,
        balanced_accuracy: (br + gr) / 2.0,
    }
}

/// How often two models agree on a set of pixels (each pixel counted, not each colour).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Agreement {
    /// Pixels compared.
    pub pixels: u64,
    /// Pixels both call the same.
    pub agree: u64,
    /// Pixels either model calls ball.
    pub either_ball: u64,
    /// Of those, pixels both call ball.
    pub both_ball: u64,
}

impl Agreement {
    /// Compares two models on every colour of a set, weighted by its count. Each distinct colour is
    /// evaluated once per model.
    pub fn add(&mut self, a: &SvmModel, b: &SvmModel, pixels: &ColourSet) {
        for (c, n) in pixels.entries() {
            let (x, y) = (a.is_ball_u8(c), b.is_ball_u8(c));
            self.pixels += n;
            if x == y {
                self.agree += n;
            }
            if x || y {
                self.either_ball += n;
                if x && y {
                    self.both_ball += n;
                }
            }
        }
    }

    /// Agreeing pixels over all.
    pub fn rate(&self) -> f64 {
        self.agree as f64 / self.pixels.max(1) as f64
    }

    /// Intersection over union of the two models' ball pixels.
    pub fn ball_iou(&self) -> f64 {
        self.both_ball as f64 / self.either_ball.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pink_and_sky() -> (ColourSet, ColourSet) {
        let (mut ball, mut bg) = (ColourSet::new(), ColourSet::new());
        for k in 0..40u8 {
            ball.add_n([215 + k / 2, 40 + k, 120 + k], 1 + k as u64 % 3);
            bg.add_n([30 + k, 80 + k, 190 + k / 2], 2);
            bg.add_n([200 - k, 200 - k, 200 - k], 1);
        }
        (ball, bg)
    }

    #[test]
    fn trains_a_separating_model_with_cross_validation() {
        let (ball, bg) = pink_and_sky();
        let (m, r) = train(&ball, &bg, &TrainParams::default()).unwrap();
        assert!(r.converged);
        assert!(r.support_vectors >= 2 && r.support_vectors < 120);
        assert!(r.training_accuracy > 0.99, "{r:?}");
        let cv = r.cross_validation.unwrap();
        assert!(cv.accuracy > 0.95, "{cv:?}");
        assert!(m.is_ball_u8([230, 60, 140]));
        assert!(!m.is_ball_u8([50, 100, 200]));
        assert!(!m.is_ball_u8([180, 180, 180]));
        // What it writes loads back as a valid model.
        let text = serde_json::to_string(&m).unwrap();
        let back = SvmModel::from_json(&text, "t").unwrap();
        for c in [[230, 60, 140], [50, 100, 200], [128, 90, 170]] {
            assert!((back.decision_u8(c) - m.decision_u8(c)).abs() < 1e-12);
        }
    }

    #[test]
    fn empty_classes_and_absurd_parameters_are_errors() {
        let (ball, bg) = pink_and_sky();
        let empty = ColourSet::new();
        let p = TrainParams::default();
        assert_eq!(train(&empty, &bg, &p).unwrap_err(), TrainError::NoBall);
        assert_eq!(
            train(&ball, &empty, &p).unwrap_err(),
            TrainError::NoBackground
        );
        for (c, gamma) in [
            (0.0, 4.0),
            (f64::NAN, 4.0),
            (1e9, 4.0),
            (30.0, -1.0),
            (30.0, 1e7),
        ] {
            let e = train(
                &ball,
                &bg,
                &TrainParams {
                    c,
                    gamma,
                    ..p.clone()
                },
            )
            .unwrap_err();
            assert!(
                matches!(e, TrainError::Parameter { .. }),
                "{c} {gamma}: {e}"
            );
        }
    }

    #[test]
    fn balancing_gives_both_classes_the_same_total_bound() {
        let (mut ball, mut bg) = (ColourSet::new(), ColourSet::new());
        ball.add_n([200, 60, 150], 5);
        for k in 0..30u8 {
            bg.add_n([150 + k, 60 + k, 150], 20);
        }
        let total = |v: &[smo::Sample], class: bool| -> f64 {
            v.iter().filter(|s| s.ball == class).map(|s| s.c).sum()
        };
        let p = TrainParams::default();
        let v = solver_samples(&ball, &bg, &p);
        assert!((total(&v, true) - total(&v, false)).abs() < 1e-6);
        // 605 pixels: C per pixel.
        assert!((total(&v, true) + total(&v, false) - 30.0 * 605.0).abs() < 1e-6);
        let u = solver_samples(
            &ball,
            &bg,
            &TrainParams {
                balanced: false,
                ..p.clone()
            },
        );
        assert_eq!(total(&u, true), 30.0 * 5.0);
        assert_eq!(total(&u, false), 30.0 * 600.0);
        // Past the budget, the weights total C per budgeted pixel.
        bg.add_n([10, 10, 10], 1_000_000);
        let w = solver_samples(&ball, &bg, &p);
        assert!((total(&w, true) + total(&w, false) - 30.0 * PIXEL_BUDGET).abs() < 1e-6);
    }
}
