//! What `locate --attitude` makes of an autopilot's log, whichever its format (a ground station's
//! `.tlog`, the autopilot's `.BIN`): the attitude and position samples it holds on the boot clock
//! (the one the LED sync's `pixhawk_us` is on), put in time order and in one local frame, then into
//! the rows the hand-made CSV would hold. Each reader only gathers; the rest is here, once.

use super::locate_cmd::Attitude;
use anyhow::{bail, Result};
use gimbal::mavlink::global::{GeoPoint, PositionFrom};
use std::path::Path;

/// A boot time further back than this from the last is a reboot of the autopilot, µs.
const REBOOT_BACK_US: u64 = 1_000_000;

/// One sample: boot time, µs, and three values (roll, pitch, yaw in degrees, or north, east, down
/// in metres).
pub(super) type Sample = (u64, [f64; 3]);

/// What a log holds for `locate`, from the vehicle.
#[derive(Default)]
pub(super) struct Gathered {
    pub attitude: Vec<Sample>,
    /// Positions already in the autopilot's local frame (LOCAL_POSITION_NED).
    pub local: Vec<Sample>,
    pub global: Vec<(u64, GeoPoint)>,
    origin: Option<(GeoPoint, PositionFrom)>,
}

/// The rows for `locate`, and what they were made of.
pub(super) struct Rows {
    pub rows: Vec<Attitude>,
    pub positions: usize,
    pub from: Option<PositionFrom>,
}

impl Gathered {
    /// An origin the log holds: the best offered serves (a log is read whole, so from its start).
    pub fn offer_origin(&mut self, at: GeoPoint, from: PositionFrom) {
        if at.is_fix() && self.origin.is_none_or(|(_, f)| from > f) {
            self.origin = Some((at, from));
        }
    }

    /// The positions in one local frame, and where they come from.
    fn positions(&self) -> (Vec<Sample>, Option<PositionFrom>) {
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
        let ned = each.map(|&(us, g)| (us, g.ned_from(&origin))).collect();
        (ned, Some(from))
    }

    /// The rows `--attitude` would read from a CSV: each attitude sample with the position there.
    ///
    /// # Errors
    /// Fewer than two attitude samples (`attitude` names them), or a reboot within the log.
    pub fn into_rows(mut self, attitude: &str, path: &Path) -> Result<Rows> {
        in_order(&mut self.attitude, attitude, path)?;
        let (mut pos, from) = self.positions();
        in_order(&mut pos, "position", path)?;
        if self.attitude.len() < 2 {
            bail!(
                "--attitude {}: needs at least two {attitude} messages",
                path.display()
            );
        }
        let rows = self.attitude.iter().map(|&(us, rpy)| Attitude {
            t_us: us as f64,
            rpy,
            ned: position_at(&pos, us),
        });
        Ok(Rows {
            rows: rows.collect(),
            positions: pos.len(),
            from,
        })
    }
}

/// The samples in time order: repeats (a frame logged twice) and stragglers dropped.
///
/// # Errors
/// A reboot within the log: its boot clock starts over, and which boot a frame's `pixhawk_us`
/// belongs to is not known here.
fn in_order(samples: &mut Vec<Sample>, what: &str, path: &Path) -> Result<()> {
    let mut last: Option<u64> = None;
    let mut err = None;
    samples.retain(|&(us, _)| {
        let keep = last.is_none_or(|l| us > l);
        if last.is_some_and(|l| l > us.saturating_add(REBOOT_BACK_US)) && err.is_none() {
            err = Some((last.unwrap_or(0), us));
        }
        if keep {
            last = Some(us);
        }
        keep
    });
    if let Some((from, to)) = err {
        bail!(
            "--attitude {}: the {what} boot time goes back from {} ms to {} ms: the autopilot \
             rebooted within the log; cut the log to the flight's boot",
            path.display(),
            from / 1000,
            to / 1000
        );
    }
    Ok(())
}

/// The position at `us`, linear between samples and held beyond the first and last.
fn position_at(p: &[Sample], us: u64) -> [f64; 3] {
    let i = p.partition_point(|&(t, _)| t <= us);
    match (i.checked_sub(1).and_then(|j| p.get(j)), p.get(i)) {
        (Some(&(ta, a)), Some(&(tb, b))) => {
            let w = (us - ta) as f64 / (tb - ta) as f64;
            [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * w)
        }
        (Some(&(_, a)), None) | (None, Some(&(_, a))) => a,
        (None, None) => [0.0; 3],
    }
}
