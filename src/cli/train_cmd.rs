//! `balltrack train`: train the colour classifier from patches and/or annotated frames, optionally
//! with hard negative mining; `balltrack lut`: compile and check colour table files.

use anyhow::{bail, Context, Result};
use balltrack::frames::{self, DecodeOptions};
use balltrack::training::mining::{self, LabelledFrame, Round};
use balltrack::training::samples::{CircleLabelling, ColourSet};
use balltrack::training::{self, Agreement, TrainParams, TrainReport};
use balltrack::truth::{self, TruthEntry};
use balltrack::vision::image::PixelFormat;
use balltrack::vision::lut::{tables_from_bytes, tables_to_bytes, ColourSpace, ColourTable};
use balltrack::vision::svm::{default_model, SvmModel};
use clap::{Args, Subcommand, ValueEnum};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Ball patches: image files or directories of them (every pixel is ball).
    #[arg(long, num_args = 1.., value_name = "DIR_OR_FILES")]
    pub ball: Vec<PathBuf>,
    /// Background patches: image files or directories of them (every pixel is background).
    #[arg(long, num_args = 1.., value_name = "DIR_OR_FILES")]
    pub background: Vec<PathBuf>,
    /// Annotated frames (directory, recording or stream): ball pixels from inside the truth circles,
    /// background from the rest of the frame. Needs --truth.
    #[arg(long, value_name = "FRAMES")]
    pub frames: Option<PathBuf>,
    /// Hard negative mining on these frames (needs --truth): track, take the false-positive pixels,
    /// retrain, for --rounds rounds.
    #[arg(long, value_name = "FRAMES_DIR")]
    pub mine: Option<PathBuf>,
    /// Truth file (the format of `eval --truth`) for --frames and --mine.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Mining rounds.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// SVM regularisation (2015: 30).
    #[arg(long, default_value_t = 30.0)]
    pub c: f64,
    /// RBF width over RGB scaled to [0, 1] (2015: 4).
    #[arg(long, default_value_t = 4.0)]
    pub gamma: f64,
    /// Do not balance the classes (by default both weigh the same in total, whatever their pixel counts).
    #[arg(long)]
    pub no_balance: bool,
    /// At most this many distinct colours per class (more are merged into lookup-table cells, then the
    /// most frequent are kept).
    #[arg(long, default_value_t = 4000)]
    pub max_colours: usize,
    /// Cross-validation folds (0: none).
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Ball pixels lie inside this fraction of the truth radius.
    #[arg(long, default_value_t = 0.7)]
    pub ball_inside: f64,
    /// Background pixels lie beyond this multiple of the truth radius (plus 3 px).
    #[arg(long, default_value_t = 1.3)]
    pub background_outside: f64,
    /// The model to compare with (label agreement, and tracking on the --mine frames). Default: the
    /// bundled 2015 model.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Also measure label agreement with --compare over every pixel of these frames.
    #[arg(long, num_args = 1.., value_name = "FRAMES")]
    pub agree_on: Vec<PathBuf>,
    /// Where to write the model (JSON, the layout of the 2015 model.json). A colour table file is
    /// written beside it with the extension .lut unless --no-lut.
    #[arg(long)]
    pub out: PathBuf,
    /// Do not write the colour table file.
    #[arg(long)]
    pub no_lut: bool,
    /// Colour spaces to compile into the table file (default: all three; on the board, name only the
    /// camera's: a model with thousands of support vectors takes about a minute per table there).
    #[arg(long, value_enum, num_args = 1..)]
    pub lut_space: Vec<SpaceArg>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The model file: the fields the tracker reads plus, as in the 2015 model.json, what it is.
#[derive(Serialize)]
struct ModelFile<'a> {
    #[serde(flatten)]
    model: &'a SvmModel,
    classes: usize,
    input: &'static str,
    decision: &'static str,
    n_support: [usize; 2],
    n_train_pixels: u64,
    source: String,
}

#[derive(Serialize)]
struct Report {
    training: TrainReport,
    mining: Vec<Round>,
    compared_with: String,
    compare_rounds: Option<Round>,
    agreement: Option<Agreement>,
    model: String,
    lut: Option<String>,
}

/// Every pixel of the images at these paths (files or directories), into one set.
fn patches(paths: &[PathBuf], what: &str) -> Result<ColourSet> {
    let mut set = ColourSet::new();
    for p in paths {
        let one = ColourSet::from_images(p).with_context(|| format!("--{what} {}", p.display()))?;
        set.merge(&one);
    }
    Ok(set)
}

