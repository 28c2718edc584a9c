//! What a hobby servo does with the pulse it is sent: a deadband on changes of command, a first-order
//! lag limited by the slew rate, and backlash between the motor and the output shaft.

use super::scenario::ServoSpec;

/// One servo's mechanics.
#[derive(Debug, Clone)]
pub struct ServoModel {
    spec: ServoSpec,
    /// The command the servo acts on (changes inside the deadband are ignored).
    setpoint_deg: f64,
    motor_deg: f64,
    output_deg: f64,
}

impl ServoModel {
    /// A servo resting at `deg`.
    pub fn new(spec: &ServoSpec, deg: f64) -> ServoModel {
        ServoModel {
            spec: spec.clone(),
            setpoint_deg: deg,
            motor_deg: deg,
            output_deg: deg,
        }
    }

    /// Where the output shaft (and so the camera and the laser) points, degrees.
    pub fn output_deg(&self) -> f64 {
        self.output_deg
    }

    /// Moves for `dt_s` seconds with `command_deg` on its input.
    pub fn advance(&mut self, command_deg: f64, dt_s: f64) {
        let s = &self.spec;
        if (command_deg - self.setpoint_deg).abs() >= s.deadband_deg {
            self.setpoint_deg = command_deg;
        }
        let want = self.setpoint_deg - self.motor_deg;
        let lagged = if s.tau_s > 0.0 {
            want * (1.0 - (-dt_s / s.tau_s).exp())
        } else {
            want
        };
        let lim = s.slew_deg_s * dt_s;
        self.motor_deg += lagged.clamp(-lim, lim);
        let half = s.backlash_deg / 2.0;
        let gap = self.motor_deg - self.output_deg;
        if gap > half {
            self.output_deg = self.motor_deg - half;
        } else if gap < -half {
            self.output_deg = self.motor_deg + half;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(tau_s: f64, slew: f64, deadband: f64, backlash: f64) -> ServoSpec {
        ServoSpec {
            tau_s,
            slew_deg_s: slew,
            deadband_deg: deadband,
            backlash_deg: backlash,
        }
    }

    #[test]
    fn lag_slew_deadband_and_backlash_each_show() {
        // Lag: after one time constant, 63 % of a small step.
        let mut s = ServoModel::new(&spec(0.1, 1e6, 0.0, 0.0), 0.0);
        for _ in 0..100 {
            s.advance(1.0, 0.001);
        }
        assert!((s.output_deg() - 0.632).abs() < 0.01, "{}", s.output_deg());
        // Slew: a big step moves at the limit.
        let mut s = ServoModel::new(&spec(0.0, 100.0, 0.0, 0.0), 0.0);
        s.advance(50.0, 0.1);
        assert!((s.output_deg() - 10.0).abs() < 1e-9);
        // Deadband: a change below it is ignored.
        let mut s = ServoModel::new(&spec(0.0, 1e6, 0.5, 0.0), 0.0);
        s.advance(0.4, 0.1);
        assert_eq!(s.output_deg(), 0.0);
        // Backlash: reversing, the output waits for the motor to cross the gap.
        let mut s = ServoModel::new(&spec(0.0, 1e6, 0.0, 1.0), 0.0);
        s.advance(5.0, 0.1);
        assert!((s.output_deg() - 4.5).abs() < 1e-9);
        s.advance(4.2, 0.1);
        assert!((s.output_deg() - 4.5).abs() < 1e-9);
    }
}
