//! A hobby servo on a PWM output: per-servo calibration, angle in, pulse out, always inside the
//! calibrated limits.
//!
//! Commands that are not finite numbers are refused (nothing is written); finite ones are clamped to the
//! soft limits and to the maximum slew rate, and an unchanged pulse is never rewritten (no jitter, no
//! needless sysfs writes).

use crate::pwm::{PwmChannel, PwmError};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// One servo's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServoCalibration {
    /// PWM period, ns (50 Hz = 20 000 000).
    pub period_ns: u64,
    /// Pulse width at 0 degrees, µs.
    pub centre_us: f64,
    /// Pulse change per degree, µs.
    pub us_per_deg: f64,
    /// The servo turns the other way (negative pulses for positive angles).
    pub reversed: bool,
    /// Lowest allowed angle, degrees.
    pub min_deg: f64,
    /// Highest allowed angle, degrees.
    pub max_deg: f64,
    /// Fastest allowed change, degrees per second.
    pub max_slew_deg_s: f64,
    /// Where `park` puts it, degrees.
    pub park_deg: f64,
}

impl Default for ServoCalibration {
    /// The 2015 wiring: 50 Hz, 1.0-2.0 ms pulses (1.5 ms centre) over +-45 degrees.
    fn default() -> Self {
        ServoCalibration {
            period_ns: 20_000_000,
            centre_us: 1500.0,
            us_per_deg: 500.0 / 45.0,
            reversed: false,
            min_deg: -45.0,
            max_deg: 45.0,
            max_slew_deg_s: 300.0,
            park_deg: 0.0,
        }
    }
}

/// Errors from a servo.
#[derive(Debug, thiserror::Error)]
pub enum ServoError {
    /// A command or time step that is NaN or infinite.
    #[error("servo command {0} is not a finite number: ignored")]
    NotFinite(f64),
    /// The calibration is unusable.
    #[error("servo calibration: {0}")]
    Calibration(String),
    /// The PWM output failed.
    #[error(transparent)]
    Pwm(#[from] PwmError),
}

impl ServoCalibration {
    /// Checks the calibration; the message names the field.
    ///
    /// # Errors
    /// [`ServoError::Calibration`].
    pub fn validate(&self) -> Result<(), ServoError> {
        let bad = |m: String| Err(ServoError::Calibration(m));
        let finite = [
            self.centre_us,
            self.us_per_deg,
            self.min_deg,
            self.max_deg,
            self.max_slew_deg_s,
            self.park_deg,
        ];
        if finite.iter().any(|v| !v.is_finite()) {
            return bad("every field must be a finite number".into());
        }
        if !(1_000_000..=100_000_000).contains(&self.period_ns) {
            return bad(format!("period_ns {} is outside 1..100 ms", self.period_ns));
        }
        if self.min_deg >= self.max_deg {
            return bad(format!(
                "min_deg {} must be below max_deg {}",
                self.min_deg, self.max_deg
            ));
        }
        if self.us_per_deg <= 0.0 || self.max_slew_deg_s <= 0.0 {
            return bad("us_per_deg and max_slew_deg_s must be > 0".into());
        }
        if self.park_deg < self.min_deg || self.park_deg > self.max_deg {
            return bad(format!("park_deg {} is outside the limits", self.park_deg));
        }
        for deg in [self.min_deg, self.max_deg] {
            let p = self.pulse_us(deg);
            if !(400.0..=2600.0).contains(&p) || p * 1000.0 > self.period_ns as f64 {
                return bad(format!("the limit {deg} degrees needs a {p:.0} us pulse, outside 400..2600 us or the period"));
            }
        }
        Ok(())
    }

    /// The pulse for an angle (not clamped), µs.
    pub fn pulse_us(&self, deg: f64) -> f64 {
        let s = if self.reversed { -1.0 } else { 1.0 };
        self.centre_us + s * self.us_per_deg * deg
    }

    /// The angle a pulse stands for, when it lies inside the limits.
    pub fn angle_from_pulse_ns(&self, ns: u64) -> Option<f64> {
        let s = if self.reversed { -1.0 } else { 1.0 };
        let deg = (ns as f64 / 1000.0 - self.centre_us) / (s * self.us_per_deg);
        (deg >= self.min_deg - 1e-6 && deg <= self.max_deg + 1e-6)
            .then(|| deg.clamp(self.min_deg, self.max_deg))
    }

    /// The pulse for an angle clamped to the limits, ns.
    pub fn pulse_ns(&self, deg: f64) -> u64 {
        (self.pulse_us(deg.clamp(self.min_deg, self.max_deg)) * 1000.0).round() as u64
    }
}

/// A servo on a PWM output.
#[derive(Debug)]
pub struct Servo<P: PwmChannel> {
    pwm: P,
    cal: ServoCalibration,
    angle: f64,
}

impl<P: PwmChannel> Servo<P> {
    /// Sets the period, moves to the park angle and enables the output.
    ///
    /// # Errors
    /// A bad calibration or the PWM's error.
    /// When the output already runs at the calibrated period with a pulse inside the limits (a servo
    /// left where a previous run put it), it stays there: no jump to park on start.
    pub fn new(mut pwm: P, cal: ServoCalibration) -> Result<Self, ServoError> {
        cal.validate()?;
        let angle = match cal.angle_from_pulse_ns(pwm.duty_ns()) {
            Some(a) if pwm.period_ns() == cal.period_ns => a,
            _ => {
                pwm.configure(cal.period_ns, cal.pulse_ns(cal.park_deg))?;
                cal.park_deg
            }
        };
        pwm.set_enabled(true)?;
        Ok(Servo { angle, pwm, cal })
    }

