//! Safety invariants of the run loop's pipeline (tracker → pointing law → servos) as property tests:
//! no frame content makes it panic, and no frame content moves a servo outside its calibrated limits.

use balltrack::control::{BallSighting, ControllerConfig, Intrinsics, PointingController};
use balltrack::tracking::{Tracker, TrackerConfig};
use balltrack::vision::detect::{Classifier, Detector, DetectorConfig, NoProbe};
use balltrack::vision::image::{Image, PixelFormat};
use gimbal::pwm::MockPwm;
use gimbal::servo::{Servo, ServoCalibration};
use proptest::prelude::*;
use std::time::Duration;

/// A frame: random bytes, or a random scene of pink discs and streaks on a random background.
fn frame() -> impl Strategy<Value = Image> {
    let format = prop_oneof![
        Just(PixelFormat::Rgb24),
        Just(PixelFormat::YCbCr24),
        Just(PixelFormat::Yuyv)
    ];
    (
        1usize..160,
        1usize..120,
        format,
        any::<u64>(),
        any::<bool>(),
    )
        .prop_map(|(w, h, format, seed, scene)| {
            let n = format.row_bytes(w) * h;
            let mut s = seed | 1;
            let mut next = move || {
                // xorshift: cheap, deterministic bytes from the seed.
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s
            };
            let data = if scene && format == PixelFormat::Rgb24 {
                let (cx, cy, r) = (
                    (next() % w as u64) as f64,
                    (next() % h as u64) as f64,
                    (next() % 40) as f64,
                );
                let bg = [next() as u8, next() as u8, next() as u8];
                let mut d = Vec::with_capacity(n);
                for y in 0..h {
                    for x in 0..w {
                        let inside =
                            (x as f64 - cx).hypot(y as f64 - cy) < r || (y as f64 - cy).abs() < 2.0;
                        d.extend_from_slice(if inside { &[250, 60, 160] } else { &bg });
                    }
                }
                d
            } else {
                (0..n).map(|_| next() as u8).collect()
            };
            Image::from_raw(w, h, format, data).expect("sized to the format")
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(if cfg!(target_arch = "arm") { 24 } else { 160 }))]

    #[test]
    fn any_frames_never_panic_and_never_drive_a_servo_past_its_limits(
        frames in proptest::collection::vec(frame(), 1..6),
        dt_ms in 1u64..200,
    ) {
        let det = Detector::new(DetectorConfig::default(), Classifier::bundled());
        let mut tracker = Tracker::new(det, TrackerConfig::default());
        let mut ctl = PointingController::new(ControllerConfig::default());
        let cal = ServoCalibration { min_deg: -30.0, max_deg: 20.0, ..ServoCalibration::default() };
        let mut pan = Servo::new(MockPwm::default(), cal.clone()).unwrap();
        let mut tilt = Servo::new(MockPwm::default(), cal.clone()).unwrap();
        let (lo, hi) = (cal.pulse_ns(cal.min_deg).min(cal.pulse_ns(cal.max_deg)),
                        cal.pulse_ns(cal.min_deg).max(cal.pulse_ns(cal.max_deg)));
        for img in &frames {
            let res = tracker.process(img, &mut NoProbe);
            if let Some(b) = res.filtered {
                prop_assert!(b.x.is_finite() && b.y.is_finite() && b.r.is_finite() && b.r > 0.0);
            }
            let intr = Intrinsics::c920(img.width, img.height);
            let meas = res.filtered.map(|s| BallSighting::new(s.x as f64, s.y as f64, s.r as f64));
            let cmd = ctl.update(meas, &intr, dt_ms as f64 / 1000.0);
            let d = Duration::from_millis(dt_ms);
            // The servo refuses a non-finite angle (an error, nothing written) and clamps the rest.
            let _ = pan.command(cmd.pan_deg, d);
            let _ = tilt.command(cmd.tilt_deg, d);
            for s in [&pan, &tilt] {
                prop_assert!(s.angle() >= cal.min_deg && s.angle() <= cal.max_deg);
                for &(file, v) in &s.pwm().writes {
                    if file == "duty_cycle" {
                        prop_assert!(v >= lo && v <= hi, "duty {v} outside {lo}..{hi}");
                    }
                }
            }
        }
    }
}
