//! The other aircraft of the formation, from its own GLOBAL_POSITION_INT (forwarded by a telemetry
//! mesh or the ground station, with its own system id): where it is relative to this vehicle, for
//! the tracker's cue. Both positions come from the same kind of message, so the difference is taken
//! between two GPS fixes, each carried by its velocity to the newer one's arrival.

use super::global::GeoPoint;
use ::mavlink::dialects::common::GLOBAL_POSITION_INT_DATA;
use serde::Serialize;

/// This vehicle's fix older than this when the target's arrives: no relative position (the two
/// would be too far apart in time for the velocity to bridge), µs.
pub const OWN_FIX_MAX_AGE_US: u64 = 2_000_000;

/// The target relative to this vehicle, as of one of its messages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TargetSample {
    /// When the target's message arrived, on the device's clock, µs.
    pub t_us: u64,
    /// The target's GPS antenna relative to this vehicle's, north, east, down, m.
    pub rel_ned_m: [f64; 3],
    /// The target's velocity relative to this vehicle's, north, east, down, m/s.
    pub rel_vel_m_s: [f64; 3],
}

impl TargetSample {
    /// The relative position carried to `now_us` (device clock) by the relative velocity.
    pub fn at(&self, now_us: u64) -> [f64; 3] {
        let dt = (now_us as f64 - self.t_us as f64) / 1e6;
        std::array::from_fn(|i| self.rel_ned_m[i] + self.rel_vel_m_s[i] * dt)
    }
}

/// A GPS fix of one aircraft with its velocity and arrival time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fix {
    at: GeoPoint,
    vel_m_s: [f64; 3],
    t_us: u64,
}

impl Fix {
    fn of(g: &GLOBAL_POSITION_INT_DATA, t_us: u64) -> Option<Fix> {
        let at = GeoPoint::new(g.lat, g.lon, g.alt);
        at.is_fix().then(|| Fix {
            at,
            vel_m_s: [g.vx, g.vy, g.vz].map(|v| f64::from(v) / 100.0),
            t_us,
        })
    }
}

/// The two aircraft's newest fixes and the relative position they give.
#[derive(Debug, Clone, Default)]
pub struct Formation {
    own: Option<Fix>,
}

impl Formation {
    /// No fix of this vehicle yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// This vehicle's GLOBAL_POSITION_INT, arrived at `t_us`.
    pub fn own(&mut self, g: &GLOBAL_POSITION_INT_DATA, t_us: u64) {
        if let Some(f) = Fix::of(g, t_us) {
            self.own = Some(f);
        }
    }

    /// The target's GLOBAL_POSITION_INT, arrived at `t_us`, relative to this vehicle's newest fix
    /// carried to then; `None` without a fix of either, or with this vehicle's too old.
    pub fn target(&self, g: &GLOBAL_POSITION_INT_DATA, t_us: u64) -> Option<TargetSample> {
        let (own, target) = (self.own?, Fix::of(g, t_us)?);
        let age_us = t_us.checked_sub(own.t_us)?;
        if age_us > OWN_FIX_MAX_AGE_US {
            return None;
        }
        let dt = age_us as f64 / 1e6;
        let apart = target.at.ned_from(&own.at);
        Some(TargetSample {
            t_us,
            rel_ned_m: std::array::from_fn(|i| apart[i] - own.vel_m_s[i] * dt),
            rel_vel_m_s: std::array::from_fn(|i| target.vel_m_s[i] - own.vel_m_s[i]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn global(
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
        vel_cm_s: [i16; 3],
    ) -> GLOBAL_POSITION_INT_DATA {
        GLOBAL_POSITION_INT_DATA {
            lat: (lat_deg * 1e7).round() as i32,
            lon: (lon_deg * 1e7).round() as i32,
            alt: (alt_m * 1000.0).round() as i32,
            vx: vel_cm_s[0],
            vy: vel_cm_s[1],
            vz: vel_cm_s[2],
            ..Default::default()
        }
    }

    #[test]
    fn the_target_is_placed_north_and_above_and_carried_by_both_velocities() {
        let mut f = Formation::new();
        let target = global(47.0002, 8.0, 510.0, [0, 200, 0]);
        assert_eq!(f.target(&target, 1_000_000), None, "no fix of our own yet");
        // This vehicle: 0.0002 degrees south of the target, 10 m lower, flying north at 1 m/s;
        // its fix arrived half a second before the target's.
        f.own(&global(47.0, 8.0, 500.0, [100, 0, 0]), 500_000);
        let s = f.target(&target, 1_000_000).unwrap();
        // 0.0002 degrees of latitude at 47 degrees: 22.24 m; less the half metre we flew since.
        assert!((s.rel_ned_m[0] - 21.74).abs() < 0.05, "{s:?}");
        assert!(
            s.rel_ned_m[1].abs() < 0.01 && (s.rel_ned_m[2] + 10.0).abs() < 0.01,
            "{s:?}"
        );
        assert_eq!(s.rel_vel_m_s, [-1.0, 2.0, 0.0]);
        let later = s.at(2_000_000);
        assert!(
            (later[0] - 20.74).abs() < 0.05 && (later[1] - 2.0).abs() < 1e-9,
            "{later:?}"
        );
        // Our fix too old, or a target without a fix: nothing.
        assert_eq!(f.target(&target, 500_000 + OWN_FIX_MAX_AGE_US + 1), None);
        assert_eq!(f.target(&global(0.0, 0.0, 0.0, [0; 3]), 1_000_000), None);
    }
}
