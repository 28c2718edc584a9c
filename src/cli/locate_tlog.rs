//! `locate --attitude FLIGHT.tlog`: the attitude log straight from a ground station's telemetry log,
//! as the hand-made CSV would hold it: each ATTITUDE at its boot time (the clock the LED sync's
//! `pixhawk_us` is on), in degrees, with the vehicle's position there, from LOCAL_POSITION_NED when
//! the log has it, else from GLOBAL_POSITION_INT about the log's GPS_GLOBAL_ORIGIN, else its
//! HOME_POSITION, else the first fix (the same order as the live link; a log is read whole, so the
//! best origin it holds serves from its start).

use super::locate_cmd::Attitude;
use anyhow::{bail, Context, Result};
use gimbal::mavlink::dialect::MavMessage;
use gimbal::mavlink::global::{GeoPoint, PositionFrom};
use gimbal::mavlink::tlog::{tlog_from_bytes, TlogMessage};
use std::path::Path;

/// A boot time further back than this from the last is a reboot of the autopilot, ms.
const REBOOT_BACK_MS: u32 = 1000;

/// What the log holds for `locate`, from the system that sent the first ATTITUDE.
#[derive(Default)]
struct Gathered {
    /// (boot ms, roll, pitch, yaw in degrees).
    attitude: Vec<(u32, [f64; 3])>,
    local: Vec<(u32, [f64; 3])>,
    global: Vec<(u32, GeoPoint)>,
    origin: Option<(GeoPoint, PositionFrom)>,
}

impl Gathered {
    fn take(&mut self, m: &MavMessage) {
        let offer = |o: &mut Option<(GeoPoint, PositionFrom)>, at: GeoPoint, from| {
            if at.is_fix() && o.is_none_or(|(_, f)| from > f) {
                *o = Some((at, from));
            }
        };
        match m {
            MavMessage::ATTITUDE(a) => {
                let rpy = [a.roll, a.pitch, a.yaw].map(|r| f64::from(r).to_degrees());
                self.attitude.push((a.time_boot_ms, rpy));
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                let ned = [p.x, p.y, p.z].map(f64::from);
                self.local.push((p.time_boot_ms, ned));
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let at = GeoPoint::new(g.lat, g.lon, g.alt);
                if at.is_fix() {
                    self.global.push((g.time_boot_ms, at));
                }
            }
            MavMessage::HOME_POSITION(h) => {
                let at = GeoPoint::new(h.latitude, h.longitude, h.altitude);
                offer(&mut self.origin, at, PositionFrom::HomePosition);
            }
            MavMessage::GPS_GLOBAL_ORIGIN(o) => {
                let at = GeoPoint::new(o.latitude, o.longitude, o.altitude);
                offer(&mut self.origin, at, PositionFrom::GpsGlobalOrigin);
            }
            _ => {}
        }
    }

    /// The positions in one local frame, and where they come from.
    fn positions(&self) -> (Vec<(u32, [f64; 3])>, Option<PositionFrom>) {
        if !self.local.is_empty() {
            return (self.local.clone(), Some(PositionFrom::LocalPositionNed));
        }
        let first = self
            .global
            .first()
            .map(|&(_, g)| (g, PositionFrom::FirstFix));
        let Some((origin, from)) = self.origin.or(first) else {
            return (Vec::new(), None);
        };
        let each = self.global.iter();
        let ned = each.map(|&(ms, g)| (ms, g.ned_from(&origin))).collect();
        (ned, Some(from))
    }
}

/// The samples in time order: repeats (a station that logged a frame twice) and stragglers dropped.
///
/// # Errors
/// A reboot within the log: its boot clock starts over, and which boot a frame's `pixhawk_us`
/// belongs to is not known here.
fn in_order(samples: &mut Vec<(u32, [f64; 3])>, what: &str, path: &Path) -> Result<()> {
    let mut last: Option<u32> = None;
    let mut err = None;
    samples.retain(|&(ms, _)| {
        let keep = last.is_none_or(|l| ms > l);
        if last.is_some_and(|l| l > ms.saturating_add(REBOOT_BACK_MS)) && err.is_none() {
            err = Some((last.unwrap_or(0), ms));
        }
        if keep {
            last = Some(ms);
        }
        keep
    });
    if let Some((from, to)) = err {
        bail!(
            "--attitude {}: the {what} boot time goes back from {from} ms to {to} ms: the autopilot \
             rebooted within the log; cut the log to the flight's boot",
            path.display()
        );
    }
    Ok(())
}

/// The position at `ms`, linear between samples and held beyond the first and last.
fn position_at(p: &[(u32, [f64; 3])], ms: u32) -> [f64; 3] {
    let i = p.partition_point(|&(t, _)| t <= ms);
    match (i.checked_sub(1).and_then(|j| p.get(j)), p.get(i)) {
        (Some(&(ta, a)), Some(&(tb, b))) => {
            let w = f64::from(ms - ta) / f64::from(tb - ta);
            [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * w)
        }
        (Some(&(_, a)), None) | (None, Some(&(_, a))) => a,
        (None, None) => [0.0; 3],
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
    of_vehicle.for_each(|m| g.take(&m.frame.message));
    in_order(&mut g.attitude, "ATTITUDE", path)?;
    let (mut pos, from) = g.positions();
    in_order(&mut pos, "position", path)?;
    if g.attitude.len() < 2 {
        bail!(
            "--attitude {}: needs at least two ATTITUDE messages",
            path.display()
        );
    }
    eprintln!(
        "--attitude {}: {} ATTITUDE of system {vehicle}, {} positions ({}); {} messages outside \
         the common dialect and {} bytes skipped",
        path.display(),
        g.attitude.len(),
        pos.len(),
        from.map_or("none: the vehicle at the origin", |f| f.name()),
        log.frames.unknown_messages,
        log.skipped_bytes + log.frames.garbage_bytes
    );
    let rows = g.attitude.iter().map(|&(ms, rpy)| Attitude {
        t_us: f64::from(ms) * 1000.0,
        rpy,
        ned: position_at(&pos, ms),
    });
    Ok(rows.collect())
}
