//! `balltrack track` and `balltrack eval`.

use super::session::{open_source, run_frames, warn_if_cut_short, Session};
use super::InputArgs;
use anyhow::{bail, Context, Result};
use balltrack::frames::Frame;
use balltrack::output::draw;
use balltrack::tracking::TrackResult;
use balltrack::training::verifier::PrPoint;
use balltrack::truth::{self, Detection};
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct TrackArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Where to write the CSV (default: standard output).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Also write every frame as a JPEG with the detection drawn into this directory.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Ground truth in the format of ../shared/data/*/truth.json.
    #[arg(long)]
    pub truth: PathBuf,
    /// Print the scores as one JSON object (with the precision-recall points).
    #[arg(long)]
    pub json: bool,
    /// Draw the precision-recall curve of the verifier's single-frame decisions (SVG): each frame's
    /// most likely candidate, reported at thresholds 0.02 .. 0.98 of its p_ball.
    #[arg(long, value_name = "FILE.svg")]
    pub pr_curve: Option<PathBuf>,
}

pub fn track(args: &TrackArgs) -> Result<ExitCode> {
    let mut session = Session::new(&args.input)?;
    let mut src = open_source(&args.input)?;
    let cut = warn_if_cut_short(src.as_ref(), &args.input);
    if let Some(dir) = &args.overlay {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating --overlay directory {}", dir.display()))?;
    }
    let out: Box<dyn Write> = match &args.output {
        Some(p) => Box::new(
            std::fs::File::create(p)
                .with_context(|| format!("creating --output {}", p.display()))?,
        ),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut csv = csv::Writer::from_writer(std::io::BufWriter::new(out));
    let bar = match (src.info().len, args.output.is_some()) {
        (Some(n), true) if n > 1 => indicatif::ProgressBar::new(n as u64),
        _ => indicatif::ProgressBar::hidden(),
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let stats = run_frames(
        &mut session,
        src.as_mut(),
        args.input.max_frames,
        |frame, res, rec| {
            csv.serialize(rec).context("writing the CSV")?;
            if let (Some(dir), Some(frame)) = (&args.overlay, frame) {
                write_overlay(dir, frame, res)?;
            }
            bar.inc(1);
            Ok(())
        },
    )?;
    csv.flush().context("writing the CSV")?;
    bar.finish_and_clear();
    let missing = match cut {
        Some(c) => format!(", {} missing (recording cut short)", c.indexed - c.replayed),
        None => String::new(),
    };
    eprintln!(
        "balltrack: {} frames, {} with the ball, {} skipped{missing}",
        stats.frames, stats.detected, stats.skipped
    );
    if let Some(path) = &args.output {
        eprintln!("balltrack: the CSV is {}", path.display());
    }
    if let Some(dir) = &args.overlay {
        eprintln!("balltrack: the overlays are in {}/", dir.display());
    }
    if stats.frames > 0 && stats.skipped == stats.frames {
        // Like `bench`: a run that decoded nothing tracked nothing, whatever the CSV says.
        eprintln!(
            "balltrack: error: no frame of {} could be decoded (every row is `skipped`)",
            args.input.input.display()
        );
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

fn write_overlay(dir: &Path, frame: &Frame, res: &TrackResult) -> Result<()> {
    let rgb = frame.image.to_rgb();
    let mut img = image::RgbImage::from_raw(rgb.width as u32, rgb.height as u32, rgb.data)
        .context("overlay buffer")?;
    let s = res.searched;
    let (x, y, w, h) = (s.x as f64, s.y as f64, s.w as f64, s.h as f64);
    draw::rect(&mut img, x, y, w, h, [80, 80, 255]);
    if let Some(c) = res.raw {
        let (x, y) = (c.x as f64, c.y as f64);
        draw::circle(&mut img, x, y, c.r as f64, [0, 255, 0]);
        draw::cross(&mut img, x, y, 3, [0, 255, 0]);
    }
    if let Some(f) = res.filtered {
        let (x, y) = (f.x as f64, f.y as f64);
        draw::circle(&mut img, x, y, 2.0, [255, 255, 0]);
        draw::cross(&mut img, x, y, 3, [255, 255, 0]);
    }
    let stem = Path::new(&frame.source)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| format!("frame_{:05}", frame.index));
    let path = dir.join(format!("{stem}.jpg"));
    img.save_with_format(&path, image::ImageFormat::Jpeg)
        .with_context(|| format!("writing overlay {}", path.display()))
}

pub fn eval(args: &EvalArgs) -> Result<ExitCode> {
    let truth = truth::load(&args.truth)?;
    if truth.is_empty() {
        bail!("truth file {} has no entries", args.truth.display());
    }
    let mut session = Session::new(&args.input)?;
    let mut src = open_source(&args.input)?;
    warn_if_cut_short(src.as_ref(), &args.input);
    let mut dets = Vec::new();
    let mut best = Vec::new();
    run_frames(
        &mut session,
        src.as_mut(),
        args.input.max_frames,
        |_, res, rec| {
            let candidate = Detection {
                frame: rec.frame,
                source: rec.source.clone(),
                found: res.best.map(|c| (c.x as f64, c.y as f64, c.r as f64)),
            };
            best.push((candidate, res.best.map_or(0.0, |c| c.p_ball)));
            let found = match (rec.x, rec.y, rec.r) {
                (Some(x), Some(y), Some(r)) => Some((x as f64, y as f64, r as f64)),
                _ => None,
            };
            dets.push(Detection {
                frame: rec.frame,
                source: rec.source.clone(),
                found,
            });
            Ok(())
        },
    )?;
    let s = truth::score(&truth, &dets);
    let pr = pr_points(&truth, &best);
    let threshold = session.tracker.detector().verifier().threshold;
    if let Some(svg) = &args.pr_curve {
        super::pr_plot::draw(
            svg,
            "verifier: precision vs recall per frame",
            &pr,
            threshold,
        )?;
    }
    if args.json {
        let mut v = serde_json::to_value(&s)?;
        v["pr_curve"] = serde_json::to_value(&pr)?;
        v["threshold"] = threshold.into();
        println!("{v}");
    } else {
        for l in &s.lines {
            println!("{l}");
        }
        let pct = |v: Option<f64>| {
            v.map(|v| format!("{:.1} %", v * 100.0))
                .unwrap_or("-".into())
        };
        let px = |v: Option<f64>| v.map(|v| format!("{v:.2} px")).unwrap_or("-".into());
        println!(
            "frames {}  present {}  detection {}  false {}  centre error p50 {} p90 {}  radius error p50 {}",
            s.frames,
            s.present,
            pct(s.detection_rate),
            pct(s.false_rate),
            px(s.err_p50),
            px(s.err_p90),
            px(s.radius_err_p50)
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The precision and recall of reporting each frame's most likely candidate when its `p_ball`
/// reaches a threshold, at thresholds 0.02 .. 0.98 (scored like [`truth::score`]): `best` holds
/// each frame's candidate with its `p_ball`.
fn pr_points(truth: &[truth::TruthEntry], best: &[(Detection, f32)]) -> Vec<PrPoint> {
    (1..50)
        .map(|i| {
            let t = i as f64 / 50.0;
            let dets: Vec<Detection> = best
                .iter()
                .map(|(d, q)| Detection {
                    found: d.found.filter(|_| *q as f64 >= t),
                    ..d.clone()
                })
                .collect();
            let s = truth::score(truth, &dets);
            let reported = s.true_detections + s.false_detections;
            PrPoint {
                threshold: t,
                precision: if reported == 0 {
                    1.0
                } else {
                    s.true_detections as f64 / reported as f64
                },
                recall: s.detection_rate.unwrap_or(0.0),
            }
        })
        .collect()
}
