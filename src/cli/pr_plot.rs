//! Drawing a precision-recall curve (SVG), for `train-verifier` and `eval`.

use anyhow::{anyhow, Result};
use balltrack::training::verifier::PrPoint;
use plotters::prelude::*;
use std::path::Path;

/// Draws `points` with the operating point `threshold` marked.
pub fn draw(path: &Path, title: &str, points: &[PrPoint], threshold: f64) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<std::io::Error>| anyhow!("drawing {}: {e}", path.display());
    let root = SVGBackend::new(path, (640, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(46)
        .build_cartesian_2d(0.0f64..1.0, 0.0f64..1.02)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("recall")
        .y_desc("precision")
        .draw()
        .map_err(e)?;
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|q| (q.recall, q.precision)),
            &BLUE,
        ))
        .map_err(e)?;
    let op = points.iter().min_by(|a, b| {
        (a.threshold - threshold)
            .abs()
            .total_cmp(&(b.threshold - threshold).abs())
    });
    if let Some(q) = op {
        chart
            .draw_series(std::iter::once(Circle::new(
                (q.recall, q.precision),
                5,
                RED.filled(),
            )))
            .map_err(e)?
            .label(format!("operating point p_ball >= {threshold:.2}"))
            .legend(|(x, y)| Circle::new((x, y), 4, RED.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}
