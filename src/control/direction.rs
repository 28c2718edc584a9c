//! Directions as gimbal angles: the ball seen at (pan, tilt) from the camera's axis, with the gimbal
//! at (pan, tilt), lies in the vehicle's (mount's) frame at the gimbal angles that would put the
//! camera's axis on it. Composed through the gimbal's rotations, not by adding angles (which is only
//! right at zero tilt).

use crate::geometry::{gimbal_angles, mount_from_gimbal};
use nalgebra::Vector3;

/// The unit vector of a direction given as gimbal angles, degrees (x right, y down, z forward).
fn unit(pan_deg: f64, tilt_deg: f64) -> Vector3<f64> {
    let (p, t) = (pan_deg.to_radians(), tilt_deg.to_radians());
    Vector3::new(t.cos() * p.sin(), t.sin(), t.cos() * p.cos())
}

/// The direction seen at `in_camera_deg` (pan, tilt from the camera's axis) with the gimbal at
/// `gimbal_deg`, as gimbal angles in the mount's frame, degrees.
pub fn in_mount(gimbal_deg: [f64; 2], in_camera_deg: [f64; 2]) -> [f64; 2] {
    let v =
        mount_from_gimbal(gimbal_deg[0], gimbal_deg[1]) * unit(in_camera_deg[0], in_camera_deg[1]);
    let (pan, tilt) = gimbal_angles(&v);
    [pan, tilt]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composition_is_exact_and_reduces_to_addition_at_zero_tilt() {
        let d = in_mount([10.0, 0.0], [3.0, 0.0]);
        assert!((d[0] - 13.0).abs() < 1e-9 && d[1].abs() < 1e-9, "{d:?}");
        let d = in_mount([0.0, 4.0], [0.0, 2.0]);
        assert!(d[0].abs() < 1e-9 && (d[1] - 6.0).abs() < 1e-9, "{d:?}");
        // Seen on the axis, the ball is where the gimbal points.
        let d = in_mount([20.0, -15.0], [0.0, 0.0]);
        assert!(
            (d[0] - 20.0).abs() < 1e-9 && (d[1] + 15.0).abs() < 1e-9,
            "{d:?}"
        );
        // Pointing the gimbal at the composed direction puts the ball on the axis.
        let (g, c) = ([12.0, 8.0], [4.0, -3.0]);
        let d = in_mount(g, c);
        let back = mount_from_gimbal(d[0], d[1]) * Vector3::z();
        let want = mount_from_gimbal(g[0], g[1]) * unit(c[0], c[1]);
        assert!((back - want).norm() < 1e-12);
    }
}
