//! `balltrack bench`: per-stage timings on recorded frames, single thread.
//!
//! Frames are streamed from the input on every pass (never all held in memory), so "decode" is the
//! source's own cost: reading and decoding a JPEG, or wrapping a YUYV payload. On ARM the same command
//! brackets work with the no-op marker syscalls the qemu instruction counter listens for (`--roi`).

use super::session::{open_source, Session};
use super::InputArgs;
use anyhow::{bail, Context, Result};
use balltrack::frames::DecodeRequest;
use balltrack::geometry::cue::CueView;
use balltrack::icount as roi;
use balltrack::tracking::{CueGate, TrackState};
use balltrack::truth::percentile;
use balltrack::vision::detect::{Probe, Stage};
use clap::{Args, ValueEnum};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Passes over the frames (at least 1); per frame the median pass is taken.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub repeat: u32,
    /// Print the results as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Instruction-counter regions: one per frame (decode + vision), or one per stage.
    #[arg(long, value_enum, default_value_t = RoiMode::Frame)]
    pub roi: RoiMode,
    /// Write one line per region (`pass,frame,state,stage`), in order, for matching the counter's log.
    #[arg(long)]
    pub roi_map: Option<PathBuf>,
    /// Every frame in ACQUIRE, as after a loss: the tracker forgets the ball after each frame but not
    /// how far its sweep of the frame has gone, so with a budget in force (`--acquire-budget`) the
    /// frames go through the sweep's bands in turn (unlike --stills, which searches each frame whole).
    #[arg(long, conflicts_with = "stills")]
    pub acquire_sweep: bool,
    /// A fresh formation cue on every frame, `X,Y,R,SIGMA` (px: the ball's expected centre and
    /// radius, one standard deviation of the centre), gated at 4 standard deviations as `run`'s
    /// `[cue]` does by default: what ACQUIRE costs while the cue is fresh.
    #[arg(long, value_name = "X,Y,R,SIGMA", value_parser = cue_gate)]
    pub cue: Option<CueGate>,
}

