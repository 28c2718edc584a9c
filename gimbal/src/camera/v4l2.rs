//! The V4L2 backend: mmap streaming with all buffers queued, a timeout on every dequeue, payloads trimmed
//! to `bytesused`, the kernel's monotonic timestamps, and a format read back from the driver.

use super::{Camera, CameraError, CameraFormat, CameraOpener, FrameMeta, Mode};
use std::path::PathBuf;
use std::time::Duration;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::{CaptureStream, Stream as _};
use v4l::video::Capture as _;
use v4l::{Device, FourCC};

/// A V4L2 capture device.
pub struct V4lCamera {
    // Declared first so it drops (STREAMOFF, unmap) before the device closes.
    stream: Option<Stream<'static>>,
    _dev: Device,
    mode: Mode,
    newest: bool,
}

fn err(e: std::io::Error) -> CameraError {
    match e.raw_os_error() {
        Some(19) | Some(5) => CameraError::Gone(e.to_string()), // ENODEV, EIO: unplugged
        _ if e.kind() == std::io::ErrorKind::TimedOut => CameraError::Timeout(Duration::ZERO),
        _ => CameraError::Io(e),
    }
}

impl V4lCamera {
    /// Opens `path`, asks for `mode`, and reads back what the driver set. With `newest`, every call
    /// returns the most recent frame, skipping older ones still queued.
    ///
    /// # Errors
    /// [`CameraError`] naming what failed.
    pub fn open(path: &std::path::Path, mode: &Mode, newest: bool) -> Result<Self, CameraError> {
        Self::open_with_controls(path, mode, newest, &[])
    }

    /// [`V4lCamera::open`], then sets camera controls by their driver names, case-insensitively
    /// (e.g. `("Exposure, Auto", 1)`, `("White Balance Temperature, Auto", 0)`, `("Focus, Auto", 0)`;
    /// `v4l2-ctl -l` lists them). A control the camera lacks is an error naming it.
    ///
    /// # Errors
    /// [`CameraError`] naming what failed.
    pub fn open_with_controls(
        path: &std::path::Path,
        mode: &Mode,
        newest: bool,
        controls: &[(String, i64)],
    ) -> Result<Self, CameraError> {
        let dev = Device::with_path(path).map_err(err)?;
        if !controls.is_empty() {
            let known = dev.query_controls().map_err(err)?;
            for (name, value) in controls {
                let d = known
                    .iter()
                    .find(|d| d.name.eq_ignore_ascii_case(name))
                    .ok_or_else(|| {
                        let names: Vec<&str> = known.iter().map(|d| d.name.as_str()).collect();
                        CameraError::Io(std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            format!(
                                "camera has no control {name:?} (it has: {})",
                                names.join(", ")
                            ),
                        ))
                    })?;
                let v = if matches!(d.typ, v4l::control::Type::Boolean) {
                    v4l::control::Value::Boolean(*value != 0)
                } else {
                    v4l::control::Value::Integer(*value)
                };
                dev.set_control(v4l::control::Control { id: d.id, value: v })
                    .map_err(err)?;
            }
        }
        let mut fmt = dev.format().map_err(err)?;
        fmt.width = mode.width;
        fmt.height = mode.height;
        fmt.fourcc = FourCC::new(&mode.format.fourcc());
        let set = dev.set_format(&fmt).map_err(err)?;
        let format = match &set.fourcc.repr {
            b"YUYV" => CameraFormat::Yuyv,
            b"MJPG" => CameraFormat::Mjpeg,
            _ => mode.format,
        };
        let params = dev
            .set_params(&v4l::video::capture::Parameters::with_fps(
                mode.fps.round().max(1.0) as u32,
            ))
            .map_err(err)?;
        let fps = if params.interval.numerator > 0 {
            params.interval.denominator as f64 / params.interval.numerator as f64
        } else {
            mode.fps
        };
        let got = Mode {
            format,
            width: set.width,
            height: set.height,
            fps,
        };
        if set.fourcc.repr != mode.format.fourcc()
            || set.width != mode.width
            || set.height != mode.height
        {
            return Err(CameraError::WrongFormat { asked: *mode, got });
        }
        let stream = Stream::with_buffers(&dev, Type::VideoCapture, 4).map_err(err)?;
        Ok(V4lCamera {
            stream: Some(stream),
            _dev: dev,
            mode: got,
            newest,
        })
    }
}

