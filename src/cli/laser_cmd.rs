//! `balltrack laser`: read the UT390B (single shots or rapid fire), and `balltrack laser-sim`, the
//! simulator on a pseudo-terminal for trying it without the device.

use anyhow::{bail, Result};
use balltrack::flight::laser::POLL_PERIOD;
use clap::{Args, Subcommand, ValueEnum};
use gimbal::clock::{Clock, MonotonicClock};
use gimbal::rangefinder::protocol::Command;
use gimbal::rangefinder::sim::{Fault, SimSettings, Simulator};
use gimbal::rangefinder::{open_port, LaserConfig, Reading, Ut390b};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct LaserArgs {
    /// The serial device (`/dev/ttyS1` or `/dev/bone/uart/1` on the BeagleBone) or a pseudo-terminal.
    #[arg(long)]
    pub port: String,
    #[command(subcommand)]
    pub action: LaserAction,
}

#[derive(Subcommand, Debug)]
pub enum LaserAction {
    /// Single shots, one JSON object per reading; exits non-zero if no distance arrived.
    Measure {
        /// Number of shots.
        #[arg(long, default_value_t = 1)]
        count: u32,
    },
    /// Rapid fire for a while, one JSON object per reading.
    Rapid {
        /// How long, seconds.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
    },
}

fn print(r: &Reading) {
    let v = match r {
        Reading::Distance {
            t_us,
            distance_mm,
            index,
        } => serde_json::json!({"t_us": t_us, "distance_mm": distance_mm, "index": index}),
        Reading::OutOfRange { t_us } => serde_json::json!({"t_us": t_us, "error": "out_of_range"}),
        Reading::WeakSignal { t_us } => serde_json::json!({"t_us": t_us, "error": "weak_signal"}),
        Reading::Timeout { t_us } => serde_json::json!({"t_us": t_us, "error": "timeout"}),
    };
    println!("{v}");
}

/// How often the simulator command looks whether its time is up.
const SIM_CHECK_PERIOD: Duration = Duration::from_millis(50);

pub fn laser(args: &LaserArgs) -> Result<ExitCode> {
    let port = open_port(&args.port)?;
    let mut dev = Ut390b::new(port, LaserConfig::default());
    let clock = MonotonicClock::default();
    let mut got = 0u32;
    match args.action {
        LaserAction::Measure { count } => {
            let mut done = 0;
            while done < count {
                dev.trigger(clock.now())?;
                for r in dev.poll(clock.now())? {
                    print(&r);
                    done += 1;
                    got += matches!(r, Reading::Distance { .. }) as u32;
                }
                clock.sleep_until(clock.now() + POLL_PERIOD);
            }
        }
        LaserAction::Rapid { seconds } => {
            if !(seconds.is_finite() && seconds > 0.0) {
                bail!("--seconds must be a positive number");
            }
            dev.send(Command::RapidStart)?;
            let end = clock.now() + Duration::from_secs_f64(seconds);
            while clock.now() < end {
                for r in dev.poll(clock.now())? {
                    print(&r);
                    got += matches!(r, Reading::Distance { .. }) as u32;
                }
                clock.sleep_until(clock.now() + POLL_PERIOD);
            }
            dev.send(Command::RapidStop)?;
        }
    }
    let s = dev.stats();
    eprintln!(
        "balltrack: {got} distances, {} bad frames, {} timeouts, {} bytes",
        s.bad_frames, s.timeouts, s.bytes
    );
    Ok(if got > 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(Args, Debug)]
pub struct LaserSimArgs {
    /// Distances to report, in turn, mm.
    #[arg(long, value_delimiter = ',', default_value = "4321")]
    pub distances_mm: Vec<u32>,
    /// A fault to inject.
    #[arg(long, value_enum, default_value_t = SimFault::None)]
    pub fault: SimFault,
    /// Single-shot delay, ms (the device takes about 1 s).
    #[arg(long, default_value_t = 1000)]
    pub single_ms: u64,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    pub seconds: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SimFault {
    None,
    Garbage,
    BadChecksum,
    OutOfRange,
    Silent,
    Close,
}

pub fn laser_sim(args: &LaserSimArgs) -> Result<ExitCode> {
    let fault = match args.fault {
        SimFault::None => Fault::None,
        SimFault::Garbage => Fault::Garbage,
        SimFault::BadChecksum => Fault::BadChecksum,
        SimFault::OutOfRange => Fault::OutOfRange,
        SimFault::Silent => Fault::Silent,
        SimFault::Close => Fault::CloseAfter(3),
    };
    let sim = Simulator::start(SimSettings {
        distances_mm: args.distances_mm.clone(),
        fault,
        single_delay: Duration::from_millis(args.single_ms),
        ..Default::default()
    })?;
    // The path on stdout, alone, so scripts can read it.
    println!("{}", sim.path());
    use std::io::Write;
    std::io::stdout().flush()?;
    let injected = match args.fault.to_possible_value() {
        Some(v) if args.fault != SimFault::None => format!("injecting --fault {}", v.get_name()),
        _ => "no fault injected".to_string(),
    };
    eprintln!("balltrack: UT390B simulator on {} ({injected})", sim.path());
    let secs = args.seconds.unwrap_or(f64::INFINITY);
    let clock = MonotonicClock::default();
    while clock.now().since_epoch().as_secs_f64() < secs {
        clock.sleep_until(clock.now() + SIM_CHECK_PERIOD);
    }
    let sent = sim.stop();
    eprintln!("balltrack: simulator sent {sent} distances");
    Ok(ExitCode::SUCCESS)
}
