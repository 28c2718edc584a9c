//! `balltrack record` and `balltrack probe`: live V4L2 capture.

use anyhow::{bail, Context, Result};
use balltrack::recording::{record, Header, PayloadFormat, RecordingWriter};
use clap::{Args, ValueEnum};
use gimbal::camera::{CameraFormat, Capture, Mode};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Fmt {
    Yuyv,
    Mjpeg,
}

#[derive(Args, Debug)]
pub struct RecordArgs {
    /// The camera (`/dev/video0`, or `/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920_*-video-index0`).
    #[arg(long)]
    pub device: PathBuf,
    /// Pixel format to ask for.
    #[arg(long, value_enum, default_value_t = Fmt::Yuyv)]
    pub format: Fmt,
    /// Frame size, WxH.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Frame rate.
    #[arg(long, default_value_t = 30)]
    pub fps: u32,
    /// The recording directory to create.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this many frames (default: until Ctrl-C).
    #[arg(long)]
    pub frames: Option<u64>,
    /// Keep only the newest frame when several are queued.
    #[arg(long)]
    pub newest: bool,
}

pub fn record_cmd(args: &RecordArgs) -> Result<ExitCode> {
    let (w, h) = args
        .size
        .split_once('x')
        .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)))
        .context("--size must look like 640x480")?;
    if w == 0 || h == 0 || args.fps == 0 {
        bail!("--size and --fps must be positive");
    }
    let format = match args.format {
        Fmt::Yuyv => CameraFormat::Yuyv,
        Fmt::Mjpeg => CameraFormat::Mjpeg,
    };
    let mode = Mode {
        format,
        width: w,
        height: h,
        fps: args.fps as f64,
    };
    super::convert::refuse_existing_recording(&args.out)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let opener = gimbal::camera::v4l2::V4lOpener {
        path: args.device.clone(),
        newest: args.newest,
        controls: Vec::new(),
    };
    let mut cap = Capture::open(opener, mode, Duration::from_secs(2), 5)
        .with_context(|| format!("opening {}", args.device.display()))?;
    let m = cap.mode();
    eprintln!(
        "balltrack: recording {:?} {}x{} at {:.1} fps from {}",
        m.format,
        m.width,
        m.height,
        m.fps,
        args.device.display()
    );
    let header = Header {
        version: 1,
        format: if format == CameraFormat::Yuyv {
            PayloadFormat::Yuyv
        } else {
            PayloadFormat::Mjpeg
        },
        width: m.width as usize,
        height: m.height as usize,
        fps: m.fps,
    };
    let mut wr = RecordingWriter::create(&args.out, &header)?;
    let stats = record(&mut cap, &mut wr, args.frames, &stop)?;
    eprintln!(
        "{}",
        serde_json::json!({"recorded": wr.frames_written(), "capture": stats})
    );
    Ok(ExitCode::SUCCESS)
}

pub fn probe() -> Result<ExitCode> {
    let lines = gimbal::camera::v4l2::probe();
    if lines.is_empty() {
        println!(
            "no video devices (is the camera plugged in? see `lsusb`, `dmesg | grep uvcvideo`)"
        );
        return Ok(ExitCode::from(1));
    }
    for l in lines {
        println!("{l}");
    }
    Ok(ExitCode::SUCCESS)
}
