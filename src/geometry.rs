//! Frames and the ball's 3-D position from the gimbal angles and the laser range (after the 2015
//! design's frames: camera z forward, x right, y down; body x forward, y right, z down).
//!
//! The *mount* frame is the camera's frame with the gimbal at pan = tilt = 0. Pan turns about the
//! mount's y axis (positive to the right), tilt about the panned x axis (positive down).

pub mod cue;

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics, in pixels of the frame they apply to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length in x, px.
    pub fx: f64,
    /// Focal length in y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl Intrinsics {
    /// The Logitech C920's (fx 1528, fy 1524, cx 967, cy 572 at 1920x1080), scaled to `width` x `height`.
    pub fn c920(width: usize, height: usize) -> Self {
        let (sx, sy) = (width as f64 / 1920.0, height as f64 / 1080.0);
        Intrinsics {
            fx: 1528.0 * sx,
            fy: 1524.0 * sy,
            cx: 967.0 * sx,
            cy: 572.0 * sy,
        }
    }

    /// The direction of a pixel as (pan, tilt) angles from the optical axis, degrees (pan positive
    /// right, tilt positive down).
    pub fn angles_from_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let u = (x - self.cx) / self.fx;
        let v = (y - self.cy) / self.fy;
        (
            u.atan().to_degrees(),
            (v / (1.0 + u * u).sqrt()).atan().to_degrees(),
        )
    }

    /// The pixel of a direction given as (pan, tilt) degrees; the inverse of [`Self::angles_from_pixel`].
    pub fn pixel_from_angles(&self, pan_deg: f64, tilt_deg: f64) -> (f64, f64) {
        let u = pan_deg.to_radians().tan();
        let v = tilt_deg.to_radians().tan() * (1.0 + u * u).sqrt();
        (self.cx + u * self.fx, self.cy + v * self.fy)
    }
}

/// Where the laser sits on the gimbal and where the gimbal sits on the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mounting {
    /// The laser's reference point relative to the gimbal's pivot, in the gimbal frame (x right, y down,
    /// z forward), metres.
    pub laser_offset_m: [f64; 3],
    /// Added to every range (the meter measures from its back edge; users report about -20 mm), mm.
    pub range_offset_mm: f64,
    /// The gimbal pivot's position in the body frame, metres.
    pub pivot_in_body_m: [f64; 3],
    /// Extra rotation of the mount relative to a forward-looking camera: roll, pitch, yaw in degrees
    /// (about body x, y, z).
    pub mount_rpy_deg: [f64; 3],
}

impl Default for Mounting {
    fn default() -> Self {
        Mounting {
            laser_offset_m: [0.0; 3],
            range_offset_mm: 0.0,
            pivot_in_body_m: [0.0; 3],
            mount_rpy_deg: [0.0; 3],
        }
    }
}

/// The rotation from the gimbal frame at (pan, tilt) to the mount frame.
pub fn mount_from_gimbal(pan_deg: f64, tilt_deg: f64) -> Rotation3<f64> {
    let pan = Rotation3::from_axis_angle(&Vector3::y_axis(), pan_deg.to_radians());
    let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), -tilt_deg.to_radians());
    pan * tilt
}

/// The gimbal angles `(pan, tilt)`, degrees, that put the camera's axis along `v`, a direction in
/// the mount frame (the inverse of [`mount_from_gimbal`] applied to the axis).
pub fn gimbal_angles(v: &Vector3<f64>) -> (f64, f64) {
    (
        v.x.atan2(v.z).to_degrees(),
        v.y.atan2(v.x.hypot(v.z)).to_degrees(),
    )
}

/// The fixed rotation from camera axes (x right, y down, z forward) to body axes (x forward, y right,
/// z down), followed by the mount's extra roll, pitch and yaw.
pub fn body_from_mount(m: &Mounting) -> Rotation3<f64> {
    let axes = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    ));
    let [r, p, y] = m.mount_rpy_deg.map(f64::to_radians);
    Rotation3::from_euler_angles(r, p, y) * axes
}

/// The ball's position in the mount frame, metres, from the gimbal angles and the laser range.
pub fn ball_in_mount(pan_deg: f64, tilt_deg: f64, range_mm: f64, m: &Mounting) -> Vector3<f64> {
    let r = (range_mm + m.range_offset_mm) / 1000.0;
    mount_from_gimbal(pan_deg, tilt_deg) * (Vector3::from(m.laser_offset_m) + Vector3::z() * r)
}

/// The ball's position in the body frame, metres.
pub fn ball_in_body(pan_deg: f64, tilt_deg: f64, range_mm: f64, m: &Mounting) -> Vector3<f64> {
    body_from_mount(m) * ball_in_mount(pan_deg, tilt_deg, range_mm, m)
        + Vector3::from(m.pivot_in_body_m)
}