/// `--cue X,Y,R,SIGMA`.
fn cue_gate(s: &str) -> Result<CueGate, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s}: {e}"))?;
    match v[..] {
        [x, y, r, sigma_px] if v.iter().all(|v| v.is_finite()) && r > 0.0 && sigma_px > 0.0 => {
            let defaults = balltrack::config::cue::CueConfig::default();
            Ok(CueGate {
                view: CueView {
                    x,
                    y,
                    r: Some(r),
                    sigma_px,
                    range_m: f64::NAN,
                },
                sigmas: defaults.gate_sigmas,
                outside_p_ball: defaults.outside_p_ball,
            })
        }
        _ => Err(format!("{s}: four numbers X,Y,R,SIGMA, R and SIGMA > 0")),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RoiMode {
    Frame,
    Stages,
}

/// Times the stages of one frame and, in `Stages` mode, marks each as a counter region.
struct StageTimer {
    current: Option<(Stage, Instant)>,
    totals: BTreeMap<Stage, f64>,
    per_stage_roi: bool,
    labels: Vec<&'static str>,
}

impl Probe for StageTimer {
    fn stage(&mut self, stage: Stage) {
        self.end();
        if self.per_stage_roi {
            self.labels.push(stage.name());
            roi::start();
        }
        self.current = Some((stage, Instant::now()));
    }
    fn end(&mut self) {
        if let Some((s, t)) = self.current.take() {
            *self.totals.entry(s).or_default() += t.elapsed().as_secs_f64() * 1e6;
            if self.per_stage_roi {
                roi::stop();
            }
        }
    }
}

const STAGES: [&str; 8] = [
    "decode",
    "classify",
    "morphology",
    "blur",
    "hough",
    "refine",
    "filter",
    "total",
];

/// What the passes measured: per frame, per stage, one value per pass.
struct Samples {
    /// `values[frame][stage]`: one value per pass, µs.
    values: Vec<Vec<Vec<f64>>>,
    /// The tracker state of each frame (last pass).
    states: Vec<TrackState>,
    /// `WxH` of the frames.
    size: String,
    /// One line per counter region, in order.
    map: Vec<String>,
    /// Which decoder decoded the frames, and how.
    decoder: &'static str,
    /// Frames decoded at a reduced scale (ACQUIRE), as a window (TRACK) and whole, last pass.
    paths: [usize; 3],
    /// The first frame of the first pass that reported the ball.
    first_found: Option<usize>,
    /// Frames ACQUIRE takes to sweep a whole frame of this size (1: searched whole every frame).
    sweep: usize,
}

pub fn bench(args: &BenchArgs) -> Result<ExitCode> {
    let repeat = args.repeat as usize;
    let mut session = Session::new(&args.input)?;
    let mut samples = Samples {
        values: Vec::new(),
        states: Vec::new(),
        size: String::new(),
        map: Vec::new(),
        decoder: "none",
        paths: [0; 3],
        first_found: None,
        sweep: 1,
    };
    // Compile the colour tables for the input's pixel format before anything is timed or counted.
    if let Some(Ok(first)) = open_source(&args.input)?.next_frame(&DecodeRequest::WHOLE) {
        session
            .tracker
            .detector()
            .prepare(first.image.format.colour_space());
    }
    for pass in 0..repeat {
        run_pass(args, &mut session, pass, repeat, &mut samples)?;
    }
    if samples.values.is_empty() {
        bail!("no decodable frames in {}", args.input.input.display());
    }
    if let Some(p) = &args.roi_map {
        write_roi_map(p, &samples.map)?;
    }
    report(args, repeat, &samples);
    Ok(ExitCode::SUCCESS)
}

/// One pass over the frames, each bracketed as one counter region (or one per stage).
fn run_pass(
    args: &BenchArgs,
    session: &mut Session,
    pass: usize,
    repeat: usize,
    out: &mut Samples,
) -> Result<()> {
    let max = args.input.max_frames.unwrap_or(usize::MAX);
    let stages_roi = args.roi == RoiMode::Stages;
    let region = if stages_roi { "decode" } else { "frame" };
    session.tracker.reset();
    let mut src = open_source(&args.input)?;
    session.expect_frames_of(src.as_ref());
    out.decoder = src.info().decoder;
    out.paths = [0; 3];
    let mut i = 0usize;
    while i < max {
        let req = session.request();
        let t0 = Instant::now();
        roi::start();
        let item = src.next_frame(&req);
        if stages_roi {
            roi::stop();
        }
        let decode_us = t0.elapsed().as_secs_f64() * 1e6;
        let frame = match item {
            Some(Ok(f)) => f,
            end_or_skip => {
                if !stages_roi {
                    roi::stop();
                }
                let what = if end_or_skip.is_none() {
                    "end"
                } else {
                    "skipped"
                };
                out.map.push(format!("{pass},{i},{what},{region}"));
                match end_or_skip {
                    Some(Err(e)) if pass == 0 => eprintln!("balltrack: skipped {e}"),
                    None => break,
                    _ => {}
                }
                continue;
            }
        };
        let mut timer = StageTimer {
            current: None,
            totals: BTreeMap::new(),
            per_stage_roi: stages_roi,
            labels: Vec::new(),
        };
        let t1 = Instant::now();
        session.tracker.observe_cue(args.cue);
        let res = session.step(&frame, src.as_mut(), &mut timer);
        timer.end();
        let vision_us = t1.elapsed().as_secs_f64() * 1e6;
        if !stages_roi {
            roi::stop();
        }
        if args.acquire_sweep {
            session.tracker.restart_acquire();
        }
        let state = if args.input.stills {
            "still"
        } else {
            res.state.name()
        };
        map_regions(
            &mut out.map,
            (pass, i, state),
            stages_roi.then_some(&timer.labels),
        );
        if out.values.len() <= i {
            out.values
                .push(vec![Vec::with_capacity(repeat); STAGES.len()]);
            out.states.push(res.state);
        }
        out.states[i] = res.state;
        note_frame(
            out,
            session,
            &frame,
            (pass == 0 && res.raw.is_some()).then_some(i),
        );
        let get = |s: Stage| timer.totals.get(&s).copied().unwrap_or(0.0);
        let vals = [
            decode_us + get(Stage::Decode),
            get(Stage::Classify),
            get(Stage::Morphology),
            get(Stage::Blur),
            get(Stage::Hough),
            get(Stage::Refine),
            get(Stage::Filter),
            decode_us + vision_us,
        ];
        for (k, v) in vals.iter().enumerate() {
            out.values[i][k].push(*v);
        }
        src.recycle(frame.image);
        i += 1;
    }
    Ok(())
}

/// One line per counter region of frame `i` of `pass` in `state`: the frame's, or, with the stages'
/// `labels`, its decoding's and then one per stage.
fn map_regions(
    map: &mut Vec<String>,
    (pass, i, state): (usize, usize, &str),
    labels: Option<&Vec<&str>>,
) {
    let Some(labels) = labels else {
        map.push(format!("{pass},{i},{state},frame"));
        return;
    };
    map.push(format!("{pass},{i},{state},decode"));
    map.extend(labels.iter().map(|l| format!("{pass},{i},{state},{l}")));
}

/// Counts how `frame` was decoded and notes its size, the sweep ACQUIRE makes of frames like it
/// and, when it is the first to report the ball (`found`), its index.
fn note_frame(
    out: &mut Samples,
    session: &mut Session,
    frame: &balltrack::frames::Frame,
    found: Option<usize>,
) {
    out.first_found = out.first_found.or(found);
    out.paths[decode_path(frame)] += 1;
    let (w, h) = frame
        .scaled
        .map_or((frame.image.width, frame.image.height), |s| {
            (s.width, s.height)
        });
    out.size = format!("{w}x{h}");
    // The sweep of the frames decoded at a scale when there are any (ACQUIRE's MJPEG frames).
    if frame.scaled.is_some() || out.paths[0] == 0 {
        out.sweep = session
            .tracker
            .acquire_sweep_len(w, h, frame.scaled.is_some());
    }
}

/// How a frame was decoded: 0 at a reduced scale, 1 as a window, 2 whole.
fn decode_path(frame: &balltrack::frames::Frame) -> usize {
    match (frame.scaled, frame.valid) {
        (Some(_), _) => 0,
        (None, Some(_)) => 1,
        (None, None) => 2,
    }
}

fn write_roi_map(p: &std::path::Path, map: &[String]) -> Result<()> {
    let mut f =
        std::fs::File::create(p).with_context(|| format!("creating --roi-map {}", p.display()))?;
    writeln!(f, "pass,frame,state,stage")?;
    for l in map {
        writeln!(f, "{l}")?;
    }
    Ok(())
}

/// Median and p99 per stage over the frames `idx` (each frame its median pass), and the frame rates.
fn summarise(per_frame: &[Vec<f64>], idx: &[usize]) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (k, name) in STAGES.iter().enumerate() {
        let v: Vec<f64> = idx.iter().map(|&i| per_frame[i][k]).collect();
        m.insert(name.to_string(), serde_json::json!({"median_us": round1(percentile(&v, 50.0)), "p95_us": round1(percentile(&v, 95.0)), "p99_us": round1(percentile(&v, 99.0)), "max_us": round1(percentile(&v, 100.0))}));
    }
    let vision: Vec<f64> = idx
        .iter()
        .map(|&i| per_frame[i][7] - per_frame[i][0])
        .collect();
    let med = percentile(&vision, 50.0).unwrap_or(0.0);
    m.insert(
        "vision_median_us".into(),
        serde_json::json!(round1(Some(med))),
    );
    m.insert(
        "vision_fps".into(),
        serde_json::json!(if med > 0.0 { (1e6 / med).round() } else { 0.0 }),
    );
    let tot = percentile(
        &idx.iter().map(|&i| per_frame[i][7]).collect::<Vec<_>>(),
        50.0,
    )
    .unwrap_or(0.0);
    m.insert(
        "fps_with_decode".into(),
        serde_json::json!(if tot > 0.0 { (1e6 / tot).round() } else { 0.0 }),
    );
    m.insert("frames".into(), serde_json::json!(idx.len()));
    serde_json::Value::Object(m)
}

