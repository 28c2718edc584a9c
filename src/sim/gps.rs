//! The target aircraft's GPS as the observer receives it, for the formation's cue: the world's
//! truth sampled at the receiver's rate, with its noise and bias, arriving late, and the observer's
//! attitude as its autopilot knows it.

use super::motion::Motion;
use super::rng::SimRng;
use super::scenario::{GpsSpec, Scenario};
use crate::flight::cue::CueFeed;
use gimbal::mavlink::target::TargetSample;

/// The feed of a scenario's `[target.gps]`.
pub struct SimGps {
    motion: Motion,
    spec: GpsSpec,
    seed: u64,
}

impl SimGps {
    /// The feed of `s`, when it has `[target.gps]` with a rate.
    pub fn of(s: &Scenario) -> Option<SimGps> {
        let spec = s.target.gps.clone()?;
        (spec.rate_hz.is_finite() && spec.rate_hz > 0.0).then(|| SimGps {
            motion: Motion::new(s),
            spec,
            seed: s.seed,
        })
    }

    /// Fix `k` (taken at `k / rate_hz` s): the truth then with its errors.
    fn fix(&self, k: u64) -> [f64; 3] {
        let t = k as f64 / self.spec.rate_hz;
        let ball = self.motion.at(t).ball;
        let mut rng = SimRng::new(self.seed ^ k, 7);
        std::array::from_fn(|i| ball[i] + self.spec.bias_m[i] + self.spec.noise_m * rng.normal())
    }
}

impl CueFeed for SimGps {
    /// The newest fix that has arrived, stamped with the time it was taken (the receiver sends no
    /// velocity).
    fn latest(&mut self, now_us: u64) -> Option<(TargetSample, Option<[f64; 3]>)> {
        let now = now_us as f64 / 1e6;
        let arrived = now - self.spec.latency_s.max(0.0);
        if arrived < 0.0 {
            return None;
        }
        let k = (arrived * self.spec.rate_hz).floor() as u64;
        let taken_us = (k as f64 / self.spec.rate_hz * 1e6).round() as u64;
        let sample = TargetSample {
            t_us: taken_us,
            rel_ned_m: self.fix(k),
            rel_vel_m_s: [0.0; 3],
        };
        Some((sample, Some(self.motion.at(now).rpy_deg)))
    }
}

impl GpsSpec {
    /// One standard deviation of one aircraft's position as `[cue] gps_sigma_m` takes it (the
    /// relative position's is √2 times that): this receiver's noise and bias together stand for
    /// the relative position's error.
    pub fn gps_sigma_m(&self) -> f64 {
        let relative =
            (self.noise_m.powi(2) + self.bias_m.iter().map(|b| b * b).sum::<f64>()).sqrt();
        relative / std::f64::consts::SQRT_2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixes_arrive_late_at_their_rate_near_the_truth() {
        let mut s = Scenario::default();
        assert!(SimGps::of(&s).is_none(), "no [target.gps], no feed");
        s.target.gps = Some(GpsSpec::default());
        let mut g = SimGps::of(&s).unwrap();
        assert!(
            g.latest(100_000).is_none(),
            "nothing has arrived before the latency"
        );
        let (a, rpy) = g.latest(1_000_000).unwrap();
        assert!(rpy.is_some());
        // At 5 Hz with 0.2 s of latency, the fix of 0.8 s: 200 ms old.
        assert_eq!(a.t_us, 800_000);
        let truth = Motion::new(&s).at(0.8).ball;
        let off: f64 = (0..3)
            .map(|i| (a.rel_ned_m[i] - truth[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(off < 6.0 * 1.5, "{off} m off");
        let (b, _) = g.latest(1_100_000).unwrap();
        assert_eq!(b, a, "the same fix, older");
    }
}
