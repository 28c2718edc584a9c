//! The candidate verifier: turns what the detector measured about a candidate circle into a
//! calibrated probability that it is the ball (`p_ball`).
//!
//! Every circle the detector refines gets a [`Features`] vector: its colour evidence (the SVM
//! decision inside, its spread, the confirming model's view, the contrast against the ring around
//! it), its shape evidence (edge support, coverage, purity, roundness of the full-resolution
//! boundary), its size, glare, the luma and chroma inside and around it, how near the frame's border
//! it lies and the light correction in force. A logistic model ([`Verifier`]) weighs them all; it is
//! trained by `balltrack train --verifier` (see [`crate::training::verifier`]) and bundled as
//! `firmware/models/verifier.json`.
//!
//! Pure: no clock, no device, no allocation per candidate.

use super::image::Image;
use super::lut::{ColourSpace, ColourTable, SCORE_SCALE};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The names of the features, in the order of [`Features::values`] and of a model's weights.
pub const FEATURE_NAMES: [&str; N_FEATURES] = [
    "pinkness",
    "pink_spread",
    "confirm",
    "ring_pink",
    "contrast",
    "fill",
    "ring",
    "coverage",
    "support",
    "purity",
    "roundness",
    "score",
    "log_r",
    "log_r_work",
    "glare",
    "luma",
    "luma_spread",
    "chroma_spread",
    "cb",
    "cr",
    "ring_luma",
    "ring_cb",
    "ring_cr",
    "border",
    "warm",
    "gain",
    "ring_confirm",
    "alike_nearby",
];

/// The number of features.
pub const N_FEATURES: usize = 28;

/// The index of `log_r` (the full-resolution radius's natural log) in [`FEATURE_NAMES`].
pub const LOG_R: usize = 12;

/// One candidate's feature vector ([`FEATURE_NAMES`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Features {
    /// The values, in the order of [`FEATURE_NAMES`].
    pub values: [f32; N_FEATURES],
}

/// What the detector measured of a candidate, the inputs of [`Features::of`].
#[derive(Debug, Clone, Copy)]
pub struct Evidence {
    /// Centre column, full-frame pixels.
    pub x: f32,
    /// Centre row.
    pub y: f32,
    /// Radius, full-frame pixels.
    pub r: f32,
    /// The subsampling step of the pass that found it (working radius = r / step).
    pub step: usize,
    /// The detector's checks ([`super::detect::Circle`]'s fields).
    pub fill: f32,
    /// Ball-coloured fraction of the working mask in the ring 1.3 r .. 1.8 r.
    pub ring: f32,
    /// Fraction of the circle's sectors with supporting edges.
    pub coverage: f32,
    /// Supporting edges over the circumference.
    pub support: f32,
    /// Fraction of the edges near the circle that lie on it.
    pub purity: f32,
    /// Fraction of the full-resolution rays whose boundary lies on the circle.
    pub roundness: f32,
    /// The detector's hand-made confidence.
    pub score: f32,
    /// Warm steps of the light correction in force.
    pub warm: u8,
    /// Gain steps of the light correction in force.
    pub gain: u8,
    /// Other candidates of the same searches of about its size, apart from it and near it.
    pub alike: usize,
}

/// Colour statistics of the full-resolution pixels of a disc or an annulus.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RegionColour {
    /// Mean decision value of the first model (pixels that are not highlights).
    pub pink: f32,
    /// Its standard deviation.
    pub pink_spread: f32,
    /// Mean decision value of the confirming model (not a number without one: the verifier then
    /// takes its training mean).
    pub confirm: f32,
    /// Mean luma, 0..1.
    pub luma: f32,
    /// Standard deviation of luma, 0..1 scale.
    pub luma_spread: f32,
    /// Root of the summed variances of Cb and Cr, 0..1 scale.
    pub chroma_spread: f32,
    /// Mean Cb, -1..1.
    pub cb: f32,
    /// Mean Cr, -1..1.
    pub cr: f32,
    /// Fraction of the samples that are highlights.
    pub glare: f32,
}

#[derive(Default)]
struct Sums {
    n: u32,
    lit: u32,
    s: [f64; 5],
    q: [f64; 4],
    confirm: f64,
    has_confirm: bool,
}

