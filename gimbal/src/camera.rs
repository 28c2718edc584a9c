//! The camera: one trait for a frame-delivering device, the Linux V4L2 backend ([`v4l2::V4lCamera`],
//! feature `v4l2`), a scripted fake (`MockCamera`, feature `testing`), and the capture logic above
//! them that never hangs and never gives up: a timeout on every dequeue, dropped frames counted from
//! sequence gaps, truncated MJPEG payloads counted and skipped, and a camera that vanishes
//! (unplugged, ENODEV) reopened when it comes back, without restarting the program.
//!
//! # Troubleshooting
//! * `Gone` right after open, or no `/dev/video*`: the C920 is not enumerated; check `lsusb` (046d:082d)
//!   and `dmesg` for uvcvideo. Use `/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920_*-video-index0`, which does
//!   not change between boots, rather than `/dev/videoN`.
//! * `WrongFormat`: the driver chose another format or size than asked; `balltrack probe` lists what the
//!   camera offers. On the BBB's USB, YUYV 640x480 at 30 fps is the largest uncompressed mode that fits.
//! * Permission denied: add the user to group `video`.

use std::time::Duration;

/// Pixel formats balltrack asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraFormat {
    /// 4:2:2 YUYV, uncompressed.
    Yuyv,
    /// Motion JPEG.
    Mjpeg,
}

impl CameraFormat {
    /// The V4L2 four-character code.
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            CameraFormat::Yuyv => *b"YUYV",
            CameraFormat::Mjpeg => *b"MJPG",
        }
    }
}

/// What was asked for, or what the driver set.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mode {
    /// Pixel format.
    pub format: CameraFormat,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
}

/// One delivered frame's facts (its payload goes into the caller's buffer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameMeta {
    /// The driver's sequence number.
    pub sequence: u32,
    /// Capture time on the monotonic clock, µs (the kernel's V4L2 timestamp).
    pub t_us: u64,
    /// Bytes of payload (already trimmed to `bytesused`).
    pub len: usize,
}

/// Camera errors, each meaning a different reaction.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// No frame within the timeout: the loop goes on.
    #[error("no frame within {0:?}")]
    Timeout(Duration),
    /// The device went away (ENODEV, unplugged): reopen it later.
    #[error("camera disconnected: {0}")]
    Gone(String),
    /// The driver set another mode than asked.
    #[error("camera set {got:?} when {asked:?} was asked (see `balltrack probe`)")]
    WrongFormat {
        /// Requested.
        asked: Mode,
        /// What the driver chose.
        got: Mode,
    },
    /// Anything else (the OS error says what).
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// A device that delivers frames.
pub trait Camera {
    /// The mode the driver really set.
    fn mode(&self) -> Mode;
    /// Waits at most `timeout` for the next frame and copies its payload into `out`.
    ///
    /// # Errors
    /// [`CameraError`].
    fn next_frame(
        &mut self,
        timeout: Duration,
        out: &mut Vec<u8>,
    ) -> Result<FrameMeta, CameraError>;
}

/// Opens cameras, so a vanished one can be opened again.
pub trait CameraOpener {
    /// Opens the device in `mode`.
    ///
    /// # Errors
    /// [`CameraError`]; `WrongFormat` when the driver will not give `mode`.
    fn open(&mut self, mode: &Mode) -> Result<Box<dyn Camera>, CameraError>;
}

/// Counters of a capture session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct CaptureStats {
    /// Frames delivered.
    pub frames: u64,
    /// Frames the driver dropped (gaps in the sequence numbers).
    pub dropped: u64,
    /// Dequeues that timed out.
    pub timeouts: u64,
    /// MJPEG payloads cut short (no end-of-image marker), skipped.
    pub truncated: u64,
    /// Times the camera vanished.
    pub disconnects: u64,
    /// Successful reopenings after a disconnect.
    pub reopens: u64,
}

/// What one call of [`Capture::next`] produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaptureEvent {
    /// A frame is in the buffer.
    Frame(FrameMeta),
    /// Nothing this time (timeout, skipped payload, or the camera is away); call again.
    Nothing,
}