/// The unit viewing direction of pixel `(x, y)` in the camera frame (x right, y down, z forward).
pub fn camera_ray(x: f64, y: f64, intr: &Intrinsics) -> Vector3<f64> {
    Vector3::new((x - intr.cx) / intr.fx, (y - intr.cy) / intr.fy, 1.0).normalize()
}

/// The rotation from body axes to the local level frame (north, east, down) for a vehicle attitude:
/// yaw about down, then pitch, then roll (the aerospace Z-Y-X convention of the Pixhawk's ATT log).
pub fn ned_from_body(roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(
        roll_deg.to_radians(),
        pitch_deg.to_radians(),
        yaw_deg.to_radians(),
    )
}

/// A position with its uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Mean, metres.
    pub mean: Vector3<f64>,
    /// Covariance, m².
    pub cov: Matrix3<f64>,
}

impl Estimate {
    /// The six sigma points `mean ± sqrt(3) L e_i` (L the Cholesky factor of the covariance): with
    /// equal weights they carry the mean and covariance exactly through any affine map, and to second
    /// order through a smooth one.
    pub fn sigma_points(&self) -> [Vector3<f64>; 6] {
        let l = nalgebra::Cholesky::new(self.cov)
            .map(|c| c.l())
            .unwrap_or_else(|| {
                // Semi-definite (a zero variance): use the symmetric square root instead.
                let e = self.cov.symmetric_eigen();
                e.eigenvectors * Matrix3::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()))
            });
        let k = 3f64.sqrt();
        let c = |i: usize| l.column(i).into_owned() * k;
        [
            self.mean + c(0),
            self.mean - c(0),
            self.mean + c(1),
            self.mean - c(1),
            self.mean + c(2),
            self.mean - c(2),
        ]
    }

    /// The mean and covariance of six equally weighted points.
    pub fn from_points(points: &[Vector3<f64>; 6]) -> Self {
        let mean = points.iter().sum::<Vector3<f64>>() / 6.0;
        let cov = points
            .iter()
            .map(|p| (p - mean) * (p - mean).transpose())
            .sum::<Matrix3<f64>>()
            / 6.0;
        Estimate { mean, cov }
    }

    /// This estimate carried through `f` by its sigma points.
    pub fn map(&self, f: impl Fn(Vector3<f64>) -> Vector3<f64>) -> Self {
        Self::from_points(&self.sigma_points().map(f))
    }

    /// The standard deviation along each axis, metres.
    pub fn sigma(&self) -> Vector3<f64> {
        self.cov.diagonal().map(|v| v.max(0.0).sqrt())
    }
}

/// How sure a located ball is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocateSettings {
    /// Centre error of a detection, px (one sigma).
    pub sigma_px: f64,
    /// Range uncertainty with a fresh on-target laser reading, m.
    pub sigma_laser_m: f64,
    /// Range assumed without one (the formation's nominal spacing), m.
    pub baseline_m: f64,
    /// Its uncertainty, as a fraction of it.
    pub baseline_sigma_frac: f64,
}

impl Default for LocateSettings {
    fn default() -> Self {
        LocateSettings {
            sigma_px: 1.5,
            sigma_laser_m: 0.05,
            baseline_m: 10.0,
            baseline_sigma_frac: 0.3,
        }
    }
}

/// The ball in the camera frame: along the pixel's ray at `range_m` (laser) or the baseline, with a
/// covariance tight across the ray (the pixel error at that range) and long along it (the range
/// error: small with the laser, large without).
pub fn ball_in_camera(
    x: f64,
    y: f64,
    intr: &Intrinsics,
    laser_range_m: Option<f64>,
    s: &LocateSettings,
) -> Estimate {
    let ray = camera_ray(x, y, intr);
    let (range, sigma_range) = match laser_range_m {
        Some(r) => (r, s.sigma_laser_m),
        None => (s.baseline_m, s.baseline_m * s.baseline_sigma_frac),
    };
    let across = range * s.sigma_px / intr.fx.min(intr.fy);
    // A frame whose z axis is the ray.
    let to_ray =
        Rotation3::rotation_between(&Vector3::z(), &ray).unwrap_or_else(Rotation3::identity);
    let local = Matrix3::from_diagonal(&Vector3::new(
        across * across,
        across * across,
        sigma_range * sigma_range,
    ));
    Estimate {
        mean: ray * range,
        cov: to_ray.matrix() * local * to_ray.matrix().transpose(),
    }
}

/// The ball through every frame of the chain, each with its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Located {
    /// Camera frame (x right, y down, z forward), relative to the camera.
    pub camera: Estimate,
    /// Body frame (x forward, y right, z down), relative to the body origin.
    pub body: Estimate,
    /// Vehicle-carried level frame (north, east, down), relative to the body origin.
    pub vehicle: Estimate,
    /// Inertial (north, east, down), relative to the vehicle position's origin.
    pub inertial: Estimate,
}

