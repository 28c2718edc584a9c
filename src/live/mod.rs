//! Live frames: a capture session as a [`FrameSource`], so everything that reads frames (the tracker,
//! `run`) reads a camera exactly as it reads a recording.

use crate::frames::{Frame, FrameError, FrameSource, MjpegDecoder};
use crate::recording::{PayloadFormat, Recording};
use crate::vision::image::{Image, PixelFormat, Rect};
use gimbal::camera::{
    Camera, CameraError, CameraFormat, CameraOpener, Capture, CaptureEvent, CaptureStats,
    FrameMeta, Mode,
};
use gimbal::clock::{Clock, MonotonicClock};
use std::path::PathBuf;
use std::time::Duration;

/// A camera as a frame source. It never ends; a call that gets no frame (timeout, skipped payload,
/// camera away) yields an `Err` item that the caller counts and skips.
pub struct CameraSource<O: CameraOpener> {
    cap: Capture<O>,
    clock: MonotonicClock,
    buf: Vec<u8>,
    decoder: MjpegDecoder,
    spare: Vec<u8>,
    index: u64,
}

impl<O: CameraOpener> CameraSource<O> {
    /// Wraps a capture session; frames are stamped on `clock` (from the kernel's buffer timestamps).
    pub fn new(cap: Capture<O>, clock: MonotonicClock) -> Self {
        CameraSource {
            cap,
            clock,
            buf: Vec::new(),
            decoder: MjpegDecoder::new(PixelFormat::YCbCr24),
            spare: Vec::new(),
            index: 0,
        }
    }

    /// The capture counters.
    pub fn stats(&self) -> gimbal::camera::CaptureStats {
        self.cap.stats()
    }
}

impl<O: CameraOpener> FrameSource for CameraSource<O> {
    fn next_frame(&mut self) -> Option<Result<Frame, FrameError>> {
        let index = self.index;
        let source = format!("live#{index}");
        let meta = match self.cap.next(&mut self.buf) {
            CaptureEvent::Frame(m) => m,
            CaptureEvent::Nothing => {
                let why = if self.cap.connected() {
                    "no frame (timeout or damaged payload)"
                } else {
                    "camera away, reconnecting"
                };
                return Some(Err(FrameError {
                    index,
                    source_name: source,
                    message: why.into(),
                }));
            }
        };
        self.index += 1;
        let mode = self.cap.mode();
        let (w, h) = (mode.width as usize, mode.height as usize);
        let image = match mode.format {
            CameraFormat::Yuyv => {
                let mut data = std::mem::take(&mut self.spare);
                data.clear();
                data.extend_from_slice(&self.buf[..meta.len]);
                Image::from_raw(w, h, PixelFormat::Yuyv, data)
                    .map(|i| (i, None))
                    .ok_or_else(|| format!("YUYV payload of {} bytes for {w}x{h}", meta.len))
            }
            CameraFormat::Mjpeg => self.decoder.decode(&self.buf[..meta.len]),
        };
        Some(Frame::from_decoded(
            index,
            source,
            self.clock.from_kernel_us(meta.t_us),
            image,
        ))
    }

    fn len_hint(&self) -> Option<usize> {
        None
    }

    fn capture_stats(&self) -> Option<CaptureStats> {
        Some(self.cap.stats())
    }

    fn set_region_hint(&mut self, region: Option<Rect>) {
        self.decoder.set_region_hint(region);
    }

    fn recycle(&mut self, image: Image) {
        match image.format {
            PixelFormat::Yuyv => self.spare = image.data,
            _ => self.decoder.recycle(image),
        }
    }
}

/// The fake camera device: a recording played as a camera, through the same [`Capture`] as V4L2
/// (pacing at the recording's frame rate, sequence numbers, monotonic timestamps, looping forever).
/// The device "vanishes" when its directory does, as `/dev/video0` does when the C920 drops off the
/// USB bus, and can be opened again when it is back: what the end-to-end fault tests unplug. While a
/// file named `STALL` exists in the directory, a dequeue hangs, ignoring its timeout, as a wedged
/// driver's does: what the watchdog test needs.
pub struct ReplayOpener {
    /// The recording directory.
    pub dir: PathBuf,
    /// The clock frames are stamped with.
    pub clock: MonotonicClock,
}

impl ReplayOpener {
    /// An opener for this recording.
    pub fn new(dir: PathBuf, clock: MonotonicClock) -> Self {
        ReplayOpener { dir, clock }
    }

    /// The camera mode a recording delivers.
    ///
    /// # Errors
    /// The recording's own error when it cannot be opened.
    pub fn mode_of(dir: &std::path::Path) -> Result<Mode, crate::recording::RecordingError> {
        let rec = Recording::open(dir, PixelFormat::YCbCr24)?;
        Ok(mode_of_header(rec.header()))
    }
}

fn mode_of_header(h: &crate::recording::Header) -> Mode {
    Mode {
        format: match h.format {
            PayloadFormat::Yuyv => CameraFormat::Yuyv,
            PayloadFormat::Mjpeg => CameraFormat::Mjpeg,
        },
        width: h.width as u32,
        height: h.height as u32,
        fps: h.fps,
    }
}

