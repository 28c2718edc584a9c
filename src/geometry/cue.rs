//! The formation's cue: where the ball must be before a pixel is looked at. The ball-carrying
//! aircraft's position relative to the observer (from its GPS over MAVLink, or the formation's
//! geometry), through the observer's attitude, the gimbal's angles and the lens, gives the ball's
//! expected pixel, its radius and how far off both may be.

use super::{camera_from_inertial, project, Intrinsics, Mounting};
use nalgebra::Vector3;

/// Where the cue came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CueSource {
    /// The target aircraft's own position, received over MAVLink.
    Mavlink,
    /// The formation's geometry from the configuration (bearing, elevation, range).
    Formation,
}

impl CueSource {
    /// Its name in the logs.
    pub fn name(self) -> &'static str {
        match self {
            CueSource::Mavlink => "mavlink",
            CueSource::Formation => "formation",
        }
    }
}

/// The ball's position relative to the observer, as a source last knew it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueFix {
    /// The ball relative to the observer's gimbal pivot, north, east, down, metres.
    pub rel_ned_m: [f64; 3],
    /// One standard deviation of that position along each axis, metres (both positions' errors).
    pub sigma_m: f64,
    /// Its age at the frame it is used for, ms.
    pub age_ms: u64,
    /// Where it came from.
    pub source: CueSource,
}

/// The formation's geometry as the configuration states it: where the ball flies relative to the
/// observer's heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Formation {
    /// Bearing from the observer's heading, degrees, positive to the right.
    pub bearing_deg: f64,
    /// Elevation above the horizon, degrees, positive up.
    pub elevation_deg: f64,
    /// Range, metres.
    pub range_m: f64,
    /// One standard deviation of the direction, degrees.
    pub sigma_deg: f64,
}

impl Formation {
    /// The fix it stands for when the observer heads `yaw_deg` (0 without an attitude: the
    /// direction is then relative to the body's level axes). Always fresh.
    pub fn fix(&self, yaw_deg: f64) -> CueFix {
        let (az, el) = (
            (yaw_deg + self.bearing_deg).to_radians(),
            self.elevation_deg.to_radians(),
        );
        let r = self.range_m;
        CueFix {
            rel_ned_m: [
                r * el.cos() * az.cos(),
                r * el.cos() * az.sin(),
                -r * el.sin(),
            ],
            sigma_m: r * self.sigma_deg.to_radians().tan(),
            age_ms: 0,
            source: CueSource::Formation,
        }
    }
}

/// What else the cue's image position is uncertain by, degrees (one standard deviation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSigma {
    /// The observer's attitude estimate.
    pub attitude_deg: f64,
    /// The gimbal's angles (servo backlash and calibration).
    pub gimbal_deg: f64,
}

/// The cue in the frame: the ball's expected pixel and radius, and one standard deviation of the
/// pixel, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueView {
    /// Expected centre, px.
    pub x: f64,
    /// Expected centre, px.
    pub y: f64,
    /// Expected radius, px, when the ball's diameter is known.
    pub r: Option<f64>,
    /// One standard deviation of the centre, px (the same along both axes).
    pub sigma_px: f64,
    /// The cue's range, metres.
    pub range_m: f64,
}

impl CueView {
    /// How many standard deviations `(x, y)` lies from the expected centre.
    pub fn sigmas_off(&self, x: f64, y: f64) -> f64 {
        (x - self.x).hypot(y - self.y) / self.sigma_px
    }
}

/// Where the camera at gimbal angles `pan_deg`, `tilt_deg` on an observer of attitude
/// `attitude_rpy_deg` (`[0, 0, 0]` when unknown: level, heading north) should see the ball of
/// `fix`, with lens `intr`. `None` when it is behind the camera, or any input is not finite.
pub fn view(
    fix: &CueFix,
    attitude_rpy_deg: [f64; 3],
    (pan_deg, tilt_deg): (f64, f64),
    mounting: &Mounting,
    intr: &Intrinsics,
    ball_diameter_m: Option<f64>,
    pose: PoseSigma,
) -> Option<CueView> {
    let rel = Vector3::from(fix.rel_ned_m);
    let cam = camera_from_inertial(rel, pan_deg, tilt_deg, mounting, attitude_rpy_deg, [0.0; 3]);
    let (x, y) = project(cam, intr)?;
    let range = cam.norm();
    let angle = [
        fix.sigma_m.max(0.0) / range,
        pose.attitude_deg.to_radians(),
        pose.gimbal_deg.to_radians(),
    ];
    let sigma_rad = angle.iter().map(|a| a * a).sum::<f64>().sqrt();
    let sigma_px = intr.fx.max(intr.fy) * sigma_rad.max(1e-4);
    let r = ball_diameter_m.map(|d| intr.fx * d / 2.0 / cam.z);
    let all = [x, y, sigma_px, range, r.unwrap_or(0.0)];
    all.iter().all(|v| v.is_finite()).then_some(CueView {
        x,
        y,
        r,
        sigma_px,
        range_m: range,
    })
}

