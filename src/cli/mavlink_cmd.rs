//! `balltrack mavlink --port PATH|udp:HOST:PORT|udpin:ADDR:PORT status`: what the MAVLink link sees, for the bench.

use anyhow::{bail, Context, Result};
use balltrack::flight::Flight;
use clap::{Args, Subcommand};
use gimbal::clock::{Clock, MonotonicClock};
use gimbal::mavlink::device::READ_TIMEOUT;
use gimbal::mavlink::{
    Endpoint, LinkEvent, LinkStatus, LinkVersion, Mavlink, MavlinkConfig, Opener,
};
use gimbal::pwm::PwmChannel;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// TIMESYNC period of `status`, ms (the flight's comes from the config).
const STATUS_TIMESYNC_MS: u64 = 250;

#[derive(Args, Debug)]
pub struct MavlinkArgs {
    /// The autopilot: a serial device (`/dev/ttyS4`, UART4 on the BeagleBone; a pseudo-terminal),
    /// `udp:HOST:PORT` (send to it, e.g. SITL) or `udpin:ADDR:PORT` (listen).
    #[arg(long, value_parser = port_arg)]
    pub port: String,
    /// Serial baud rate (TELEM2's `SERIAL2_BAUD`).
    #[arg(long, default_value_t = 921_600)]
    pub baud: u32,
    /// The autopilot's system id; 0 takes the first autopilot heard.
    #[arg(long, default_value_t = 0)]
    pub system_id: u8,
    /// The MAVLink version to send in: auto (the autopilot's), 1 or 2.
    #[arg(long, default_value = "auto", value_parser = ["auto", "1", "2"])]
    pub link_version: String,
    /// The other aircraft's system id (`[cue] system_id`): its GLOBAL_POSITION_INT is shown
    /// relative to this vehicle's; 0: none.
    #[arg(long, default_value_t = 0)]
    pub target_system_id: u8,
    #[command(subcommand)]
    pub action: MavlinkAction,
}

