//! Argument parsing and the subcommands. Raw arguments are parsed here and turned into validated
//! settings before anything is built.

mod bench;
#[cfg(feature = "v4l2")]
mod capture_cmd;
mod config_cmd;
mod convert;
mod gimbal_cmd;
mod laser_cmd;
mod locate_bin;
mod locate_cmd;
mod locate_log;
mod locate_tlog;
mod mavlink_cmd;
mod plot_cmd;
mod pr_plot;
mod run;
mod run_announce;
mod run_dir;
mod run_parts;
mod session;
mod sim_cmd;
mod startup_cmd;
mod sync_cmd;
mod track;
mod train_cmd;
mod verifier_cmd;

use anyhow::Result;
use balltrack::vision::detect::MAX_MIN_RADIUS_PX;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Finds the neon-pink ball in camera frames and recordings.
#[derive(Parser, Debug)]
#[command(name = "balltrack", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Track the ball through frames and write one CSV row per frame (exit status 2 when no frame
    /// could be decoded).
    Track(track::TrackArgs),
    /// Score the tracker against a ground-truth file.
    Eval(track::EvalArgs),
    /// Time the pipeline per stage on recorded frames (single thread).
    Bench(bench::BenchArgs),
    /// Turn image files or a stream into a recording (YUYV or MJPEG payloads with an index).
    Convert(convert::ConvertArgs),
    /// Drive the laser gimbal's servos: sweep, center, park, set.
    Gimbal(gimbal_cmd::GimbalArgs),
    /// Fly a virtual flight (--scenario FILE), or run the pointing law's simulation; print the figures.
    Sim(gimbal_cmd::SimArgs),
    /// Read the UT390B laser rangefinder: single shots or rapid fire, one JSON object per reading.
    Laser(laser_cmd::LaserArgs),
    /// Run a UT390B simulator on a pseudo-terminal (prints its path) for trying `laser` without the device.
    LaserSim(laser_cmd::LaserSimArgs),
    /// The onboard program: camera, tracker, pointing loop, servos, laser and logs, from a config file.
    Run(run::RunArgs),
    /// The Pixhawk over MAVLink: `mavlink --port PATH|udp:HOST:PORT|udpin:ADDR:PORT status` prints what the link sees.
    Mavlink(mavlink_cmd::MavlinkArgs),
    /// Configuration files: `config check FILE`.
    Config(config_cmd::ConfigArgs),
    /// Locate the ball in the body, vehicle and inertial frames (with covariance) from a run's frames.csv
    /// and a Pixhawk attitude log (fails, writing nothing, when no record can be located).
    Locate(locate_cmd::LocateArgs),
    /// Draw a flight at a glance (SVG): the ball in the image, seen from above, and the laser distance.
    Plot(plot_cmd::PlotArgs),
    /// Train the colour classifier (RBF SVM) from patches or annotated frames, with hard negative mining.
    Train(train_cmd::TrainArgs),
    /// Rebuild the candidate verifier (the model that says "no ball") from labelled frames, with
    /// grouped cross-validation and its precision-recall curve.
    TrainVerifier(verifier_cmd::VerifierArgs),
    /// Colour table files: `lut build` compiles a model, `lut check` verifies a file against its model.
    Lut(train_cmd::LutArgs),
    /// Find the Pixhawk power LED's turn-on in a start-up recording: LED frame, on-time, Pixhawk time zero.
    Sync(sync_cmd::SyncArgs),
    /// Make a synthetic start-up recording (a Pixhawk LED coming on at a known time, and an attitude
    /// log) from a recording, for trying `sync` and `locate` on a desktop.
    LedStartup(startup_cmd::StartupArgs),
    /// Record from a V4L2 camera: payloads exactly as delivered, with sequence numbers and timestamps.
    #[cfg(feature = "v4l2")]
    Record(capture_cmd::RecordArgs),
    /// List video devices with their formats, sizes and frame rates.
    #[cfg(feature = "v4l2")]
    Probe,
    /// Record from a V4L2 camera (not in this build: it needs `--features board`).
    #[cfg(not(feature = "v4l2"))]
    Record(NeedsBoard),
    /// List video devices (not in this build: it needs `--features board`).
    #[cfg(not(feature = "v4l2"))]
    Probe(NeedsBoard),
}

/// The arguments of a command this build lacks: taken as they come, so the user hears which build
/// has it rather than a complaint about its options.
#[cfg(not(feature = "v4l2"))]
#[derive(Args, Debug)]
struct NeedsBoard {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    _rest: Vec<String>,
}

/// The error for a camera command in a build without V4L2 capture.
#[cfg(not(feature = "v4l2"))]
fn needs_board(command: &str) -> Result<ExitCode> {
    anyhow::bail!(
        "`balltrack {command}` needs V4L2 capture, which this build does not have: build with \
         `cargo build --release --features board` (needs cmake, nasm and libclang-dev; see README \
         \"On the BeagleBone\")"
    )
}

