//! GLOBAL_POSITION_INT as a position source: latitude, longitude and altitude put in a local
//! north-east-down frame, for an autopilot that sends no LOCAL_POSITION_NED (ArduPilot of MAVLink 1
//! days, a plane without an EKF origin streamed).
//!
//! The frame's origin is, best first: GPS_GLOBAL_ORIGIN (the EKF's origin, the one
//! LOCAL_POSITION_NED would be relative to), HOME_POSITION, else the first fix heard. A better
//! origin arriving later replaces a worse one (the positions after it move by the difference;
//! [`GlobalFrame::set_origin`] says so, and the device reports it once). The conversion is exact on
//! the WGS-84 ellipsoid (through earth-centred coordinates), the altitudes (above mean sea level)
//! taken as heights: over the few kilometres of a flight the geoid's slope is far below a centimetre.

use super::position::PositionSample;
use ::mavlink::dialects::common::GLOBAL_POSITION_INT_DATA;
use serde::Serialize;

/// WGS-84 semi-major axis, m.
const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Where the position samples come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionFrom {
    /// GLOBAL_POSITION_INT about the first fix heard.
    FirstFix,
    /// GLOBAL_POSITION_INT about HOME_POSITION.
    HomePosition,
    /// GLOBAL_POSITION_INT about GPS_GLOBAL_ORIGIN.
    GpsGlobalOrigin,
    /// LOCAL_POSITION_NED, the autopilot's own.
    LocalPositionNed,
}

impl PositionFrom {
    /// Its name in the logs and in `status --json`.
    pub fn name(self) -> &'static str {
        match self {
            PositionFrom::FirstFix => "first_fix",
            PositionFrom::HomePosition => "home_position",
            PositionFrom::GpsGlobalOrigin => "gps_global_origin",
            PositionFrom::LocalPositionNed => "local_position_ned",
        }
    }
}

/// A point on the earth: latitude and longitude (degrees × 10⁷) and altitude (mm), as MAVLink
/// sends them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct GeoPoint {
    /// Latitude, degrees × 10⁷.
    pub lat_e7: i32,
    /// Longitude, degrees × 10⁷.
    pub lon_e7: i32,
    /// Altitude above mean sea level, mm.
    pub alt_mm: i32,
}

impl GeoPoint {
    /// A point as MAVLink sends it.
    pub fn new(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Self {
        GeoPoint {
            lat_e7,
            lon_e7,
            alt_mm,
        }
    }

    /// No fix: MAVLink's (0, 0) (a point in the Gulf of Guinea no flight of ours reaches).
    pub fn is_fix(&self) -> bool {
        self.lat_e7 != 0 || self.lon_e7 != 0
    }

    fn ecef(&self) -> [f64; 3] {
        let (lat, lon) = (
            (f64::from(self.lat_e7) * 1e-7).to_radians(),
            (f64::from(self.lon_e7) * 1e-7).to_radians(),
        );
        let h = f64::from(self.alt_mm) * 1e-3;
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let n = WGS84_A / (1.0 - e2 * lat.sin().powi(2)).sqrt();
        [
            (n + h) * lat.cos() * lon.cos(),
            (n + h) * lat.cos() * lon.sin(),
            (n * (1.0 - e2) + h) * lat.sin(),
        ]
    }

    /// `self` in the north-east-down frame at `origin`, m.
    pub fn ned_from(&self, origin: &GeoPoint) -> [f64; 3] {
        let (p, o) = (self.ecef(), origin.ecef());
        let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        let lat = (f64::from(origin.lat_e7) * 1e-7).to_radians();
        let lon = (f64::from(origin.lon_e7) * 1e-7).to_radians();
        let (sl, cl) = lat.sin_cos();
        let (so, co) = lon.sin_cos();
        [
            -sl * co * d[0] - sl * so * d[1] + cl * d[2],
            -so * d[0] + co * d[1],
            -cl * co * d[0] - cl * so * d[1] - sl * d[2],
        ]
    }
}

/// The local frame GLOBAL_POSITION_INT samples are put in.
#[derive(Debug, Clone, Default)]
pub struct GlobalFrame {
    origin: Option<(GeoPoint, PositionFrom)>,
}

impl GlobalFrame {
    /// No origin yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The origin and where it came from.
    pub fn origin(&self) -> Option<(GeoPoint, PositionFrom)> {
        self.origin
    }

