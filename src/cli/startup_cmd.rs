//! `balltrack led-startup`: a synthetic start-up recording for trying `sync` and `locate` without a
//! Pixhawk: the frames of a recording with a Pixhawk-like power LED coming on at a known time, and
//! an attitude log in Pixhawk time to go with it. Deterministic: the same options give the same bytes.

use super::convert::{refuse_existing_recording, SourceArgs};
use anyhow::{bail, Context, Result};
use balltrack::recording::{Header, PayloadFormat, RecordingWriter};
use balltrack::sync::startup::{Startup, StartupLed};
use balltrack::vision::image::Image;
use clap::Args;
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct StartupArgs {
    #[command(flatten)]
    pub input: SourceArgs,
    /// The recording directory to create (MJPEG); `led-truth.json` and `attitude.csv` go in it too.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// When the LED comes on, ms after the first frame.
    #[arg(long, default_value_t = 200.0)]
    pub on_ms: f64,
    /// Frame rate of the recording made.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Each frame's exposure, µs (0 = the whole frame period).
    #[arg(long, default_value_t = 0)]
    pub exposure_us: u32,
    /// The LED's centre, X,Y px (bottom left; drawn in a dark 88-px Pixhawk case that stays put).
    #[arg(long, value_delimiter = ',', default_values_t = [60.0, 420.0])]
    pub led_at: Vec<f64>,
    /// Pixhawk log time zero after the LED lights, ms.
    #[arg(long, default_value_t = 343.67)]
    pub delay_ms: f64,
    /// Convert at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
}

pub fn led_startup(args: &StartupArgs) -> Result<ExitCode> {
    if !(args.fps.is_finite() && args.fps > 0.0) || args.led_at.len() != 2 {
        bail!("--fps must be positive and --led-at X,Y");
    }
    refuse_existing_recording(&args.out)?;
    let period_us = 1e6 / args.fps;
    let s = Startup {
        period_us,
        exposure_us: if args.exposure_us > 0 {
            (args.exposure_us as f64).min(period_us)
        } else {
            period_us
        },
        led: StartupLed {
            centre_px: [args.led_at[0], args.led_at[1]],
            radius_px: 3.0,
            peak_luma: 300.0,
            on_us: args.on_ms * 1000.0,
        },
        walker: None,
        case_px: Some([args.led_at[0] - 44.0, args.led_at[1] - 44.0, 88.0, 88.0]),
        noise: 1.5,
        gain_drift: 0.0,
        seed: 2015,
    };
    let mut src = args.input.open()?;
    let mut writer: Option<RecordingWriter> = None;
    let mut n = 0usize;
    while let Some(item) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
        if args.max_frames.is_some_and(|m| n >= m) {
            break;
        }
        let Ok(frame) = item else { continue };
        let img = s.render(&frame.image, n);
        let w = match writer.as_mut() {
            Some(w) => w,
            None => writer.insert(RecordingWriter::create(&args.out, &header(&img, args.fps))?),
        };
        w.append(
            n as u64,
            s.frame_time_us(n),
            &jpeg(&img)?,
            Duration::from_secs_f64(1.0 / args.fps),
        )?;
        n += 1;
    }
    let Some(mut w) = writer else {
        bail!("no decodable frames in {}", args.input.input.display());
    };
    w.sync()?;
    let zero_us = s.led.on_us + args.delay_ms * 1000.0;
    let truth = serde_json::json!({"led_centre_px": s.led.centre_px, "led_on_us": s.led.on_us,
        "pixhawk_zero_us": zero_us, "period_us": s.period_us, "exposure_us": s.exposure_us});
    std::fs::write(args.out.join("led-truth.json"), format!("{truth}\n"))
        .context("writing led-truth.json")?;
    let end_us = s.frame_time_us(n) as f64 - zero_us + 1e6;
    write_attitude(&args.out.join("attitude.csv"), end_us)?;
    eprintln!(
        "balltrack: wrote {n} frames to {} (LED on at {:.1} ms, Pixhawk time zero at {:.1} ms), led-truth.json and attitude.csv",
        args.out.display(), s.led.on_us / 1000.0, zero_us / 1000.0
    );
    Ok(ExitCode::SUCCESS)
}

fn header(img: &Image, fps: f64) -> Header {
    Header {
        version: 1,
        format: PayloadFormat::Mjpeg,
        width: img.width,
        height: img.height,
        fps,
    }
}

fn jpeg(img: &Image) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
        .encode(
            &img.data,
            img.width as u32,
            img.height as u32,
            image::ExtendedColorType::Rgb8,
        )
        .context("encoding JPEG")?;
    Ok(out)
}

/// A made-up Pixhawk attitude log at 50 Hz from log time 0 to `end_us`: hovering 10 m up, rolling
/// gently, yawing slowly, drifting north at 0.5 m/s.
fn write_attitude(path: &Path, end_us: f64) -> Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    writeln!(
        f,
        "time_us,roll_deg,pitch_deg,yaw_deg,north_m,east_m,down_m"
    )?;
    let mut t = 0.0;
    while t <= end_us {
        let s = t / 1e6;
        let roll = 2.0 * (std::f64::consts::TAU * s / 4.0).sin();
        writeln!(
            f,
            "{:.0},{roll:.3},1.000,{:.3},{:.3},0.000,-10.000",
            t,
            30.0 + 5.0 * s,
            0.5 * s
        )?;
        t += 20_000.0;
    }
    f.flush()?;
    Ok(())
}
