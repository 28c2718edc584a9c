//! ATTITUDE samples on the Pixhawk's boot clock, and the attitude at a given Pixhawk time.
//!
//! Interpolation is linear in each Euler angle between the two samples around the time, the yaw
//! taken the short way round ±π. At ArduPilot's 10-50 Hz and a vehicle's rates this is far inside
//! the attitude's own error; a time outside the samples, or between two samples further apart than
//! the allowed gap, or across a reboot, has no attitude.

use super::timeline::{Around, NoSample, Timed, Timeline};
use ::mavlink::dialects::common::ATTITUDE_DATA;
use serde::Serialize;
use std::f64::consts::PI;

/// One ATTITUDE message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttitudeSample {
    /// When it arrived, local monotonic µs.
    pub t_local_us: u64,
    /// The Pixhawk's time of the attitude, ms since its boot.
    pub time_boot_ms: u32,
    /// The same, µs: what the samples are ordered and interpolated by (a log's attitude may carry
    /// µs, a message ms).
    pub pixhawk_us: i64,
    /// Which boot of the autopilot it belongs to (the device's reboot count when it arrived).
    pub boot: u32,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Yaw, rad.
    pub yaw_rad: f64,
    /// Roll rate, rad/s.
    pub roll_rate_rad_s: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate_rad_s: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

impl AttitudeSample {
    /// From the message and its arrival time (boot 0; the device sets it).
    pub fn new(a: &ATTITUDE_DATA, t_local_us: u64) -> Self {
        AttitudeSample {
            t_local_us,
            time_boot_ms: a.time_boot_ms,
            pixhawk_us: i64::from(a.time_boot_ms) * 1000,
            boot: 0,
            roll_rad: f64::from(a.roll),
            pitch_rad: f64::from(a.pitch),
            yaw_rad: f64::from(a.yaw),
            roll_rate_rad_s: f64::from(a.rollspeed),
            pitch_rate_rad_s: f64::from(a.pitchspeed),
            yaw_rate_rad_s: f64::from(a.yawspeed),
        }
    }
}

impl Timed for AttitudeSample {
    fn pixhawk_us(&self) -> i64 {
        self.pixhawk_us
    }
    fn boot(&self) -> u32 {
        self.boot
    }
}

/// An attitude at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Attitude {
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Yaw, rad, in (-π, π].
    pub yaw_rad: f64,
}

impl Attitude {
    /// The attitude a fraction `f` (0..1) of the way from `a` to `b`: linear in each Euler angle,
    /// the yaw the short way round ±π. The one interpolation of the product: `run` uses it between
    /// the link's ATTITUDE messages and `locate` between a log's rows, so the two place the ball
    /// alike.
    pub fn between(a: &Attitude, b: &Attitude, f: f64) -> Attitude {
        Attitude {
            roll_rad: a.roll_rad + f * (b.roll_rad - a.roll_rad),
            pitch_rad: a.pitch_rad + f * (b.pitch_rad - a.pitch_rad),
            yaw_rad: wrap(a.yaw_rad + f * wrap(b.yaw_rad - a.yaw_rad)),
        }
    }
}

/// Why there is no attitude at a time.
pub type NoAttitude = NoSample;

/// The recent samples of one boot, in Pixhawk time order.
#[derive(Debug, Clone)]
pub struct AttitudeHistory(Timeline<AttitudeSample>);

impl AttitudeHistory {
    /// Keeps up to `capacity` samples; refuses to interpolate across gaps over `max_gap_ms`.
    pub fn new(capacity: usize, max_gap_ms: u32) -> Self {
        AttitudeHistory(Timeline::new(capacity, max_gap_ms))
    }

    /// Samples refused as out of order (time going back within a boot).
    pub fn out_of_order(&self) -> u64 {
        self.0.out_of_order()
    }

    /// Adds a sample; one of a new boot clears the older boot's samples.
    pub fn push(&mut self, s: AttitudeSample) {
        self.0.push(s);
    }