    /// Offers an origin (HOME_POSITION, GPS_GLOBAL_ORIGIN); true when it replaced the one in use
    /// (none, or a worse kind, or the same kind moved).
    pub fn set_origin(&mut self, at: GeoPoint, from: PositionFrom) -> bool {
        if !at.is_fix() {
            return false;
        }
        let better = match self.origin {
            None => true,
            Some((o, f)) => from > f || (from == f && o != at),
        };
        if better {
            self.origin = Some((at, from));
        }
        better
    }

    /// The message as a position sample in the local frame (boot 0; the device sets it), taking it
    /// as the origin when there is none; `None` without a fix.
    pub fn sample(
        &mut self,
        g: &GLOBAL_POSITION_INT_DATA,
        t_local_us: u64,
    ) -> Option<PositionSample> {
        let at = GeoPoint::new(g.lat, g.lon, g.alt);
        if !at.is_fix() {
            return None;
        }
        if self.origin.is_none() {
            self.origin = Some((at, PositionFrom::FirstFix));
        }
        let (origin, _) = self.origin?;
        Some(PositionSample {
            t_local_us,
            time_boot_ms: g.time_boot_ms,
            pixhawk_us: i64::from(g.time_boot_ms) * 1000,
            boot: 0,
            ned_m: at.ned_from(&origin),
            velocity_m_s: [g.vx, g.vy, g.vz].map(|v| f64::from(v) / 100.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(lat_deg: f64, lon_deg: f64, alt_m: f64) -> GeoPoint {
        GeoPoint {
            lat_e7: (lat_deg * 1e7).round() as i32,
            lon_e7: (lon_deg * 1e7).round() as i32,
            alt_mm: (alt_m * 1e3).round() as i32,
        }
    }

    #[test]
    fn a_thousandth_of_a_degree_at_the_equator_is_the_textbook_distance() {
        let o = point(0.0, 0.0, 0.0);
        // A degree of latitude at the equator is a(1 - e²) · π/180 = 110 574.3 m (the meridian's
        // radius of curvature there); of longitude, a · π/180 = 111 319.5 m.
        let n = point(0.001, 0.0, 0.0).ned_from(&o);
        assert!((n[0] - 110.5743).abs() < 0.001, "{n:?}");
        assert!(n[1].abs() < 1e-6);
        let e = point(0.0, 0.001, 0.0).ned_from(&o);
        assert!((e[1] - 111.3195).abs() < 0.001, "{e:?}");
        // The earth curves away below the tangent plane: d = s² / 2R, about 1 mm here.
        assert!(
            (e[2] - 111.3195f64.powi(2) / (2.0 * WGS84_A)).abs() < 1e-4,
            "{e:?}"
        );
        let up = point(0.0, 0.0, 25.0).ned_from(&o);
        assert!((up[2] + 25.0).abs() < 1e-6, "{up:?}");
    }

    #[test]
    fn the_origin_is_the_best_offered_and_the_first_fix_without_one() {
        let mut f = GlobalFrame::new();
        let g = GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 5000,
            lat: 515_000_000,
            lon: -1_200_000,
            alt: 80_000,
            vx: 250,
            ..Default::default()
        };
        let s = f.sample(&g, 7).unwrap();
        assert_eq!(s.ned_m, [0.0, 0.0, 0.0]);
        assert_eq!(s.velocity_m_s, [2.5, 0.0, 0.0]);
        assert_eq!(f.origin().unwrap().1, PositionFrom::FirstFix);
        let home = point(51.4999, -0.12, 70.0);
        assert!(f.set_origin(home, PositionFrom::HomePosition));
        let s = f.sample(&g, 8).unwrap();
        assert!((s.ned_m[0] - 11.13).abs() < 0.05 && (s.ned_m[2] + 10.0).abs() < 0.01);
        let origin = point(51.5, -0.12, 80.0);
        assert!(
            !f.set_origin(home, PositionFrom::HomePosition),
            "the same again"
        );
        assert!(f.set_origin(origin, PositionFrom::GpsGlobalOrigin));
        assert!(
            !f.set_origin(home, PositionFrom::HomePosition),
            "not a worse one"
        );
        let none = GLOBAL_POSITION_INT_DATA::default();
        assert_eq!(f.sample(&none, 9), None, "no fix");
    }
}
