//! The ball's direction in the vehicle's frame, tracked per axis by a small Kalman filter on angle,
//! rate and acceleration (a constant-acceleration model driven by white jerk), stepped by the time
//! that really passed between the frames' exposures.
//!
//! Steady motion (a ramp, or a constant acceleration) is followed with no steady lag, because the
//! model contains it; a dropped frame only lengthens the prediction step (the rate is not divided by
//! the wrong interval); a measurement far from the prediction re-seeds the axis (a new ball, or the
//! same one after a break).

/// Settings of one axis's filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSettings {
    /// Standard deviation of one direction measurement, degrees.
    pub meas_noise_deg: f64,
    /// Spectral density of the ball's jerk, as the standard deviation it gives over one second,
    /// degrees/s³ (the filter's one tuning knob: larger follows faster and passes more noise).
    pub jerk_deg_s3: f64,
    /// The spread assumed for the rate of a newly seen ball, degrees/s.
    pub initial_rate_deg_s: f64,
    /// The spread assumed for its acceleration, degrees/s².
    pub initial_accel_deg_s2: f64,
    /// A measurement this many standard deviations (and at least `reseed_min_deg`) off the
    /// prediction re-seeds the axis.
    pub reseed_sigmas: f64,
    /// See `reseed_sigmas`, degrees.
    pub reseed_min_deg: f64,
}

/// Angle, rate and acceleration of one axis, degrees, degrees/s, degrees/s².
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisState {
    /// Angle, degrees.
    pub pos_deg: f64,
    /// Rate, degrees/s.
    pub rate_deg_s: f64,
    /// Acceleration, degrees/s².
    pub accel_deg_s2: f64,
}

impl AxisState {
    /// The state `dt` seconds on, with no new information.
    pub fn ahead(&self, dt: f64) -> AxisState {
        AxisState {
            pos_deg: self.pos_deg + self.rate_deg_s * dt + 0.5 * self.accel_deg_s2 * dt * dt,
            rate_deg_s: self.rate_deg_s + self.accel_deg_s2 * dt,
            accel_deg_s2: self.accel_deg_s2,
        }
    }

    fn as_array(&self) -> [f64; 3] {
        [self.pos_deg, self.rate_deg_s, self.accel_deg_s2]
    }

    fn from_array(x: [f64; 3]) -> AxisState {
        AxisState {
            pos_deg: x[0],
            rate_deg_s: x[1],
            accel_deg_s2: x[2],
        }
    }
}

type Mat3 = [[f64; 3]; 3];

/// One axis's filter: the state and its covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisFilter {
    state: AxisState,
    cov: Mat3,
}

impl AxisFilter {
    /// A filter seeded by a first measurement: the angle known to the measurement noise, the rate and
    /// acceleration to their initial spreads.
    pub fn seeded(z_deg: f64, s: &EstimatorSettings) -> AxisFilter {
        let mut cov = [[0.0; 3]; 3];
        cov[0][0] = s.meas_noise_deg.powi(2);
        cov[1][1] = s.initial_rate_deg_s.powi(2);
        cov[2][2] = s.initial_accel_deg_s2.powi(2);
        AxisFilter {
            state: AxisState {
                pos_deg: z_deg,
                ..AxisState::default()
            },
            cov,
        }
    }

    /// The current estimate.
    pub fn state(&self) -> AxisState {
        self.state
    }