/// The capture logic over any opener.
pub struct Capture<O: CameraOpener> {
    opener: O,
    mode: Mode,
    camera: Option<Box<dyn Camera>>,
    last_seq: Option<u32>,
    stats: CaptureStats,
    timeout: Duration,
    retry_every: u32,
    away_calls: u32,
}

/// True when a JPEG payload ends with its end-of-image marker (padding allowed).
fn jpeg_complete(p: &[u8]) -> bool {
    let mut end = p.len();
    while end > 0 && p[end - 1] == 0 && p.len() - end < 64 {
        end -= 1;
    }
    end >= 4 && p[0] == 0xFF && p[1] == 0xD8 && p[end - 2] == 0xFF && p[end - 1] == 0xD9
}

impl<O: CameraOpener> Capture<O> {
    /// Opens the camera. `timeout` bounds every dequeue; while the camera is away, reopening is tried
    /// every `retry_every` calls.
    ///
    /// # Errors
    /// The first open's error: a camera that is not there at start, or will not take the mode, is a
    /// configuration problem to report, not to retry silently.
    pub fn open(
        mut opener: O,
        mode: Mode,
        timeout: Duration,
        retry_every: u32,
    ) -> Result<Self, CameraError> {
        let cam = opener.open(&mode)?;
        let got = cam.mode();
        if got.format != mode.format || got.width != mode.width || got.height != mode.height {
            return Err(CameraError::WrongFormat { asked: mode, got });
        }
        Ok(Capture {
            opener,
            mode: got,
            camera: Some(cam),
            last_seq: None,
            stats: CaptureStats::default(),
            timeout,
            retry_every: retry_every.max(1),
            away_calls: 0,
        })
    }

    /// The mode in use.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Counters so far.
    pub fn stats(&self) -> CaptureStats {
        self.stats
    }

    /// Whether the camera is currently open.
    pub fn connected(&self) -> bool {
        self.camera.is_some()
    }

    /// The next frame into `out`, or [`CaptureEvent::Nothing`]. Never blocks longer than the timeout.
    pub fn next(&mut self, out: &mut Vec<u8>) -> CaptureEvent {
        let Some(cam) = self.camera.as_mut() else {
            self.away_calls += 1;
            if self.away_calls.is_multiple_of(self.retry_every) {
                if let Ok(c) = self.opener.open(&self.mode) {
                    let m = c.mode();
                    if m.format == self.mode.format
                        && m.width == self.mode.width
                        && m.height == self.mode.height
                    {
                        self.camera = Some(c);
                        self.stats.reopens += 1;
                        self.last_seq = None;
                    }
                }
            } else {
                std::thread::sleep(self.timeout.min(Duration::from_millis(100)));
            }
            return CaptureEvent::Nothing;
        };
        match cam.next_frame(self.timeout, out) {
            Ok(meta) => {
                if let Some(last) = self.last_seq {
                    self.stats.dropped += meta.sequence.wrapping_sub(last).saturating_sub(1) as u64;
                }
                self.last_seq = Some(meta.sequence);
                if self.mode.format == CameraFormat::Mjpeg && !jpeg_complete(&out[..meta.len]) {
                    self.stats.truncated += 1;
                    return CaptureEvent::Nothing;
                }
                self.stats.frames += 1;
                CaptureEvent::Frame(meta)
            }
            Err(CameraError::Timeout(_)) => {
                self.stats.timeouts += 1;
                CaptureEvent::Nothing
            }
            Err(_) => {
                // Gone, or an I/O error that leaves the stream unusable: drop it and reopen later.
                self.stats.disconnects += 1;
                self.camera = None;
                self.away_calls = 0;
                CaptureEvent::Nothing
            }
        }
    }
}

#[cfg(any(test, feature = "testing"))]
mod mock;
#[cfg(any(test, feature = "testing"))]
pub use mock::{MockCamera, MockOpener, MockStep};