    /// The attitude at `pixhawk_us` (µs since the autopilot's boot).
    ///
    /// # Errors
    /// [`NoAttitude`] when the samples do not cover the time.
    pub fn at(&self, pixhawk_us: i64) -> Result<Attitude, NoAttitude> {
        match self.0.around(pixhawk_us, 0)? {
            Around::After { .. } => Err(NoSample::OutOfRange),
            around => Ok(interpolated(around).0),
        }
    }

    /// As [`AttitudeHistory::at`], and a time after the newest sample by at most `ahead_ms` (an
    /// ATTITUDE still on its way when a frame is logged) is carried forward from that sample with its
    /// body rates, turned into Euler-angle rates; the flag says which. Within a few tens of ms and a
    /// vehicle's rates the error is second order in the rates.
    ///
    /// # Errors
    /// [`NoAttitude`] when neither covers the time.
    pub fn at_or_ahead(
        &self,
        pixhawk_us: i64,
        ahead_ms: u32,
    ) -> Result<(Attitude, bool), NoAttitude> {
        Ok(interpolated(self.0.around(pixhawk_us, ahead_ms)?))
    }
}

/// The attitude where a time falls, and whether it was carried past the newest sample.
fn interpolated(around: Around<AttitudeSample>) -> (Attitude, bool) {
    match around {
        Around::At(a) => (angles(&a), false),
        Around::Between { a, b, f } => (Attitude::between(&angles(&a), &angles(&b), f), false),
        Around::After { last, dt_us } => (carried(&last, dt_us as f64 / 1e6), true),
    }
}

/// `s` carried forward by `dt` s: the body rates p, q, r as Euler-angle rates (ZYX).
fn carried(s: &AttitudeSample, dt: f64) -> Attitude {
    let (p, q, r) = (s.roll_rate_rad_s, s.pitch_rate_rad_s, s.yaw_rate_rad_s);
    let (sr, cr) = s.roll_rad.sin_cos();
    let cp = s.pitch_rad.cos().max(1e-6);
    let roll_dot = p + (q * sr + r * cr) * s.pitch_rad.sin() / cp;
    let pitch_dot = q * cr - r * sr;
    let yaw_dot = (q * sr + r * cr) / cp;
    Attitude {
        roll_rad: s.roll_rad + roll_dot * dt,
        pitch_rad: s.pitch_rad + pitch_dot * dt,
        yaw_rad: wrap(s.yaw_rad + yaw_dot * dt),
    }
}

fn angles(s: &AttitudeSample) -> Attitude {
    Attitude {
        roll_rad: s.roll_rad,
        pitch_rad: s.pitch_rad,
        yaw_rad: wrap(s.yaw_rad),
    }
}

