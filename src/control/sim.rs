//! A closed-loop simulation for tests and tuning: a ball moving in 3-D in front of a simulated gimbal
//! and camera (pinhole projection with the intrinsics, one frame of camera latency, servo slew and
//! first-order lag), feeding the real [`PointingController`] frame by frame.

use super::{BallSighting, Intrinsics, PointingController};
use nalgebra::{Rotation3, Vector3};

/// The simulated hardware.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Frames per second.
    pub fps: f64,
    /// Image size, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Servo time constant, s (first-order lag towards the commanded angle).
    pub servo_tau_s: f64,
    /// Servo slew limit, degrees per second.
    pub servo_slew_deg_s: f64,
    /// Frames between exposure and the command that acts on it.
    pub latency_frames: usize,
    /// Ball radius, m.
    pub ball_radius_m: f64,
    /// Pixel noise on the detected centre, px (deterministic pseudo-random).
    pub noise_px: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            fps: 30.0,
            width: 640,
            height: 480,
            intrinsics: Intrinsics::c920(640, 480),
            servo_tau_s: 0.04,
            servo_slew_deg_s: 400.0,
            latency_frames: 1,
            ball_radius_m: 0.12,
            noise_px: 0.5,
        }
    }
}

/// One simulated frame.
#[derive(Debug, Clone, Copy)]
pub struct SimFrame {
    /// Time, s.
    pub t: f64,
    /// Actual gimbal pan, degrees.
    pub pan_deg: f64,
    /// Actual gimbal tilt, degrees.
    pub tilt_deg: f64,
    /// Commanded pan, degrees.
    pub cmd_pan_deg: f64,
    /// Commanded tilt, degrees.
    pub cmd_tilt_deg: f64,
    /// Angle between the aim and the ball, degrees.
    pub error_deg: f64,
    /// The ball's angular radius, degrees.
    pub ball_deg: f64,
    /// The aim is inside the ball's disc (truth, not the controller's own estimate).
    pub on_target: bool,
}

fn camera_from_mount(pan_deg: f64, tilt_deg: f64) -> Rotation3<f64> {
    // The mount-to-camera rotation: undo pan (about y), then tilt (about the camera's x).
    let pan = Rotation3::from_axis_angle(&Vector3::y_axis(), pan_deg.to_radians());
    let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), -tilt_deg.to_radians());
    (pan * tilt).inverse()
}

/// Runs `seconds` of simulation of a ball at `ball(t)` (metres, mount frame), starting with the gimbal
/// at (`pan0`, `tilt0`).
pub fn run(
    cfg: &SimConfig,
    ctl: &mut PointingController,
    ball: impl Fn(f64) -> Vector3<f64>,
    seconds: f64,
    start: (f64, f64),
) -> Vec<SimFrame> {
    let dt = 1.0 / cfg.fps;
    let n = (seconds * cfg.fps).round() as usize;
    let (mut pan, mut tilt) = start;
    let mut pending: std::collections::VecDeque<Option<BallSighting>> =
        std::collections::VecDeque::new();
    let mut out = Vec::with_capacity(n);
    let mut rng: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut noise = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let intr = cfg.intrinsics;
    for k in 0..n {
        let t = k as f64 * dt;
        let p = ball(t);
        // What the camera sees now.
        let pc = camera_from_mount(pan, tilt) * p;
        let seen = (pc.z > 0.1).then(|| {
            let x = intr.cx + intr.fx * pc.x / pc.z + cfg.noise_px * noise();
            let y = intr.cy + intr.fy * pc.y / pc.z + cfg.noise_px * noise();
            BallSighting::new(x, y, intr.fx * cfg.ball_radius_m / pc.z)
        });
        let seen = seen.filter(|b| {
            b.x_px >= 0.0
                && b.y_px >= 0.0
                && b.x_px < cfg.width as f64
                && b.y_px < cfg.height as f64
        });
        let (bp, bt) = crate::geometry::gimbal_angles(&p);
        let aim = camera_from_mount(pan, tilt).inverse() * Vector3::z();
        let err = aim.angle(&p.normalize()).to_degrees();
        let ball_deg = (cfg.ball_radius_m / p.norm()).asin().to_degrees();
        let _ = (bp, bt);
        pending.push_back(seen);
        let meas = if pending.len() > cfg.latency_frames {
            pending.pop_front().flatten()
        } else {
            None
        };
        let cmd = ctl.update(meas, &intr, dt);
        out.push(SimFrame {
            t,
            pan_deg: pan,
            tilt_deg: tilt,
            cmd_pan_deg: cmd.pan_deg,
            cmd_tilt_deg: cmd.tilt_deg,
            error_deg: err,
            ball_deg,
            on_target: err <= ball_deg,
        });
        // The servos move during the frame: first-order lag, limited by slew.
        let follow = |cur: f64, target: f64| {
            let want = (target - cur) * (1.0 - (-dt / cfg.servo_tau_s).exp());
            let lim = cfg.servo_slew_deg_s * dt;
            cur + want.clamp(-lim, lim)
        };
        pan = follow(pan, cmd.pan_deg);
        tilt = follow(tilt, cmd.tilt_deg);
    }
    out
}

/// Step-response figures of a pan run towards `target_deg` from `start_deg`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepFigures {
    /// Time after which the pan stays within 5 % of the step of the target, s.
    pub settling_s: f64,
    /// Largest excursion past the target, as a fraction of the step.
    pub overshoot: f64,
}

