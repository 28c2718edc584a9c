//! The RBF support-vector colour classifier, exactly as scikit-learn evaluates it.
//!
//! `f(x) = sum_i dual_coef[i] * exp(-gamma * |x - sv_i|^2) + intercept`, with `x` the pixel's RGB scaled
//! to `[0, 1]`; `f > 0` means ball. This is the slow reference: the tracker only ever uses the
//! [`ColourTable`](super::lut::ColourTable) compiled from it.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Errors from loading or checking a model file.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read model file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The JSON is malformed or a field is missing or has the wrong type.
    #[error("model file {path} is not a valid SVM model: {source}")]
    Parse {
        /// The file.
        path: String,
        /// What serde said, naming the field.
        source: serde_json::Error,
    },
    /// The fields parse but do not describe a usable RBF SVM.
    #[error("model file {path} is inconsistent: {source}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        source: ModelProblem,
    },
}

/// What makes a model that parses unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelProblem {
    /// A device, or a file too big to be a model.
    #[error("not a regular file of at most {} MiB", MAX_MODEL_BYTES >> 20)]
    NotASmallFile,
    /// A kernel other than RBF.
    #[error("kernel is {0:?}, only \"rbf\" is supported")]
    Kernel(String),
    /// A kernel width that is not a positive number.
    #[error("gamma must be a positive number, got {0}")]
    Gamma(f64),
    /// No support vectors.
    #[error("support_vectors is empty")]
    NoSupportVectors,
    /// Support vectors and coefficients that do not pair up.
    #[error("{vectors} support_vectors but {coefs} dual_coef")]
    Lengths {
        /// Support vectors.
        vectors: usize,
        /// Dual coefficients.
        coefs: usize,
    },
    /// A NaN or an infinity.
    #[error("support_vectors, dual_coef and intercept must be finite numbers")]
    NotFinite,
}

/// The largest model file read (a model with 100,000 support vectors is about 10 MiB).
pub const MAX_MODEL_BYTES: u64 = 64 << 20;

/// A binary RBF SVM over RGB colours in `[0, 1]`, in the JSON layout of `../shared/data/svm/model.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SvmModel {
    /// Always `"rbf"`.
    pub kernel: String,
    /// RBF width: `exp(-gamma * d^2)`.
    pub gamma: f64,
    /// Support vectors, `[r, g, b]` in `[0, 1]`.
    pub support_vectors: Vec<[f64; 3]>,
    /// `y_i * alpha_i` for each support vector (scikit-learn's public `dual_coef_`).
    pub dual_coef: Vec<f64>,
    /// The bias term (scikit-learn's public `intercept_`).
    pub intercept: f64,
    /// Regularisation used for training, when known.
    #[serde(default, rename = "C", skip_serializing_if = "Option::is_none")]
    pub c: Option<f64>,
}

impl SvmModel {
    /// Reads and validates a model file.
    ///
    /// # Errors
    /// [`ModelError`] naming the file and the missing or bad field.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let p = path.display().to_string();
        let read_err = |source| ModelError::Read {
            path: p.clone(),
            source,
        };
        // A model is a small regular file: refuse a device (/dev/zero would never end) or a huge file.
        let meta = std::fs::metadata(path).map_err(read_err)?;
        if !meta.is_file() || meta.len() > MAX_MODEL_BYTES {
            return Err(ModelError::Invalid {
                path: p,
                source: ModelProblem::NotASmallFile,
            });
        }
        let text = std::fs::read_to_string(path).map_err(read_err)?;
        Self::from_json(&text, &p)
    }

    /// Parses and validates a model from JSON text; `origin` names it in errors.
    ///
    /// # Errors
    /// [`ModelError::Parse`] or [`ModelError::Invalid`].
    pub fn from_json(text: &str, origin: &str) -> Result<Self, ModelError> {
        let model: SvmModel = serde_json::from_str(text).map_err(|source| ModelError::Parse {
            path: origin.to_string(),
            source,
        })?;
        model.validate().map_err(|source| ModelError::Invalid {
            path: origin.to_string(),
            source,
        })?;
        Ok(model)
    }

    fn validate(&self) -> Result<(), ModelProblem> {
        if self.kernel != "rbf" {
            return Err(ModelProblem::Kernel(self.kernel.clone()));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return Err(ModelProblem::Gamma(self.gamma));
        }
        if self.support_vectors.is_empty() {
            return Err(ModelProblem::NoSupportVectors);
        }
        if self.support_vectors.len() != self.dual_coef.len() {
            return Err(ModelProblem::Lengths {
                vectors: self.support_vectors.len(),
                coefs: self.dual_coef.len(),
            });
        }
        let finite = self
            .support_vectors
            .iter()
            .flatten()
            .chain(&self.dual_coef)
            .all(|v| v.is_finite());
        if !finite || !self.intercept.is_finite() {
            return Err(ModelProblem::NotFinite);
        }
        Ok(())
    }

    /// The decision value for an RGB colour given in `[0, 1]`.
    pub fn decision(&self, rgb: [f64; 3]) -> f64 {
        let mut f = self.intercept;
        for (sv, a) in self.support_vectors.iter().zip(&self.dual_coef) {
            let d2 = (rgb[0] - sv[0]).powi(2) + (rgb[1] - sv[1]).powi(2) + (rgb[2] - sv[2]).powi(2);
            f += a * (-self.gamma * d2).exp();
        }
        f
    }

    /// The decision value for an 8-bit RGB colour.
    pub fn decision_u8(&self, rgb: [u8; 3]) -> f64 {
        self.decision([
            rgb[0] as f64 / 255.0,
            rgb[1] as f64 / 255.0,
            rgb[2] as f64 / 255.0,
        ])
    }

    /// True when the exact decision function calls this 8-bit colour ball.
    pub fn is_ball_u8(&self, rgb: [u8; 3]) -> bool {
        self.decision_u8(rgb) > 0.0
    }

    /// A stable 64-bit fingerprint of the model's numbers (FNV-1a over their bit patterns), stored in
    /// compiled tables so a stale table is never used with a changed model.
    pub fn fingerprint(&self) -> u64 {
        let vectors = self
            .support_vectors
            .iter()
            .zip(&self.dual_coef)
            .flat_map(|(sv, &a)| sv.iter().copied().chain(std::iter::once(a)));
        fingerprint_of([self.gamma, self.intercept].into_iter().chain(vectors))
    }
}

