//! `balltrack gimbal`: drive the laser gimbal's servos directly (sweep, center, park, set), against the
//! board's sysfs or any directory laid out like it; and `balltrack sim`, the closed-loop simulation.

use anyhow::{Context, Result};
use balltrack::control::sim::{self, SimConfig};
use balltrack::control::ControllerConfig;
use clap::{Args, Subcommand};
use gimbal::pwm::{fake, SysfsPwm};
use gimbal::servo::{Servo, ServoCalibration};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct GimbalArgs {
    /// The sysfs root (`/sys` on the board; a fake tree made by `--make-fake-tree` elsewhere).
    #[arg(long, default_value = "/sys")]
    pub pwm_root: PathBuf,
    /// Device address of the pan servo's PWM chip (EHRPWM1, P9_14).
    #[arg(long, default_value = "48302200")]
    pub pan_chip: String,
    /// PWM channel of the pan servo.
    #[arg(long, default_value_t = 0)]
    pub pan_channel: u32,
    /// Device address of the tilt servo's PWM chip (EHRPWM0, P9_21).
    #[arg(long, default_value = "48300200")]
    pub tilt_chip: String,
    /// PWM channel of the tilt servo.
    #[arg(long, default_value_t = 1)]
    pub tilt_channel: u32,
    /// First create a fake BeagleBone PWM tree at --pwm-root (for trying this on a desktop).
    #[arg(long)]
    pub make_fake_tree: bool,
    #[command(subcommand)]
    pub action: GimbalAction,
}

#[derive(Subcommand, Debug)]
pub enum GimbalAction {
    /// Move both servos slowly across their whole range and back (like the 2015 servo test).
    Sweep {
        /// Sweep rate, degrees per second.
        #[arg(long, default_value_t = 30.0)]
        rate: f64,
    },
    /// Move both servos to 0 degrees.
    Center,
    /// Move both servos to the park position.
    Park,
    /// Move to the given angles (an angle beyond the calibrated limits is clamped to them, with a warning).
    Set {
        /// Pan angle, degrees.
        #[arg(long, allow_hyphen_values = true)]
        pan: f64,
        /// Tilt angle, degrees.
        #[arg(long, allow_hyphen_values = true)]
        tilt: f64,
    },
}

const FRAME: Duration = Duration::from_millis(33);