/// The frames of a source that have a truth entry, decoded as the tracker decodes them.
fn labelled_frames(path: &Path, truth: &[TruthEntry], what: &str) -> Result<Vec<LabelledFrame>> {
    let (out, unlabelled) = mining::labelled_frames(path, truth)
        .with_context(|| format!("--{what} {}", path.display()))?;
    if out.is_empty() {
        bail!(
            "--{what} {}: none of its {unlabelled} frames has an entry in the truth file",
            path.display()
        );
    }
    if unlabelled > 0 {
        eprintln!(
            "--{what} {}: {} labelled frames used, {unlabelled} without a truth entry skipped",
            path.display(),
            out.len()
        );
    }
    Ok(out)
}

fn print_round(label: &str, r: &Round) {
    let err = r
        .err_p50
        .map(|e| format!("{e:.2} px"))
        .unwrap_or_else(|| "-".into());
    eprintln!(
        "{label:<10} detected {}/{}  false detections {}/{}  false-positive pixels {}  support vectors {}  centre error p50 {err}",
        r.true_detections, r.present, r.false_detections, r.frames, r.false_positive_pixels, r.support_vectors
    );
}

pub fn train(a: &TrainArgs) -> Result<ExitCode> {
    let (params, labelling, truth) = checked(a)?;
    let mut ball = patches(&a.ball, "ball")?;
    let mut background = patches(&a.background, "background")?;
    if let (Some(dir), Some(t)) = (&a.frames, &truth) {
        for f in labelled_frames(dir, t, "frames")? {
            labelling.add_frame(&f.image, &f.truth, &mut ball, &mut background);
        }
    }
    let compare = match &a.compare {
        Some(p) => SvmModel::load(p)?,
        None => default_model(),
    };
    let compare_name = a
        .compare
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "bundled 2015 model".into());

    eprintln!(
        "training on {} ball pixels ({} colours) and {} background pixels ({} colours), C {} gamma {}{}",
        ball.pixels(),
        ball.distinct(),
        background.pixels(),
        background.distinct(),
        a.c,
        a.gamma,
        if params.balanced { ", classes balanced" } else { "" }
    );
    let (model, report, rounds, compare_round) = match (&a.mine, &truth) {
        (Some(dir), Some(t)) => {
            let frames = labelled_frames(dir, t, "mine")?;
            let (cr, _) = mining::score_round(0, &compare, &frames, &labelling);
            print_round("compared", &cr);
            let (m, r, log) = mining::mine(
                &ball,
                &background,
                &frames,
                &params,
                a.rounds,
                &labelling,
                |r| print_round(&format!("round {}", r.round), r),
            )?;
            (m, r, log, Some(cr))
        }
        _ => {
            let (m, r) = training::train(&ball, &background, &params)?;
            (m, r, Vec::new(), None)
        }
    };
    for n in &report.notes {
        eprintln!("note: {n}");
    }

    let agreement = agreement_on(&a.agree_on, &model, &compare)?;

    write_model(&a.out, &model, &report)?;
    let lut_path = (!a.no_lut).then(|| a.out.with_extension("lut"));
    if let Some(p) = &lut_path {
        // Compile what the file says, exactly as a run will read it.
        let written = SvmModel::load(&a.out)?;
        let spaces: Vec<ColourSpace> = if a.lut_space.is_empty() {
            ALL_SPACES.to_vec()
        } else {
            a.lut_space.iter().map(|&s| s.into()).collect()
        };
        write_tables(p, &written, &spaces)?;
    }

    let out = Report {
        training: report,
        mining: rounds,
        compared_with: compare_name,
        compare_rounds: compare_round,
        agreement,
        model: a.out.display().to_string(),
        lut: lut_path.map(|p| p.display().to_string()),
    };
    print_report(&out, a.json)?;
    Ok(ExitCode::SUCCESS)
}