    /// The angle last commanded (after clamping), degrees.
    pub fn angle(&self) -> f64 {
        self.angle
    }

    /// The calibration.
    pub fn calibration(&self) -> &ServoCalibration {
        &self.cal
    }

    /// The PWM output.
    pub fn pwm(&self) -> &P {
        &self.pwm
    }

    /// Moves towards `deg`, clamped to the limits and to what the slew rate allows in `dt`.
    /// Returns the angle commanded.
    ///
    /// # Errors
    /// [`ServoError::NotFinite`] (nothing written), or the PWM's error.
    pub fn command(&mut self, deg: f64, dt: Duration) -> Result<f64, ServoError> {
        if !deg.is_finite() {
            return Err(ServoError::NotFinite(deg));
        }
        let step = self.cal.max_slew_deg_s * dt.as_secs_f64();
        let target = deg.clamp(self.cal.min_deg, self.cal.max_deg);
        let next = (self.angle + (target - self.angle).clamp(-step, step))
            .clamp(self.cal.min_deg, self.cal.max_deg);
        self.write(next)?;
        Ok(next)
    }

    /// Moves straight to the park angle (no slew limit: used when stopping).
    ///
    /// # Errors
    /// The PWM's error.
    pub fn park(&mut self) -> Result<(), ServoError> {
        self.write(self.cal.park_deg)
    }

    /// Stops the pulses (the servo goes limp).
    ///
    /// # Errors
    /// The PWM's error.
    pub fn disable(&mut self) -> Result<(), ServoError> {
        Ok(self.pwm.set_enabled(false)?)
    }

    fn write(&mut self, deg: f64) -> Result<(), ServoError> {
        // set_duty_ns writes only when the pulse changes.
        self.pwm.set_duty_ns(self.cal.pulse_ns(deg))?;
        self.angle = deg;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pwm::MockPwm;
    use proptest::prelude::*;

    #[test]
    fn angle_to_pulse_follows_the_2015_wiring() {
        let c = ServoCalibration::default();
        assert_eq!(c.pulse_ns(0.0), 1_500_000);
        assert_eq!(c.pulse_ns(45.0), 2_000_000);
        assert_eq!(c.pulse_ns(-45.0), 1_000_000);
        assert_eq!(c.pulse_ns(90.0), 2_000_000, "clamped");
        let r = ServoCalibration {
            reversed: true,
            ..c
        };
        assert_eq!(r.pulse_ns(45.0), 1_000_000);
    }

    #[test]
    fn nan_is_refused_and_nothing_is_written() {
        let mut s = Servo::new(MockPwm::default(), ServoCalibration::default()).unwrap();
        let n = s.pwm().writes.len();
        assert!(matches!(
            s.command(f64::NAN, Duration::from_millis(33)),
            Err(ServoError::NotFinite(_))
        ));
        assert!(s.command(f64::INFINITY, Duration::from_millis(33)).is_err());
        assert_eq!(s.pwm().writes.len(), n);
        assert_eq!(s.angle(), 0.0);
    }

    #[test]
    fn slew_is_limited_and_unchanged_pulses_are_not_rewritten() {
        let mut s = Servo::new(MockPwm::default(), ServoCalibration::default()).unwrap();
        let a = s.command(40.0, Duration::from_millis(10)).unwrap();
        assert!(
            (a - 3.0).abs() < 1e-9,
            "300 deg/s for 10 ms = 3 deg, got {a}"
        );
        let n = s.pwm().writes.len();
        s.command(a, Duration::from_millis(10)).unwrap();
        assert_eq!(s.pwm().writes.len(), n);
    }

    #[test]
    fn bad_calibrations_are_refused() {
        for c in [
            ServoCalibration {
                min_deg: 10.0,
                max_deg: -10.0,
                ..Default::default()
            },
            ServoCalibration {
                us_per_deg: f64::NAN,
                ..Default::default()
            },
            ServoCalibration {
                max_deg: 200.0,
                ..Default::default()
            },
            ServoCalibration {
                park_deg: 60.0,
                ..Default::default()
            },
        ] {
            assert!(matches!(
                Servo::new(MockPwm::default(), c).unwrap_err(),
                ServoError::Calibration(_)
            ));
        }
    }

    proptest! {
        #[test]
        fn commands_never_leave_the_limits(cmds in proptest::collection::vec(
            prop_oneof![any::<f64>(), -1e6f64..1e6, Just(f64::NAN), Just(f64::NEG_INFINITY)], 1..60),
            dt_ms in 0u64..2000, lo in -80.0f64..-1.0, span in 1.0f64..80.0, reversed in any::<bool>()) {
            let hi = (lo + span).min(80.0);
            let cal = ServoCalibration { min_deg: lo, max_deg: hi, park_deg: (lo + hi) / 2.0, reversed, ..Default::default() };
            let (pmin, pmax) = {
                let (a, b) = (cal.pulse_ns(cal.min_deg), cal.pulse_ns(cal.max_deg));
                (a.min(b), a.max(b))
            };
            let mut s = Servo::new(MockPwm::default(), cal.clone()).unwrap();
            for c in cmds {
                let _ = s.command(c, Duration::from_millis(dt_ms));
                prop_assert!(s.angle() >= cal.min_deg && s.angle() <= cal.max_deg);
            }
            for (f, v) in &s.pwm().writes {
                if *f == "duty_cycle" {
                    prop_assert!(*v >= pmin && *v <= pmax, "duty {} outside {}..{}", v, pmin, pmax);
                }
            }
        }
    }
}
