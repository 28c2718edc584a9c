//! `balltrack bench`: per-stage timings on recorded frames, single thread.

use super::session::{open_source, Session};
use super::InputArgs;
use anyhow::{bail, Result};
use balltrack::frames::{self, Frame};
use balltrack::tracking::TrackState;
use balltrack::truth::percentile;
use balltrack::vision::detect::{Probe, Stage};
use clap::Args;
use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Passes over the frames; per frame the median pass is taken.
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Print the results as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Marks the start and end of a frame's work for the qemu instruction counter
/// (`write(-1, NULL, 0x1CE0/0x1CE1)`; a harmless EBADF on real hardware).
#[cfg(target_arch = "arm")]
mod roi {
    unsafe extern "C" {
        fn write(fd: i32, buf: *const u8, n: usize) -> isize;
    }
    pub fn start() {
        unsafe { write(-1, std::ptr::null(), 0x1CE0) };
    }
    pub fn stop() {
        unsafe { write(-1, std::ptr::null(), 0x1CE1) };
    }
}
#[cfg(not(target_arch = "arm"))]
mod roi {
    pub fn start() {}
    pub fn stop() {}
}

/// Accumulates wall time per stage for one frame.
struct StageTimer {
    current: Option<(Stage, Instant)>,
    totals: BTreeMap<Stage, f64>,
}

impl Probe for StageTimer {
    fn stage(&mut self, stage: Stage) {
        self.end();
        self.current = Some((stage, Instant::now()));
    }
    fn end(&mut self) {
        if let Some((s, t)) = self.current.take() {
            *self.totals.entry(s).or_default() += t.elapsed().as_secs_f64() * 1e6;
        }
    }
}

const STAGES: [&str; 7] = ["decode", "classify", "morphology", "blur", "hough", "filter", "total"];

pub fn bench(args: &BenchArgs) -> Result<ExitCode> {
    let mut src = open_source(&args.input)?;
    let mut raw_frames: Vec<(Frame, Option<Vec<u8>>)> = Vec::new();
    let max = args.input.max_frames.unwrap_or(usize::MAX);
    while let Some(f) = src.next_frame() {
        if raw_frames.len() >= max {
            break;
        }
        match f {
            Ok(f) => raw_frames.push((f, None)),
            Err(e) => eprintln!("balltrack: skipped {e}"),
        }
    }
    if raw_frames.is_empty() {
        bail!("no decodable frames in {}", args.input.input.display());
    }
    // Keep the compressed bytes of image files so decode can be timed too.
    if args.input.input.is_dir() {
        let files: Vec<_> = frames::ImageFiles::open_dir(&args.input.input, Default::default())?.files().to_vec();
        for ((_, bytes), path) in raw_frames.iter_mut().zip(files) {
            *bytes = std::fs::read(path).ok();
        }
    }
    let repeat = args.repeat.max(1);
    let n = raw_frames.len();
    // samples[frame][stage] = one value per pass
    let mut samples = vec![vec![Vec::with_capacity(repeat); STAGES.len()]; n];
    let mut states = vec![TrackState::Acquire; n];
    let mut session = Session::new(&args.input)?;
    for _ in 0..repeat {
        session.tracker.reset();
        for (i, (frame, bytes)) in raw_frames.iter().enumerate() {
            let t0 = Instant::now();
            roi::start();
            let decode_us = match bytes {
                Some(b) => {
                    let _img = frames::decode_image_bytes(b, frame.image.format);
                    t0.elapsed().as_secs_f64() * 1e6
                }
                None => 0.0,
            };
            let mut timer = StageTimer { current: None, totals: BTreeMap::new() };
            let t1 = Instant::now();
            let res = session.process(frame, &mut timer);
            timer.end();
            let vision_us = t1.elapsed().as_secs_f64() * 1e6;
            roi::stop();
            let staged: f64 = timer.totals.values().sum();
            states[i] = res.state;
            let get = |s: Stage| timer.totals.get(&s).copied().unwrap_or(0.0);
            let vals = [decode_us, get(Stage::Classify), get(Stage::Morphology), get(Stage::Blur), get(Stage::Hough), (vision_us - staged).max(0.0), decode_us + vision_us];
            for (k, v) in vals.iter().enumerate() {
                samples[i][k].push(*v);
            }
        }
    }
    let per_frame: Vec<Vec<f64>> = samples.iter().map(|st| st.iter().map(|v| percentile(v, 50.0).unwrap_or(0.0)).collect()).collect();
    let summarise = |idx: &[usize]| -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (k, name) in STAGES.iter().enumerate() {
            let v: Vec<f64> = idx.iter().map(|&i| per_frame[i][k]).collect();
            m.insert(
                name.to_string(),
                serde_json::json!({"median_us": round1(percentile(&v, 50.0)), "p99_us": round1(percentile(&v, 99.0))}),
            );
        }
        let vision: Vec<f64> = idx.iter().map(|&i| per_frame[i][6] - per_frame[i][0]).collect();
        let med = percentile(&vision, 50.0).unwrap_or(0.0);
        m.insert("vision_median_us".into(), serde_json::json!(round1(Some(med))));
        m.insert("vision_fps".into(), serde_json::json!(if med > 0.0 { (1e6 / med).round() } else { 0.0 }));
        let tot = percentile(&idx.iter().map(|&i| per_frame[i][6]).collect::<Vec<_>>(), 50.0).unwrap_or(0.0);
        m.insert("fps_with_decode".into(), serde_json::json!(if tot > 0.0 { (1e6 / tot).round() } else { 0.0 }));
        m.insert("frames".into(), serde_json::json!(idx.len()));
        serde_json::Value::Object(m)
    };
    let all: Vec<usize> = (0..n).collect();
    let mut by_state = serde_json::Map::new();
    for st in [TrackState::Acquire, TrackState::Track, TrackState::Lost] {
        let idx: Vec<usize> = (0..n).filter(|&i| states[i] == st && !args.input.stills).collect();
        if !idx.is_empty() {
            by_state.insert(st.name().into(), summarise(&idx));
        }
    }
    let (w, h) = (raw_frames[0].0.image.width, raw_frames[0].0.image.height);
    let report = serde_json::json!({
        "frames": n, "size": format!("{w}x{h}"), "repeat": repeat,
        "all": summarise(&all), "states": by_state,
    });
    if args.json {
        println!("{report}");
    } else {
        println!("{} frames of {w}x{h}, {repeat} passes, single thread; per stage: median / p99 microseconds per frame", n);
        print_table("all frames", &report["all"]);
        for (k, v) in by_state.iter() {
            print_table(k, v);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn round1(v: Option<f64>) -> f64 {
    v.map(|v| (v * 10.0).round() / 10.0).unwrap_or(0.0)
}

fn print_table(title: &str, v: &serde_json::Value) {
    print!("{title:<11} ({:>4} frames):", v["frames"]);
    for s in STAGES {
        print!("  {s} {}/{}", v[s]["median_us"], v[s]["p99_us"]);
    }
    println!("  | vision {} fps, with decode {} fps", v["vision_fps"], v["fps_with_decode"]);
}