impl RegionColour {
    /// Statistics of the pixels at distance `r0..=r1` from `(cx, cy)`, sampled on a grid of about
    /// 14 x 14 over the region's bounding box, whatever its size. Highlights count only as glare.
    pub fn of(
        img: &Image,
        table: &ColourTable,
        confirm: Option<&ColourTable>,
        (cx, cy): (f32, f32),
        r0: f32,
        r1: f32,
    ) -> Self {
        let space = img.format.colour_space();
        let stride = (2.0 * r1 / 14.0).max(1.0);
        let (a2, b2) = (r0 * r0, r1 * r1);
        let mut sums = Sums {
            has_confirm: confirm.is_some(),
            ..Sums::default()
        };
        let mut y = (cy - r1).max(0.0);
        while y <= (cy + r1).min(img.height as f32 - 1.0) {
            let mut x = (cx - r1).max(0.0);
            while x <= (cx + r1).min(img.width as f32 - 1.0) {
                let d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
                if d2 >= a2 && d2 <= b2 {
                    let c = img.channels((x + 0.5) as usize, (y + 0.5) as usize);
                    sums.add(space, table, confirm, c);
                }
                x += stride;
            }
            y += stride;
        }
        sums.finish()
    }
}

impl Sums {
    #[inline]
    fn add(
        &mut self,
        space: ColourSpace,
        table: &ColourTable,
        confirm: Option<&ColourTable>,
        c: [u8; 3],
    ) {
        if space.is_highlight(c) {
            self.lit += 1;
            return;
        }
        let (l, cb, cr) = space.ycc(c);
        let d = table.score(c[0], c[1], c[2]) as f64 / SCORE_SCALE;
        let v = [d, l as f64 / 255.0, cb as f64 / 128.0, cr as f64 / 128.0];
        for (k, v) in v.iter().enumerate() {
            self.s[k] += v;
            self.q[k] += v * v;
        }
        if let Some(t) = confirm {
            self.confirm += t.score(c[0], c[1], c[2]) as f64 / SCORE_SCALE;
        }
        self.n += 1;
    }

    fn finish(&self) -> RegionColour {
        let total = self.n + self.lit;
        let glare = if total == 0 {
            0.0
        } else {
            self.lit as f32 / total as f32
        };
        if self.n == 0 {
            return RegionColour {
                glare,
                confirm: f32::NAN,
                ..RegionColour::default()
            };
        }
        let n = self.n as f64;
        let mean = |k: usize| self.s[k] / n;
        let var = |k: usize| (self.q[k] / n - mean(k) * mean(k)).max(0.0);
        RegionColour {
            pink: mean(0) as f32,
            pink_spread: var(0).sqrt() as f32,
            confirm: if self.has_confirm {
                (self.confirm / n) as f32
            } else {
                f32::NAN
            },
            luma: mean(1) as f32,
            luma_spread: var(1).sqrt() as f32,
            chroma_spread: (var(2) + var(3)).sqrt() as f32,
            cb: mean(2) as f32,
            cr: mean(3) as f32,
            glare,
        }
    }
}

impl Features {
    /// The feature vector of a candidate from its evidence and the colour of its inside (within
    /// 0.7 r) and of the ring around it (1.3 r .. 1.8 r), in a frame of `width` x `height`.
    pub fn of(
        e: &Evidence,
        inside: &RegionColour,
        ring: &RegionColour,
        width: usize,
        height: usize,
    ) -> Self {
        let r = e.r.max(0.5);
        let border = [
            e.x,
            e.y,
            width as f32 - 1.0 - e.x,
            height as f32 - 1.0 - e.y,
        ]
        .into_iter()
        .fold(f32::INFINITY, f32::min);
        let values = [
            inside.pink,
            inside.pink_spread,
            inside.confirm,
            ring.pink,
            inside.pink - ring.pink,
            e.fill,
            e.ring,
            e.coverage,
            e.support.min(2.0),
            e.purity,
            e.roundness,
            e.score,
            r.ln(),
            (r / e.step.max(1) as f32).ln(),
            inside.glare,
            inside.luma,
            inside.luma_spread,
            inside.chroma_spread,
            inside.cb,
            inside.cr,
            ring.luma,
            ring.cb,
            ring.cr,
            (border / r).clamp(0.0, 3.0),
            e.warm as f32,
            e.gain as f32,
            ring.confirm,
            (e.alike as f32).ln_1p(),
        ];
        Features { values }
    }
}