#[cfg(feature = "v4l2")]
pub mod v4l2;

#[cfg(test)]
mod tests {
    use super::*;

    fn mode(format: CameraFormat) -> Mode {
        Mode {
            format,
            width: 640,
            height: 480,
            fps: 30.0,
        }
    }

    fn jpeg(n: u8) -> Vec<u8> {
        vec![0xFF, 0xD8, n, n, 0xFF, 0xD9]
    }

    fn frame(sequence: u32, payload: Vec<u8>) -> MockStep {
        MockStep::Frame {
            sequence,
            t_us: sequence as u64 * 33_333,
            payload,
        }
    }

    fn drain(c: &mut Capture<MockOpener>, calls: usize) -> Vec<(FrameMeta, Vec<u8>)> {
        let mut out = Vec::new();
        let mut buf = Vec::new();
        for _ in 0..calls {
            if let CaptureEvent::Frame(m) = c.next(&mut buf) {
                out.push((m, buf[..m.len].to_vec()));
            }
        }
        out
    }

    #[test]
    fn timeouts_gaps_and_truncated_payloads_are_counted_not_fatal() {
        let steps = vec![
            frame(10, jpeg(1)),
            MockStep::Timeout,
            frame(11, jpeg(2)),
            frame(14, jpeg(3)),
            frame(15, vec![0xFF, 0xD8, 7, 7, 7]),
            frame(16, jpeg(4)),
        ];
        let opener = MockOpener {
            opens: vec![Some((None, steps))].into(),
        };
        let mut c = Capture::open(
            opener,
            mode(CameraFormat::Mjpeg),
            Duration::from_millis(5),
            3,
        )
        .unwrap();
        let got = drain(&mut c, 8);
        assert_eq!(
            got.iter().map(|g| g.0.sequence).collect::<Vec<_>>(),
            vec![10, 11, 14, 16]
        );
        assert_eq!(got[1].1, jpeg(2), "payload byte-exact");
        let s = c.stats();
        assert_eq!((s.frames, s.dropped, s.truncated), (4, 2, 1), "{s:?}");
        assert!(s.timeouts >= 1);
    }

    #[test]
    fn a_camera_that_vanishes_is_reopened_when_it_comes_back() {
        let opener = MockOpener {
            opens: vec![
                Some((
                    None,
                    vec![frame(1, jpeg(1)), frame(2, jpeg(2)), MockStep::Gone],
                )),
                None, // still unplugged at the first retry
                Some((None, vec![frame(1, jpeg(9))])),
            ]
            .into(),
        };
        let mut c = Capture::open(
            opener,
            mode(CameraFormat::Mjpeg),
            Duration::from_millis(1),
            2,
        )
        .unwrap();
        let got = drain(&mut c, 12);
        assert_eq!(
            got.iter().map(|g| g.1[2]).collect::<Vec<_>>(),
            vec![1, 2, 9]
        );
        let s = c.stats();
        assert_eq!((s.disconnects, s.reopens), (1, 1), "{s:?}");
        assert_eq!(s.dropped, 0, "a new session's sequence numbers start over");
    }

    #[test]
    fn a_driver_that_sets_another_format_is_reported() {
        let got = Mode {
            format: CameraFormat::Mjpeg,
            ..mode(CameraFormat::Yuyv)
        };
        let opener = MockOpener {
            opens: vec![Some((Some(got), vec![]))].into(),
        };
        let e = Capture::open(
            opener,
            mode(CameraFormat::Yuyv),
            Duration::from_millis(1),
            1,
        )
        .err()
        .unwrap();
        assert!(matches!(e, CameraError::WrongFormat { .. }), "{e}");
        assert!(e.to_string().contains("balltrack probe"));
        let opener = MockOpener {
            opens: vec![None].into(),
        };
        assert!(matches!(
            Capture::open(
                opener,
                mode(CameraFormat::Yuyv),
                Duration::from_millis(1),
                1
            ),
            Err(CameraError::Gone(_))
        ));
    }
}
