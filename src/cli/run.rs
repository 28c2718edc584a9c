//! `balltrack run --config FILE`: the onboard program. Checks the configuration, makes the run
//! directory, builds the real parts ([`super::run_parts`]) and runs the [`balltrack::flight`] loop on
//! them, with the Pixhawk link and the web view when configured. SIGINT/SIGTERM park the servos, stop
//! the laser, and flush and close the logs.

use super::run_dir::RunDir;
use anyhow::{Context, Result};
use balltrack::config::Config;
use balltrack::flight::Flight;
use balltrack::view::server::Sources;
use balltrack::view::{Publisher, ViewServer};
use clap::Args;
use gimbal::clock::MonotonicClock;
use gimbal::pwm::SysfsPwm;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The configuration file (see firmware/balltrack.toml).
    #[arg(long)]
    pub config: PathBuf,
}

pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let cfg = Config::load_checked(&args.config)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handlers")?;
    }
    let dir = RunDir::create(&cfg.log.dir)?;
    let run_dir = dir.path().to_path_buf();
    eprintln!("balltrack: logging to {}", run_dir.display());
    let clock = MonotonicClock::default();
    let started = super::run_parts::parts(&cfg, stop, run_dir.clone(), &clock)
        .and_then(|p| Flight::new(p, &cfg).map_err(anyhow::Error::from))
        .and_then(|f| super::mavlink_cmd::attach(f, &cfg.link_config(), &clock))
        // Kept until the run is over: the page shows the last frames too.
        .and_then(|f| with_live_view(f, &cfg, &run_dir));
    let (mut flight, _view) = match started {
        Ok(f) => f,
        Err(e) => {
            // A start that failed leaves no run directory behind, not even one with the empty
            // logs its parts had opened: no frame was run.
            dir.abandon();
            return Err(e);
        }
    };
    flight.run()?;
    let summary = flight.finish();
    eprintln!("{}", serde_json::json!({ "summary": summary }));
    let _ = std::io::stderr().flush();
    Ok(if summary.parked {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

/// Starts the web view when `[view]` is on. An address that cannot be listened on ends the run
/// before its first frame, with the servos parked.
fn with_live_view(
    flight: Flight<SysfsPwm, MonotonicClock>,
    cfg: &Config,
    run_dir: &Path,
) -> Result<(Flight<SysfsPwm, MonotonicClock>, Option<ViewServer>)> {
    if !cfg.view.enabled {
        return Ok((flight, None));
    }
    let publisher = Publisher::new(&cfg.sync);
    let sources = Sources {
        health: flight.shared_health(),
        log_dir: run_dir.to_path_buf(),
        log_queue: cfg.log.queue,
    };
    match ViewServer::start(&cfg.view, &publisher, sources) {
        Ok(server) => {
            eprintln!("balltrack: live view on http://{}/", server.addr());
            Ok((flight.with_sink(publisher), Some(server)))
        }
        Err(e) => {
            let _ = flight.finish();
            Err(e.into())
        }
    }
}
