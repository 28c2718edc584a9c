//! `locate --attitude FLIGHT.tlog`: the attitude log straight from a ground station's telemetry log,
//! as the hand-made CSV would hold it: each ATTITUDE at its boot time (the clock the LED sync's
//! `pixhawk_us` is on), in degrees, with the vehicle's position there, from LOCAL_POSITION_NED when
//! the log has it, else from GLOBAL_POSITION_INT about the log's GPS_GLOBAL_ORIGIN, else its
//! HOME_POSITION, else the first fix (the same order as the live link; a log is read whole, so the
//! best origin it holds serves from its start).

use super::locate_cmd::Attitude;
use super::locate_log::Gathered;
use anyhow::{bail, Context, Result};
use gimbal::mavlink::dialect::MavMessage;
use gimbal::mavlink::global::{GeoPoint, PositionFrom};
use gimbal::mavlink::tlog::{tlog_from_bytes, TlogMessage};
use std::path::Path;

/// A boot stamp, ms, as the shared samples hold it, µs.
fn us(ms: u32) -> u64 {
    u64::from(ms) * 1000
}

/// Takes what `locate` wants of one message.
fn take(g: &mut Gathered, m: &MavMessage) {
    match m {
        MavMessage::ATTITUDE(a) => {
            let rpy = [a.roll, a.pitch, a.yaw].map(|r| f64::from(r).to_degrees());
            g.attitude.push((us(a.time_boot_ms), rpy));
        }
        MavMessage::LOCAL_POSITION_NED(p) => {
            let ned = [p.x, p.y, p.z].map(f64::from);
            g.local.push((us(p.time_boot_ms), ned));
        }
        MavMessage::GLOBAL_POSITION_INT(p) => {
            let at = GeoPoint::new(p.lat, p.lon, p.alt);
            if at.is_fix() {
                g.global.push((us(p.time_boot_ms), at));
            }
        }
        MavMessage::HOME_POSITION(h) => {
            let at = GeoPoint::new(h.latitude, h.longitude, h.altitude);
            g.offer_origin(at, PositionFrom::HomePosition);
        }
        MavMessage::GPS_GLOBAL_ORIGIN(o) => {
            let at = GeoPoint::new(o.latitude, o.longitude, o.altitude);
            g.offer_origin(at, PositionFrom::GpsGlobalOrigin);
        }
        _ => {}
    }
}

/// Reads `path` as a `.tlog` into the rows `--attitude` would read from a CSV.
///
/// # Errors
/// The file cannot be read, holds fewer than two ATTITUDE messages, or spans a reboot.
pub fn attitude_from_tlog(path: &Path) -> Result<Vec<Attitude>> {
    let bytes =
        std::fs::read(path).with_context(|| format!("reading --attitude {}", path.display()))?;
    let log = tlog_from_bytes(&bytes);
    let is_attitude = |m: &&TlogMessage| matches!(m.frame.message, MavMessage::ATTITUDE(_));
    let Some(first) = log.messages.iter().find(is_attitude) else {
        bail!(
            "--attitude {}: no ATTITUDE message in it ({} messages read): not a telemetry log \
             of the vehicle? (ArduPilot streams ATTITUDE at SRn_EXTRA1 Hz)",
            path.display(),
            log.messages.len()
        );
    };
    let vehicle = first.frame.header.system_id;
    let mut g = Gathered::default();
    let of_vehicle = log
        .messages
        .iter()
        .filter(|m| m.frame.header.system_id == vehicle);
    of_vehicle.for_each(|m| take(&mut g, &m.frame.message));
    let made = g.into_rows("ATTITUDE", path)?;
    eprintln!(
        "--attitude {}: {} ATTITUDE of system {vehicle}, {} positions ({}); {} messages \
         outside the common dialect and {} bytes skipped",
        path.display(),
        made.rows.len(),
        made.positions,
        made.from
            .map_or("none: the vehicle at the origin", |f| f.name()),
        log.frames.unknown_messages,
        log.skipped_bytes + log.frames.garbage_bytes
    );
    Ok(made.rows)
}
