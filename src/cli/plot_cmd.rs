//! `balltrack plot`: a flight at a glance, as SVG: the ball's path in the image, its path seen from
//! above, and the laser distance over time.

use anyhow::{bail, Context, Result};
use clap::Args;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A run's frames.csv.
    #[arg(long)]
    pub track: PathBuf,
    /// The output of `balltrack locate` for the same run: the top view is then north/east; without
    /// it, the laser-located ball in the gimbal mount's frame (x right, z forward).
    #[arg(long)]
    pub located: Option<PathBuf>,
    /// The run's laser.csv, for the distance panel (default: laser.csv beside --track, if there).
    #[arg(long)]
    pub laser: Option<PathBuf>,
    /// Frame size, for the image-plane panel (default: the smallest common camera size, 640x480 to
    /// 1920x1080, that holds every detection).
    #[arg(long)]
    pub size: Option<String>,
    /// The SVG to write.
    #[arg(long)]
    pub out: PathBuf,
}

fn columns(path: &Path, names: &[&str]) -> Result<balltrack::telemetry::NumericRows> {
    Ok(balltrack::telemetry::read_csv_columns(path, names)?.0)
}

/// [`columns`] where only the first `required` names must be there: a CSV without the others
/// (`track`'s, which has no laser or mount columns) reads them as empty.
fn columns_some(
    path: &Path,
    names: &[&str],
    required: usize,
) -> Result<balltrack::telemetry::NumericRows> {
    let header: Vec<String> = csv::Reader::from_path(path)
        .and_then(|mut r| r.headers().map(|h| h.iter().map(str::to_string).collect()))
        .unwrap_or_default();
    let present: Vec<&str> = names
        .iter()
        .enumerate()
        .filter(|&(i, n)| i < required || header.iter().any(|h| h == n))
        .map(|(_, n)| *n)
        .collect();
    let at: Vec<Option<usize>> = names
        .iter()
        .map(|n| present.iter().position(|p| p == n))
        .collect();
    Ok(columns(path, &present)?
        .into_iter()
        .map(|r| at.iter().map(|i| i.and_then(|i| r[i])).collect())
        .collect())
}

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(0.5);
    (lo - pad, hi + pad)
}

/// Frame sizes the C920 (and most webcams) deliver, smallest first.
const CAMERA_SIZES: [(f64, f64); 6] = [
    (640.0, 480.0),
    (720.0, 480.0),
    (800.0, 600.0),
    (1280.0, 720.0),
    (1600.0, 896.0),
    (1920.0, 1080.0),
];

/// The smallest of [`CAMERA_SIZES`] that holds every point (with its radius), else the points' extent.
fn size_for(points: &[(f64, f64, f64)]) -> (f64, f64) {
    let (xm, ym) = points.iter().fold((0.0f64, 0.0f64), |(a, b), &(x, y, r)| {
        (a.max(x + r), b.max(y + r))
    });
    CAMERA_SIZES
        .iter()
        .copied()
        .find(|&(w, h)| xm <= w && ym <= h)
        .unwrap_or((xm.ceil(), ym.ceil()))
}

/// The laser's readings with a distance: (time on the run's clock, µs; distance, mm).
fn laser_readings(path: &Path) -> Result<Vec<(f64, f64)>> {
    Ok(columns(path, &["t_us", "distance_mm"])
        .with_context(|| format!("--laser {}", path.display()))?
        .iter()
        .filter_map(|r| Some((r[0]?, r[1]?)))
        .collect())
}

/// Without laser.csv: one reading per run of frames showing the same one (its age only grows while
/// it is the latest). Returns (frame time, µs; distance, mm) at the first frame that shows each.
fn readings_from_frames(rows: &balltrack::telemetry::NumericRows) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut last: Option<(f64, f64)> = None; // (distance, age) in the previous frame
    for r in rows {
        match (r[0], r[3], r[6]) {
            (Some(t), Some(mm), age) => {
                let age = age.unwrap_or(0.0);
                let same = last.is_some_and(|(m, a)| m == mm && age >= a);
                if !same {
                    out.push((t, mm));
                }
                last = Some((mm, age));
            }
            _ => last = None,
        }
    }
    out
}