/// Prints the figures, as JSON or as tables: all frames, then per tracker state.
fn report(args: &BenchArgs, repeat: usize, s: &Samples) {
    let n = s.values.len();
    let per_frame: Vec<Vec<f64>> = s
        .values
        .iter()
        .map(|st| {
            st.iter()
                .map(|v| percentile(v, 50.0).unwrap_or(0.0))
                .collect()
        })
        .collect();
    let all: Vec<usize> = (0..n).collect();
    let mut by_state = serde_json::Map::new();
    if !args.input.stills {
        for st in [TrackState::Acquire, TrackState::Track, TrackState::Lost] {
            let idx: Vec<usize> = (0..n).filter(|&i| s.states[i] == st).collect();
            if !idx.is_empty() {
                by_state.insert(st.name().into(), summarise(&per_frame, &idx));
            }
        }
    }
    let size = &s.size;
    let report = serde_json::json!({
        "frames": n, "size": size, "repeat": repeat, "all": summarise(&per_frame, &all), "states": by_state,
        "peak_heap_bytes": crate::peak_heap_bytes(), "decoder": s.decoder,
        "frames_decoded": {"scaled": s.paths[0], "window": s.paths[1], "whole": s.paths[2]},
        "acquire_sweep_frames": s.sweep, "first_found_frame": s.first_found,
    });
    if args.json {
        println!("{report}");
    } else {
        println!("{n} frames of {size}, {repeat} passes, one thread; per stage: median / p95 / worst µs per frame; peak heap {:.1} MB", crate::peak_heap_bytes() as f64 / 1e6);
        let [scaled, window, whole] = s.paths;
        println!(
            "decoder: {}; frames decoded at a reduced scale {scaled}, as a window {window}, whole {whole}",
            s.decoder
        );
        let found = s
            .first_found
            .map_or("never".into(), |f| format!("at frame {f}"));
        println!(
            "ACQUIRE sweeps a frame in {} frame(s); the ball was first reported {found}",
            s.sweep
        );
        print_table("all frames", &report["all"]);
        for (k, v) in by_state.iter() {
            print_table(k, v);
        }
    }
}

fn round1(v: Option<f64>) -> f64 {
    v.map(|v| (v * 10.0).round() / 10.0).unwrap_or(0.0)
}

fn print_table(title: &str, v: &serde_json::Value) {
    print!("{title:<10} ({:>4} frames):", v["frames"]);
    for s in STAGES {
        print!(
            "  {s} {}/{}/{}",
            v[s]["median_us"], v[s]["p95_us"], v[s]["max_us"]
        );
    }
    println!(
        "  | vision {} fps, with decode {} fps",
        v["vision_fps"], v["fps_with_decode"]
    );
}