    /// Moves the estimate `dt` seconds on (grows the covariance by the jerk over that time).
    pub fn predict(&mut self, dt: f64, s: &EstimatorSettings) {
        if dt <= 0.0 {
            return;
        }
        self.state = self.state.ahead(dt);
        let f = [[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]];
        let fp = mul(&f, &self.cov);
        let mut p = mul_t(&fp, &f);
        let q = s.jerk_deg_s3.powi(2);
        let (d2, d3) = (dt * dt, dt * dt * dt);
        let qm = [
            [d3 * d2 / 20.0, d2 * d2 / 8.0, d3 / 6.0],
            [d2 * d2 / 8.0, d3 / 3.0, d2 / 2.0],
            [d3 / 6.0, d2 / 2.0, dt],
        ];
        for (i, row) in p.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v += q * qm[i][j];
            }
        }
        self.cov = p;
    }

    /// Takes a measurement of the angle; re-seeds when it is far off the prediction. Returns
    /// whether it re-seeded.
    pub fn correct(&mut self, z_deg: f64, s: &EstimatorSettings) -> bool {
        let r = s.meas_noise_deg.powi(2);
        let innov = z_deg - self.state.pos_deg;
        let var = self.cov[0][0] + r;
        let gate = (s.reseed_sigmas * var.sqrt()).max(s.reseed_min_deg);
        let plausible = innov.abs() <= gate && var > 0.0;
        if !plausible {
            *self = AxisFilter::seeded(z_deg, s);
            return true;
        }
        let k = [
            self.cov[0][0] / var,
            self.cov[1][0] / var,
            self.cov[2][0] / var,
        ];
        let mut x = self.state.as_array();
        for i in 0..3 {
            x[i] += k[i] * innov;
        }
        let row0 = self.cov[0];
        for (i, row) in self.cov.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v -= k[i] * row0[j];
            }
        }
        self.state = AxisState::from_array(x);
        if !x
            .iter()
            .chain(self.cov.iter().flatten())
            .all(|v| v.is_finite())
        {
            *self = AxisFilter::seeded(z_deg, s);
            return true;
        }
        false
    }
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// `a * bᵀ`.
fn mul_t(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[j][k]).sum();
        }
    }
    c
}

/// The ball's direction (pan, tilt) in the vehicle's frame, with the time of its last measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionEstimator {
    settings: EstimatorSettings,
    axes: Option<[AxisFilter; 2]>,
    /// The exposure time of the last measurement taken, s.
    t_s: f64,
}

impl DirectionEstimator {
    /// An estimator that has seen nothing.
    pub fn new(settings: EstimatorSettings) -> DirectionEstimator {
        DirectionEstimator {
            settings,
            axes: None,
            t_s: 0.0,
        }
    }

    /// Whether there is an estimate.
    pub fn is_tracking(&self) -> bool {
        self.axes.is_some()
    }

    /// Forgets the ball.
    pub fn reset(&mut self) {
        self.axes = None;
    }

    /// Takes the direction measured in a frame exposed at `t_s` (pan, tilt degrees); a time not after
    /// the last measurement's adds no motion. Non-finite input is ignored. Returns whether an axis
    /// was re-seeded.
    pub fn measure(&mut self, t_s: f64, dir_deg: [f64; 2]) -> bool {
        if !(t_s.is_finite() && dir_deg.iter().all(|v| v.is_finite())) {
            return false;
        }
        let s = self.settings;
        let dt = (t_s - self.t_s).max(0.0);
        self.t_s = self.t_s.max(t_s);
        match &mut self.axes {
            None => {
                self.axes = Some(dir_deg.map(|z| AxisFilter::seeded(z, &s)));
                true
            }
            Some(axes) => {
                let mut reseeded = false;
                for (a, z) in axes.iter_mut().zip(dir_deg) {
                    a.predict(dt, &s);
                    reseeded |= a.correct(z, &s);
                }
                reseeded
            }
        }
    }

    /// The estimate at time `t_s` (extrapolated from the last measurement), per axis.
    pub fn at(&self, t_s: f64) -> Option<[AxisState; 2]> {
        let dt = t_s - self.t_s;
        let dt = if dt.is_finite() { dt } else { 0.0 };
        self.axes
            .as_ref()
            .map(|a| a.each_ref().map(|f| f.state().ahead(dt)))
    }

