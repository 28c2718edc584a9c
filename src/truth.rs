//! Ground truth files and scoring, as `../shared/tools/baseline/score.py` defines them.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// One labelled frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthEntry {
    /// File name the label belongs to.
    #[serde(default)]
    pub file: Option<String>,
    /// Frame index, for recordings.
    #[serde(default)]
    pub frame: Option<u64>,
    /// Whether the ball is in the frame.
    pub present: bool,
    /// Centre column, px.
    pub x: Option<f64>,
    /// Centre row, px.
    pub y: Option<f64>,
    /// Radius, px.
    pub r: Option<f64>,
    /// What makes the frame hard.
    #[serde(default)]
    pub note: Option<String>,
}

/// A truth file that cannot be used. Each names the file; the cause is kept as the source.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// The file could not be read.
    #[error("cannot read truth file {path}")]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a JSON list of entries.
    #[error("truth file {path} is not valid")]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// The parser's message, with line and column.
        source: serde_json::Error,
    },
    /// An entry lacks what it needs.
    #[error("truth file {path}: entry {index} {problem}")]
    Entry {
        /// The file.
        path: std::path::PathBuf,
        /// 0-based entry.
        index: usize,
        /// What it lacks.
        problem: &'static str,
    },
}

/// Reads a truth file.
///
/// # Errors
/// [`TruthError`] naming the file and what is wrong with it.
pub fn load(path: &Path) -> Result<Vec<TruthEntry>, TruthError> {
    let text = std::fs::read_to_string(path).map_err(|source| TruthError::Read {
        path: path.into(),
        source,
    })?;
    let entries: Vec<TruthEntry> =
        serde_json::from_str(&text).map_err(|source| TruthError::Json {
            path: path.into(),
            source,
        })?;
    for (index, e) in entries.iter().enumerate() {
        let problem = if e.present && (e.x.is_none() || e.y.is_none() || e.r.is_none()) {
            "is present but lacks x, y or r"
        } else if e.file.is_none() && e.frame.is_none() {
            "has neither file nor frame"
        } else {
            continue;
        };
        return Err(TruthError::Entry {
            path: path.into(),
            index,
            problem,
        });
    }
    Ok(entries)
}

/// A detection to be scored: where it came from and what it found.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Frame index.
    pub frame: u64,
    /// Source name.
    pub source: String,
    /// `(x, y, r)` when detected.
    pub found: Option<(f64, f64, f64)>,
}

/// Scores, with the same keys as score.py's `--json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    /// Truth entries scored.
    pub frames: usize,
    /// Entries with the ball present.
    pub present: usize,
    /// TRUE / present.
    pub detection_rate: Option<f64>,
    /// FALSE / frames.
    pub false_rate: Option<f64>,
    /// Median centre error of TRUE detections, px.
    pub err_p50: Option<f64>,
    /// 90th percentile centre error, px.
    pub err_p90: Option<f64>,
    /// Median radius error, px.
    pub radius_err_p50: Option<f64>,
    /// TRUE detections (not in score.py's JSON).
    #[serde(skip)]
    pub true_detections: usize,
    /// FALSE detections (not in score.py's JSON).
    #[serde(skip)]
    pub false_detections: usize,
    /// One line per entry.
    #[serde(skip)]
    pub lines: Vec<String>,
}

/// numpy's default (linear) percentile.
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q / 100.0 * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    Some(v[lo] + (v[hi] - v[lo]) * (pos - lo as f64))
}

/// Scores detections against truth: TRUE when present and within max(3 px, r/2) of the centre.
pub fn score(truth: &[TruthEntry], dets: &[Detection]) -> Score {
    let (mut n_true, mut n_false) = (0usize, 0usize);
    let (mut errs, mut rerrs, mut lines) = (Vec::new(), Vec::new(), Vec::new());
    for t in truth {
        let by_source = t
            .file
            .as_ref()
            .and_then(|f| dets.iter().find(|d| &d.source == f));
        let d = by_source.or_else(|| t.frame.and_then(|f| dets.iter().find(|d| d.frame == f)));
        let name = t
            .file
            .clone()
            .unwrap_or_else(|| format!("frame {}", t.frame.unwrap_or(0)));
        let outcome = match (d.and_then(|d| d.found), t.present) {
            (None, true) => "miss".to_string(),
            (None, false) => "ok (absent)".to_string(),
            (Some(_), false) => {
                n_false += 1;
                "FALSE (ball absent)".to_string()
            }
            (Some((x, y, r)), true) => {
                let (tx, ty, tr) = (t.x.unwrap_or(0.0), t.y.unwrap_or(0.0), t.r.unwrap_or(0.0));
                let err = (x - tx).hypot(y - ty);
                if err <= (0.5 * tr).max(3.0) {
                    n_true += 1;
                    errs.push(err);
                    rerrs.push((r - tr).abs());
                    format!("TRUE  err {err:.2} px, r {r:.1} vs {tr:.1}")
                } else {
                    n_false += 1;
                    format!("FALSE err {err:.1} px")
                }
            }
        };
        lines.push(format!(
            "  {name:<22} {outcome}{}",
            if d.is_none() { " (no row)" } else { "" }
        ));
    }
    let present = truth.iter().filter(|t| t.present).count();
    let r4 = |v: f64| (v * 1e4).round() / 1e4;
    let r3 = |v: Option<f64>| v.map(|v| (v * 1e3).round() / 1e3);
    Score {
        frames: truth.len(),
        present,
        detection_rate: (present > 0).then(|| r4(n_true as f64 / present as f64)),
        false_rate: (!truth.is_empty()).then(|| r4(n_false as f64 / truth.len() as f64)),
        err_p50: r3(percentile(&errs, 50.0)),
        err_p90: r3(percentile(&errs, 90.0)),
        radius_err_p50: r3(percentile(&rerrs, 50.0)),
        true_detections: n_true,
        false_detections: n_false,
        lines,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_truth_file_is_a_typed_error_that_keeps_its_cause() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("truth.json");
        let e = load(&p).unwrap_err();
        assert!(
            matches!(&e, TruthError::Read { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
        );
        std::fs::write(
            &p,
            "[{\"frame\": 0, \"present\": false}, {\"frame\": 1, \"present\": true}]",
        )
        .unwrap();
        assert!(matches!(
            load(&p).unwrap_err(),
            TruthError::Entry { index: 1, .. }
        ));
        std::fs::write(&p, "{").unwrap();
        let e = load(&p).unwrap_err();
        assert!(std::error::Error::source(&e).is_some(), "{e}");
    }
}