/// Locates the ball: camera → mount (gimbal angles; the camera rides on the gimbal) → body (the fixed
/// mount rotation and the pivot's position) → vehicle (attitude) → inertial (vehicle position).
pub fn locate(
    camera: Estimate,
    pan_deg: f64,
    tilt_deg: f64,
    m: &Mounting,
    attitude_rpy_deg: [f64; 3],
    vehicle_ned_m: [f64; 3],
) -> Located {
    let mount = mount_from_gimbal(pan_deg, tilt_deg);
    let body_r = body_from_mount(m);
    let pivot = Vector3::from(m.pivot_in_body_m);
    let body = camera.map(|p| body_r * (mount * p) + pivot);
    let att = ned_from_body(
        attitude_rpy_deg[0],
        attitude_rpy_deg[1],
        attitude_rpy_deg[2],
    );
    let vehicle = body.map(|p| att * p);
    let pos = Vector3::from(vehicle_ned_m);
    let inertial = vehicle.map(|p| p + pos);
    Located {
        camera,
        body,
        vehicle,
        inertial,
    }
}

/// Projects a point given in the camera frame to a pixel (the inverse of [`camera_ray`] at a range).
pub fn project(p: Vector3<f64>, intr: &Intrinsics) -> Option<(f64, f64)> {
    (p.z > 0.0).then(|| (intr.cx + intr.fx * p.x / p.z, intr.cy + intr.fy * p.y / p.z))
}