/// The gimbal angles `(pan, tilt)`, degrees, that point the camera at `fix` on an observer of
/// attitude `attitude_rpy_deg`. `None` when an input is not finite. The servos' limits are the
/// servos' to keep.
pub fn pointing(
    fix: &CueFix,
    attitude_rpy_deg: [f64; 3],
    mounting: &Mounting,
) -> Option<(f64, f64)> {
    let mount = camera_from_inertial(
        Vector3::from(fix.rel_ned_m),
        0.0,
        0.0,
        mounting,
        attitude_rpy_deg,
        [0.0; 3],
    );
    let (pan, tilt) = super::gimbal_angles(&mount);
    (pan.is_finite() && tilt.is_finite() && mount.norm() > 0.0).then_some((pan, tilt))
}

#[cfg(test)]
mod tests {
    use super::*;

    const POSE: PoseSigma = PoseSigma {
        attitude_deg: 0.0,
        gimbal_deg: 0.0,
    };

    fn ahead(bearing_deg: f64, elevation_deg: f64) -> CueFix {
        Formation {
            bearing_deg,
            elevation_deg,
            range_m: 15.0,
            sigma_deg: 2.0,
        }
        .fix(0.0)
    }

    #[test]
    fn a_ball_dead_ahead_is_at_the_principal_point_with_its_size() {
        let intr = Intrinsics::c920(640, 480);
        let m = Mounting::default();
        let v = view(
            &ahead(0.0, 0.0),
            [0.0; 3],
            (0.0, 0.0),
            &m,
            &intr,
            Some(0.24),
            POSE,
        )
        .unwrap();
        assert!(
            (v.x - intr.cx).abs() < 1e-9 && (v.y - intr.cy).abs() < 1e-9,
            "{v:?}"
        );
        let r = v.r.unwrap();
        assert!((r - intr.fx * 0.12 / 15.0).abs() < 1e-9, "radius {r}");
        // 2 degrees of direction error at about 509 px of focal length.
        let want = intr.fx.max(intr.fy) * 2f64.to_radians().tan();
        assert!((v.sigma_px - want).abs() < 0.5, "{} vs {want}", v.sigma_px);
    }

    #[test]
    fn right_and_up_in_the_world_are_right_and_up_in_the_frame_and_the_gimbal_follows() {
        let intr = Intrinsics::c920(640, 480);
        let m = Mounting::default();
        let fix = ahead(10.0, 5.0);
        let v = view(&fix, [0.0; 3], (0.0, 0.0), &m, &intr, None, POSE).unwrap();
        assert!(v.x > intr.cx && v.y < intr.cy, "{v:?}");
        assert_eq!(v.r, None);
        let (pan, tilt) = pointing(&fix, [0.0; 3], &m).unwrap();
        assert!(
            (pan - 10.0).abs() < 1e-6 && (tilt + 5.0).abs() < 0.5,
            "{pan} {tilt}"
        );
        // Pointed there, the camera sees it in the middle.
        let v = view(&fix, [0.0; 3], (pan, tilt), &m, &intr, None, POSE).unwrap();
        assert!(
            (v.x - intr.cx).abs() < 1e-6 && (v.y - intr.cy).abs() < 1e-6,
            "{v:?}"
        );
        // The observer turned 10 degrees right: the ball, fixed in the world, is straight ahead.
        let world = ahead(10.0, 0.0);
        let v = view(&world, [0.0, 0.0, 10.0], (0.0, 0.0), &m, &intr, None, POSE).unwrap();
        assert!((v.x - intr.cx).abs() < 1e-6, "{v:?}");
    }

    #[test]
    fn behind_the_camera_or_not_finite_is_no_view() {
        let intr = Intrinsics::c920(640, 480);
        let m = Mounting::default();
        assert!(view(
            &ahead(180.0, 0.0),
            [0.0; 3],
            (0.0, 0.0),
            &m,
            &intr,
            None,
            POSE
        )
        .is_none());
        let mut nan = ahead(0.0, 0.0);
        nan.rel_ned_m[0] = f64::NAN;
        assert!(view(&nan, [0.0; 3], (0.0, 0.0), &m, &intr, None, POSE).is_none());
        assert!(pointing(&nan, [0.0; 3], &m).is_none());
        let at = ahead(0.0, 0.0);
        assert!(view(&at, [f64::NAN, 0.0, 0.0], (0.0, 0.0), &m, &intr, None, POSE).is_none());
        assert!(pointing(&at, [0.0, f64::INFINITY, 0.0], &m).is_none());
    }

    #[test]
    fn the_attitude_and_the_gimbal_widen_the_ellipse() {
        let intr = Intrinsics::c920(640, 480);
        let m = Mounting::default();
        let fix = ahead(0.0, 0.0);
        let tight = view(&fix, [0.0; 3], (0.0, 0.0), &m, &intr, None, POSE).unwrap();
        let pose = PoseSigma {
            attitude_deg: 3.0,
            gimbal_deg: 1.0,
        };
        let wide = view(&fix, [0.0; 3], (0.0, 0.0), &m, &intr, None, pose).unwrap();
        assert!(wide.sigma_px > 1.5 * tight.sigma_px, "{tight:?} {wide:?}");
        assert!((wide.sigmas_off(wide.x + wide.sigma_px * 4.0, wide.y) - 4.0).abs() < 1e-9);
    }
}
