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
    /// Frame size, for the image-plane panel.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// The SVG to write.
    #[arg(long)]
    pub out: PathBuf,
}

fn columns(path: &Path, names: &[&str]) -> Result<balltrack::telemetry::NumericRows> {
    Ok(balltrack::telemetry::read_csv_columns(path, names)
        .map_err(anyhow::Error::msg)?
        .0)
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

pub fn plot(a: &PlotArgs) -> Result<ExitCode> {
    let (w, h) = a
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<f64>().ok()?, h.parse::<f64>().ok()?)))
        .filter(|&(w, h)| w > 0.0 && h > 0.0)
        .with_context(|| format!("--size {}: expected WxH", a.size))?;
    if a.out.extension().and_then(|e| e.to_str()) != Some("svg") {
        bail!(
            "--out {}: only SVG is written (name it .svg)",
            a.out.display()
        );
    }
    let fr = columns(
        &a.track,
        &[
            "t_us",
            "x",
            "y",
            "distance_mm",
            "ball_mount_x_m",
            "ball_mount_z_m",
        ],
    )?;
    if fr.is_empty() {
        bail!("{}: no records", a.track.display());
    }
    let t0 = fr.iter().find_map(|r| r[0]).unwrap_or(0.0);
    let image: Vec<(f64, f64)> = fr.iter().filter_map(|r| Some((r[1]?, r[2]?))).collect();
    let dist: Vec<(f64, f64)> = fr
        .iter()
        .filter_map(|r| Some(((r[0]? - t0) / 1e6, r[3]? / 1000.0)))
        .collect();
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

    let root = SVGBackend::new(&a.out, (1500, 460)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let style = ShapeStyle::from(&BLUE).stroke_width(1);

    let mut c = ChartBuilder::on(&panels[0])
        .caption(
            format!("image plane ({} detections)", image.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..w, h..0.0)?;
    c.configure_mesh().x_desc("x, px").y_desc("y, px").draw()?;
    c.draw_series(LineSeries::new(image.iter().copied(), style))?;
    c.draw_series(image.iter().map(|&p| Circle::new(p, 1, BLUE.filled())))?;

    let (x0, x1) = range(top.iter().map(|p| p.0));
    let (y0, y1) = range(top.iter().map(|p| p.1));
    let mut c = ChartBuilder::on(&panels[1])
        .caption(
            format!("seen from above ({} located)", top.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    c.configure_mesh()
        .x_desc(top_labels.0)
        .y_desc(top_labels.1)
        .draw()?;
    c.draw_series(LineSeries::new(
        top.iter().copied(),
        ShapeStyle::from(&RED).stroke_width(1),
    ))?;
    c.draw_series(top.iter().map(|&p| Circle::new(p, 1, RED.filled())))?;

    let (t_lo, t_hi) = range(fr.iter().filter_map(|r| r[0]).map(|t| (t - t0) / 1e6));
    let (d0, d1) = range(dist.iter().map(|p| p.1));
    let mut c = ChartBuilder::on(&panels[2])
        .caption(
            format!("laser distance ({} readings)", dist.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(t_lo..t_hi, d0.min(0.0)..d1)?;
    c.configure_mesh()
        .x_desc("time, s")
        .y_desc("distance, m")
        .draw()?;
    c.draw_series(dist.iter().map(|&p| Circle::new(p, 2, GREEN.filled())))?;
    root.present()
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{}: {} detections, {} located, {} distances",
        a.out.display(),
        image.len(),
        top.len(),
        dist.len()
    );
    Ok(ExitCode::SUCCESS)
}
