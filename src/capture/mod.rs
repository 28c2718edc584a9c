//! The camera's frames: a capture session as a [`FrameSource`], so everything that reads frames (the tracker,
//! `run`) reads a camera exactly as it reads a recording.

use crate::frames::{DecodeRequest, Frame, FrameError, FrameSource, MjpegDecoder, SourceInfo};
use crate::vision::image::{Image, PixelFormat};
use gimbal::camera::{CameraFormat, CameraOpener, Capture, CaptureEvent};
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
    /// How long the last call waited for the camera ([`FrameSource::waited`]).
    waited: std::time::Duration,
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
            waited: std::time::Duration::ZERO,
        }
    }

    /// The capture counters.
    pub fn stats(&self) -> gimbal::camera::CaptureStats {
        self.cap.stats()
    }
}

impl<O: CameraOpener> FrameSource for CameraSource<O> {
    fn info(&self) -> SourceInfo {
        let mode = self.cap.mode();
        SourceInfo {
            decoder: match mode.format {
                CameraFormat::Yuyv => "none (YUYV)",
                CameraFormat::Mjpeg => self.decoder.describe(),
            },
            capture: Some(self.cap.stats()),
            waited: self.waited,
            frame_size: Some((mode.width as usize, mode.height as usize)),
            ..SourceInfo::of_len(None)
        }
    }

    fn next_frame(&mut self, req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        // A camera's ACQUIRE frames take the DCT-scaled path and the sweep's bands as a recording's
        // do (`vision::detect::bands`).
        self.decoder.request(req);
        let index = self.index;
        let source = format!("live#{index}");
        let asked = std::time::Instant::now();
        let event = self.cap.next(&mut self.buf);
        self.waited = asked.elapsed();
        let meta = match event {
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
        let scaled = match mode.format {
            CameraFormat::Mjpeg => self.decoder.scaled(),
            CameraFormat::Yuyv => None,
        };
        let t_us = self.clock.from_kernel_us(meta.t_us);
        Some(
            Frame::from_decoded(index, source, t_us, image).map(|mut f| {
                f.scaled = scaled;
                f
            }),
        )
    }

    fn compressed(&self) -> Option<&[u8]> {
        self.buf.get(..self.mjpeg_len).filter(|b| !b.is_empty())
    }

    fn full_res(&mut self) -> Option<&mut dyn crate::vision::detect::FullRes> {
        match self.cap.mode().format {
            CameraFormat::Yuyv => None,
            CameraFormat::Mjpeg => self.decoder.full_res(),
        }
    }

    fn recycle(&mut self, image: Image) {
        match image.format {
            PixelFormat::Yuyv => self.spare = image.data,
            _ => self.decoder.recycle(image),
        }
    }
}

/// A fake MJPEG camera, 720x480 at 30 fps, that plays `steps` once (for tests).
#[cfg(any(test, feature = "testing"))]
pub fn mjpeg_test_camera(
    steps: Vec<gimbal::camera::MockStep>,
    clock: &MonotonicClock,
) -> CameraSource<gimbal::camera::MockOpener> {
    let mode = gimbal::camera::Mode {
        format: CameraFormat::Mjpeg,
        width: 720,
        height: 480,
        fps: 30.0,
    };
    let opener = gimbal::camera::MockOpener {
        opens: vec![Some((None, steps))].into(),
    };
    let cap = Capture::open(opener, mode, std::time::Duration::from_millis(1), 1)
        .expect("a fake camera opens");
    CameraSource::new(cap, clock.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use gimbal::camera::MockStep;

    fn sample_jpeg() -> Vec<u8> {
        std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/sunny_sample/frame_0000.jpg"
        ))
        .unwrap()
    }

    /// A camera's MJPEG frames take the hints as a recording's do: a band at a DCT scale, then the
    /// regions of that frame at full resolution.
    #[cfg(feature = "turbojpeg")]
    #[test]
    fn a_camera_decodes_at_the_hinted_scale_and_rows_and_its_regions_in_full() {
        let jpg = sample_jpeg();
        let steps = (1..=2)
            .map(|sequence| MockStep::Frame {
                sequence,
                t_us: 5_000_000 + u64::from(sequence) * 33_333,
                payload: jpg.clone(),
            })
            .collect();
        let mut src = mjpeg_test_camera(steps, &MonotonicClock::default());
        assert!(
            src.info().decoder.contains("turbo"),
            "{}",
            src.info().decoder
        );
        let req = crate::frames::DecodeRequest {
            region: None,
            scale: 4,
            rows: Some((96, 224)),
        };
        let f = src.next_frame(&req).unwrap().unwrap();
        let s = f.scaled.expect("decoded at the scale");
        assert_eq!((f.image.width, f.image.height), (180, 120));
        assert_eq!((s.scale, s.rows), (4, (96, 224)));
        let mut whole = Image::from_raw(1, 1, PixelFormat::Rgb24, vec![0; 3]).unwrap();
        crate::frames::turbo::TurboDecoder::new()
            .unwrap()
            .decode_region(&jpg, None, &mut whole)
            .unwrap();
        let region = crate::vision::image::Rect {
            x: 320,
            y: 100,
            w: 32,
            h: 32,
        };
        let full = src
            .full_res()
            .expect("a scaled frame has its full resolution");
        full.decode_regions(&[region]).unwrap();
        let img = full.full();
        // Inside the region's edges, where the crop's chroma upsampling sees the same samples.
        let worst = (2..region.h - 2)
            .flat_map(|j| (2..region.w - 2).map(move |i| (region.x + i, region.y + j)))
            .map(|(x, y)| {
                let (a, b) = (img.channels(x, y), whole.channels(x, y));
                (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap()
            })
            .max()
            .unwrap();
        assert!(
            worst <= 2,
            "the region differs from a whole decode by {worst} levels"
        );
        let f = src
            .next_frame(&crate::frames::DecodeRequest::WHOLE)
            .unwrap()
            .unwrap();
        assert!(f.scaled.is_none() && f.image.width == 720);
    }

    #[test]
    fn a_fake_camera_feeds_the_tracker_like_a_recording() {
        let jpg = sample_jpeg();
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
        let clock = MonotonicClock::default();
        let mut src = mjpeg_test_camera(steps, &clock);
        let items: Vec<Result<Frame, FrameError>> = (0..4)
            .filter_map(|_| src.next_frame(&crate::frames::DecodeRequest::WHOLE))
            .collect();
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