/// Settling time and overshoot of a run.
pub fn step_figures(frames: &[SimFrame], start_deg: f64, target_deg: f64) -> StepFigures {
    let step = target_deg - start_deg;
    let band = 0.05 * step.abs();
    let mut settling = 0.0;
    for f in frames {
        if (f.pan_deg - target_deg).abs() > band {
            settling = f.t;
        }
    }
    let past = frames
        .iter()
        .map(|f| (f.pan_deg - target_deg) * step.signum())
        .fold(0.0f64, f64::max);
    StepFigures {
        settling_s: settling + 1.0 / 30.0,
        overshoot: past / step.abs(),
    }
}

/// A still ball `deg` degrees right of the boresight, 8 m away (the step-response case).
pub fn still_ball(deg: f64) -> impl Fn(f64) -> Vector3<f64> {
    let p = Vector3::new(
        8.0 * deg.to_radians().sin(),
        0.0,
        8.0 * deg.to_radians().cos(),
    );
    move |_| p
}

/// A ball 5 m away swinging +-15 degrees across the view with a peak rate of 30 degrees/s (15 sin 2t),
/// and +-5 degrees vertically (the tracking case; use with a 0.1 m ball).
pub fn swing_30deg_s(t: f64) -> Vector3<f64> {
    let a = (15.0 * (2.0 * t).sin()).to_radians();
    let e = (5.0 * (1.3 * t).sin()).to_radians();
    Vector3::new(
        5.0 * a.sin() * e.cos(),
        5.0 * e.sin(),
        5.0 * a.cos() * e.cos(),
    )
}

/// The two cases the gains are judged by: the 10-degree step's figures, and the fraction of frames on
/// target (with the worst error and the ball's angular radius, degrees) after the first second of the swing.
pub fn standard_cases(ctl: &super::ControllerConfig) -> (StepFigures, f64, f64, f64) {
    let cfg = SimConfig::default();
    // The controller is told this hardware's latency (a measurement goes one frame late and its
    // command acts at once).
    let ctl = &super::ControllerConfig {
        latency_s: cfg.latency_frames as f64 / cfg.fps,
        ..ctl.clone()
    };
    let mut c = PointingController::new(ctl.clone());
    let step = step_figures(
        &run(&cfg, &mut c, still_ball(10.0), 2.0, (0.0, 0.0)),
        0.0,
        10.0,
    );
    let mut c = PointingController::new(ctl.clone());
    let frames = run(
        &SimConfig {
            ball_radius_m: 0.1,
            ..cfg
        },
        &mut c,
        swing_30deg_s,
        8.0,
        (0.0, 0.0),
    );
    let after: Vec<&SimFrame> = frames.iter().filter(|f| f.t >= 1.0).collect();
    let on = after.iter().filter(|f| f.on_target).count() as f64 / after.len().max(1) as f64;
    let worst = after.iter().map(|f| f.error_deg).fold(0.0, f64::max);
    (
        step,
        on,
        worst,
        after.first().map(|f| f.ball_deg).unwrap_or(0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::super::ControllerConfig;
    use super::*;

    #[test]
    fn a_ten_degree_step_settles_fast_without_overshoot_and_a_30_deg_s_swing_is_held() {
        let (f, on, worst, ball) = standard_cases(&ControllerConfig::default());
        eprintln!("step 10 deg: {f:?}; swing: on target {on:.3}, worst {worst:.2} deg, ball {ball:.2} deg");
        assert!(f.settling_s <= 0.5, "{f:?}");
        assert!(f.overshoot <= 0.10, "{f:?}");
        assert!(on >= 0.95, "on target only {on}");
    }

    #[test]
    fn random_and_nan_measurements_never_push_commands_outside_the_limits() {
        let cfg = ControllerConfig::default();
        let mut ctl = PointingController::new(cfg.clone());
        let i = Intrinsics::c920(640, 480);
        let mut rng = 12345u64;
        for _ in 0..20_000 {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let pick = |s: u64| match s % 7 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => -1e12,
                3 => 1e12,
                _ => (s % 2000) as f64 - 500.0,
            };
            let m = if rng.is_multiple_of(5) {
                None
            } else {
                Some(BallSighting::new(
                    pick(rng >> 3),
                    pick(rng >> 17),
                    pick(rng >> 31),
                ))
            };
            let dt = if rng.is_multiple_of(11) {
                f64::NAN
            } else {
                ((rng >> 40) % 100) as f64 / 1000.0
            };
            let o = ctl.update(m, &i, dt);
            assert!(o.pan_deg.is_finite() && o.tilt_deg.is_finite());
            assert!(o.pan_deg >= cfg.pan_limits_deg.0 && o.pan_deg <= cfg.pan_limits_deg.1);
            assert!(o.tilt_deg >= cfg.tilt_limits_deg.0 && o.tilt_deg <= cfg.tilt_limits_deg.1);
        }
    }
}
#[cfg(test)]
mod sweep {
    use super::super::ControllerConfig;
    use super::*;

    /// The gain grid behind the defaults: prints settling time, overshoot and on-target fraction.
    #[test]
    #[ignore = "a tuning aid, not a check: prints the gain grid (run with --ignored --nocapture)"]
    fn grid() {
        for jerk in [50.0, 100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0] {
            for noise in [0.01, 0.03, 0.1] {
                let (f, on, worst, _) = standard_cases(&ControllerConfig {
                    jerk_deg_s3: jerk,
                    meas_noise_deg: noise,
                    ..Default::default()
                });
                println!(
                    "jerk {jerk} noise {noise}: settle {:.3} over {:.3} on {on:.3} worst {worst:.3}",
                    f.settling_s, f.overshoot
                );
            }
        }
    }
}
