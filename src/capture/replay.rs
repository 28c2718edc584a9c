//! The fake camera device, for the end-to-end tests (feature `testing`; not in the board's binary).

use crate::recording::{PayloadFormat, Recording};
use crate::vision::image::PixelFormat;
use gimbal::camera::{Camera, CameraError, CameraFormat, CameraOpener, FrameMeta, Mode};
use gimbal::clock::{Clock, MonotonicClock};
use std::path::PathBuf;
use std::time::Duration;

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
