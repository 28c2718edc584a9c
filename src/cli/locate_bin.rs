//! `locate --attitude FLIGHT.BIN`: the attitude log straight from the autopilot's own dataflash log,
//! as the hand-made CSV would hold it: each ATT record at its boot time (TimeUS, or TimeMS in older
//! logs: the clock the LED sync's `pixhawk_us` is on), in degrees (a centi-degree field, format
//! character `c`/`C`, divided by 100, as its FMT says), with the vehicle's position there from POS
//! (the EKF's estimate), else from GPS (3D fixes of the first receiver), about the log's ORGN (the
//! EKF origin, else the home it records), else the first fix: the order the `.tlog` route uses.

use super::locate_cmd::Attitude;
use super::locate_log::Gathered;
use anyhow::{bail, Context, Result};
use gimbal::mavlink::dataflash::{dataflash_from_bytes, Dataflash, Format, Record, Value};
use gimbal::mavlink::global::{GeoPoint, PositionFrom};
use std::path::Path;

/// GPS Status of a 3D fix (ArduPilot's GPS_OK_FIX_3D and better).
const GPS_3D_FIX: i64 = 3;

/// One record with its layout, to read fields by label.
struct Fields<'a> {
    f: &'a Format,
    r: &'a Record,
}

impl Fields<'_> {
    fn raw(&self, label: &str) -> Option<(&Value, u8)> {
        let (i, c) = self.f.field(label)?;
        self.r.values.get(i).map(|v| (v, c))
    }

    /// An integer field as stored.
    fn int(&self, label: &str) -> Option<i64> {
        match self.raw(label)? {
            (Value::Int(v), _) => Some(*v),
            _ => None,
        }
    }

    /// A number in the unit its format character says: centi-scaled ones divided by 100.
    fn number(&self, label: &str) -> Option<f64> {
        match self.raw(label)? {
            (Value::Int(v), b'c' | b'C' | b'e' | b'E') => Some(*v as f64 / 100.0),
            (Value::Int(v), _) => Some(*v as f64),
            (Value::Real(v), _) => Some(*v),
            _ => None,
        }
    }

    /// The boot time, µs: TimeUS, or TimeMS in logs before ArduPilot 3.3.
    fn boot_us(&self) -> Option<u64> {
        let us = self
            .int("TimeUS")
            .or_else(|| Some(self.int("TimeMS")? * 1000))?;
        u64::try_from(us).ok()
    }

    /// Lat, Lng (degrees × 10⁷, `L`) and Alt (m; × 100 when centi-scaled) as a point; None off a fix.
    fn point(&self) -> Option<GeoPoint> {
        let alt_mm = match self.raw("Alt")? {
            (Value::Int(cm), b'c' | b'C' | b'e' | b'E') => cm * 10,
            (Value::Int(m), _) => m * 1000,
            (Value::Real(m), _) => (m * 1000.0).round() as i64,
            _ => return None,
        };
        let e7 = |l: &str| i32::try_from(self.int(l)?).ok();
        let at = GeoPoint::new(e7("Lat")?, e7("Lng")?, i32::try_from(alt_mm).ok()?);
        at.is_fix().then_some(at)
    }
}

/// The records named `name`, each with its layout.
fn named<'a>(log: &'a Dataflash, name: &str) -> Vec<Fields<'a>> {
    let Some(f) = log.format_named(name) else {
        return Vec::new();
    };
    log.named(name).map(|r| Fields { f, r }).collect()
}

/// The fixes of the POS records, else of the first GPS's 3D fixes.
fn fixes(log: &Dataflash) -> (Vec<(u64, GeoPoint)>, &'static str) {
    let of = |rs: Vec<Fields>, ok: &dyn Fn(&Fields) -> bool| -> Vec<(u64, GeoPoint)> {
        let each = rs.iter().filter(|r| ok(r));
        each.filter_map(|r| Some((r.boot_us()?, r.point()?)))
            .collect()
    };
    let pos = of(named(log, "POS"), &|_| true);
    if !pos.is_empty() {
        return (pos, "POS");
    }
    let first_3d = |r: &Fields| {
        r.int("I").unwrap_or(0) == 0 && r.int("Status").is_none_or(|s| s >= GPS_3D_FIX)
    };
    (of(named(log, "GPS"), &first_3d), "GPS")
}

/// ATT, the positions and their origin, as the shared route takes them.
fn gather(log: &Dataflash) -> (Gathered, &'static str) {
    let mut g = Gathered::default();
    for r in named(log, "ATT") {
        let rpy = ["Roll", "Pitch", "Yaw"].map(|l| r.number(l));
        if let (Some(us), [Some(roll), Some(pitch), Some(yaw)]) = (r.boot_us(), rpy) {
            g.attitude.push((us, [roll, pitch, yaw]));
        }
    }
    let (global, source) = fixes(log);
    g.global = global;
    for r in named(log, "ORGN") {
        // ORGN Type 0 is the EKF origin, 1 the home (AHRS); the same ranks as their MAVLink messages.
        let from = match r.int("Type") {
            Some(0) => PositionFrom::GpsGlobalOrigin,
            _ => PositionFrom::HomePosition,
        };
        r.point()
            .into_iter()
            .for_each(|at| g.offer_origin(at, from));
    }
    for r in named(log, "HOME") {
        let home = r.point();
        home.into_iter()
            .for_each(|at| g.offer_origin(at, PositionFrom::HomePosition));
    }
    (g, source)
}

/// Reads `path` as a dataflash `.BIN` into the rows `--attitude` would read from a CSV.
///
/// # Errors
/// The file cannot be read, is no dataflash log, holds fewer than two ATT records, or spans a reboot.
pub fn attitude_from_bin(path: &Path) -> Result<Vec<Attitude>> {
    let bytes =
        std::fs::read(path).with_context(|| format!("reading --attitude {}", path.display()))?;
    let log =
        dataflash_from_bytes(&bytes).with_context(|| format!("--attitude {}", path.display()))?;
    if log.format_named("ATT").is_none() {
        bail!(
            "--attitude {}: no ATT records in it ({} records read): ArduPilot logs them with \
             the LOG_BITMASK bit ATTITUDE_FAST or ATTITUDE_MED",
            path.display(),
            log.records.len()
        );
    }
    let (g, source) = gather(&log);
    let made = g.into_rows("ATT", path)?;
    eprintln!(
        "--attitude {}: {} ATT, {} positions from {source} ({}); {} records of no FMT and {} \
         bytes skipped{}",
        path.display(),
        made.rows.len(),
        made.positions,
        made.from
            .map_or("none: the vehicle at the origin", |f| f.name()),
        log.unknown_records,
        log.skipped_bytes,
        if log.cut_final_record {
            "; the final record cut short and dropped"
        } else {
            ""
        }
    );
    Ok(made.rows)
}
