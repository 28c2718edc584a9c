//! `balltrack convert`: turns image files (or any input) into a recording, for tests, benchmarks and
//! users with old footage.

use anyhow::{bail, Context, Result};
use balltrack::frames::{self, convert_rgb, DecodeOptions, FrameSource};
use balltrack::recording::{Header, PayloadFormat, RecordingWriter};
use balltrack::vision::image::{Image, PixelFormat};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// The input of a command that only reads frames (`convert`, `sync`): no tracker, so none of the
/// tracker's options.
#[derive(Args, Debug, Clone)]
pub struct SourceArgs {
    /// A recording directory (from `record` or `convert`), a directory of .jpg/.png frames (sorted by
    /// name), one image, or an .mjpeg stream file.
    #[arg(long, short)]
    pub input: PathBuf,
}

impl SourceArgs {
    /// Opens the input.
    ///
    /// # Errors
    /// When it does not exist or holds no frames.
    pub fn open(&self) -> Result<Box<dyn FrameSource>> {
        frames::open(&self.input, DecodeOptions::default())
            .with_context(|| format!("opening --input {}", self.input.display()))
    }
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    #[command(flatten)]
    pub input: SourceArgs,
    /// Convert at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// The recording directory to create (refused if it already holds a recording).
    #[arg(long)]
    pub out: PathBuf,
    /// Payload format: raw `yuyv` (as the C920 streams 640x480) or `mjpeg`.
    #[arg(long, value_parser = ["yuyv", "mjpeg"], default_value = "yuyv")]
    pub format: String,
    /// Resize every frame to WxH (e.g. 640x480) first.
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Frame rate for the timestamps when the input has none of its own.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// JPEG quality for `mjpeg`.
    #[arg(long, default_value_t = 90)]
    pub quality: u8,
    /// For `mjpeg`: a restart marker every N rows of MCUs (0: none), to test a camera stream that
    /// has restart markers. The frames are rewritten losslessly (same pixels) by libjpeg-turbo,
    /// so this needs the `board` (or `turbojpeg`) feature.
    #[arg(long, default_value_t = 0)]
    pub restart_rows: usize,
}

/// Adds restart markers to each MJPEG payload of a conversion (`--restart-rows`).
struct Restarts {
    /// The rewriter and the rows of MCUs per restart interval, when there are restart markers.
    #[cfg(feature = "turbojpeg")]
    turbo: Option<(balltrack::frames::turbo::TurboDecoder, usize)>,
}

impl Restarts {
    /// For `--restart-rows rows` (0: none) of a `format` recording.
    fn new(rows: usize, format: PayloadFormat) -> Result<Self> {
        if rows > 0 && format != PayloadFormat::Mjpeg {
            bail!("--restart-rows is for --format mjpeg");
        }
        if rows > 65535 {
            bail!("--restart-rows must be at most 65535, got {rows}");
        }
        #[cfg(feature = "turbojpeg")]
        let turbo = if rows > 0 {
            Some((balltrack::frames::turbo::TurboDecoder::new()?, rows))
        } else {
            None
        };
        #[cfg(not(feature = "turbojpeg"))]
        if rows > 0 {
            bail!("--restart-rows needs libjpeg-turbo: build with --features board");
        }
        Ok(Restarts {
            #[cfg(feature = "turbojpeg")]
            turbo,
        })
    }

    /// The payload with its restart markers (unchanged without `--restart-rows`).
    fn apply(&mut self, jpeg: Vec<u8>) -> Result<Vec<u8>> {
        #[cfg(feature = "turbojpeg")]
        if let Some((t, rows)) = self.turbo.as_mut() {
            return t
                .with_restart_rows(&jpeg, *rows)
                .context("adding restart markers");
        }
        Ok(jpeg)
    }
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("size must look like 640x480, got {s:?}"))?;
    let p = |side: &str, v: &str| match v.parse::<u32>() {
        Ok(n) if (1..=8192).contains(&n) => Ok(n),
        Ok(n) => Err(format!(
            "{side} {n} in {s:?}: a frame side must be 1..=8192 px"
        )),
        Err(_) => Err(format!(
            "{side} {v:?} in {s:?} is not a whole number of pixels"
        )),
    };
    Ok((p("width", w)?, p("height", h)?))
}

/// Refuses an `--out` that already holds a recording, saying what to do, before any work is done
/// (the writer refuses it too, but only once the first frame is ready, and without the remedy).
///
/// # Errors
/// When `out` holds a `recording.json`.
pub fn refuse_existing_recording(out: &Path) -> Result<()> {
    if out.join("recording.json").exists() {
        bail!(
            "--out {} already holds a recording: remove it first (rm -r {}) or choose another --out",
            out.display(),
            out.display()
        );
    }
    Ok(())
}

pub fn convert(args: &ConvertArgs) -> Result<ExitCode> {
    if !(args.fps.is_finite() && args.fps > 0.0) {
        bail!("--fps must be a positive number, got {}", args.fps);
    }
    refuse_existing_recording(&args.out)?;
    let mut src = args.input.open()?;
    let mut writer: Option<RecordingWriter> = None;
    let format = if args.format == "mjpeg" {
        PayloadFormat::Mjpeg
    } else {
        PayloadFormat::Yuyv
    };
    let mut restarts = Restarts::new(args.restart_rows, format)?;
    let mut n = 0u64;
    while let Some(item) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
        if args.max_frames.is_some_and(|m| n as usize >= m) {
            break;
        }
        let frame = match item {
            Ok(f) => f,
            Err(e) => {
                eprintln!("balltrack: skipped {e}");
                continue;
            }
        };
        let mut rgb = frame.image.to_rgb();
        if let Some((w, h)) = args.size {
            let buf = image::RgbImage::from_raw(rgb.width as u32, rgb.height as u32, rgb.data)
                .context("frame buffer")?;
            let out = image::imageops::resize(&buf, w, h, image::imageops::FilterType::Triangle);
            rgb = Image::from_raw(w as usize, h as usize, PixelFormat::Rgb24, out.into_raw())
                .context("resized frame")?;
        }
        if format == PayloadFormat::Yuyv && rgb.width % 2 == 1 {
            bail!(
                "{}x{} frames cannot be YUYV: it packs two pixels in four bytes, so the width must be even (give --size {}x{} or --format mjpeg)",
                rgb.width,
                rgb.height,
                rgb.width - 1,
                rgb.height
            );
        }
        if writer.is_none() {
            let header = Header {
                version: 1,
                format,
                width: rgb.width,
                height: rgb.height,
                fps: args.fps,
            };
            writer = Some(RecordingWriter::create(&args.out, &header)?);
        }
        let payload = match format {
            PayloadFormat::Yuyv => convert_rgb(&rgb, PixelFormat::Yuyv).data,
            PayloadFormat::Mjpeg => {
                let mut out = Vec::new();
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, args.quality)
                    .encode(
                        &rgb.data,
                        rgb.width as u32,
                        rgb.height as u32,
                        image::ExtendedColorType::Rgb8,
                    )
                    .context("encoding JPEG")?;
                restarts.apply(out)?
            }
        };
        let t_us = (n as f64 * 1e6 / args.fps).round() as i64;
        if let Some(w) = writer.as_mut() {
            w.append(n, t_us, &payload, Duration::from_secs_f64(1.0 / args.fps))?;
        }
        n += 1;
    }
    match writer {
        Some(mut w) => {
            w.sync()?;
            eprintln!("balltrack: wrote {n} frames to {}", args.out.display());
            Ok(ExitCode::SUCCESS)
        }
        None => bail!("no decodable frames in {}", args.input.input.display()),
    }
}
