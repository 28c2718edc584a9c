//! `balltrack run --config FILE`: the onboard program. Checks the configuration, makes the run
//! directory, builds the real parts ([`super::run_parts`]) and runs the [`balltrack::flight`] loop on
//! them, with the Pixhawk link and the web view when configured. SIGINT/SIGTERM park the servos, stop
//! the laser, and flush and close the logs.

use anyhow::{bail, Context, Result};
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

/// Run directories are `run-0001` .. `run-99999`.
const MAX_RUNS: u32 = 100_000;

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
    let run_dir = next_run_dir(&cfg.log.dir)?;
    eprintln!("balltrack: logging to {}", run_dir.display());
    let clock = MonotonicClock::default();
    let started = super::run_parts::parts(&cfg, stop, run_dir.clone(), &clock)
        .and_then(|p| Flight::new(p, &cfg).map_err(anyhow::Error::from))
        .and_then(|f| super::mavlink_cmd::attach(f, &cfg.mavlink, &clock));
    let flight = match started {
        Ok(f) => f,
        Err(e) => {
            // A start that failed leaves no empty run directory behind (one with logs stays).
            let _ = std::fs::remove_dir(&run_dir);
            return Err(e);
        }
    };
    // Kept until the run is over: the page shows the last frames too.
    let (mut flight, _view) = with_live_view(flight, &cfg, &run_dir)?;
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

/// Starts the web view when `[live]` is on. An address that cannot be listened on ends the run
/// before its first frame, with the servos parked.
fn with_live_view(
    flight: Flight<SysfsPwm, MonotonicClock>,
    cfg: &Config,
    run_dir: &Path,
) -> Result<(Flight<SysfsPwm, MonotonicClock>, Option<ViewServer>)> {
    if !cfg.live.enabled {
        return Ok((flight, None));
    }
    let publisher = Publisher::new(&cfg.sync);
    let sources = Sources {
        health: flight.shared_health(),
        log_dir: run_dir.to_path_buf(),
        log_queue: cfg.log.queue,
    };
    match ViewServer::start(&cfg.live, &publisher, sources) {
        Ok(server) => {
            eprintln!("balltrack: live view on http://{}/", server.addr());
            Ok((flight.with_view(publisher), Some(server)))
        }
        Err(e) => {
            let _ = flight.finish();
            Err(e.into())
        }
    }
}

fn next_run_dir(base: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(base)
        .with_context(|| format!("creating log directory {}", base.display()))?;
    for i in 1..MAX_RUNS {
        let d = base.join(format!("run-{i:04}"));
        if std::fs::create_dir(&d).is_ok() {
            return Ok(d);
        }
    }
    bail!("no free run directory under {}", base.display())
}
