//! The virtual camera: a [`FrameSource`] whose frames show what a C920 on the gimbal sees. Each
//! call moves the world on to the next frame's delivery: it reads the pulses the loop last wrote
//! back from the PWM outputs, runs the servos' mechanics with them, renders each frame whose
//! exposure has ended, sets the run's manual clock to the delivery time, lets the laser thread
//! look at its port, and hands the frame over.

use super::laser::LaserScene;
use super::render::{Instant, Renderer};
use super::rng::SimRng;
use super::scenario::{Scenario, VirtualFormat};
use super::world::{FrameTruth, World};
use crate::control::Intrinsics;
use crate::flight::PanTilt;
use crate::frames::{DecodeRequest, Frame, FrameError, FrameSource, SourceInfo};
use crate::vision::image::{Image, PixelFormat};
use gimbal::clock::{Clock, ManualTime, MonotonicClock, Timestamp};
use gimbal::pwm::PwmChannel;
use gimbal::servo::ServoCalibration;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Instants of an exposure that the ball and the occluder are drawn at.
const BLUR_INSTANTS: usize = 5;
/// How long the camera waits, in real time, for the laser thread to look at its port.
const LASER_WAIT: Duration = Duration::from_secs(5);

/// A PWM output read back, with the calibration that turns its pulse into an angle.
pub struct Readback<P: PwmChannel> {
    /// A second handle on the output the loop writes.
    pub pwm: P,
    /// The servo's calibration.
    pub cal: ServoCalibration,
}

/// What the virtual camera tells the run: the truth of every frame it delivered, and what each
/// render cost in real time.
#[derive(Debug, Default)]
pub struct CameraLog {
    /// The truth of every frame delivered, in order.
    pub truth: Vec<FrameTruth>,
    /// Real time of each frame's rendering and encoding, ms.
    pub render_ms: Vec<f64>,
    /// Keep the rendered pixels of every this many frames for an overlay (0: none).
    pub keep_every: u64,
    /// The pixels kept (frame number, RGB), until the run takes them.
    pub kept: VecDeque<(u64, Vec<u8>)>,
}

/// Shared with the run.
pub type TruthLog = Arc<Mutex<CameraLog>>;

/// The camera, the world it looks at, and the run's time.
pub struct VirtualCamera<P: PwmChannel> {
    scenario: Scenario,
    world: World,
    renderer: Renderer,
    readback: PanTilt<Readback<P>>,
    time: ManualTime,
    /// The laser thread's port is looked at every this much (none: no laser thread).
    laser_poll: Option<Duration>,
    laser: Arc<Mutex<LaserScene>>,
    truth: TruthLog,
    intr: Intrinsics,
    captured: u64,
    delivered: u64,
    frames: u64,
    queue: VecDeque<(Frame, FrameTruth)>,
    drops: SimRng,
    spare: Option<Image>,
    /// Real time, for the renderer's cost.
    wall: MonotonicClock,
}

/// What the virtual camera is built from.
pub struct CameraParts<P: PwmChannel> {
    /// The scenario.
    pub scenario: Scenario,
    /// The world, at time 0.
    pub world: World,
    /// The renderer.
    pub renderer: Renderer,
    /// The PWM outputs, read back.
    pub readback: PanTilt<Readback<P>>,
    /// The run's manual clock's handle.
    pub time: ManualTime,
    /// The laser thread's poll period (none: no laser thread).
    pub laser_poll: Option<Duration>,
    /// Shared with the virtual rangefinder.
    pub laser: Arc<Mutex<LaserScene>>,
    /// Where the truth of each delivered frame goes.
    pub truth: TruthLog,
}

impl<P: PwmChannel> VirtualCamera<P> {
    /// The camera of `parts`.
    pub fn new(parts: CameraParts<P>) -> Self {
        let s = &parts.scenario;
        let frames = (s.duration_s * s.camera.fps).round() as u64;
        VirtualCamera {
            intr: Intrinsics::c920(s.camera.width, s.camera.height),
            drops: SimRng::new(s.seed, 4),
            frames,
            world: parts.world,
            renderer: parts.renderer,
            readback: parts.readback,
            time: parts.time,
            laser_poll: parts.laser_poll,
            laser: parts.laser,
            truth: parts.truth,
            scenario: parts.scenario,
            captured: 0,
            delivered: 0,
            queue: VecDeque::new(),
            spare: None,
            wall: MonotonicClock::default(),
        }
    }

