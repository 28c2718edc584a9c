//! `balltrack train-verifier`: rebuilds the candidate verifier from labelled frames.

use anyhow::{bail, Context, Result};
use balltrack::frames::decode_image_bytes;
use balltrack::training::verifier::{
    add_as_shot, build_as_shot, build_dataset, choose_thresholds, choose_tiny_threshold,
    class_totals, cross_validate, fit_logistic_weighted, folds_of, frame_figures, pr_curve,
    sample_weights, Dataset, FrameFigures, Instance, LabelledFrame, PrPoint, Search, Weighting,
    TINY_RADIUS_PX,
};
use balltrack::vision::detect::{Detector, DetectorConfig, FINE_MIN_RADIUS_PX};
use balltrack::vision::image::{Image, PixelFormat};
use balltrack::vision::verifier::{Bar, Verifier};
use clap::Args;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct VerifierArgs {
    /// A directory of labelled frames with its truth.json (repeat for several sets).
    #[arg(long = "set", required = true, value_name = "DIR")]
    pub sets: Vec<PathBuf>,
    /// A directory of real footage in quantity (e.g. the corpus's composites and ball-free frames,
    /// `scripts/corpus-composite.py`) with its truth.json, searched as it is with no re-makes;
    /// entries whose note names a source ("corpus SOURCE") are grouped by it (repeat for several).
    #[arg(long = "corpus", value_name = "DIR")]
    pub corpus: Vec<PathBuf>,
    /// A directory of background patches (.jpg) pasted into composites (e.g. the 2015 training
    /// patches); files named ball* are left out.
    #[arg(long, value_name = "DIR")]
    pub patches: Option<PathBuf>,
    /// Where to write the verifier (JSON).
    #[arg(long, short)]
    pub output: PathBuf,
    /// Folds of the grouped cross-validation (all variants of a frame in one fold).
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Seed of the variants, composites and folds.
    #[arg(long, default_value_t = 2015)]
    pub seed: u64,
    /// Also draw the out-of-fold precision-recall curve of the candidates (SVG).
    #[arg(long, value_name = "FILE.svg")]
    pub pr_curve: Option<PathBuf>,
    /// The colour model the candidates are found with (JSON; default: the bundled 2015 model). A
    /// verifier is trained for one colour model: track with the same.
    #[arg(long, value_name = "MODEL.json")]
    pub model: Option<PathBuf>,
    /// The confirming colour model (JSON) instead of the bundled one (see `track --confirm-model`).
    #[arg(long, value_name = "MODEL.json")]
    pub confirm_model: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also write every candidate (its image, label, out-of-fold p_ball and features) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub dump: Option<PathBuf>,
    /// Search the frames only as they are (no re-makes, no composites): with --dump, to look at the
    /// candidates of a labelled set; the model written is fitted on those alone.
    #[arg(long)]
    pub as_shot: bool,
    /// Weigh a source frame's candidates of one class as N at most (a long corpus video searched
    /// frame by frame then counts as much as a few of its frames; default: every candidate alike).
    #[arg(long, value_name = "N")]
    pub group_cap: Option<f64>,
    /// Give the shared labelled frames (with their re-makes) this fraction of each class's weight,
    /// the corpus the rest (default: in proportion to their candidates).
    #[arg(long, value_name = "F")]
    pub shared_share: Option<f64>,
}

/// Regularisation strengths tried; the one with the lowest out-of-fold log loss is kept.
const LAMBDAS: [f64; 3] = [1e-3, 1e-2, 1e-1];

#[derive(Serialize)]
struct Report {
    groups: usize,
    instances: usize,
    candidates: usize,
    ball_candidates: usize,
    lambda: f64,
    /// The written model's fingerprint (FNV-1a of its numbers).
    fingerprint: String,
    threshold: f64,
    weak_threshold: f64,
    /// The bar of candidates under `tiny_radius_px`.
    tiny_threshold: f64,
    tiny_radius_px: f64,
    /// Out of sample (grouped CV) at the operating point, by variant.
    out_of_sample: BTreeMap<String, FrameFigures>,
    /// The final model on its own training data, by variant.
    in_sample: BTreeMap<String, FrameFigures>,
    pr_curve: Vec<PrPoint>,
}

