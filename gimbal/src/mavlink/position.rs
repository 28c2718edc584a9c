//! LOCAL_POSITION_NED samples on the Pixhawk clock, and the vehicle's position at a given Pixhawk
//! time: linear between two samples, or carried forward from the newest by its velocity.

use super::timeline::{Around, NoSample, Timed, Timeline};
use ::mavlink::dialects::common::LOCAL_POSITION_NED_DATA;
use serde::Serialize;

/// One LOCAL_POSITION_NED message: the vehicle in the autopilot's local frame (north, east, down
/// from its EKF origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PositionSample {
    /// When it arrived, local monotonic µs.
    pub t_local_us: u64,
    /// The Pixhawk's time of the position, ms since its boot.
    pub time_boot_ms: u32,
    /// The same, µs (what the samples are ordered and interpolated by).
    pub pixhawk_us: i64,
    /// Which boot of the autopilot it belongs to (the device's reboot count when it arrived).
    pub boot: u32,
    /// North, east, down, m.
    pub ned_m: [f64; 3],
    /// Its velocity, north, east, down, m/s.
    pub velocity_m_s: [f64; 3],
}

impl PositionSample {
    /// From the message and its arrival time (boot 0; the device sets it).
    pub fn new(p: &LOCAL_POSITION_NED_DATA, t_local_us: u64) -> Self {
        PositionSample {
            t_local_us,
            time_boot_ms: p.time_boot_ms,
            pixhawk_us: i64::from(p.time_boot_ms) * 1000,
            boot: 0,
            ned_m: [p.x, p.y, p.z].map(f64::from),
            velocity_m_s: [p.vx, p.vy, p.vz].map(f64::from),
        }
    }
}

impl Timed for PositionSample {
    fn pixhawk_us(&self) -> i64 {
        self.pixhawk_us
    }
    fn boot(&self) -> u32 {
        self.boot
    }
}

/// The recent positions of one boot.
#[derive(Debug, Clone)]
pub struct PositionHistory(Timeline<PositionSample>);

impl PositionHistory {
    /// Keeps up to `capacity` samples; refuses to interpolate across gaps over `max_gap_ms`.
    pub fn new(capacity: usize, max_gap_ms: u32) -> Self {
        PositionHistory(Timeline::new(capacity, max_gap_ms))
    }

    /// Adds a sample; one of a new boot clears the older boot's samples.
    pub fn push(&mut self, s: PositionSample) {
        self.0.push(s);
    }

    /// Samples refused as out of order.
    pub fn out_of_order(&self) -> u64 {
        self.0.out_of_order()
    }

    /// The vehicle's position (north, east, down, m) at `pixhawk_us`, and whether it was carried
    /// forward (at most `ahead_ms` past the newest sample, by its velocity).
    ///
    /// # Errors
    /// [`NoSample`] when the samples do not cover the time.
    pub fn at_or_ahead(
        &self,
        pixhawk_us: i64,
        ahead_ms: u32,
    ) -> Result<([f64; 3], bool), NoSample> {
        Ok(match self.0.around(pixhawk_us, ahead_ms)? {
            Around::At(s) => (s.ned_m, false),
            Around::Between { a, b, f } => {
                let p = std::array::from_fn(|i| a.ned_m[i] + f * (b.ned_m[i] - a.ned_m[i]));
                (p, false)
            }
            Around::After { last, dt_us } => {
                let dt = dt_us as f64 / 1e6;
                let p = std::array::from_fn(|i| last.ned_m[i] + last.velocity_m_s[i] * dt);
                (p, true)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(ms: u32, ned: [f64; 3], vel: [f64; 3]) -> PositionSample {
        PositionSample {
            t_local_us: 0,
            time_boot_ms: ms,
            pixhawk_us: i64::from(ms) * 1000,
            boot: 0,
            ned_m: ned,
            velocity_m_s: vel,
        }
    }

    #[test]
    fn the_position_is_interpolated_between_samples_and_carried_by_the_velocity_after() {
        let mut h = PositionHistory::new(16, 200);
        h.push(sample(1000, [10.0, -4.0, -20.0], [5.0, 0.0, 0.0]));
        h.push(sample(1100, [10.5, -3.0, -21.0], [5.0, 10.0, -2.0]));
        let (p, ahead) = h.at_or_ahead(1_040_000, 50).unwrap();
        assert!(!ahead);
        for (got, want) in p.iter().zip([10.2, -3.6, -20.4]) {
            assert!((got - want).abs() < 1e-12, "{p:?}");
        }
        let (p, ahead) = h.at_or_ahead(1_120_000, 50).unwrap();
        assert!(ahead);
        for (got, want) in p.iter().zip([10.6, -2.8, -21.04]) {
            assert!((got - want).abs() < 1e-12, "{p:?}");
        }
        assert_eq!(h.at_or_ahead(1_200_000, 50), Err(NoSample::OutOfRange));
        assert_eq!(h.at_or_ahead(900_000, 50), Err(NoSample::OutOfRange));
    }

    #[test]
    fn from_the_message() {
        let m = LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1234,
            x: 1.5,
            y: -2.0,
            z: -30.25,
            vx: 0.5,
            vy: 0.0,
            vz: -1.0,
        };
        let s = PositionSample::new(&m, 77);
        assert_eq!(s.ned_m, [1.5, -2.0, -30.25]);
        assert_eq!(s.velocity_m_s, [0.5, 0.0, -1.0]);
        assert_eq!((s.time_boot_ms, s.t_local_us, s.boot), (1234, 77, 0));
    }
}