#[derive(Subcommand, Debug)]
pub enum MavlinkAction {
    /// Listen for a while, then print what the link saw: heartbeat, system id, the Pixhawk clock's
    /// offset and its uncertainty, the ATTITUDE rate, the fault counters (exit status 1 when no
    /// heartbeat came).
    Status {
        /// How long to listen, seconds.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// `--port` as written, refused when a UDP address has no port.
fn port_arg(s: &str) -> Result<String, String> {
    match balltrack::config::mavlink_port_error(s) {
        Some(e) => Err(e),
        None => Ok(s.to_string()),
    }
}

/// `run`'s link, when `[mavlink]` names a port: the device on its own thread (an absent port is a
/// counted fault it keeps retrying, not an error), handed to the flight loop.
///
/// # Errors
/// The thread could not be started (the flight is finished, servos parked, first).
pub(crate) fn attach<P: PwmChannel + Send + 'static>(
    flight: Flight<P, MonotonicClock>,
    cfg: &MavlinkConfig,
    clock: &MonotonicClock,
) -> Result<Flight<P, MonotonicClock>> {
    let Some(endpoint) = cfg.endpoint() else {
        return Ok(flight);
    };
    let ep = endpoint.clone();
    let opener: Opener = Box::new(move || ep.open(READ_TIMEOUT));
    let dev = match Mavlink::spawn(opener, Arc::new(clock.clone()), cfg.clone()) {
        Ok(d) => d,
        Err(e) => {
            let _ = flight.finish();
            return Err(e).context("starting the MAVLink thread");
        }
    };
    eprintln!(
        "balltrack: mavlink: {endpoint}, system {}, ball reports at {} Hz as {:?}; events in mavlink.jsonl",
        cfg.system_id, cfg.send_hz, cfg.position_as
    );
    let start = serde_json::json!({
        "event": "start",
        "port": endpoint.to_string(),
        // CLOCK_MONOTONIC (µs) at the run clock's zero, as in `status --json`.
        "clock_epoch_kernel_us": -clock.from_kernel_us(0),
        "config": cfg,
    });
    Ok(flight.with_autopilot(Box::new(dev), start))
}

pub fn mavlink(args: &MavlinkArgs) -> Result<ExitCode> {
    let MavlinkAction::Status { seconds, json } = args.action;
    if !(seconds.is_finite() && seconds > 0.0) {
        bail!("--seconds must be a positive number, not {seconds}");
    }
    let cfg = MavlinkConfig {
        port: args.port.clone(),
        baud: args.baud,
        system_id: args.system_id,
        // On the bench an estimate should settle within the first seconds.
        timesync_ms: STATUS_TIMESYNC_MS,
        version: match args.link_version.as_str() {
            "1" => LinkVersion::V1,
            "2" => LinkVersion::V2,
            _ => LinkVersion::Auto,
        },
        target_system_id: args.target_system_id,
        ..Default::default()
    };
    cfg.validate()?;
    let endpoint = Endpoint::parse(&args.port, args.baud);
    let clock = Arc::new(MonotonicClock::default());
    let ep = endpoint.clone();
    let opener: Opener = Box::new(move || ep.open(READ_TIMEOUT));
    let dev = Mavlink::spawn(opener, clock.clone(), cfg)?;
    let end = clock.now() + Duration::from_secs_f64(seconds);
    let mut events = Vec::new();
    while clock.now() < end {
        clock.sleep_until((clock.now() + Duration::from_millis(100)).min(end));
        for e in dev.take_events() {
            if !json {
                eprintln!("mavlink: {}", describe(&e));
            }
            events.push(e);
        }
    }
    let s = dev.status();
    if json {
        let v = serde_json::json!({
            "port": endpoint.to_string(),
            // CLOCK_MONOTONIC (µs) at the local clock's zero: how another process on this machine
            // puts the local times below on its own clock.
            "clock_epoch_kernel_us": -clock.from_kernel_us(0),
            "status": s,
            "events": events,
        });
        println!("{v}");
    } else {
        print_status(&endpoint, &s);
    }
    Ok(if s.heartbeats > 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn describe(e: &LinkEvent) -> String {
    match e {
        LinkEvent::Opened { .. } => "port open".into(),
        LinkEvent::OpenFailed { error, .. } => format!("cannot open the port: {error} (retrying)"),
        LinkEvent::PortFailed { error, .. } => format!("the port failed: {error} (reopening)"),
        LinkEvent::Heartbeat { system_id, .. } => format!("heartbeat from system {system_id}"),
        LinkEvent::Silent { .. } => "silent: no heartbeat".into(),
        LinkEvent::WrongSystem { system_id, .. } => {
            format!("messages from system {system_id} ignored (not the autopilot's id)")
        }
        LinkEvent::NeedsV2 {
            message_id,
            dropped: true,
            ..
        } => format!("message {message_id} needs MAVLink 2 (id over 255): not sent in MAVLink 1"),
        LinkEvent::NeedsV2 { message_id, .. } => {
            format!(
                "message {message_id}: its extension fields do not go in MAVLink 1 (sent without)"
            )
        }
        LinkEvent::PositionFrom { from, .. } => format!("positions now from {}", from.name()),
        LinkEvent::Version { sending, .. } => {
            format!("the autopilot speaks MAVLink {sending}: answering in it")
        }
        LinkEvent::Reboot { jump_us, .. } => {
            format!(
                "the autopilot rebooted (boot clock {:.3} s back)",
                *jump_us as f64 / 1e6
            )
        }
    }
}

fn print_status(endpoint: &Endpoint, s: &LinkStatus) {
    let open = if s.open { "open" } else { "NOT open" };
    println!("link       {endpoint} ({open})");
    match (s.system_id, s.last_heartbeat_us) {
        (Some(id), Some(last)) => println!(
            "heartbeat  system {id}: {} received, last {:.1} s ago{}",
            s.heartbeats,
            s.t_us.saturating_sub(last) as f64 / 1e6,
            if s.silent { " (SILENT now)" } else { "" }
        ),
        _ => println!("heartbeat  none"),
    }
    match s.clock {
        Some(c) => println!(
            "clock      pixhawk = local {:+.6} s ± {:.3} ms ({:?}; TIMESYNC {} answered of {} sent)",
            c.offset_us as f64 / 1e6,
            c.uncertainty_us as f64 / 1e3,
            c.source,
            s.timesync_answers,
            s.timesync_sent
        ),
        None => println!("clock      unknown (no TIMESYNC answer, no SYSTEM_TIME)"),
    }
    match s.attitude {
        Some(a) => println!(
            "attitude   {:.1} Hz ({} received): roll {:.2}° pitch {:.2}° yaw {:.2}°",
            s.attitude_hz,
            s.attitudes,
            a.roll_rad.to_degrees(),
            a.pitch_rad.to_degrees(),
            a.yaw_rad.to_degrees()
        ),
        None => println!("attitude   none"),
    }
    match (s.position, s.position_from) {
        (Some(p), Some(from)) => println!(
            "position   north {:.2} m, east {:.2} m, down {:.2} m ({}; {} received, {} GLOBAL_POSITION_INT)",
            p.ned_m[0], p.ned_m[1], p.ned_m[2], from.name(), s.positions, s.global_positions
        ),
        _ => println!("position   none ({} GLOBAL_POSITION_INT without a fix)", s.global_positions),
    }
    match s.target {
        Some(t) => println!(
            "target     north {:.2} m, east {:.2} m, down {:.2} m of this vehicle, {:.1} s ago ({} received)",
            t.rel_ned_m[0],
            t.rel_ned_m[1],
            t.rel_ned_m[2],
            s.t_us.saturating_sub(t.t_us) as f64 / 1e6,
            s.target_positions
        ),
        None if s.target_positions > 0 => println!(
            "target     {} GLOBAL_POSITION_INT, none placed yet (no fix of this vehicle's, or of its)",
            s.target_positions
        ),
        None => {}
    }
    let f = &s.frames;
    println!(
        "frames     {} decoded ({} MAVLink 1, {} MAVLink 2, {} signed and not verified) from {} bytes; {} garbage bytes, {} bad CRC, {} bad length, {} unknown messages",
        f.frames, f.frames_v1, f.frames_v2, f.signed_unverified, f.bytes, f.garbage_bytes, f.bad_crc, f.bad_length, f.unknown_messages
    );
    let heard = s.autopilot_version.map_or("-".into(), |v| v.to_string());
    println!(
        "version    the autopilot's heartbeats MAVLink {heard}; balltrack sends MAVLink {} ({} messages needed 2)",
        s.sending_version, s.faults.needs_v2
    );
    let x = &s.faults;
    println!(
        "faults     open failures {}, port errors {}, silences {}, wrong system {}, reboots {}",
        x.open_failures, x.port_errors, x.silences, x.wrong_system, x.reboots
    );
}