pub fn train_verifier(a: &VerifierArgs) -> Result<ExitCode> {
    check_args(a)?;
    let ds = candidates(a)?;
    let positives = ds.samples.iter().filter(|s| s.label).count();
    let weighting = Weighting {
        group_cap: a.group_cap,
        shared_share: a.shared_share,
    };
    let weights = sample_weights(&ds, weighting);
    let (mut model, oof, lambda) = fit(a, &ds, &weights);
    let (threshold, weak, tiny) = (model.threshold, model.weak_threshold, model.tiny_threshold);
    let fitted: Vec<f32> = ds
        .samples
        .iter()
        .map(|s| model.p_ball(&s.features))
        .collect();
    let report = Report {
        groups: ds.groups.len(),
        instances: ds.instances.len(),
        candidates: ds.samples.len(),
        ball_candidates: positives,
        lambda,
        fingerprint: format!("{:016x}", model.fingerprint()),
        threshold,
        weak_threshold: weak,
        tiny_threshold: tiny,
        tiny_radius_px: TINY_RADIUS_PX,
        out_of_sample: by_variant(&ds, &oof, model.bar()),
        in_sample: by_variant(&ds, &fitted, model.bar()),
        pr_curve: pr_curve(&ds, &oof),
    };
    model.trained = serde_json::json!({
        "by": "balltrack train-verifier",
        "sets": a.sets.iter().map(|p| file_name(p)).collect::<Vec<_>>(),
        "corpus": a.corpus.iter().map(|p| last_two(p)).collect::<Vec<_>>(),
        "seed": a.seed, "folds": a.folds, "lambda": lambda,
        "groups": report.groups, "candidates": report.candidates, "ball_candidates": positives,
    });
    if !weighting.is_default() {
        model.trained["weighting"] = serde_json::to_value(weighting)?;
    }
    model.validate().context("the trained verifier")?;
    let text = serde_json::to_string_pretty(&model)? + "\n";
    std::fs::write(&a.output, text).with_context(|| format!("writing {}", a.output.display()))?;
    if let Some(svg) = &a.pr_curve {
        super::pr_plot::draw(
            svg,
            "verifier, out of sample: candidates' precision vs recall",
            &report.pr_curve,
            threshold,
        )?;
    }
    if let Some(path) = &a.dump {
        dump(path, &ds, &oof, &folds_of(&ds.groups, a.folds, a.seed))?;
    }
    print_report(&report, a.json)?;
    Ok(ExitCode::SUCCESS)
}

fn check_args(a: &VerifierArgs) -> Result<()> {
    if a.folds < 2 {
        bail!("--folds must be at least 2, got {}", a.folds);
    }
    if a.group_cap.is_some_and(|c| c.is_nan() || c <= 0.0) {
        bail!("--group-cap must be positive");
    }
    if a.shared_share
        .is_some_and(|f| f.is_nan() || f <= 0.0 || f >= 1.0)
    {
        bail!("--shared-share must be between 0 and 1");
    }
    Ok(())
}

/// The candidates of every set, labelled: the labelled frames with their re-makes (or as shot),
/// then the corpus's frames as shot. Both kinds must be there.
fn candidates(a: &VerifierArgs) -> Result<Dataset> {
    let mut frames = Vec::new();
    for dir in &a.sets {
        frames.extend(load_set(dir)?);
    }
    let patches = match &a.patches {
        Some(d) => load_patches(d)?,
        None => Vec::new(),
    };
    eprintln!(
        "balltrack: {} labelled frames, {} patches; making variants and composites",
        frames.len(),
        patches.len()
    );
    // The same candidates in every build, so that either rebuilds the bundled verifier to the byte.
    let mut det = Detector::new(
        DetectorConfig {
            min_radius_px: FINE_MIN_RADIUS_PX,
            ..DetectorConfig::default()
        },
        balltrack::config::load_classifier_confirmed(
            a.model.as_deref(),
            None,
            a.confirm_model.as_deref(),
        )?,
    );
    let bar = indicatif::ProgressBar::new(frames.len() as u64);
    let ds = if a.as_shot {
        build_as_shot(&frames, &mut det)
    } else {
        build_dataset(&frames, &patches, &mut det, a.seed, |i| {
            bar.set_position(i as u64)
        })
    };
    bar.finish_and_clear();
    let mut ds = ds;
    for dir in &a.corpus {
        let frames = load_set(dir)?;
        eprintln!(
            "balltrack: {} frames of {} searched as shot",
            frames.len(),
            dir.display()
        );
        let bar = indicatif::ProgressBar::new(frames.len() as u64);
        add_as_shot(&mut ds, &frames, &mut det, |i| bar.set_position(i as u64));
        bar.finish_and_clear();
    }
    let positives = ds.samples.iter().filter(|s| s.label).count();
    if positives == 0 || positives == ds.samples.len() {
        bail!(
            "the sets gave {positives} ball candidates of {}: both kinds are needed",
            ds.samples.len()
        );
    }
    Ok(ds)
}