    /// The exposure time of the last measurement, s.
    pub fn last_s(&self) -> f64 {
        self.t_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> EstimatorSettings {
        EstimatorSettings {
            meas_noise_deg: 0.03,
            jerk_deg_s3: 300.0,
            initial_rate_deg_s: 60.0,
            initial_accel_deg_s2: 200.0,
            reseed_sigmas: 6.0,
            reseed_min_deg: 3.0,
        }
    }

    #[test]
    fn a_ramp_is_followed_with_zero_steady_lag_in_angle_and_rate() {
        let mut e = DirectionEstimator::new(settings());
        let ramp = |t: f64| [5.0 + 30.0 * t, -2.0 - 12.0 * t];
        for k in 0..90 {
            let t = k as f64 / 30.0;
            e.measure(t, ramp(t));
        }
        let t = 89.0 / 30.0;
        let s = e.at(t).unwrap();
        assert!((s[0].pos_deg - ramp(t)[0]).abs() < 1e-6, "{s:?}");
        assert!((s[0].rate_deg_s - 30.0).abs() < 1e-4, "{s:?}");
        assert!((s[1].rate_deg_s + 12.0).abs() < 1e-4, "{s:?}");
        // Predicted 0.1 s ahead it is where the ramp will be.
        let ahead = e.at(t + 0.1).unwrap();
        assert!(
            (ahead[0].pos_deg - ramp(t + 0.1)[0]).abs() < 1e-4,
            "{ahead:?}"
        );
    }

    #[test]
    fn a_constant_acceleration_is_followed_without_lag() {
        let mut e = DirectionEstimator::new(settings());
        let path = |t: f64| 0.5 * 40.0 * t * t;
        for k in 0..90 {
            let t = k as f64 / 30.0;
            e.measure(t, [path(t), 0.0]);
        }
        let t = 89.0 / 30.0;
        let s = e.at(t).unwrap()[0];
        assert!((s.pos_deg - path(t)).abs() < 1e-4, "{s:?}");
        assert!((s.accel_deg_s2 - 40.0).abs() < 1e-2, "{s:?}");
    }

    #[test]
    fn a_dropped_frame_does_not_skew_the_rate() {
        let ramp = |t: f64| 30.0 * t;
        let run = |drop: Option<usize>| {
            let mut e = DirectionEstimator::new(settings());
            for k in 0..60 {
                if Some(k) == drop {
                    continue;
                }
                let t = k as f64 / 30.0;
                e.measure(t, [ramp(t), 0.0]);
            }
            e.at(59.0 / 30.0).unwrap()[0]
        };
        // The frame just before the last one is lost: the last step spans two periods.
        let s = run(Some(58));
        assert!((s.rate_deg_s - 30.0).abs() < 1e-4, "{s:?}");
        assert!((s.pos_deg - ramp(59.0 / 30.0)).abs() < 1e-6, "{s:?}");
        assert_eq!(
            run(Some(58)).rate_deg_s.round(),
            run(None).rate_deg_s.round()
        );
    }

    #[test]
    fn noise_is_smoothed_and_a_jump_reseeds() {
        let mut e = DirectionEstimator::new(EstimatorSettings {
            jerk_deg_s3: 50.0,
            ..settings()
        });
        let mut rng = 7u64;
        let (mut est_sq, mut meas_sq, mut n_sq) = (0.0, 0.0, 0.0);
        for k in 0..300 {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1);
            let n = ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1;
            e.measure(k as f64 / 30.0, [10.0 + n, 0.0]);
            if k > 30 {
                est_sq += (e.at(k as f64 / 30.0).unwrap()[0].pos_deg - 10.0).powi(2);
                meas_sq += n * n;
                n_sq += 1.0;
            }
        }
        let (est, meas) = ((est_sq / n_sq).sqrt(), (meas_sq / n_sq).sqrt());
        assert!(
            est < 0.9 * meas,
            "estimate {est} deg rms, measurements {meas}"
        );
        assert!(e.measure(10.0, [25.0, 0.0]), "a 15 degree jump re-seeds");
        assert_eq!(e.at(10.0).unwrap()[0].pos_deg, 25.0);
        assert_eq!(e.at(10.0).unwrap()[0].rate_deg_s, 0.0);
    }

    #[test]
    fn non_finite_measurements_change_nothing() {
        let mut e = DirectionEstimator::new(settings());
        e.measure(0.0, [1.0, 2.0]);
        let before = e.clone();
        e.measure(f64::NAN, [1.0, 2.0]);
        e.measure(0.1, [f64::INFINITY, 2.0]);
        e.measure(0.1, [1.0, f64::NAN]);
        assert_eq!(e, before);
        assert!(e.at(f64::NAN).unwrap()[0].pos_deg.is_finite());
    }
}