pub fn plot(a: &PlotArgs) -> Result<ExitCode> {
    let given_size = match &a.size {
        None => None,
        Some(s) => Some(
            s.split_once('x')
                .and_then(|(w, h)| Some((w.parse::<f64>().ok()?, h.parse::<f64>().ok()?)))
                .filter(|&(w, h)| w > 0.0 && h > 0.0)
                .with_context(|| format!("--size {s}: expected WxH"))?,
        ),
    };
    if a.out.extension().and_then(|e| e.to_str()) != Some("svg") {
        bail!(
            "--out {}: only SVG is written (name it .svg)",
            a.out.display()
        );
    }
    // frames.csv of `run` and `sim` has every column; `track`'s CSV only the first three.
    let fr = columns_some(
        &a.track,
        &[
            "t_us",
            "x",
            "y",
            "distance_mm",
            "ball_mount_x_m",
            "ball_mount_z_m",
            "distance_age_ms",
            "r",
            "mono_us",
        ],
        3,
    )?;
    if fr.is_empty() {
        bail!("{}: no records", a.track.display());
    }
    let t0 = fr.iter().find_map(|r| r[0]).unwrap_or(0.0);
    let circles: Vec<(f64, f64, f64)> = fr
        .iter()
        .filter_map(|r| Some((r[1]?, r[2]?, r[7].unwrap_or(0.0))))
        .collect();
    let image: Vec<(f64, f64)> = circles.iter().map(|&(x, y, _)| (x, y)).collect();
    let (w, h) = given_size.unwrap_or_else(|| size_for(&circles));
    // laser.csv is stamped on the run's clock (mono_us in frames.csv), frames.csv's t_us on the
    // frames' own; the panel's time is seconds since the first frame on either.
    let laser_csv = a.laser.clone().or_else(|| {
        let p = a.track.with_file_name("laser.csv");
        p.is_file().then_some(p)
    });
    let dist: Vec<(f64, f64)> = match &laser_csv {
        Some(p) => {
            let m0 = fr.iter().find_map(|r| r[8]).unwrap_or(0.0);
            laser_readings(p)?
                .into_iter()
                .map(|(t, mm)| ((t - m0) / 1e6, mm / 1000.0))
                .collect()
        }
        None => readings_from_frames(&fr)
            .into_iter()
            .map(|(t, mm)| ((t - t0) / 1e6, mm / 1000.0))
            .collect(),
    };
    let (top, top_labels): (Vec<(f64, f64)>, (&str, &str)) = match &a.located {
        Some(p) => (
            columns(p, &["east_m", "north_m"])?
                .iter()
                .filter_map(|r| Some((r[0]?, r[1]?)))
                .collect(),
            ("east, m", "north, m"),
        ),
        None => (
            fr.iter().filter_map(|r| Some((r[4]?, r[5]?))).collect(),
            ("right of the mount, m", "ahead of the mount, m"),
        ),
    };

    let (t_lo, t_hi) = range(
        fr.iter()
            .filter_map(|r| r[0])
            .map(|t| (t - t0) / 1e6)
            .chain(dist.iter().map(|p| p.0)),
    );
    let panels = Panels {
        image: &image,
        size: (w, h),
        top: &top,
        top_labels,
        dist: &dist,
        time: (t_lo, t_hi),
    };
    draw(&a.out, &panels)?;
    // A CSV does not say the frames' size: say where the panel's came from.
    let size = match given_size {
        Some(_) => format!("{w}x{h}"),
        None => format!(
            "{w}x{h} (the smallest camera size that holds them: the CSV does not record the frame size; --size WxH gives it)"
        ),
    };
    println!(
        "{}: {} detections in {size}, {} located, {} laser readings ({})",
        a.out.display(),
        image.len(),
        top.len(),
        dist.len(),
        match &laser_csv {
            Some(p) => format!("from {}", p.display()),
            None => "from the frames, no laser.csv".into(),
        }
    );
    Ok(ExitCode::SUCCESS)
}

/// What the three panels show.
struct Panels<'a> {
    image: &'a [(f64, f64)],
    size: (f64, f64),
    top: &'a [(f64, f64)],
    top_labels: (&'a str, &'a str),
    dist: &'a [(f64, f64)],
    time: (f64, f64),
}

/// Draws the image plane, the view from above and the laser distances side by side (SVG).
fn draw(out: &Path, p: &Panels) -> Result<()> {
    let root = SVGBackend::new(out, (1500, 460)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let style = ShapeStyle::from(&BLUE).stroke_width(1);

    let mut c = ChartBuilder::on(&panels[0])
        .caption(
            format!("image plane ({} detections)", p.image.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..p.size.0, p.size.1..0.0)?;
    c.configure_mesh().x_desc("x, px").y_desc("y, px").draw()?;
    c.draw_series(LineSeries::new(p.image.iter().copied(), style))?;
    c.draw_series(p.image.iter().map(|&p| Circle::new(p, 1, BLUE.filled())))?;

    let (x0, x1) = range(p.top.iter().map(|p| p.0));
    let (y0, y1) = range(p.top.iter().map(|p| p.1));
    let mut c = ChartBuilder::on(&panels[1])
        .caption(
            format!("seen from above ({} located)", p.top.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    c.configure_mesh()
        .x_desc(p.top_labels.0)
        .y_desc(p.top_labels.1)
        .draw()?;
    c.draw_series(LineSeries::new(
        p.top.iter().copied(),
        ShapeStyle::from(&RED).stroke_width(1),
    ))?;
    c.draw_series(p.top.iter().map(|&p| Circle::new(p, 1, RED.filled())))?;

    let (d0, d1) = range(p.dist.iter().map(|p| p.1));
    let mut c = ChartBuilder::on(&panels[2])
        .caption(
            format!("laser distance ({} readings)", p.dist.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(p.time.0..p.time.1, d0.min(0.0)..d1)?;
    c.configure_mesh()
        .x_desc("time, s")
        .y_desc("distance, m")
        .draw()?;
    c.draw_series(p.dist.iter().map(|&p| Circle::new(p, 2, GREEN.filled())))?;
    root.present()
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}