/// The model with the regularisation of the lowest out-of-fold log loss, its operating points
/// chosen on the out-of-fold scores; with those scores and the regularisation.
fn fit(a: &VerifierArgs, ds: &Dataset, weights: &[f64]) -> (Verifier, Vec<f32>, f64) {
    let (lambda, oof, _) = LAMBDAS
        .iter()
        .map(|&l| {
            let oof = cross_validate(ds, weights, a.folds, a.seed, l);
            let loss = log_loss(ds, weights, &oof);
            (l, oof, loss)
        })
        .min_by(|x, y| x.2.total_cmp(&y.2))
        .expect("LAMBDAS is not empty");
    let (threshold, weak) = choose_thresholds(ds, &oof);
    let tiny = choose_tiny_threshold(ds, &oof, threshold);
    let all: Vec<_> = ds.samples.iter().collect();
    let mut model = fit_logistic_weighted(&all, weights, lambda);
    model.threshold = threshold;
    model.weak_threshold = weak;
    model.tiny_radius_px = TINY_RADIUS_PX;
    model.tiny_threshold = tiny;
    (model, oof, lambda)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The last two components of a path (`test/with`): where a corpus set came from, without the
/// machine's own directories.
fn last_two(p: &Path) -> String {
    let parts: Vec<String> = p
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

/// The out-of-fold log loss, each class weighing one half, its samples weighed as in the fit.
fn log_loss(ds: &Dataset, weights: &[f64], p: &[f32]) -> f64 {
    let (pos, neg) = class_totals(ds.samples.iter(), weights);
    ds.samples
        .iter()
        .zip(p)
        .zip(weights)
        .map(|((s, &q), w)| {
            let q = (q as f64).clamp(1e-6, 1.0 - 1e-6);
            if s.label {
                -q.ln() * w / pos
            } else {
                -(1.0 - q).ln() * w / neg
            }
        })
        .sum()
}

/// Whole-frame figures by variant ("ALL" for every variant, "window" for the window searches).
/// Whole-frame searches at `t`; window searches (a track continued) at `t`'s bar for any size.
fn by_variant(ds: &Dataset, p: &[f32], t: Bar) -> BTreeMap<String, FrameFigures> {
    let mut names: Vec<&str> = ds.instances.iter().map(|i| i.variant.as_str()).collect();
    names.sort();
    names.dedup();
    let whole = |i: &Instance| i.search == Search::Whole;
    let mut out: BTreeMap<String, FrameFigures> = names
        .into_iter()
        .map(|n| {
            (
                n.to_string(),
                frame_figures(ds, p, t, |i| whole(i) && i.variant == n),
            )
        })
        .collect();
    out.insert("ALL".into(), frame_figures(ds, p, t, whole));
    // The frames as they were shot, set by set.
    let set = |i: &Instance| {
        ds.groups[i.group]
            .split('/')
            .next()
            .unwrap_or("")
            .to_string()
    };
    let mut sets: Vec<String> = ds.instances.iter().map(set).collect();
    sets.sort();
    sets.dedup();
    for name in sets {
        let f = frame_figures(ds, p, t, |i| {
            whole(i) && i.variant == "original" && set(i) == name
        });
        out.insert(format!("original, {name}"), f);
    }
    let flat = Bar::flat(t.p);
    out.insert("window".into(), frame_figures(ds, p, flat, |i| !whole(i)));
    out
}

fn print_report(r: &Report, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(r)?);
        return Ok(());
    }
    println!(
        "{} frames, {} images searched, {} candidates ({} of them the ball); lambda {}",
        r.groups, r.instances, r.candidates, r.ball_candidates, r.lambda
    );
    println!("fingerprint {}", r.fingerprint);
    println!(
        "operating point p_ball >= {:.2}; confirmed over time >= {:.2}; under {} px of radius >= {:.2}",
        r.threshold, r.weak_threshold, r.tiny_radius_px, r.tiny_threshold
    );
    println!(
        "{:<26} {:>22} {:>22}",
        "variant", "out of sample det/false", "in sample det/false"
    );
    for (name, o) in &r.out_of_sample {
        let i = &r.in_sample[name];
        let pct = |f: &FrameFigures| {
            format!(
                "{:5.1} % / {:4.1} %",
                100.0 * f.detection_rate(),
                100.0 * f.false_rate()
            )
        };
        println!("{name:<26} {:>22} {:>22}", pct(o), pct(i));
    }
    Ok(())
}

