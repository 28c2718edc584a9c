//! The world's truth at any time: the observer's attitude, the ball's and the occluder's positions
//! (north, east, down from the observer's pivot, metres). Smooth and deterministic: every random
//! part is a sum of sinusoids whose frequencies and phases are drawn once from the seed.

use super::rng::SimRng;
use super::scenario::{Manoeuvre, Scenario};
use nalgebra::Vector3;
use std::f64::consts::TAU;

/// Sinusoids per random signal.
const COMPONENTS: usize = 3;

/// A smooth zero-mean random signal with a given standard deviation.
#[derive(Debug, Clone)]
struct Smooth {
    parts: [(f64, f64, f64); COMPONENTS],
}

impl Smooth {
    /// Frequencies between 0.3 and 1 times `hz`; the amplitude makes the spread `sigma`.
    fn new(rng: &mut SimRng, sigma: f64, hz: f64) -> Smooth {
        let amp = sigma * (2.0 / COMPONENTS as f64).sqrt();
        let parts = std::array::from_fn(|_| {
            let f = hz * (0.3 + 0.7 * rng.uniform());
            (amp, f, TAU * rng.uniform())
        });
        Smooth { parts }
    }

    fn at(&self, t: f64) -> f64 {
        self.parts
            .iter()
            .map(|(a, f, p)| a * (TAU * f * t + p).sin())
            .sum()
    }
}

/// The observer's attitude and the paths of the ball and the occluder.
#[derive(Debug, Clone)]
pub struct Motion {
    scenario: Scenario,
    wobble: [Smooth; 3],
    gust: [Smooth; 3],
}

/// Where everything is at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// The observer's roll, pitch, yaw, degrees.
    pub rpy_deg: [f64; 3],
    /// The ball's centre, m (north, east, down from the pivot).
    pub ball: Vector3<f64>,
    /// The occluder's centre, when it is out.
    pub occluder: Option<Vector3<f64>>,
}

impl Motion {
    /// The motion of a scenario, from its seed.
    pub fn new(s: &Scenario) -> Motion {
        let mut rng = SimRng::new(s.seed, 1);
        let o = &s.observer;
        let wobble = std::array::from_fn(|k| Smooth::new(&mut rng, o.wobble_deg[k], o.wobble_hz));
        let g = &s.target;
        let gust = std::array::from_fn(|_| Smooth::new(&mut rng, g.gust_m, g.gust_hz));
        Motion {
            scenario: s.clone(),
            wobble,
            gust,
        }
    }

    /// Everything at time `t`, s.
    pub fn at(&self, t: f64) -> Pose {
        let o = &self.scenario.observer;
        let rpy_deg = std::array::from_fn(|k| self.wobble[k].at(t) + o.drift_deg_s[k] * t);
        let (bearing, elevation, range) = self.ball_direction(t);
        let gust = Vector3::new(self.gust[0].at(t), self.gust[1].at(t), self.gust[2].at(t));
        let ball = ned_from_direction(bearing, elevation, range) + gust;
        Pose {
            rpy_deg,
            ball,
            occluder: self.occluder_at(t, bearing, elevation),
        }
    }

    /// The ball's bearing and elevation, degrees, and range, m, before the gusts.
    fn ball_direction(&self, t: f64) -> (f64, f64, f64) {
        let g = &self.scenario.target;
        let swing = g.swing_deg * (TAU * t / g.swing_period_s.max(1e-3)).sin();
        let bob = g.bob_deg * (TAU * t / g.bob_period_s.max(1e-3)).sin();
        let (mut b, mut e, mut r) = (g.bearing_deg + swing, g.elevation_deg + bob, g.range_m);
        for m in &g.manoeuvre {
            let w = manoeuvre_weight(m, t);
            b += w * m.bearing_deg;
            e += w * m.elevation_deg;
            r += w * m.range_m;
        }
        (b, e, r.max(1.0))
    }

    fn occluder_at(&self, t: f64, bearing: f64, elevation: f64) -> Option<Vector3<f64>> {
        let oc = self.scenario.occluder.as_ref()?;
        if t < oc.start_s || t > oc.end_s {
            return None;
        }
        let f = (t - oc.start_s) / (oc.end_s - oc.start_s).max(1e-6);
        let b = bearing + oc.from_deg + f * (oc.to_deg - oc.from_deg);
        Some(ned_from_direction(b, elevation, oc.range_m))
    }
}

/// How much of a manoeuvre's offsets apply at `t` (0-1, smoothly ramped in and out).
fn manoeuvre_weight(m: &Manoeuvre, t: f64) -> f64 {
    let ramp = m.ramp_s.max(1e-3);
    let up = ((t - m.start_s) / ramp).clamp(0.0, 1.0);
    let down = ((t - m.start_s - ramp - m.hold_s) / ramp).clamp(0.0, 1.0);
    let smooth = |x: f64| x * x * (3.0 - 2.0 * x);
    smooth(up) - smooth(down)
}

/// A point at `range` m in the direction (bearing right of north, elevation up), degrees.
pub fn ned_from_direction(bearing_deg: f64, elevation_deg: f64, range: f64) -> Vector3<f64> {
    let (b, e) = (bearing_deg.to_radians(), elevation_deg.to_radians());
    Vector3::new(e.cos() * b.cos(), e.cos() * b.sin(), -e.sin()) * range
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_swing_reaches_its_rate_and_a_manoeuvre_returns() {
        let mut s = Scenario::default();
        s.target.swing_deg = 15.0;
        s.target.swing_period_s = TAU * 15.0 / 30.0;
        s.target.manoeuvre.push(Manoeuvre {
            start_s: 10.0,
            ramp_s: 1.0,
            hold_s: 1.0,
            bearing_deg: 40.0,
            ..Manoeuvre::default()
        });
        let m = Motion::new(&s);
        let dir = |t: f64| {
            let b = m.at(t).ball;
            b.y.atan2(b.x).to_degrees()
        };
        let rate = (dir(0.001) - dir(-0.001)) / 0.002;
        assert!((rate - 30.0).abs() < 0.5, "{rate}");
        let swing = |t: f64| 15.0 * (TAU * t / s.target.swing_period_s).sin();
        assert!((dir(11.5) - swing(11.5) - 40.0).abs() < 1e-6);
        assert!((dir(13.5) - swing(13.5)).abs() < 1e-6);
    }
}