/// An angle in (-π, π].
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(ms: u32, roll: f64, yaw: f64, boot: u32) -> AttitudeSample {
        AttitudeSample {
            t_local_us: 0,
            time_boot_ms: ms,
            pixhawk_us: i64::from(ms) * 1000,
            boot,
            roll_rad: roll,
            pitch_rad: -roll,
            yaw_rad: yaw,
            roll_rate_rad_s: 0.0,
            pitch_rate_rad_s: 0.0,
            yaw_rate_rad_s: 0.0,
        }
    }

    #[test]
    fn between_two_samples_the_angles_are_interpolated() {
        let mut h = AttitudeHistory::new(16, 100);
        h.push(sample(1000, 0.0, 1.0, 0));
        h.push(sample(1020, 0.2, 1.4, 0));
        let a = h.at(1_005_000).unwrap();
        assert!((a.roll_rad - 0.05).abs() < 1e-12);
        assert!((a.pitch_rad + 0.05).abs() < 1e-12);
        assert!((a.yaw_rad - 1.1).abs() < 1e-12);
        assert_eq!(h.at(1_020_000).unwrap().roll_rad, 0.2);
    }

    #[test]
    fn yaw_goes_the_short_way_across_pi() {
        let mut h = AttitudeHistory::new(16, 100);
        h.push(sample(0, 0.0, PI - 0.1, 0));
        h.push(sample(20, 0.0, -PI + 0.1, 0));
        let y = h.at(10_000).unwrap().yaw_rad;
        assert!((y.abs() - PI).abs() < 1e-9, "{y}");
        let y = h.at(5_000).unwrap().yaw_rad;
        assert!((y - (PI - 0.05)).abs() < 1e-9, "{y}");
    }

    #[test]
    fn outside_the_samples_or_across_a_gap_there_is_no_attitude() {
        let mut h = AttitudeHistory::new(16, 100);
        assert_eq!(h.at(0), Err(NoAttitude::OutOfRange));
        h.push(sample(1000, 0.0, 0.0, 0));
        h.push(sample(1500, 0.1, 0.0, 0));
        assert_eq!(h.at(999_000), Err(NoAttitude::OutOfRange));
        assert_eq!(h.at(1_600_000), Err(NoAttitude::OutOfRange));
        assert_eq!(h.at(1_200_000), Err(NoAttitude::Gap { gap_ms: 500 }));
    }

    #[test]
    fn a_new_boot_clears_the_old_one_and_time_going_back_is_refused() {
        let mut h = AttitudeHistory::new(16, 100);
        h.push(sample(5000, 0.3, 0.0, 0));
        h.push(sample(5020, 0.3, 0.0, 0));
        h.push(sample(5010, 0.9, 0.0, 0));
        assert_eq!(h.out_of_order(), 1);
        h.push(sample(100, 0.0, 0.0, 1));
        h.push(sample(120, 0.2, 0.0, 1));
        assert_eq!(h.at(5_010_000), Err(NoAttitude::OutOfRange));
        assert!((h.at(110_000).unwrap().roll_rad - 0.1).abs() < 1e-12);
    }

    #[test]
    fn just_past_the_newest_sample_the_attitude_is_carried_forward_by_its_rates() {
        let mut h = AttitudeHistory::new(16, 100);
        let (roll, pitch, yaw_dot) = (0.2f64, -0.1f64, 0.5f64);
        // A pure yaw-rate turn at fixed roll and pitch, as body rates.
        let mut s = sample(1000, roll, 1.0, 0);
        s.pitch_rad = pitch;
        s.roll_rate_rad_s = -yaw_dot * pitch.sin();
        s.pitch_rate_rad_s = yaw_dot * roll.sin() * pitch.cos();
        s.yaw_rate_rad_s = yaw_dot * roll.cos() * pitch.cos();
        h.push(s);
        let (a, ahead) = h.at_or_ahead(1_040_000, 50).unwrap();
        assert!(ahead);
        assert!((a.yaw_rad - (1.0 + 0.04 * yaw_dot)).abs() < 1e-12, "{a:?}");
        assert!((a.roll_rad - roll).abs() < 1e-12 && (a.pitch_rad - pitch).abs() < 1e-12);
        assert_eq!(h.at_or_ahead(1_060_000, 50), Err(NoAttitude::OutOfRange));
        assert_eq!(h.at_or_ahead(999_000, 50), Err(NoAttitude::OutOfRange));
        let (_, ahead) = h.at_or_ahead(1_000_000, 50).unwrap();
        assert!(!ahead, "at a sample: no carrying");
    }

    #[test]
    fn the_history_keeps_only_its_capacity() {
        let mut h = AttitudeHistory::new(3, 100);
        for i in 0..10 {
            h.push(sample(i * 10, i as f64, 0.0, 0));
        }
        assert_eq!(h.at(50_000), Err(NoAttitude::OutOfRange));
        assert!((h.at(85_000).unwrap().roll_rad - 8.5).abs() < 1e-12);
    }
}
