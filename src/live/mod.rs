//! Live frames: a capture session as a [`FrameSource`], so everything that reads frames (the tracker,
//! `run`) reads a camera exactly as it reads a recording.

use crate::frames::{Frame, FrameError, FrameSource, MjpegDecoder};
use crate::vision::image::{Image, PixelFormat, Rect};
use gimbal::camera::{CameraFormat, CameraOpener, Capture, CaptureEvent, CaptureStats};
use gimbal::clock::MonotonicClock;

#[cfg(any(test, feature = "testing"))]
mod replay;
#[cfg(any(test, feature = "testing"))]
pub use replay::ReplayOpener;

/// A camera as a frame source. It never ends; a call that gets no frame (timeout, skipped payload,
/// camera away) yields an `Err` item that the caller counts and skips.
pub struct CameraSource<O: CameraOpener> {
    cap: Capture<O>,
    clock: MonotonicClock,
    buf: Vec<u8>,
    decoder: MjpegDecoder,
    spare: Vec<u8>,
    index: u64,
    /// The length of the last MJPEG payload in `buf` (0: the last frame was not MJPEG).
    mjpeg_len: usize,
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
            mjpeg_len: 0,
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
        self.mjpeg_len = match mode.format {
            CameraFormat::Mjpeg => meta.len,
            CameraFormat::Yuyv => 0,
        };
        let image = match mode.format {
            CameraFormat::Yuyv => {
                let mut data = std::mem::take(&mut self.spare);
                data.clear();
                data.extend_from_slice(&self.buf[..meta.len]);
                Image::from_raw(w, h, PixelFormat::Yuyv, data)
                    .map(|i| (i, None))
                    .ok_or_else(|| format!("YUYV payload of {} bytes for {w}x{h}", meta.len))
            }
            CameraFormat::Mjpeg => self
                .decoder
                .decode(&self.buf[..meta.len])
                .map_err(|e| e.to_string()),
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

    fn compressed(&self) -> Option<&[u8]> {
        self.buf.get(..self.mjpeg_len).filter(|b| !b.is_empty())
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
