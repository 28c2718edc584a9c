//! What `balltrack run` says at its start: which parts are real and which are replays or fakes.

use balltrack::config::{Config, LaserMode};
use balltrack::frames::FrameSource;
use std::path::Path;

/// Which parts are real and which are replays or fakes, and what the laser gate will do: one line each.
pub(super) fn announce(cfg: &Config, source: &dyn FrameSource) -> Vec<String> {
    let cam = &cfg.camera;
    let camera = match &cam.device {
        Some(dev) => format!(
            "camera: live, {} ({}x{} {:?} at {} fps)",
            dev.display(),
            cam.width,
            cam.height,
            cam.format,
            cam.fps
        ),
        None => {
            let n = source.info().len.map_or("?".into(), |n| n.to_string());
            let pace = if cam.realtime {
                "at its own pace"
            } else {
                "as fast as possible"
            };
            let cut = source
                .info()
                .cut_short
                .map_or(String::new(), |c| format!("; warning: it is {c}"));
            format!(
                "camera: a replay of {} ({n} frames, {pace}, {} loop(s); 0 = forever){cut}",
                cam.input.display(),
                cam.loops
            )
        }
    };
    let servos = if cfg.pwm.root == Path::new("/sys") {
        "servos: real, sysfs PWM under /sys".to_string()
    } else {
        format!(
            "servos: PWM under {} (not /sys: a fake tree or a test rig)",
            cfg.pwm.root.display()
        )
    };
    let laser = match (cfg.laser.mode, cfg.laser.port.as_str()) {
        (LaserMode::Off, _) => "laser: none (laser.mode = \"off\")".to_string(),
        (_, "") => "laser: none (laser.port is empty)".to_string(),
        (mode, port) if port.starts_with("/dev/pts/") => format!(
            "laser: {} shots on {port}, a pseudo-terminal (the simulator, `balltrack laser-sim`?)",
            mode_name(mode)
        ),
        (mode, port) => format!("laser: {} shots on the UT390B at {port}", mode_name(mode)),
    };
    let mut lines = vec![camera, servos, laser];
    if cfg.laser_in_use() && cfg.laser.mode == LaserMode::Single {
        lines.push(if cfg.laser.driver.gate_on_target {
            "laser gate: a shot only while the gimbal is on target (laser.gate_on_target = true); a replay does not follow the gimbal and may never come on target, so it may never fire (gate_on_target = false fires regardless)".to_string()
        } else {
            "laser gate: off (laser.gate_on_target = false): it fires whether or not the gimbal is on target".to_string()
        });
    }
    lines
}

fn mode_name(mode: LaserMode) -> &'static str {
    match mode {
        LaserMode::Off => "no",
        LaserMode::Single => "single",
        LaserMode::Rapid => "rapid",
    }
}