    fn period_s(&self) -> f64 {
        1.0 / self.scenario.camera.fps
    }

    /// The middle of frame `k`'s exposure, s.
    fn capture_s(&self, k: u64) -> f64 {
        (k as f64 + 0.5) * self.period_s()
    }

    /// The exposure's half length, s (never longer than the latency: a frame is not delivered
    /// before its exposure ends).
    fn half_exposure_s(&self) -> f64 {
        let c = &self.scenario;
        (c.light.exposure_ms / 2000.0).min(c.camera.latency_ms / 1000.0)
    }

    /// The commands on the servos' inputs: the pulses read back, as angles.
    fn commands(&mut self) -> [f64; 2] {
        let angle = |r: &mut Readback<P>, now: f64| {
            let _ = r.pwm.resync();
            r.cal.angle_from_pulse_ns(r.pwm.duty_ns()).unwrap_or(now)
        };
        let now = self.world.gimbal_at(self.world.t_s);
        [
            angle(&mut self.readback.pan, now[0]),
            angle(&mut self.readback.tilt, now[1]),
        ]
    }

    /// Moves the world to `t_s`, rendering every frame whose exposure ends by then.
    fn advance_to(&mut self, t_s: f64, cmd: [f64; 2]) {
        loop {
            let end = self.capture_s(self.captured) + self.half_exposure_s();
            if end > t_s || self.captured >= self.frames {
                break;
            }
            self.world.advance_to(end, cmd);
            self.capture();
        }
        self.world.advance_to(t_s, cmd);
    }

    /// Renders frame `captured` (its exposure has just ended) into the queue.
    fn capture(&mut self) {
        let k = self.captured;
        self.captured += 1;
        let mid = self.capture_s(k);
        let half = self.half_exposure_s();
        let instants: Vec<Instant> = (0..BLUR_INSTANTS)
            .map(|i| {
                let f = i as f64 / (BLUR_INSTANTS - 1) as f64;
                self.world.instant(mid - half + 2.0 * half * f)
            })
            .collect();
        let c = &self.scenario.camera;
        let (w, h) = (c.width, c.height);
        let truth = self.world.truth(k, mid, &self.intr, [w, h]);
        let t0 = self.wall.now();
        let rgb = self.renderer.render(&instants);
        let image = match c.format {
            VirtualFormat::Yuyv => yuyv_from_rgb(rgb, w, h, self.spare.take()),
            VirtualFormat::Mjpeg => mjpeg_round_trip(rgb, w, h),
        };
        if let Ok(mut log) = self.truth.lock() {
            log.render_ms
                .push((self.wall.now() - t0).as_secs_f64() * 1e3);
            if log.keep_every > 0 && k.is_multiple_of(log.keep_every) {
                log.kept.push_back((k, rgb.to_vec()));
            }
        }
        let frame = Frame {
            index: k,
            source: format!("virtual#{k}"),
            t_us: (mid * 1e6).round() as i64,
            image,
            valid: None,
            scaled: None,
        };
        self.queue.push_back((frame, truth));
    }

    /// Sets the run's clock to `t_s` and waits until the laser thread has looked at its port then.
    fn set_clock(&mut self, t_s: f64) {
        let now = Timestamp::from_micros((t_s * 1e6).round() as u64);
        if let Ok(mut l) = self.laser.lock() {
            l.beam = Some(self.world.beam(t_s));
        }
        self.time.set(now);
        if let Some(poll) = self.laser_poll {
            self.time.wait_for_sleeper(now + poll, LASER_WAIT);
        }
    }
}