impl Drop for V4lCamera {
    fn drop(&mut self) {
        // v4l's Stream panics in Drop when STREAMOFF fails for any reason but ENODEV; stop it here
        // and, if that fails, leak it rather than panic on the flight path.
        if let Some(mut s) = self.stream.take() {
            if s.stop().is_err() {
                std::mem::forget(s);
            }
        }
    }
}

impl Camera for V4lCamera {
    fn mode(&self) -> Mode {
        self.mode
    }

    fn next_frame(
        &mut self,
        timeout: Duration,
        out: &mut Vec<u8>,
    ) -> Result<FrameMeta, CameraError> {
        let stream = self
            .stream
            .as_mut()
            .ok_or_else(|| CameraError::Gone("stream closed".into()))?;
        stream.set_timeout(timeout);
        let take =
            |stream: &mut Stream<'static>, out: &mut Vec<u8>| -> Result<FrameMeta, CameraError> {
                let (buf, meta) = CaptureStream::next(stream).map_err(|e| match err(e) {
                    CameraError::Timeout(_) => CameraError::Timeout(timeout),
                    other => other,
                })?;
                let len = (meta.bytesused as usize).min(buf.len());
                out.clear();
                out.extend_from_slice(&buf[..len]);
                let t_us = meta.timestamp.sec as u64 * 1_000_000 + meta.timestamp.usec as u64;
                Ok(FrameMeta {
                    sequence: meta.sequence,
                    t_us,
                    len,
                })
            };
        let mut meta = take(stream, out)?;
        if self.newest {
            // Anything already waiting is newer: take it instead (the skipped ones show as sequence gaps).
            stream.set_timeout(Duration::from_millis(1));
            while let Ok(m) = take(stream, out) {
                meta = m;
            }
        }
        Ok(meta)
    }
}

/// Opens a V4L2 device by path, again after it vanished.
pub struct V4lOpener {
    /// The device (`/dev/video0`, or a stable `/dev/v4l/by-id/...` link).
    pub path: PathBuf,
    /// Always hand out the newest frame.
    pub newest: bool,
    /// Controls to set at every open, by driver name.
    pub controls: Vec<(String, i64)>,
}

impl CameraOpener for V4lOpener {
    fn open(&mut self, mode: &Mode) -> Result<Box<dyn Camera>, CameraError> {
        Ok(Box::new(V4lCamera::open_with_controls(
            &self.path,
            mode,
            self.newest,
            &self.controls,
        )?))
    }
}

/// One line per video device: its name, formats, sizes and frame rates, as `balltrack probe` prints.
pub fn probe() -> Vec<String> {
    let mut out = Vec::new();
    for node in v4l::context::enum_devices() {
        let path = node.path().display().to_string();
        let name = node.name().unwrap_or_default();
        let Ok(dev) = Device::with_path(node.path()) else {
            out.push(format!("{path}: {name} (cannot open)"));
            continue;
        };
        out.push(format!("{path}: {name}"));
        for f in dev.enum_formats().unwrap_or_default() {
            let mut sizes = Vec::new();
            for s in dev.enum_framesizes(f.fourcc).unwrap_or_default() {
                for d in s.size.to_discrete() {
                    let rates: Vec<String> = dev
                        .enum_frameintervals(f.fourcc, d.width, d.height)
                        .unwrap_or_default()
                        .iter()
                        .filter_map(|i| match i.interval {
                            v4l::frameinterval::FrameIntervalEnum::Discrete(fr)
                                if fr.numerator > 0 =>
                            {
                                Some(format!(
                                    "{:.0}",
                                    fr.denominator as f64 / fr.numerator as f64
                                ))
                            }
                            _ => None,
                        })
                        .collect();
                    sizes.push(format!("{}x{}@{}", d.width, d.height, rates.join("/")));
                }
            }
            out.push(format!(
                "  {} ({}): {}",
                f.fourcc,
                f.description,
                sizes.join(" ")
            ));
        }
    }
    out
}