pub fn gimbal(args: &GimbalArgs) -> Result<ExitCode> {
    // The fake tree's class links name their targets by this path; relative, they would dangle.
    let pwm_root = std::path::absolute(&args.pwm_root)
        .with_context(|| format!("--pwm-root {}", args.pwm_root.display()))?;
    if args.make_fake_tree {
        fake::beaglebone(&pwm_root, fake::Naming::Beagle)
            .with_context(|| format!("creating a fake PWM tree at {}", pwm_root.display()))?;
    }
    let open = |chip: &str, ch: u32| SysfsPwm::open(&pwm_root, chip, ch, Duration::from_secs(2));
    let cal = ServoCalibration::default();
    let mut pan =
        Servo::new(open(&args.pan_chip, args.pan_channel)?, cal.clone()).context("pan servo")?;
    let mut tilt =
        Servo::new(open(&args.tilt_chip, args.tilt_channel)?, cal.clone()).context("tilt servo")?;
    let mut go = |p: f64, t: f64, rate: f64| -> Result<()> {
        let fast = ServoCalibration {
            max_slew_deg_s: rate,
            ..cal.clone()
        };
        let step = fast.max_slew_deg_s * FRAME.as_secs_f64();
        loop {
            let dp = (p - pan.angle()).clamp(-step, step);
            let dt = (t - tilt.angle()).clamp(-step, step);
            pan.command(pan.angle() + dp, Duration::from_secs(1))?;
            tilt.command(tilt.angle() + dt, Duration::from_secs(1))?;
            if (pan.angle() - p.clamp(cal.min_deg, cal.max_deg)).abs() < 1e-9
                && (tilt.angle() - t.clamp(cal.min_deg, cal.max_deg)).abs() < 1e-9
            {
                return Ok(());
            }
            std::thread::sleep(FRAME);
        }
    };
    match &args.action {
        GimbalAction::Sweep { rate } => {
            anyhow::ensure!(
                rate.is_finite() && *rate > 0.0,
                "--rate must be a positive number"
            );
            for (p, t) in [
                (cal.min_deg, 0.0),
                (cal.max_deg, 0.0),
                (0.0, 0.0),
                (0.0, cal.min_deg),
                (0.0, cal.max_deg),
                (0.0, 0.0),
            ] {
                go(p, t, *rate)?;
                eprintln!("balltrack: gimbal at pan {p:+.1} tilt {t:+.1} degrees");
            }
        }
        GimbalAction::Center => go(0.0, 0.0, 60.0)?,
        GimbalAction::Park => go(cal.park_deg, cal.park_deg, 60.0)?,
        GimbalAction::Set { pan, tilt } => {
            anyhow::ensure!(
                pan.is_finite() && tilt.is_finite(),
                "angles must be finite numbers"
            );
            for (axis, angle) in [("pan", *pan), ("tilt", *tilt)] {
                let clamped = angle.clamp(cal.min_deg, cal.max_deg);
                if clamped != angle {
                    eprintln!(
                        "balltrack: warning: --{axis} {angle} is beyond the servo's limits ({:+} to {:+} degrees): clamped to {clamped:+}",
                        cal.min_deg, cal.max_deg
                    );
                }
            }
            go(*pan, *tilt, 60.0)?
        }
    }
    println!(
        "{}",
        serde_json::json!({"pan_deg": pan.angle(), "tilt_deg": tilt.angle(), "pan_duty_ns": gimbal::pwm::PwmChannel::duty_ns(pan.pwm()), "tilt_duty_ns": gimbal::pwm::PwmChannel::duty_ns(tilt.pwm())})
    );
    Ok(ExitCode::SUCCESS)
}

#[derive(Args, Debug)]
pub struct SimArgs {
    /// Print the figures as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Fly a virtual flight (scenarios/*.toml): the real loop on a rendered camera that sees what
    /// the gimbal points at. Without it: the pointing law on synthetic measurements.
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
    /// With --scenario: the loop's configuration (default: the built-in defaults); the scenario sets
    /// the controller, the ball's size and the laser's mode.
    #[arg(long, requires = "scenario")]
    pub config: Option<std::path::PathBuf>,
    /// With --scenario: where the run directories (run-NNNN, with frames.csv and laser.csv) go.
    #[arg(long, default_value = "sim-logs", requires = "scenario")]
    pub logs: std::path::PathBuf,
    /// With --scenario: write every Nth frame with the truth and the detection drawn on into the run
    /// directory's overlays/ (0: none).
    #[arg(long, default_value_t = 10, requires = "scenario")]
    pub overlay_every: u64,
}

/// Runs the closed-loop simulation cases and prints settling time, overshoot and on-target fraction.
pub fn simulate(args: &SimArgs) -> Result<ExitCode> {
    if let Some(scenario) = &args.scenario {
        return super::sim_cmd::run(
            scenario,
            args.config.as_deref(),
            &args.logs,
            args.overlay_every,
            args.json,
        );
    }
    let (step, on, worst, ball_deg) = sim::standard_cases(&ControllerConfig::default());
    let frames_after = (7.0 * SimConfig::default().fps).round() as usize;
    let report = serde_json::json!({
        "step_10deg": {"settling_s": step.settling_s, "overshoot": step.overshoot},
        "swing_30deg_s": {"on_target": on, "worst_error_deg": worst, "ball_radius_deg": ball_deg, "frames": frames_after},
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "10 degree step: settles in {:.3} s, overshoot {:.1} %",
            step.settling_s,
            100.0 * step.overshoot
        );
        println!(
            "ball swinging at up to 30 degrees/s: on target in {:.1} % of {} frames after the first second (worst error {:.2} deg, ball radius {:.2} deg)",
            100.0 * on,
            frames_after,
            worst,
            ball_deg
        );
    }
    Ok(ExitCode::SUCCESS)
}