/// Why a verifier model was refused.
#[derive(Debug, thiserror::Error)]
pub enum VerifierError {
    /// The file could not be read.
    #[error("reading {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The JSON is not a verifier model.
    #[error("not a verifier model: {0}")]
    Parse(#[from] serde_json::Error),
    /// The model does not fit this build's features or holds unusable values.
    #[error("unusable verifier model: {0}")]
    Invalid(String),
}

/// A logistic model over standardised features: `p = 1 / (1 + exp(-(b + sum w_i (f_i - m_i) / s_i)))`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Verifier {
    /// "logistic".
    pub kind: String,
    /// The feature names, which must be [`FEATURE_NAMES`] in order.
    pub features: Vec<String>,
    /// Feature means of the training set.
    pub mean: Vec<f64>,
    /// Feature scales (standard deviations, at least a small floor).
    pub scale: Vec<f64>,
    /// Weights over the standardised features.
    pub weights: Vec<f64>,
    /// Intercept.
    pub bias: f64,
    /// The operating point: a candidate is reported from one frame alone at or above this `p_ball`.
    pub threshold: f64,
    /// A weaker candidate, at or above this, is reported when confirmed over time (a consistent
    /// position and size in 2 of 3 frames), and keeps a track alive.
    pub weak_threshold: f64,
    /// A candidate of a smaller radius than this (full-frame pixels; 0: none is) rests on a few
    /// dozen pixels: a far ball, or a pink ear or a lip. Outside a track it is reported only at or
    /// above `tiny_threshold` (alone or over time).
    #[serde(default)]
    pub tiny_radius_px: f64,
    /// See `tiny_radius_px`: the lowest operating point at which no such candidate was a false
    /// detection out of fold.
    #[serde(default)]
    pub tiny_threshold: f64,
    /// How it was trained (free-form, for people).
    #[serde(default)]
    pub trained: serde_json::Value,
}

/// The `p_ball` a candidate must reach to be reported, by its size: `p`, or `tiny_p` (if higher)
/// for a candidate of a radius under `tiny_radius_px`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// The bar of a candidate of any size.
    pub p: f64,
    /// Radii under this (full-frame pixels) are tiny.
    pub tiny_radius_px: f64,
    /// The bar of a tiny candidate.
    pub tiny_p: f64,
}

impl Bar {
    /// One bar for every size.
    pub fn flat(p: f64) -> Bar {
        Bar {
            p,
            tiny_radius_px: 0.0,
            tiny_p: 0.0,
        }
    }

    /// Whether a candidate of radius `r` is tiny (a NaN radius is, when there is a tiny bar).
    pub fn is_tiny(&self, r: f32) -> bool {
        self.tiny_radius_px > 0.0 && (r.is_nan() || (r as f64) < self.tiny_radius_px)
    }

    /// The bar of a candidate of radius `r` ([`Bar::is_tiny`]).
    pub fn for_radius(&self, r: f32) -> f64 {
        if self.is_tiny(r) {
            self.p.max(self.tiny_p)
        } else {
            self.p
        }
    }
}

const BUNDLED: &str = include_str!("../../firmware/models/verifier.json");

impl Verifier {
    /// The verifier shipped in `firmware/models/verifier.json`.
    pub fn bundled() -> Self {
        Self::from_json(BUNDLED).expect("the bundled verifier is valid (a test checks it)")
    }

    /// A verifier from its JSON.
    ///
    /// # Errors
    /// When it does not parse or fails [`Verifier::validate`].
    pub fn from_json(text: &str) -> Result<Self, VerifierError> {
        let v: Verifier = serde_json::from_str(text)?;
        v.validate()?;
        Ok(v)
    }

    /// A verifier from a JSON file.
    ///
    /// # Errors
    /// When it cannot be read, does not parse or fails [`Verifier::validate`].
    pub fn load(path: &Path) -> Result<Self, VerifierError> {
        let text = std::fs::read_to_string(path).map_err(|source| VerifierError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text)
    }