/// The inverse of [`locate`]'s rigid chain: an inertial point in the camera frame.
pub fn camera_from_inertial(
    p: Vector3<f64>,
    pan_deg: f64,
    tilt_deg: f64,
    m: &Mounting,
    attitude_rpy_deg: [f64; 3],
    vehicle_ned_m: [f64; 3],
) -> Vector3<f64> {
    let att = ned_from_body(
        attitude_rpy_deg[0],
        attitude_rpy_deg[1],
        attitude_rpy_deg[2],
    );
    let body = att.inverse() * (p - Vector3::from(vehicle_ned_m));
    let mount = body_from_mount(m).inverse() * (body - Vector3::from(m.pivot_in_body_m));
    mount_from_gimbal(pan_deg, tilt_deg).inverse() * mount
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vector3<f64>, b: [f64; 3]) {
        assert!((a - Vector3::from(b)).norm() < 1e-9, "{a:?} vs {b:?}");
    }

    #[test]
    fn hand_computed_cases() {
        let m = Mounting::default();
        // Straight ahead, 5 m.
        close(ball_in_mount(0.0, 0.0, 5000.0, &m), [0.0, 0.0, 5.0]);
        close(ball_in_body(0.0, 0.0, 5000.0, &m), [5.0, 0.0, 0.0]);
        // Pure pan: 90 degrees right is +x in the mount, +y (right) in the body.
        close(ball_in_mount(90.0, 0.0, 2000.0, &m), [2.0, 0.0, 0.0]);
        close(ball_in_body(90.0, 0.0, 2000.0, &m), [0.0, 2.0, 0.0]);
        // Pan 30: (sin 30, 0, cos 30) * 4 m.
        close(
            ball_in_mount(30.0, 0.0, 4000.0, &m),
            [2.0, 0.0, 4.0 * 30f64.to_radians().cos()],
        );
        // Pure tilt: 90 degrees down is +y in the mount, +z (down) in the body.
        close(ball_in_mount(0.0, 90.0, 3000.0, &m), [0.0, 3.0, 0.0]);
        close(ball_in_body(0.0, 90.0, 3000.0, &m), [0.0, 0.0, 3.0]);
        // Tilt 30 up: (0, -sin 30, cos 30) * 2 m.
        close(
            ball_in_mount(0.0, -30.0, 2000.0, &m),
            [0.0, -1.0, 2.0 * 30f64.to_radians().cos()],
        );
    }

    #[test]
    fn mounting_offsets() {
        // Laser 5 cm right of and 2 cm below the pivot, range offset -20 mm; pivot 10 cm ahead of and
        // 15 cm below the body origin.
        let m = Mounting {
            laser_offset_m: [0.05, 0.02, 0.0],
            range_offset_mm: -20.0,
            pivot_in_body_m: [0.10, 0.0, 0.15],
            ..Default::default()
        };
        close(ball_in_mount(0.0, 0.0, 1020.0, &m), [0.05, 0.02, 1.0]);
        close(ball_in_body(0.0, 0.0, 1020.0, &m), [1.10, 0.05, 0.17]);
        // Panned 90 right, the laser's right offset now points backwards (-z in the mount).
        close(ball_in_mount(90.0, 0.0, 1020.0, &m), [1.0, 0.02, -0.05]);
        // A camera mounted pitched 90 degrees down looks along body +z.
        let down = Mounting {
            mount_rpy_deg: [0.0, -90.0, 0.0],
            ..Default::default()
        };
        close(ball_in_body(0.0, 0.0, 1000.0, &down), [0.0, 0.0, 1.0]);
    }

    fn c920() -> Intrinsics {
        Intrinsics::c920(1920, 1080)
    }

    #[test]
    fn a_pixel_at_the_principal_point_looks_straight_ahead_and_off_centre_by_atan() {
        let i = c920();
        close(camera_ray(i.cx, i.cy, &i), [0.0, 0.0, 1.0]);
        // fx pixels right of centre is 45 degrees right.
        let r = camera_ray(i.cx + i.fx, i.cy, &i);
        close(r, [0.5f64.sqrt(), 0.0, 0.5f64.sqrt()]);
    }

    #[test]
    fn attitude_hand_computed() {
        // Yaw 90 (facing east): body forward is east.
        close(
            ned_from_body(0.0, 0.0, 90.0) * Vector3::x(),
            [0.0, 1.0, 0.0],
        );
        // Pitch 90 up: body forward is up (-down).
        close(
            ned_from_body(0.0, 90.0, 0.0) * Vector3::x(),
            [0.0, 0.0, -1.0],
        );
        // Roll 90 right: body right is down.
        close(
            ned_from_body(90.0, 0.0, 0.0) * Vector3::y(),
            [0.0, 0.0, 1.0],
        );
    }

    #[test]
    fn sigma_points_carry_mean_and_covariance_exactly_through_rigid_maps() {
        let e = ball_in_camera(1200.0, 400.0, &c920(), None, &LocateSettings::default());
        let back = Estimate::from_points(&e.sigma_points());
        assert!((back.mean - e.mean).norm() < 1e-9);
        assert!((back.cov - e.cov).norm() < 1e-9);
        let r = ned_from_body(10.0, -20.0, 135.0);
        let t = Vector3::new(3.0, -4.0, -50.0);
        let m = e.map(|p| r * p + t);
        assert!((m.mean - (r * e.mean + t)).norm() < 1e-9);
        assert!((m.cov - r.matrix() * e.cov * r.matrix().transpose()).norm() < 1e-9);
    }

    #[test]
    fn without_the_laser_the_uncertainty_is_long_along_the_ray_and_tight_across() {
        let s = LocateSettings::default();
        let i = c920();
        let no_laser = ball_in_camera(i.cx, i.cy, &i, None, &s);
        let sig = no_laser.sigma();
        assert!(
            (sig.z - 3.0).abs() < 1e-9,
            "30 % of a 10 m baseline along z: {sig:?}"
        );
        assert!(sig.x < 0.02 && sig.y < 0.02, "{sig:?}");
        let laser = ball_in_camera(i.cx, i.cy, &i, Some(8.0), &s);
        assert!((laser.mean.z - 8.0).abs() < 1e-9);
        assert!((laser.sigma().z - 0.05).abs() < 1e-9);
        // Off axis, the long axis follows the ray.
        let off = ball_in_camera(i.cx + i.fx, i.cy, &i, None, &s);
        let e = off.cov.symmetric_eigen();
        let k = e.eigenvalues.imax();
        let axis = e.eigenvectors.column(k).into_owned();
        assert!(axis.dot(&camera_ray(i.cx + i.fx, i.cy, &i)).abs() > 0.9999);
    }

    #[test]
    fn round_trip_a_known_point_is_located_back() {
        let m = Mounting {
            laser_offset_m: [0.0; 3],
            range_offset_mm: 0.0,
            pivot_in_body_m: [0.1, 0.0, 0.2],
            mount_rpy_deg: [0.0, -10.0, 0.0],
        };
        let (pan, tilt, att, pos) = (12.0, -7.0, [3.0, -4.0, 250.0], [10.0, -20.0, -30.0]);
        let i = Intrinsics::c920(640, 480);
        let ball = Vector3::new(14.0, -25.0, -31.0);
        let cam = camera_from_inertial(ball, pan, tilt, &m, att, pos);
        let (px, py) = project(cam, &i).expect("in front of the camera");
        let est = ball_in_camera(px, py, &i, Some(cam.norm()), &LocateSettings::default());
        let loc = locate(est, pan, tilt, &m, att, pos);
        assert!(
            (loc.inertial.mean - ball).norm() < 1e-9,
            "{:?}",
            loc.inertial.mean
        );
        // The covariance is the camera one rotated: same total variance in every frame.
        assert!((loc.inertial.cov.trace() - est.cov.trace()).abs() < 1e-9);
    }
}
