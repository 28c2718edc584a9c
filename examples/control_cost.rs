//! What the pointing law costs per frame on the board: `control_cost [FRAMES]`.
//!
//! Runs the controller ([`PointingController::update`]) on a ball swinging at up to 30 degrees per
//! second across a 640x480 C920 frame at 30 fps, with a short gap without the ball every 90 frames,
//! and brackets each update with the qemu instruction counter's markers (`scripts/control-cost.sh`
//! runs it under `qemu-arm -cpu cortex-a8`). Prints the last command, so the work cannot be dropped.

use balltrack::control::{BallSighting, ControllerConfig, Intrinsics, PointingController};
use balltrack::icount as roi;

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .map_or(300, |n| n.parse().expect("FRAMES"));
    let intr = Intrinsics::c920(640, 480);
    let mut ctl = PointingController::new(ControllerConfig::default());
    let dt = 1.0 / 30.0;
    let mut last = None;
    for i in 0..frames {
        let t = i as f64 * dt;
        // 15 degrees of swing at 1/pi Hz is 30 deg/s at the centre; about 26 px per degree.
        let x = 320.0 + 15.0 * 26.0 * (2.0 * t).sin() * 0.2;
        let y = 240.0 + 20.0 * (0.7 * t).sin();
        let ball = (i % 90 >= 3).then(|| BallSighting::new(x, y, 12.0));
        roi::start();
        let cmd = ctl.update(ball, &intr, dt);
        roi::stop();
        last = Some(cmd);
    }
    println!("{last:?}");
}