    /// Checks that the model fits this build's features and holds usable numbers.
    ///
    /// # Errors
    /// What is wrong, by name.
    pub fn validate(&self) -> Result<(), VerifierError> {
        let bad = |m: String| Err(VerifierError::Invalid(m));
        if self.kind != "logistic" {
            return bad(format!("kind {:?}, expected \"logistic\"", self.kind));
        }
        if self.features.iter().map(String::as_str).ne(FEATURE_NAMES) {
            return bad(format!(
                "its features {:?} are not this build's {:?}",
                self.features, FEATURE_NAMES
            ));
        }
        for (name, v) in [
            ("mean", &self.mean),
            ("scale", &self.scale),
            ("weights", &self.weights),
        ] {
            if v.len() != N_FEATURES || v.iter().any(|x| !x.is_finite()) {
                return bad(format!("{name} must hold {N_FEATURES} finite numbers"));
            }
        }
        if self.scale.iter().any(|&s| s <= 0.0) || !self.bias.is_finite() {
            return bad("scales must be > 0 and the bias finite".into());
        }
        let tiny_ok = self.tiny_radius_px.is_finite() && self.tiny_radius_px >= 0.0;
        if !tiny_ok || !(0.0..=1.0).contains(&self.tiny_threshold) {
            return bad(format!(
                "tiny_radius_px ({}) must be >= 0 and tiny_threshold ({}) in 0..1",
                self.tiny_radius_px, self.tiny_threshold
            ));
        }
        if !(0.0..=1.0).contains(&self.weak_threshold)
            || !(self.weak_threshold..=1.0).contains(&self.threshold)
        {
            return bad(format!(
                "thresholds must satisfy 0 <= weak_threshold ({}) <= threshold ({}) <= 1",
                self.weak_threshold, self.threshold
            ));
        }
        Ok(())
    }

    /// The probability that a candidate with these features is the ball. A feature that is not a
    /// number counts as its training mean, so the result is always a number in 0..1.
    pub fn p_ball(&self, f: &Features) -> f32 {
        let mut z = self.bias;
        for (i, &v) in f.values.iter().enumerate() {
            if v.is_finite() {
                z += self.weights[i] * (v as f64 - self.mean[i]) / self.scale[i];
            }
        }
        (1.0 / (1.0 + (-z.clamp(-40.0, 40.0)).exp())) as f32
    }

    /// The bar a candidate reported from one frame alone must reach ([`Verifier::threshold`]).
    pub fn bar(&self) -> Bar {
        Bar {
            p: self.threshold,
            tiny_radius_px: self.tiny_radius_px,
            tiny_p: self.tiny_threshold,
        }
    }

    /// A fingerprint of the model's numbers (FNV-1a over their bits), for logs and table files.
    pub fn fingerprint(&self) -> u64 {
        let all = self
            .mean
            .iter()
            .chain(&self.scale)
            .chain(&self.weights)
            .chain([&self.bias, &self.threshold, &self.weak_threshold])
            // A verifier without a tiny bar keeps the fingerprint it had before there was one.
            .chain(
                [&self.tiny_radius_px, &self.tiny_threshold]
                    .into_iter()
                    .filter(|_| self.tiny_radius_px > 0.0),
            );
        super::svm::fingerprint_of(all.copied())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(weights: [f64; N_FEATURES], bias: f64) -> Verifier {
        Verifier {
            kind: "logistic".into(),
            features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
            mean: vec![0.0; N_FEATURES],
            scale: vec![1.0; N_FEATURES],
            weights: weights.to_vec(),
            bias,
            threshold: 0.5,
            weak_threshold: 0.2,
            tiny_radius_px: 0.0,
            tiny_threshold: 0.0,
            trained: serde_json::Value::Null,
        }
    }

    #[test]
    fn the_bundled_verifier_is_valid_and_fits_this_build() {
        let v = Verifier::bundled();
        assert_eq!(v.features.len(), N_FEATURES);
        assert!(v.weak_threshold < v.threshold);
    }

    #[test]
    fn p_ball_is_the_logistic_of_the_weighted_features_and_survives_nan() {
        let mut w = [0.0; N_FEATURES];
        w[0] = 2.0;
        let m = model(w, -1.0);
        let mut f = Features::default();
        f.values[0] = 1.0;
        let p = m.p_ball(&f);
        assert!((p - 1.0 / (1.0 + (-1.0f32).exp())).abs() < 1e-6, "{p}");
        f.values[0] = f32::NAN;
        let p = m.p_ball(&f);
        assert!((p - 1.0 / (1.0 + 1.0f32.exp())).abs() < 1e-6, "{p}");
        f.values[0] = f32::INFINITY;
        assert!(m.p_ball(&f).is_finite());
    }

    #[test]
    fn a_model_for_other_features_or_with_bad_numbers_is_refused_by_name() {
        let mut m = model([0.0; N_FEATURES], 0.0);
        m.features.swap(0, 1);
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("features"), "{e}");
        let mut m = model([0.0; N_FEATURES], 0.0);
        m.weights[3] = f64::NAN;
        assert!(m.validate().unwrap_err().to_string().contains("weights"));
        let mut m = model([0.0; N_FEATURES], 0.0);
        m.threshold = 0.1;
        assert!(m.validate().unwrap_err().to_string().contains("threshold"));
        assert!(Verifier::from_json("{}").is_err());
    }

