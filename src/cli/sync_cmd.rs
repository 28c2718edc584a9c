//! `balltrack sync`: offline Pixhawk sync from a recording of the start-up, with the same LED
//! watcher as `run`.

use super::convert::SourceArgs;
use anyhow::{bail, Result};
use balltrack::sync::{LedOutcome, LedWatcher, LED_SEARCH_BLOCK_PX};
use balltrack::vision::image::Rect;
use clap::Args;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct SyncArgs {
    #[command(flatten)]
    pub input: SourceArgs,
    /// The LED's region, X,Y,W,H in pixels (default: searched for: a small, steady, near-saturated
    /// step; "not found" rather than a guess).
    #[arg(long, value_delimiter = ',')]
    pub led_roi: Option<Vec<usize>>,
    /// Pixhawk log time zero after the LED lights, ms (2015 measurement: 343.67).
    #[arg(long, default_value_t = 343.67)]
    pub delay_ms: f64,
    /// Each frame's exposure, µs, as the camera was set (`camera.exposure_us`, or "Exposure
    /// (Absolute)" x 100 µs); 0 = the whole frame period (the period is the frames' own).
    #[arg(long, default_value_t = 0)]
    pub exposure_us: u32,
    /// Frames from the start to look at.
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub fn sync(args: &SyncArgs) -> Result<ExitCode> {
    let roi = match &args.led_roi {
        Some(v) if v.len() != 4 => bail!("--led-roi takes X,Y,W,H"),
        Some(v) => Some(Rect {
            x: v[0],
            y: v[1],
            w: v[2].max(1),
            h: v[3].max(1),
        }),
        None => None,
    };
    let exposure = (args.exposure_us > 0).then_some(args.exposure_us as f64);
    let mut watcher = LedWatcher::new(
        roi,
        LED_SEARCH_BLOCK_PX,
        args.frames,
        33_333.0,
        exposure,
        args.delay_ms * 1000.0,
    );
    let mut src = args.input.open()?;
    let (mut n, mut outcome) = (0usize, None);
    while let Some(f) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
        match f {
            Ok(f) => {
                n += 1;
                outcome = watcher.push(f.t_us, &f.image);
                if outcome.is_some() {
                    break;
                }
            }
            Err(e) => eprintln!("balltrack: skipped {e}"),
        }
    }
    if n < 6 {
        bail!("need at least 6 decodable frames, got {n}");
    }
    let outcome = outcome.or_else(|| watcher.finish());
    let (r, s) = match outcome {
        Some(LedOutcome::Found { roi, sync }) => (roi, sync),
        Some(LedOutcome::NotFound { why }) => match roi {
            Some(r) => bail!(
                "no LED found in the region {},{},{},{}: {why}",
                r.x,
                r.y,
                r.w,
                r.h
            ),
            None => bail!("no LED found in the first {n} frames: {why}"),
        },
        None => bail!("no LED found in the first {n} frames"),
    };
    let v = serde_json::json!({"led_roi": [r.x, r.y, r.w, r.h], "led_frame": s.frame, "led_on_us": s.led_on_us.round(),
        "sigma_us": s.sigma_us.round(), "pixhawk_zero_us": s.pixhawk_zero_us.round(), "contrast": (s.contrast * 10.0).round() / 10.0,
        "period_us": s.period_us.round(), "exposure_us": s.exposure_us.round()});
    if args.json {
        println!("{v}");
    } else {
        println!(
            "LED at {},{} {}x{}: on in frame {} at {:.1} ms (+- {:.1} ms; frames every {:.1} ms, exposed {:.1} ms); Pixhawk log time zero at {:.1} ms of the recording's clock",
            r.x, r.y, r.w, r.h, s.frame, s.led_on_us / 1000.0, s.sigma_us / 1000.0,
            s.period_us / 1000.0, s.exposure_us / 1000.0, s.pixhawk_zero_us / 1000.0
        );
    }
    Ok(ExitCode::SUCCESS)
}
