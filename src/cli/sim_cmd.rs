//! `balltrack sim --scenario FILE [--json]`: a virtual flight. The real onboard loop runs on a
//! rendered camera that sees what the gimbal points at, the virtual UT390B and a manual clock,
//! faster than real time; prints the figures and leaves the run's logs (frames.csv, laser.csv) in
//! a run directory like `balltrack run`'s. Without `--scenario`, `sim` is the pointing law's
//! simulation on synthetic measurements (`gimbal_cmd::simulate`).

use anyhow::{Context, Result};
use balltrack::config::Config;
use balltrack::sim::figures::Figures;
use balltrack::sim::{flight_config, fly_with, Scenario};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Runs the scenario and prints its figures.
pub fn run(
    scenario: &Path,
    config: Option<&Path>,
    logs: &Path,
    overlay_every: u64,
    json: bool,
) -> Result<ExitCode> {
    let s = Scenario::load(scenario)?;
    let base = match config {
        Some(p) => Config::load(p).map_err(anyhow::Error::msg)?,
        None => Config::default(),
    };
    // Absolute: the fake PWM tree's links must resolve from anywhere.
    let run_dir = std::fs::canonicalize(next_run_dir(logs)?)?;
    let cfg = flight_config(&s, &base, &run_dir);
    let out = fly_with(&s, &cfg, &run_dir, overlay_every)?;
    if json {
        println!("{}", serde_json::to_string(&out.figures)?);
    } else {
        print_figures(&out.figures);
    }
    eprintln!("balltrack: logs in {}", run_dir.display());
    Ok(ExitCode::SUCCESS)
}

fn next_run_dir(base: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(base).with_context(|| format!("creating {}", base.display()))?;
    (1..100_000)
        .map(|i| base.join(format!("run-{i:04}")))
        .find(|d| std::fs::create_dir(d).is_ok())
        .with_context(|| format!("no free run directory under {}", base.display()))
}

fn print_figures(f: &Figures) {
    let pct = |v: f64| 100.0 * v;
    let opt = |v: Option<f64>| v.map_or("never".into(), |v| format!("{v:.2} s"));
    println!(
        "scenario {}: {:.1} s, {} frames ({} processed, {} lost), ball in view in {}",
        f.scenario, f.sim_s, f.frames, f.processed, f.lost, f.visible
    );
    println!(
        "first sight at {}, on target {} later",
        opt(f.first_sight_s),
        opt(f.time_to_on_target_s)
    );
    println!("laser spot on the ball: {:.1} % of in-view frames once acquired ({:.1} % of all in-view frames); {} in-view frames pointed elsewhere", pct(f.on_ball_once_acquired), pct(f.on_ball_all), f.pointed_elsewhere);
    println!(
        "pointing error: median {:.3} deg, p90 {:.3}, p99 {:.3}",
        f.error_deg.p50, f.error_deg.p90, f.error_deg.p99
    );
    let l = &f.laser;
    println!("laser: {} distances ({} on the ball, {} within 5 cm; {} off it), {} failed shots; {} logged as on target, {} of them not a hit", l.distances, l.on_ball, l.within_5cm, l.off_ball, l.failed, l.logged_on_target, l.logged_on_target_not_hit);
    println!("detections: {} false ({} with no ball in view), {} missed; loop said on target while off the ball in {} frames", f.false_detections, f.detections_while_absent, f.missed_detections, f.claimed_on_target_off_ball);
    let frames = |v: &[Option<u64>]| -> String {
        let v: Vec<String> = v
            .iter()
            .map(|r| r.map_or("never".into(), |n| n.to_string()))
            .collect();
        v.join(", ")
    };
    if !f.reacquire_frames.is_empty() {
        println!(
            "reacquired after each absence within (frames): {}",
            frames(&f.reacquire_frames)
        );
    }
    if !f.reach_frames.is_empty() {
        println!(
            "beam on the ball after each return within the gimbal's reach (frames): {}",
            frames(&f.reach_frames)
        );
    }
    println!(
        "servos: travel {:.1} / {:.1} deg, {} / {} reversals (pan / tilt)",
        f.servo_travel_deg[0], f.servo_travel_deg[1], f.servo_reversals[0], f.servo_reversals[1]
    );
    println!("real time {:.2} s ({:.1}x real time): renderer {:.2} ms/frame, the rest of the loop {:.2} ms/frame", f.wall_s, f.sim_s / f.wall_s.max(1e-9), f.render_ms_per_frame, f.loop_ms_per_frame);
}