fn load_set(dir: &Path) -> Result<Vec<LabelledFrame>> {
    let truth_path = dir.join("truth.json");
    let truth = balltrack::truth::load(&truth_path)?;
    let set = file_name(dir);
    let mut out = Vec::new();
    for e in truth {
        let Some(file) = &e.file else {
            bail!("{}: an entry has no \"file\"", truth_path.display());
        };
        let path = dir.join(file);
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let rgb = decode_image_bytes(&bytes, PixelFormat::Rgb24)
            .with_context(|| path.display().to_string())?;
        let ball = match (e.present, e.x, e.y, e.r) {
            (true, Some(x), Some(y), Some(r)) => Some((x as f32, y as f32, r as f32)),
            _ => None,
        };
        // A corpus frame belongs to its source (a video, a photo), whatever its file is called.
        let group = match e.note.as_deref().and_then(|n| n.strip_prefix("corpus ")) {
            Some(source) => format!("corpus/{}", without_frame_number(source)),
            None => format!("{set}/{file}"),
        };
        out.push(LabelledFrame { group, rgb, ball });
    }
    Ok(out)
}

/// A corpus note's source without the frame of a video it names (`bikes.mp4 frame 12`).
fn without_frame_number(source: &str) -> &str {
    match source.rsplit_once(" frame ") {
        Some((video, n)) if n.bytes().all(|b| b.is_ascii_digit()) => video,
        _ => source,
    }
}

fn load_patches(dir: &Path) -> Result<Vec<Image>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading --patches {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = file_name(p);
            name.ends_with(".jpg") && !name.starts_with("ball")
        })
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| {
            let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
            decode_image_bytes(&bytes, PixelFormat::Rgb24).with_context(|| p.display().to_string())
        })
        .collect()
}

/// The kind of the pasted distractor a candidate's centre lies on (within its radius), if any.
fn pasted_under(i: &Instance, x: f32, y: f32) -> String {
    i.pasted
        .iter()
        .find(|(_, (px, py, r))| (x - px).hypot(y - py) <= r.max(3.0) * 1.5)
        .map(|(k, _)| format!("{k:?}").to_lowercase())
        .unwrap_or_default()
}

/// One row per candidate; an image without any candidate gets one row with the candidate's
/// columns empty, so that every image searched is counted.
fn dump(path: &Path, ds: &Dataset, oof: &[f32], fold: &[usize]) -> Result<()> {
    use balltrack::vision::verifier::FEATURE_NAMES;
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    let mut head = vec![
        "image", "frame", "fold", "variant", "search", "present", "truth_r", "label", "p_oof",
    ];
    head.extend(FEATURE_NAMES);
    head.extend(["x", "y", "pasted"]);
    w.write_record(&head)?;
    let image = |n: usize| {
        let i = &ds.instances[n];
        vec![
            n.to_string(),
            ds.groups[i.group].clone(),
            fold[i.group].to_string(),
            i.variant.clone(),
            format!("{:?}", i.search).to_lowercase(),
            (i.present as u8).to_string(),
            i.truth_r.map(|r| format!("{r:.2}")).unwrap_or_default(),
        ]
    };
    let mut has = vec![false; ds.instances.len()];
    for (s, p) in ds.samples.iter().zip(oof) {
        has[s.instance] = true;
        let mut row = image(s.instance);
        row.extend([(s.label as u8).to_string(), format!("{p:.4}")]);
        row.extend(s.features.values.iter().map(|v| format!("{v:.4}")));
        row.extend([format!("{:.1}", s.x), format!("{:.1}", s.y)]);
        row.push(pasted_under(&ds.instances[s.instance], s.x, s.y));
        w.write_record(&row)?;
    }
    for n in (0..ds.instances.len()).filter(|&n| !has[n]) {
        let mut row = image(n);
        row.resize(head.len(), String::new());
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}