/// FNV-1a over the bit patterns of `values` (little-endian), the fingerprint of a model's numbers.
pub fn fingerprint_of(values: impl IntoIterator<Item = f64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

/// The 2015 model, shipped in the binary so the tracker runs with no files beside it.
pub const DEFAULT_MODEL_JSON: &str = include_str!("../../firmware/models/svm2015.json");

/// Loads the bundled 2015 model.
pub fn default_model() -> SvmModel {
    // The bundled file is checked by a unit test, so this cannot fail in a released build.
    SvmModel::from_json(DEFAULT_MODEL_JSON, "bundled svm2015.json")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The JSON of the bundled confirming model: every 2015 patch (skin, jacket, shirt, sky... as
/// background), C 30, gamma 4, balanced classes.
pub const CONFIRM_MODEL_JSON: &str = include_str!("../../firmware/models/patches2015-all.json");

/// Loads the bundled confirming model.
pub fn confirm_model() -> SvmModel {
    // Checked by a unit test, like the default model.
    SvmModel::from_json(CONFIRM_MODEL_JSON, "bundled patches2015-all.json")
        .unwrap_or_else(|e| panic!("{e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_confirming_model_loads() {
        let m = confirm_model();
        assert!(
            m.decision([0.69, 0.41, 0.55]) > 0.0,
            "a sunlit ball colour is ball"
        );
        assert!(m.decision([0.46, 0.38, 0.42]) < 0.0, "a skin colour is not");
    }

    #[test]
    fn bundled_model_loads_and_classifies_pink_and_grey() {
        let m = default_model();
        assert_eq!(m.support_vectors.len(), 26);
        assert!(m.is_ball_u8([250, 60, 160]), "neon pink must be ball");
        assert!(!m.is_ball_u8([128, 128, 128]), "grey must not be ball");
        assert!(!m.is_ball_u8([40, 90, 200]), "sky blue must not be ball");
    }

    #[test]
    fn missing_field_names_it() {
        let err = SvmModel::from_json(
            r#"{"kernel":"rbf","gamma":4,"support_vectors":[[0,0,0]]}"#,
            "x.json",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("dual_coef"), "{err}");
    }

    #[test]
    fn inconsistent_lengths_rejected() {
        let err = SvmModel::from_json(
            r#"{"kernel":"rbf","gamma":4,"support_vectors":[[0,0,0]],"dual_coef":[1,2],"intercept":0}"#,
            "x.json",
        )
        .unwrap_err();
        let lengths = ModelProblem::Lengths {
            vectors: 1,
            coefs: 2,
        };
        assert!(
            matches!(&err, ModelError::Invalid { source, .. } if *source == lengths),
            "{err}"
        );
    }

    #[test]
    fn bad_gamma_rejected() {
        let err = SvmModel::from_json(
            r#"{"kernel":"rbf","gamma":-1,"support_vectors":[[0,0,0]],"dual_coef":[1],"intercept":0}"#,
            "x.json",
        )
        .unwrap_err();
        assert!(err.to_string().contains("gamma"));
    }
}
