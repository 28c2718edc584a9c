//! `balltrack sync`: offline Pixhawk sync from a recording of the start-up.

use super::convert::SourceArgs;
use anyhow::{bail, Result};
use balltrack::sync::{find_led_on, find_led_roi, led_samples, scene_luma};
use balltrack::vision::image::Rect;
use clap::Args;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct SyncArgs {
    #[command(flatten)]
    pub input: SourceArgs,
    /// The LED's region, X,Y,W,H in pixels (default: found automatically).
    #[arg(long, value_delimiter = ',')]
    pub led_roi: Option<Vec<usize>>,
    /// Pixhawk log time zero after the LED lights, ms (2015 measurement: 343.67).
    #[arg(long, default_value_t = 343.67)]
    pub delay_ms: f64,
    /// Frames from the start to look at.
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn sync(args: &SyncArgs) -> Result<ExitCode> {
    let mut src = args.input.open()?;
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame() {
        if frames.len() >= args.frames {
            break;
        }
        match f {
            Ok(f) => frames.push((f.t_us, f.image)),
            Err(e) => eprintln!("balltrack: skipped {e}"),
        }
    }
    if frames.len() < 6 {
        bail!("need at least 6 decodable frames, got {}", frames.len());
    }
    let roi = match &args.led_roi {
        Some(v) if v.len() != 4 => bail!("--led-roi takes X,Y,W,H"),
        Some(v) => Rect { x: v[0], y: v[1], w: v[2].max(1), h: v[3].max(1) },
        None => match find_led_roi(&frames, 8) {
            Some(r) => r,
            None => bail!("no LED found: no region brightens and stays bright in the first {} frames (give --led-roi)", frames.len()),
        },
    };
    let mut gaps: Vec<i64> = frames
        .windows(2)
        .map(|w| w[1].0 - w[0].0)
        .filter(|g| *g > 0)
        .collect();
    gaps.sort();
    let period = gaps.get(gaps.len() / 2).copied().unwrap_or(33_333) as f64;
    let samples = led_samples(&frames, roi, &scene_luma(&frames));
    let Some(s) = find_led_on(&samples, period, args.delay_ms * 1000.0) else {
        bail!(
            "no clear LED-on step in the region {},{},{},{}",
            roi.x,
            roi.y,
            roi.w,
            roi.h
        );
    };
    let v = serde_json::json!({"led_roi": [roi.x, roi.y, roi.w, roi.h], "led_frame": s.frame, "led_on_us": s.led_on_us.round(),
        "sigma_us": s.sigma_us.round(), "pixhawk_zero_us": s.pixhawk_zero_us.round(), "contrast": (s.contrast * 10.0).round() / 10.0});
    if args.json {
        println!("{v}");
    } else {
        println!(
            "LED at {},{} {}x{}: on in frame {} at {:.1} ms (+- {:.1} ms); Pixhawk log time zero at {:.1} ms of the recording's clock",
            roi.x, roi.y, roi.w, roi.h, s.frame, s.led_on_us / 1000.0, s.sigma_us / 1000.0, s.pixhawk_zero_us / 1000.0
        );
    }
    Ok(ExitCode::SUCCESS)
}