    #[test]
    fn a_tiny_candidate_must_reach_the_tiny_bar_and_a_model_without_one_is_as_it_was() {
        assert_eq!(FEATURE_NAMES[LOG_R], "log_r");
        let mut m = model([0.0; N_FEATURES], 0.0);
        let before = m.fingerprint();
        let old_chain = m.mean.iter().chain(&m.scale).chain(&m.weights);
        let old_chain = old_chain.chain([&m.bias, &m.threshold, &m.weak_threshold]);
        assert_eq!(
            before,
            super::super::svm::fingerprint_of(old_chain.copied())
        );
        assert_eq!(m.bar().for_radius(2.0), 0.5, "no tiny bar: one bar for all");
        m.tiny_radius_px = 5.0;
        m.tiny_threshold = 0.8;
        assert_ne!(m.fingerprint(), before);
        let bar = m.bar();
        assert_eq!((bar.for_radius(4.9), bar.for_radius(5.0)), (0.8, 0.5));
        assert_eq!(
            bar.for_radius(f32::NAN),
            0.8,
            "a NaN radius is held to the higher bar"
        );
        assert!(bar.is_tiny(f32::NAN) && !Bar::flat(0.5).is_tiny(f32::NAN));
        m.tiny_threshold = 0.2;
        assert_eq!(
            m.bar().for_radius(3.0),
            0.5,
            "never below the operating point"
        );
        m.tiny_threshold = 1.5;
        assert!(m.validate().unwrap_err().to_string().contains("tiny"));
        m.tiny_threshold = 0.8;
        m.tiny_radius_px = f64::NAN;
        assert!(m.validate().unwrap_err().to_string().contains("tiny"));
        // A file from before the tiny bar reads as having none.
        let mut old: serde_json::Value =
            serde_json::to_value(model([0.0; N_FEATURES], 0.0)).unwrap();
        old.as_object_mut().unwrap().remove("tiny_radius_px");
        old.as_object_mut().unwrap().remove("tiny_threshold");
        let v = Verifier::from_json(&old.to_string()).unwrap();
        assert_eq!((v.tiny_radius_px, v.tiny_threshold), (0.0, 0.0));
    }

    #[test]
    fn region_colour_reads_a_pink_disc_against_grey() {
        use crate::vision::detect::Classifier;
        use crate::vision::image::PixelFormat;
        let (w, h) = (64usize, 64usize);
        let mut data = vec![128u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let d = ((x as f32 - 32.0).powi(2) + (y as f32 - 32.0).powi(2)).sqrt();
                if d <= 12.0 {
                    data[(y * w + x) * 3..][..3].copy_from_slice(&[235, 60, 150]);
                }
            }
        }
        let img = Image::from_raw(w, h, PixelFormat::Rgb24, data).unwrap();
        let c = Classifier::bundled();
        let t = c.table(ColourSpace::Rgb);
        let inside = RegionColour::of(&img, t, None, (32.0, 32.0), 0.0, 0.7 * 12.0);
        let ring = RegionColour::of(&img, t, None, (32.0, 32.0), 1.3 * 12.0, 1.8 * 12.0);
        assert!(inside.pink > 0.5 && ring.pink < 0.0, "{inside:?} {ring:?}");
        assert!(inside.pink_spread < 0.05 && inside.luma_spread < 0.01);
        assert!(
            inside.cr > 0.3 && ring.cr.abs() < 0.02,
            "{inside:?} {ring:?}"
        );
        assert!((ring.luma - 128.0 / 255.0).abs() < 0.01);
        assert_eq!(inside.glare, 0.0);
    }
}
