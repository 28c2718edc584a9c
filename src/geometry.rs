//! Frames and the ball's 3-D position from the gimbal angles and the laser range (after the 2015
//! design's frames: camera z forward, x right, y down; body x forward, y right, z down).
//!
//! The *mount* frame is the camera's frame with the gimbal at pan = tilt = 0. Pan turns about the
//! mount's y axis (positive to the right), tilt about the panned x axis (positive down).

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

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
}
