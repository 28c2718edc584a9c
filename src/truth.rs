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

/// Reads a truth file.
///
/// # Errors
/// A message naming the file and what is wrong with it.
pub fn load(path: &Path) -> Result<Vec<TruthEntry>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read truth file {}: {e}", path.display()))?;
    let entries: Vec<TruthEntry> = serde_json::from_str(&text)
        .map_err(|e| format!("truth file {} is not valid: {e}", path.display()))?;
    for (i, e) in entries.iter().enumerate() {
        if e.present && (e.x.is_none() || e.y.is_none() || e.r.is_none()) {
            return Err(format!(
                "truth file {}: entry {i} is present but lacks x, y or r",
                path.display()
            ));
        }
        if e.file.is_none() && e.frame.is_none() {
            return Err(format!(
                "truth file {}: entry {i} has neither file nor frame",
                path.display()
            ));
        }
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
