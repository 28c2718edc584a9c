//! `balltrack locate`: the ball's position in the body, vehicle and inertial frames, with covariance,
//! from a run's `frames.csv` and a Pixhawk attitude (and position) log.

use anyhow::{bail, Context, Result};
use balltrack::config::Config;
use balltrack::geometry::Intrinsics;
use balltrack::geometry::{ball_in_camera, locate, LocateSettings, Mounting};
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct LocateArgs {
    /// A run's frames.csv (it must carry Pixhawk time: the LED sync found).
    #[arg(long)]
    pub track: PathBuf,
    /// Pixhawk attitude log, CSV with a header: `time_us` (Pixhawk log time, µs), `roll_deg`,
    /// `pitch_deg`, `yaw_deg`, and optionally `north_m`, `east_m`, `down_m` (the vehicle's position);
    /// other columns are ignored. Rows in time order. Or a ground station's `.tlog` of the flight
    /// (its ATTITUDE and LOCAL_POSITION_NED or GLOBAL_POSITION_INT), or the autopilot's dataflash
    /// `.BIN` (its ATT and POS or GPS).
    #[arg(long)]
    pub attitude: PathBuf,
    /// The run's configuration, for `[mounting]` (default: an untilted camera at the body origin).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Frame size the x, y columns refer to.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// A laser reading counts when on target and at most this old, ms.
    #[arg(long, default_value_t = 200)]
    pub max_age_ms: u64,
    /// Range assumed without a laser reading, m (default: the config's `[locate]`, else 10).
    #[arg(long)]
    pub baseline_m: Option<f64>,
    /// Centre error of a detection, px, one sigma (default: the config's `[locate]`, else 1.5).
    #[arg(long)]
    pub sigma_px: Option<f64>,
    /// Output CSV (default: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One attitude sample.
#[derive(Debug, Clone, Copy)]
pub struct Attitude {
    /// Pixhawk boot time, µs.
    pub t_us: f64,
    /// Roll, pitch, yaw, degrees.
    pub rpy: [f64; 3],
    /// The vehicle's position, north, east, down, m.
    pub ned: [f64; 3],
}

#[derive(Serialize)]
struct Row {
    frame: u64,
    pixhawk_us: i64,
    range: &'static str,
    cam_x_m: f64,
    cam_y_m: f64,
    cam_z_m: f64,
    body_x_m: f64,
    body_y_m: f64,
    body_z_m: f64,
    vehicle_n_m: f64,
    vehicle_e_m: f64,
    vehicle_d_m: f64,
    north_m: f64,
    east_m: f64,
    down_m: f64,
    cov_nn: f64,
    cov_ne: f64,
    cov_nd: f64,
    cov_ee: f64,
    cov_ed: f64,
    cov_dd: f64,
}

fn read_attitude(path: &PathBuf) -> Result<Vec<Attitude>> {
    let mut rd = csv::Reader::from_path(path)
        .with_context(|| format!("reading --attitude {}", path.display()))?;
    let h = rd.headers()?.clone();
    let col = |n: &str| h.iter().position(|c| c.trim() == n);
    let need = |n: &str| {
        col(n).with_context(|| {
            format!(
                "--attitude {}: no column {n} (expected time_us, roll_deg, pitch_deg, yaw_deg)",
                path.display()
            )
        })
    };
    let (t, r, p, y) = (
        need("time_us")?,
        need("roll_deg")?,
        need("pitch_deg")?,
        need("yaw_deg")?,
    );
    let pos = [col("north_m"), col("east_m"), col("down_m")];
    let mut out: Vec<Attitude> = Vec::new();
    for (i, rec) in rd.records().enumerate() {
        let rec = rec.with_context(|| format!("--attitude {}: row {}", path.display(), i + 2))?;
        let num = |k: usize| -> Result<f64> {
            let v: f64 = rec.get(k).unwrap_or("").trim().parse().with_context(|| {
                format!("--attitude {}: row {}: not a number", path.display(), i + 2)
            })?;
            if !v.is_finite() {
                bail!("--attitude {}: row {}: not finite", path.display(), i + 2);
            }
            Ok(v)
        };
        let a = Attitude {
            t_us: num(t)?,
            rpy: [num(r)?, num(p)?, num(y)?],
            ned: [
                pos[0].map(num).transpose()?.unwrap_or(0.0),
                pos[1].map(num).transpose()?.unwrap_or(0.0),
                pos[2].map(num).transpose()?.unwrap_or(0.0),
            ],
        };
        if out.last().is_some_and(|l| a.t_us <= l.t_us) {
            bail!(
                "--attitude {}: row {}: time goes backwards",
                path.display(),
                i + 2
            );
        }
        out.push(a);
    }
    if out.len() < 2 {
        bail!("--attitude {}: needs at least two rows", path.display());
    }
    Ok(out)
}

/// The attitude at `t` (the angles by the interpolation `run` uses, the position linear); `None`
/// outside the log.
fn attitude_at(log: &[Attitude], t: f64) -> Option<Attitude> {
    let i = log.partition_point(|a| a.t_us <= t);
    if i == 0 || i == log.len() && t > log[log.len() - 1].t_us {
        return None;
    }
    let (a, b) = (log[i - 1], log[i.min(log.len() - 1)]);
    if b.t_us <= a.t_us {
        return Some(a);
    }
    let w = (t - a.t_us) / (b.t_us - a.t_us);
    let lerp = |x: f64, y: f64| x + (y - x) * w;
    // The angles as `run` interpolates them between ATTITUDE messages.
    let rad = |v: &Attitude| gimbal::mavlink::attitude::Attitude {
        roll_rad: v.rpy[0].to_radians(),
        pitch_rad: v.rpy[1].to_radians(),
        yaw_rad: v.rpy[2].to_radians(),
    };
    let at = gimbal::mavlink::attitude::Attitude::between(&rad(&a), &rad(&b), w);
    Some(Attitude {
        t_us: t,
        rpy: [at.roll_rad, at.pitch_rad, at.yaw_rad].map(f64::to_degrees),
        ned: [
            lerp(a.ned[0], b.ned[0]),
            lerp(a.ned[1], b.ned[1]),
            lerp(a.ned[2], b.ned[2]),
        ],
    })
}

/// The frame's intrinsics (the config's `[camera.lens]` or the C920's, at `--size`), mounting and
/// locate settings from the arguments and the optional config.
fn settings_of(a: &LocateArgs) -> Result<(Intrinsics, Mounting, LocateSettings)> {
    let (w, h) = a
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
        .filter(|&(w, h)| w > 0 && h > 0)
        .with_context(|| format!("--size {}: expected WxH, e.g. 640x480", a.size))?;
    let (lens, mounting, from_config) = match &a.config {
        Some(p) => {
            let c = Config::load(p)?;
            (c.camera.lens, c.mounting, c.locate)
        }
        None => Default::default(),
    };
    let settings = LocateSettings {
        baseline_m: a.baseline_m.unwrap_or(from_config.baseline_m),
        sigma_px: a.sigma_px.unwrap_or(from_config.sigma_px),
        ..from_config
    };
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !(positive(settings.baseline_m) && positive(settings.sigma_px)) {
        bail!("--baseline-m and --sigma-px must be positive numbers");
    }
    Ok((lens.at(w, h), mounting, settings))
}

/// The located ball of one record: frame and Pixhawk time, pixel, gimbal angles, laser range.
#[allow(clippy::too_many_arguments)]
fn located_row(
    (frame, px_us): (u64, i64),
    (x, y): (f64, f64),
    (pan, tilt): (f64, f64),
    laser: Option<f64>,
    at: &Attitude,
    intr: &Intrinsics,
    mounting: &Mounting,
    settings: &LocateSettings,
) -> Row {
    let cam = ball_in_camera(x, y, intr, laser, settings);
    let l = locate(cam, pan, tilt, mounting, at.rpy, at.ned);
    let (cm, b, v, n, k) = (
        l.camera.mean,
        l.body.mean,
        l.vehicle.mean,
        l.inertial.mean,
        l.inertial.cov,
    );
    Row {
        frame,
        pixhawk_us: px_us,
        range: if laser.is_some() { "laser" } else { "baseline" },
        cam_x_m: cm.x,
        cam_y_m: cm.y,
        cam_z_m: cm.z,
        body_x_m: b.x,
        body_y_m: b.y,
        body_z_m: b.z,
        vehicle_n_m: v.x,
        vehicle_e_m: v.y,
        vehicle_d_m: v.z,
        north_m: n.x,
        east_m: n.y,
        down_m: n.z,
        cov_nn: k[(0, 0)],
        cov_ne: k[(0, 1)],
        cov_nd: k[(0, 2)],
        cov_ee: k[(1, 1)],
        cov_ed: k[(1, 2)],
        cov_dd: k[(2, 2)],
    }
}

pub fn locate_cmd(a: &LocateArgs) -> Result<ExitCode> {
    let (intr, mounting, settings) = settings_of(a)?;
    let ext = a.attitude.extension().and_then(|e| e.to_str());
    let att = match ext.map(str::to_ascii_lowercase).as_deref() {
        Some("tlog") => super::locate_tlog::attitude_from_tlog(&a.attitude)?,
        Some("bin") => super::locate_bin::attitude_from_bin(&a.attitude)?,
        _ => read_attitude(&a.attitude)?,
    };
    let (rows, partial) =
        balltrack::telemetry::read_csv_columns(&a.track, &balltrack::record::LOCATE_COLUMNS)
            .context("--track: not a frames.csv of `balltrack run`?")?;
    let with_ball = rows.iter().filter(|r| r[1].is_some() && r[2].is_some());
    let (balls, timed) = with_ball.fold((0usize, 0usize), |(b, t), r| {
        (b + 1, t + r[8].is_some() as usize)
    });
    if balls == 0 {
        bail!(
            "--track {}: none of its {} records has a detection: nothing to locate",
            a.track.display(),
            rows.len()
        );
    }
    if timed == 0 {
        bail!(
            "--track {}: no record carries Pixhawk time (pixhawk_us is empty): the run never found the \
             Pixhawk LED. Run with `[sync] enabled = true` and the LED's `led_roi` in the config, and \
             film the Pixhawk powering up at the start",
            a.track.display()
        );
    }
    let out: Box<dyn Write> = match &a.out {
        Some(p) => Box::new(
            std::fs::File::create(p).with_context(|| format!("creating --out {}", p.display()))?,
        ),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut wtr = csv::Writer::from_writer(out);
    let (mut written, mut no_ball, mut no_time, mut outside) = (0usize, 0usize, 0usize, 0usize);
    for r in &rows {
        let (Some(x), Some(y)) = (r[1], r[2]) else {
            no_ball += 1;
            continue;
        };
        let Some(px_us) = r[8].map(|t| t as i64) else {
            no_time += 1;
            continue;
        };
        let Some(at) = attitude_at(&att, px_us as f64) else {
            outside += 1;
            continue;
        };
        let (pan, tilt) = (r[3].unwrap_or(0.0), r[4].unwrap_or(0.0));
        let laser = match (r[5], r[6], r[7]) {
            (Some(on), Some(mm), Some(age)) if on == 1.0 && age <= a.max_age_ms as f64 => {
                Some((mm + mounting.range_offset_mm) / 1000.0)
            }
            _ => None,
        };
        let at_frame = (r[0].unwrap_or(0.0) as u64, px_us);
        let row = located_row(
            at_frame,
            (x, y),
            (pan, tilt),
            laser,
            &at,
            &intr,
            &mounting,
            &settings,
        );
        wtr.serialize(row)?;
        written += 1;
    }
    wtr.flush()?;
    drop(wtr);
    if written == 0 {
        if let Some(p) = &a.out {
            // Nothing but a header: leave no file that looks like a result.
            let _ = std::fs::remove_file(p);
        }
        eprintln!(
            "balltrack: error: none of the {balls} detections could be located: {outside} are outside the \
             attitude log's time span ({:.3} s to {:.3} s of Pixhawk time)",
            att[0].t_us / 1e6,
            att[att.len() - 1].t_us / 1e6
        );
        return Ok(ExitCode::from(1));
    }
    eprintln!(
        "located {written} of {} records; skipped {no_ball} without a ball, {no_time} without Pixhawk time, {outside} outside the attitude log{}",
        rows.len(),
        if partial { " (the track file's last record was cut and dropped)" } else { "" }
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gimbal::mavlink::attitude::{AttitudeHistory, AttitudeSample};

    /// `locate` places the attitude between a log's rows where `run` places it between the same
    /// ATTITUDE messages, across the yaw's wrap too.
    #[test]
    fn locate_interpolates_the_attitude_as_run_does() {
        let rows = [(1_000u32, [2.0, -1.0, 179.0]), (1_100, [4.0, 3.0, -177.0])];
        let mut run = AttitudeHistory::new(8, 1000);
        let mut log = Vec::new();
        for (ms, rpy) in rows {
            let [roll_rad, pitch_rad, yaw_rad] = rpy.map(f64::to_radians);
            run.push(AttitudeSample {
                t_local_us: 0,
                time_boot_ms: ms,
                pixhawk_us: i64::from(ms) * 1000,
                boot: 0,
                roll_rad,
                pitch_rad,
                yaw_rad,
                roll_rate_rad_s: 0.0,
                pitch_rate_rad_s: 0.0,
                yaw_rate_rad_s: 0.0,
            });
            log.push(Attitude {
                t_us: f64::from(ms) * 1000.0,
                rpy,
                ned: [0.0; 3],
            });
        }
        for t_us in [1_000_000i64, 1_025_000, 1_050_000, 1_099_000] {
            let a = run.at(t_us).unwrap();
            let l = attitude_at(&log, t_us as f64).unwrap();
            let want = [a.roll_rad, a.pitch_rad, a.yaw_rad].map(f64::to_degrees);
            for k in 0..3 {
                assert!(
                    (l.rpy[k] - want[k]).abs() < 1e-9,
                    "{t_us}: {l:?} vs {want:?}"
                );
            }
        }
        // Halfway across the wrap: 181 degrees, not -1.
        let mid = attitude_at(&log, 1_050_000.0).unwrap().rpy[2];
        assert!((mid.rem_euclid(360.0) - 181.0).abs() < 1e-9, "{mid}");
    }
}