struct ReplayCamera {
    dir: PathBuf,
    rec: Recording,
    mode: Mode,
    next: usize,
    sequence: u32,
    period: Duration,
    due: gimbal::clock::Timestamp,
    clock: MonotonicClock,
}

impl CameraOpener for ReplayOpener {
    fn open(&mut self, _mode: &Mode) -> Result<Box<dyn Camera>, CameraError> {
        let rec = Recording::open(&self.dir, PixelFormat::YCbCr24)
            .map_err(|e| CameraError::Gone(e.to_string()))?;
        if rec.entries().is_empty() {
            return Err(CameraError::Gone(format!(
                "{}: no frames",
                self.dir.display()
            )));
        }
        let mode = mode_of_header(rec.header());
        let fps = if mode.fps > 0.0 && mode.fps.is_finite() {
            mode.fps
        } else {
            30.0
        };
        Ok(Box::new(ReplayCamera {
            dir: self.dir.clone(),
            rec,
            mode,
            next: 0,
            sequence: 0,
            period: Duration::from_secs_f64(1.0 / fps),
            due: self.clock.now(),
            clock: self.clock.clone(),
        }))
    }
}

impl Camera for ReplayCamera {
    fn mode(&self) -> Mode {
        self.mode
    }

    fn next_frame(
        &mut self,
        timeout: Duration,
        out: &mut Vec<u8>,
    ) -> Result<FrameMeta, CameraError> {
        if !crate::recording::is_recording(&self.dir) {
            return Err(CameraError::Gone(format!(
                "{} vanished",
                self.dir.display()
            )));
        }
        while self.dir.join("STALL").exists() {
            std::thread::sleep(Duration::from_millis(10));
            self.due = self.clock.now();
        }
        let now = self.clock.now();
        if self.due > now {
            let wait = self.due - now;
            if wait > timeout {
                std::thread::sleep(timeout);
                return Err(CameraError::Timeout(timeout));
            }
            std::thread::sleep(wait);
        } else if now - self.due > self.period * 4 {
            // Fell behind (the reader was busy): a camera drops frames rather than queue them.
            let behind = ((now - self.due).as_secs_f64() / self.period.as_secs_f64()) as u32;
            self.sequence = self.sequence.wrapping_add(behind);
            self.due = now;
        }
        self.due += self.period;
        let payload = self
            .rec
            .payload(self.next)
            .map_err(|e| CameraError::Gone(format!("{}: {e}", self.dir.display())))?;
        self.next = (self.next + 1) % self.rec.entries().len();
        self.sequence = self.sequence.wrapping_add(1);
        out.clear();
        out.extend_from_slice(&payload);
        Ok(FrameMeta {
            sequence: self.sequence,
            // Kernel CLOCK_MONOTONIC, as V4L2 stamps buffers.
            t_us: gimbal::clock::kernel_monotonic_us(),
            len: payload.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gimbal::camera::{MockOpener, MockStep, Mode};
    use std::time::Duration;

    #[test]
    fn a_fake_camera_feeds_the_tracker_like_a_recording() {
        let jpg = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/sunny_sample/frame_0000.jpg"
        ))
        .unwrap();
        let steps = vec![
            MockStep::Frame {
                sequence: 1,
                t_us: 5_000_000,
                payload: jpg.clone(),
            },
            MockStep::Timeout,
            MockStep::Frame {
                sequence: 2,
                t_us: 5_033_333,
                payload: jpg[..jpg.len() / 2].to_vec(),
            },
            MockStep::Frame {
                sequence: 3,
                t_us: 5_066_666,
                payload: jpg.clone(),
            },
        ];
        let mode = Mode {
            format: CameraFormat::Mjpeg,
            width: 720,
            height: 480,
            fps: 30.0,
        };
        let cap = Capture::open(
            MockOpener {
                opens: vec![Some((None, steps))].into(),
            },
            mode,
            Duration::from_millis(1),
            1,
        )
        .unwrap();
        let clock = MonotonicClock::default();
        let mut src = CameraSource::new(cap, clock.clone());
        let items: Vec<Result<Frame, FrameError>> =
            (0..4).filter_map(|_| src.next_frame()).collect();
        assert!(items[0].is_ok() && items[1].is_err() && items[2].is_err() && items[3].is_ok());
        let f = items[3].as_ref().unwrap();
        assert_eq!(
            (f.t_us, f.image.width, f.image.height),
            (clock.from_kernel_us(5_066_666), 720, 480),
            "kernel timestamps put on the run's clock"
        );
        let s = src.stats();
        assert_eq!((s.frames, s.truncated, s.timeouts), (2, 1, 1));
        let det = crate::vision::detect::Detector::new(
            Default::default(),
            crate::vision::detect::Classifier::new(crate::vision::svm::default_model()),
        );
        let mut t = crate::tracking::Tracker::new(det, Default::default());
        let r = t.process(&f.image, &mut crate::vision::detect::NoProbe);
        let c = r.raw.expect("the ball");
        assert!(
            (c.x - 330.6).abs() < 4.0 && (c.y - 128.8).abs() < 4.0,
            "{c:?}"
        );
    }
}