impl<P: PwmChannel> FrameSource for VirtualCamera<P> {
    // The rendered frame is whole: a camera without a decoder has nothing to save.
    fn next_frame(&mut self, _req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        let cmd = self.commands();
        loop {
            if self.delivered >= self.frames {
                return None;
            }
            let k = self.delivered;
            self.delivered += 1;
            let due = self.capture_s(k) + self.scenario.camera.latency_ms / 1000.0;
            self.advance_to(due, cmd);
            self.set_clock(due);
            let (frame, truth) = self.queue.pop_front()?;
            if self.drops.uniform() < self.scenario.camera.drop_rate {
                continue;
            }
            if let Ok(mut log) = self.truth.lock() {
                log.truth.push(truth);
            }
            return Some(Ok(frame));
        }
    }

    fn info(&self) -> SourceInfo {
        SourceInfo::of_len(Some(self.frames as usize))
    }

    fn recycle(&mut self, image: Image) {
        self.spare = Some(image);
    }
}

/// RGB as YUYV in video range (BT.601, what the C920 sends), into `spare`'s buffer when there is
/// one. Fixed point with 8 fraction bits; chroma is the mean of the pair's.
pub fn yuyv_from_rgb(rgb: &[u8], w: usize, h: usize, spare: Option<Image>) -> Image {
    let mut data = spare.map(|i| i.data).unwrap_or_default();
    data.clear();
    data.reserve(PixelFormat::Yuyv.row_bytes(w) * h);
    let luma = |p: &[u8]| {
        let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
        ((66 * r + 129 * g + 25 * b + 128) >> 8) + 16
    };
    for row in rgb.chunks_exact(w * 3).take(h) {
        for pair in row.chunks(6) {
            let b_px = if pair.len() == 6 {
                &pair[3..6]
            } else {
                &pair[0..3]
            };
            let (r, g, b) = (
                pair[0] as i32 + b_px[0] as i32,
                pair[1] as i32 + b_px[1] as i32,
                pair[2] as i32 + b_px[2] as i32,
            );
            let cb = ((-38 * r - 74 * g + 112 * b + 256) >> 9) + 128;
            let cr = ((112 * r - 94 * g - 18 * b + 256) >> 9) + 128;
            data.extend_from_slice(&[
                luma(&pair[0..3]) as u8,
                cb.clamp(16, 240) as u8,
                luma(b_px) as u8,
                cr.clamp(16, 240) as u8,
            ]);
        }
    }
    Image {
        width: w,
        height: h,
        format: PixelFormat::Yuyv,
        data,
    }
}

/// RGB compressed as the camera's MJPEG would be (quality 85), then decoded as a recording's frame is.
fn mjpeg_round_trip(rgb: &[u8], w: usize, h: usize) -> Image {
    let mut jpeg = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 85);
    let encoded = enc.encode(rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8);
    encoded
        .ok()
        .and_then(|_| crate::frames::decode_image_bytes(&jpeg, PixelFormat::YCbCr24).ok())
        .unwrap_or_else(|| Image {
            width: w,
            height: h,
            format: PixelFormat::Rgb24,
            data: rgb.to_vec(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::lut::ColourSpace;

    #[test]
    fn yuyv_is_video_range_bt601_as_the_tracker_reads_it_and_mjpeg_decodes_to_the_frame_size() {
        let colours = [[255u8, 255, 255], [0, 0, 0], [230, 80, 160], [40, 120, 210]];
        for c in colours {
            let rgb: Vec<u8> = c.iter().copied().cycle().take(4 * 2 * 3).collect();
            let img = yuyv_from_rgb(&rgb, 4, 2, None);
            let want = ColourSpace::YCbCrVideo.channels_from_rgb(c);
            let got = img.channels(1, 1);
            for k in 0..3 {
                assert!(
                    (got[k] as i32 - want[k] as i32).abs() <= 1,
                    "{c:?}: {got:?} vs {want:?}"
                );
            }
        }
        let rgb = vec![128u8; 64 * 48 * 3];
        let img = mjpeg_round_trip(&rgb, 64, 48);
        assert_eq!(
            (img.width, img.height, img.format),
            (64, 48, PixelFormat::YCbCr24)
        );
    }
}