/// Options shared by every command that reads frames.
#[derive(Args, Debug, Clone)]
pub struct InputArgs {
    /// A recording directory (from `record` or `convert`), a directory of .jpg/.png frames (sorted by
    /// name), one image, or an .mjpeg stream file.
    #[arg(long, short)]
    pub input: PathBuf,
    /// The SVM colour model (JSON, scikit-learn layout). Default: the bundled 2015 model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Colour tables compiled from --model by `balltrack lut build` (refused if stale).
    #[arg(long)]
    pub lut: Option<PathBuf>,
    /// The confirming colour model (JSON) instead of the bundled one (firmware/models/
    /// patches2015-all.json): it confirms --model, or the bundled 2015 model.
    #[arg(long, value_name = "MODEL.json")]
    pub confirm_model: Option<PathBuf>,
    /// The candidate verifier (JSON, from `balltrack train-verifier`). Default: the bundled one.
    #[arg(long)]
    pub verifier: Option<PathBuf>,
    /// The ball's diameter, metres: with --range, only the radii it can have are searched.
    #[arg(long, value_name = "METRES", requires = "range")]
    pub ball_diameter: Option<f64>,
    /// The nearest and farthest range the ball is expected at, metres (with --ball-diameter).
    #[arg(long, num_args = 2, value_names = ["NEAR", "FAR"], requires = "ball_diameter")]
    pub range: Option<Vec<f64>>,
    /// The camera's focal length in pixels at the frames' size (default: the C920's, scaled).
    #[arg(long, value_name = "PX")]
    pub focal_px: Option<f64>,
    /// Treat every frame as an independent image: no tracking state, no filter.
    #[arg(long)]
    pub stills: bool,
    /// Process at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Classify every frame as if in daylight: no correction of the colour tables for warm light
    /// (tungsten, a late sun) or a dim exposure, read from the frame's white patch.
    #[arg(long)]
    pub no_light_correction: bool,
    /// The smallest ball radius searched, pixels (default 3.5; under 5 a whole-frame search adds a
    /// pass at full resolution around the ball-coloured pixels).
    #[arg(long, value_name = "PX", value_parser = positive_px)]
    pub min_radius: Option<f32>,
    /// Search the full-resolution pass (radii under 5 px) over every pixel, not only around the
    /// pixels a half-resolution classification finds ball-coloured (for comparison).
    #[arg(long)]
    pub exhaustive_fine_pass: bool,
    /// ACQUIRE's budget per frame, millions of Cortex-A8 instructions (`[detector]
    /// acquire_budget_mi`; the BeagleBone's configuration sets 30): a whole-frame search that costs
    /// more is spread over a sweep of frames. 0 (the default) searches every ACQUIRE frame whole.
    #[arg(long, value_name = "MI", value_parser = budget_mi, conflicts_with = "stills")]
    pub acquire_budget: Option<f32>,
}

/// A budget in millions of instructions: a finite number >= 0.
fn budget_mi(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not a budget in millions of instructions (a number >= 0)"
        )),
    }
}

/// A radius floor in pixels: a finite number > 0, at most [`MAX_MIN_RADIUS_PX`].
fn positive_px(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= MAX_MIN_RADIUS_PX => Ok(v),
        _ => Err(format!(
            "{s:?} is not a radius in pixels (a number > 0 and at most {MAX_MIN_RADIUS_PX})"
        )),
    }
}

/// Parses the command line and runs the command.
pub fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Track(a) => track::track(&a),
        Command::Eval(a) => track::eval(&a),
        Command::Bench(a) => bench::bench(&a),
        Command::Convert(a) => convert::convert(&a),
        Command::Gimbal(a) => gimbal_cmd::gimbal(&a),
        Command::Sim(a) => gimbal_cmd::simulate(&a),
        Command::Laser(a) => laser_cmd::laser(&a),
        Command::LaserSim(a) => laser_cmd::laser_sim(&a),
        Command::Run(a) => run::run(&a),
        Command::Config(a) => config_cmd::config(&a),
        Command::Mavlink(a) => mavlink_cmd::mavlink(&a),
        Command::Sync(a) => sync_cmd::sync(&a),
        Command::LedStartup(a) => startup_cmd::led_startup(&a),
        Command::Train(a) => train_cmd::train(&a),
        Command::Locate(a) => locate_cmd::locate_cmd(&a),
        Command::Plot(a) => plot_cmd::plot(&a),
        Command::Lut(a) => train_cmd::lut(&a),
        Command::TrainVerifier(a) => verifier_cmd::train_verifier(&a),
        #[cfg(feature = "v4l2")]
        Command::Record(a) => capture_cmd::record_cmd(&a),
        #[cfg(feature = "v4l2")]
        Command::Probe => capture_cmd::probe(),
        #[cfg(not(feature = "v4l2"))]
        Command::Record(_) => needs_board("record"),
        #[cfg(not(feature = "v4l2"))]
        Command::Probe(_) => needs_board("probe"),
    }
}
