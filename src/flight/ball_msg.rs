//! The ball as MAVLink messages for the autopilot: LANDING_TARGET (its direction from the camera's
//! axis, its angular size, the laser's distance when fresh and on target) and its relative position
//! as a DEBUG_VECT or three NAMED_VALUE_FLOATs.

use crate::geometry::{Intrinsics, Located};
use gimbal::mavlink::dialect::{
    LandingTargetType, MavFrame, MavMessage, DEBUG_VECT_DATA, LANDING_TARGET_DATA,
    NAMED_VALUE_FLOAT_DATA,
};
use gimbal::mavlink::PositionMessage;

/// One report of the ball.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallReport {
    /// Right of the camera's axis, rad.
    pub angle_x: f64,
    /// Below the camera's axis, rad.
    pub angle_y: f64,
    /// Its angular diameter across and down, rad.
    pub size: [f64; 2],
    /// The laser's distance, m, when a fresh on-target reading exists.
    pub distance_m: Option<f64>,
    /// The ball relative to the vehicle, m: north, east, down when the attitude is known, else
    /// forward, right, down in the body frame.
    pub position_m: [f64; 3],
    /// Whether `position_m` is in the vehicle (level) frame.
    pub level: bool,
}

impl BallReport {
    /// The report of a located ball of radius `r_px`; `level` when its vehicle frame is real (the
    /// attitude known).
    pub fn new(
        l: &Located,
        r_px: f64,
        intr: &Intrinsics,
        laser_m: Option<f64>,
        level: bool,
    ) -> Self {
        let c = l.camera.mean;
        let p = if level { l.vehicle.mean } else { l.body.mean };
        BallReport {
            angle_x: c.x.atan2(c.z),
            angle_y: c.y.atan2(c.z),
            size: [2.0 * (r_px / intr.fx).atan(), 2.0 * (r_px / intr.fy).atan()],
            distance_m: laser_m,
            position_m: [p.x, p.y, p.z],
            level,
        }
    }
}

/// The messages of one report, stamped `time_us` (Pixhawk boot time when known).
pub fn messages(
    b: &BallReport,
    time_us: u64,
    time_boot_ms: u32,
    position_as: PositionMessage,
) -> impl Iterator<Item = MavMessage> {
    let target = MavMessage::LANDING_TARGET(LANDING_TARGET_DATA {
        time_usec: time_us,
        angle_x: b.angle_x as f32,
        angle_y: b.angle_y as f32,
        // No range without the laser: 0, which ArduPilot takes as unknown.
        distance: b.distance_m.unwrap_or(0.0) as f32,
        size_x: b.size[0] as f32,
        size_y: b.size[1] as f32,
        target_num: 0,
        frame: MavFrame::MAV_FRAME_BODY_FRD,
        mavtype: LandingTargetType::LANDING_TARGET_TYPE_VISION_OTHER,
        ..Default::default()
    });
    let [x, y, z] = b.position_m.map(|v| v as f32);
    let mut out = vec![target];
    match position_as {
        PositionMessage::DebugVect => out.push(MavMessage::DEBUG_VECT(DEBUG_VECT_DATA {
            time_usec: time_us,
            x,
            y,
            z,
            name: if b.level { "BALL_VEH" } else { "BALL_BODY" }.into(),
        })),
        PositionMessage::NamedValueFloat => {
            let names = if b.level {
                ["ball_n", "ball_e", "ball_d"]
            } else {
                ["ball_bx", "ball_by", "ball_bz"]
            };
            for (name, value) in names.into_iter().zip([x, y, z]) {
                out.push(MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                    time_boot_ms,
                    value,
                    name: name.into(),
                }));
            }
        }
    }
    out.into_iter()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{ball_in_camera, locate, LocateSettings, Mounting};

    fn located(x: f64, y: f64, yaw: f64) -> (Located, Intrinsics) {
        let intr = Intrinsics::c920(640, 480);
        let cam = ball_in_camera(x, y, &intr, Some(8.0), &LocateSettings::default());
        let l = locate(
            cam,
            0.0,
            0.0,
            &Mounting::default(),
            [0.0, 0.0, yaw],
            [0.0; 3],
        );
        (l, intr)
    }

    #[test]
    fn a_ball_right_of_and_below_the_axis_has_positive_angles_and_its_pixel_direction() {
        let (l, intr) = located(420.0, 300.0, 0.0);
        let b = BallReport::new(&l, 10.0, &intr, Some(8.0), true);
        let ax = ((420.0 - intr.cx) / intr.fx).atan();
        let ay = ((300.0 - intr.cy) / intr.fy).atan();
        assert!((b.angle_x - ax).abs() < 1e-9, "{} vs {ax}", b.angle_x);
        assert!((b.angle_y - ay).abs() < 1e-9);
        assert!((b.size[0] - 2.0 * (10.0 / intr.fx).atan()).abs() < 1e-12);
        let msgs: Vec<_> = messages(&b, 5_000_000, 5000, PositionMessage::DebugVect).collect();
        let MavMessage::LANDING_TARGET(t) = &msgs[0] else {
            panic!("{msgs:?}")
        };
        assert_eq!((t.time_usec, t.distance), (5_000_000, 8.0));
        let MavMessage::DEBUG_VECT(v) = &msgs[1] else {
            panic!("{msgs:?}")
        };
        assert_eq!(v.name.to_str().unwrap(), "BALL_VEH");
        assert!((f64::from(v.x) - l.vehicle.mean.x).abs() < 1e-5);
    }

    #[test]
    fn named_values_carry_the_body_frame_without_an_attitude() {
        let (l, intr) = located(320.0, 240.0, 90.0);
        let b = BallReport::new(&l, 10.0, &intr, None, false);
        let msgs: Vec<_> = messages(&b, 1, 7, PositionMessage::NamedValueFloat).collect();
        assert_eq!(msgs.len(), 4);
        let MavMessage::LANDING_TARGET(t) = &msgs[0] else {
            panic!()
        };
        assert_eq!(t.distance, 0.0, "no laser: unknown");
        let MavMessage::NAMED_VALUE_FLOAT(n) = &msgs[1] else {
            panic!()
        };
        assert_eq!((n.name.to_str().unwrap(), n.time_boot_ms), ("ball_bx", 7));
        assert!((f64::from(n.value) - l.body.mean.x).abs() < 1e-5);
    }
}