/// The training settings, the labelling and the truth from the arguments, each checked.
fn checked(
    a: &TrainArgs,
) -> Result<(TrainParams, CircleLabelling, Option<Vec<truth::TruthEntry>>)> {
    let params = TrainParams {
        c: a.c,
        gamma: a.gamma,
        balanced: !a.no_balance,
        max_colours: a.max_colours,
        folds: a.folds,
        ..TrainParams::default()
    };
    params.validate()?;
    let labelling = CircleLabelling {
        ball_inside: a.ball_inside,
        background_outside: a.background_outside,
        ..CircleLabelling::default()
    };
    if !(a.ball_inside > 0.0 && a.ball_inside <= 1.0) {
        bail!("--ball-inside must be within (0, 1], got {}", a.ball_inside);
    }
    if !(a.background_outside >= 1.0 && a.background_outside <= 10.0) {
        bail!(
            "--background-outside must be within 1 ..= 10, got {}",
            a.background_outside
        );
    }
    let truth = match &a.truth {
        Some(p) => Some(truth::load(p)?),
        None if a.frames.is_some() || a.mine.is_some() => {
            bail!("--frames and --mine need --truth")
        }
        None => None,
    };
    if a.ball.is_empty() && a.background.is_empty() && a.frames.is_none() {
        bail!(
            "nothing to train on: give --ball and --background patches, or --frames with --truth"
        );
    }

    Ok((params, labelling, truth))
}

/// Agreement of `model` with `compare` over the pixels of the `--agree-on` inputs (none: `None`).
fn agreement_on(
    inputs: &[PathBuf],
    model: &SvmModel,
    compare: &SvmModel,
) -> Result<Option<Agreement>> {
    Ok(if inputs.is_empty() {
        None
    } else {
        let mut pixels = ColourSet::new();
        for p in inputs {
            let mut src = frames::open(
                p,
                DecodeOptions {
                    format: PixelFormat::Rgb24,
                    ..DecodeOptions::default()
                },
            )
            .with_context(|| format!("--agree-on {}", p.display()))?;
            while let Some(f) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
                match f {
                    Ok(f) => pixels.add_image(&f.image),
                    Err(e) => eprintln!(
                        "--agree-on {}: skipped {}: {}",
                        p.display(),
                        e.source_name,
                        e.message
                    ),
                }
            }
        }
        let mut ag = Agreement::default();
        ag.add(model, compare, &pixels);
        Some(ag)
    })
}

/// Prints what `train` did: one JSON object, or lines for people.
fn print_report(out: &Report, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        let t = &out.training;
        println!(
            "model {}: {} support vectors, {} solver iterations{}",
            out.model,
            t.support_vectors,
            t.iterations,
            if t.converged { "" } else { " (NOT converged)" }
        );
        println!(
            "trained on {} ball colours ({} px) and {} background colours ({} px); {} colours in both",
            t.ball_colours, t.ball_pixels, t.background_colours, t.background_pixels, t.conflicting_colours
        );
        println!("training accuracy {:.2} %", 100.0 * t.training_accuracy);
        if let Some(cv) = &t.cross_validation {
            println!(
                "{}-fold cross-validation over held-out colours: accuracy {:.2} %, ball recall {:.2} %, background recall {:.2} %, balanced {:.2} %",
                cv.folds,
                100.0 * cv.accuracy,
                100.0 * cv.ball_recall,
                100.0 * cv.background_recall,
                100.0 * cv.balanced_accuracy
            );
        }
        if let Some(ag) = &out.agreement {
            println!(
                "agreement with {} over {} pixels: {:.3} % (ball pixels: intersection over union {:.1} %)",
                out.compared_with,
                ag.pixels,
                100.0 * ag.rate(),
                100.0 * ag.ball_iou()
            );
        }
        if let Some(p) = &out.lut {
            println!("colour tables: {p}");
        }
    }
    Ok(())
}

fn write_model(path: &Path, model: &SvmModel, report: &TrainReport) -> Result<()> {
    let n_ball = model.dual_coef.iter().filter(|&&a| a > 0.0).count();
    let file = ModelFile {
        model,
        classes: 2,
        input: "rgb in [0,1]",
        decision:
            "f(x)=sum_i dual_coef[i]*exp(-gamma*|x-sv_i|^2)+intercept; class 1 (ball) iff f(x)>0",
        // scikit-learn orders by class: background (0), then ball (1).
        n_support: [model.dual_coef.len() - n_ball, n_ball],
        n_train_pixels: report.ball_pixels + report.background_pixels,
        source: format!(
            "balltrack {} train (SMO, C={}, gamma={})",
            env!("CARGO_PKG_VERSION"),
            model.c.unwrap_or(f64::NAN),
            model.gamma
        ),
    };
    let text = serde_json::to_string_pretty(&file)?;
    write_atomically(path, text.as_bytes())
}

/// Writes via a temporary file and a rename, so a crash or a full disk never leaves half a file.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("partial");
    let mut f =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

const ALL_SPACES: [ColourSpace; 3] = [
    ColourSpace::Rgb,
    ColourSpace::YCbCrFull,
    ColourSpace::YCbCrVideo,
];

fn write_tables(path: &Path, model: &SvmModel, spaces: &[ColourSpace]) -> Result<()> {
    let tables = ColourTable::build_all(model, spaces);
    let refs: Vec<&ColourTable> = tables.iter().collect();
    write_atomically(path, &tables_to_bytes(&refs))
}

#[derive(Args, Debug)]
pub struct LutArgs {
    #[command(subcommand)]
    pub command: LutCommand,
}

#[derive(Subcommand, Debug)]
pub enum LutCommand {
    /// Compile a model into a colour table file (all colour spaces, or the ones named).
    Build {
        /// The model (JSON). Default: the bundled 2015 model.
        #[arg(long)]
        model: Option<PathBuf>,
        /// The table file to write.
        #[arg(long)]
        out: PathBuf,
        /// Colour spaces to compile (default: all three).
        #[arg(long, value_enum, num_args = 1..)]
        space: Vec<SpaceArg>,
    },
    /// Check that a table file is intact and was compiled from this model (exit status 1 if not).
    Check {
        /// The model (JSON). Default: the bundled 2015 model.
        #[arg(long)]
        model: Option<PathBuf>,
        /// The table file.
        #[arg(long)]
        lut: PathBuf,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SpaceArg {
    /// 8-bit RGB (PNG frames).
    Rgb,
    /// Full-range YCbCr (JPEG and MJPEG frames).
    YcbcrFull,
    /// Video-range YCbCr (V4L2 YUYV capture).
    YcbcrVideo,
}

/// A colour space by the name `--space` takes.
fn space_name(s: ColourSpace) -> &'static str {
    match s {
        ColourSpace::Rgb => "rgb",
        ColourSpace::YCbCrFull => "ycbcr-full",
        ColourSpace::YCbCrVideo => "ycbcr-video",
    }
}

/// Colour spaces by their `--space` names, comma-separated.
fn space_names(spaces: impl IntoIterator<Item = ColourSpace>) -> String {
    spaces
        .into_iter()
        .map(space_name)
        .collect::<Vec<_>>()
        .join(", ")
}

impl From<SpaceArg> for ColourSpace {
    fn from(s: SpaceArg) -> Self {
        match s {
            SpaceArg::Rgb => ColourSpace::Rgb,
            SpaceArg::YcbcrFull => ColourSpace::YCbCrFull,
            SpaceArg::YcbcrVideo => ColourSpace::YCbCrVideo,
        }
    }
}

fn load_model(p: &Option<PathBuf>) -> Result<SvmModel> {
    Ok(match p {
        Some(p) => SvmModel::load(p)?,
        None => default_model(),
    })
}

pub fn lut(a: &LutArgs) -> Result<ExitCode> {
    match &a.command {
        LutCommand::Build { model, out, space } => {
            let m = load_model(model)?;
            let spaces: Vec<ColourSpace> = if space.is_empty() {
                ALL_SPACES.to_vec()
            } else {
                space.iter().map(|&s| s.into()).collect()
            };
            write_tables(out, &m, &spaces)?;
            println!(
                "{}: {} tables ({}) from model {:016x} ({} support vectors)",
                out.display(),
                spaces.len(),
                space_names(spaces.iter().copied()),
                m.fingerprint(),
                m.support_vectors.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        LutCommand::Check { model, lut } => {
            let m = load_model(model)?;
            let bytes = std::fs::read(lut).with_context(|| format!("reading {}", lut.display()))?;
            match tables_from_bytes(&bytes, Some(&m)) {
                Ok(t) => {
                    let spaces = space_names(t.iter().map(|t| t.space()));
                    println!(
                        "{}: ok, {} tables ({spaces}) compiled from model {:016x}",
                        lut.display(),
                        t.len(),
                        m.fingerprint()
                    );
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("{}: {e}", lut.display());
                    Ok(ExitCode::from(1))
                }
            }
        }
    }
}
