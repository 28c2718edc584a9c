//! The checks of a configuration beyond each section's own validation: values that parse but make
//! no sense (a zero size or frame rate, a limit beyond the servo's range, a NaN), and the inputs
//! that must exist before a run starts.

use super::{Config, Problem};

/// Largest capture size taken, px (the C920's largest mode is 1920x1080; UVC goes to 4096).
const MAX_SIDE_PX: u32 = 8192;
/// Highest capture frame rate taken.
const MAX_FPS: u32 = 240;

/// Appends every problem of `c` not found by the sections' own validation.
pub(super) fn more_problems(c: &Config, p: &mut Vec<Problem>) {
    camera(c, p);
    limits(c, p);
    numbers(c, p);
    let baud = c.laser.driver.baud;
    if baud == 0 {
        p.push(Problem::new("laser.baud", "must be > 0"));
    }
    if c.laser.max_age_ms == 0 {
        p.push(Problem::new("laser.max_age_ms", "must be > 0"));
    }
    if let Some(m) = mavlink_port_error(&c.mavlink.port) {
        p.push(Problem::new("mavlink.port", format!("mavlink.port: {m}")));
    }
    if let Some([x, y, w, h]) = c.sync.led_roi {
        if w == 0 || h == 0 {
            let m = format!("sync.led_roi [{x}, {y}, {w}, {h}] has no area (width and height > 0)");
            p.push(Problem::new("sync.led_roi", m));
        }
    }
}

fn camera(c: &Config, p: &mut Vec<Problem>) {
    let cam = &c.camera;
    for (key, v) in [("camera.width", cam.width), ("camera.height", cam.height)] {
        if !(1..=MAX_SIDE_PX).contains(&v) {
            p.push(Problem::new(
                key,
                format!("{key} = {v}: must be 1..={MAX_SIDE_PX} px"),
            ));
        }
    }
    if !(1..=MAX_FPS).contains(&cam.fps) {
        let m = format!("camera.fps = {}: must be 1..={MAX_FPS}", cam.fps);
        p.push(Problem::new("camera.fps", m));
    }
    if cam.format == gimbal::camera::CameraFormat::Yuyv && cam.width % 2 == 1 {
        let m = format!("camera.width = {}: YUYV needs an even width", cam.width);
        p.push(Problem::new("camera.width", m));
    }
    if let Err(e) = cam.lens.validate() {
        p.push(Problem::of(e));
    }
    if let Some(dev) = &cam.device {
        if let Some(m) = device_in_this_build(dev) {
            p.push(Problem::new("camera.device", m));
        }
    }
    if cam.device.is_none() {
        if cam.input.as_os_str().is_empty() {
            let m = "camera.input: not set, and no camera.device: set one of them";
            p.push(Problem::new("camera.input", m));
        } else if !cam.input.exists() {
            let m = format!("camera.input: {} does not exist", cam.input.display());
            p.push(Problem::new("camera.input", m));
        }
    }
}

/// Why this build cannot open `dev` as a camera, if it cannot: a build without V4L2 has no live
/// camera (a test build still takes a recording as its fake camera device).
fn device_in_this_build(dev: &std::path::Path) -> Option<String> {
    if cfg!(feature = "v4l2")
        || (cfg!(feature = "testing") && crate::frames::recording::is_recording(dev))
    {
        return None;
    }
    Some(format!(
        "camera.device = {}: this build has no V4L2 capture, so `run` cannot open a camera \
         (build with `--features board`, or replay a recording with camera.input)",
        dev.display()
    ))
}

/// The controller's limits must lie inside the servos' own: beyond them the servo would clamp a
/// command the controller believes it gave.
fn limits(c: &Config, p: &mut Vec<Problem>) {
    let ctl = &c.controller;
    for (key, (lo, hi), servo, s) in [
        (
            "controller.pan_limits_deg",
            ctl.pan_limits_deg,
            "pan_servo",
            &c.pan_servo,
        ),
        (
            "controller.tilt_limits_deg",
            ctl.tilt_limits_deg,
            "tilt_servo",
            &c.tilt_servo,
        ),
    ] {
        if lo < s.min_deg || hi > s.max_deg {
            let m = format!(
                "{key} ({lo}, {hi}) reaches beyond {servo}'s range {} ..= {} degrees",
                s.min_deg, s.max_deg
            );
            p.push(Problem::new(key, m));
        }
    }
}

/// Numbers no section validates: NaN or infinite offsets.
fn numbers(c: &Config, p: &mut Vec<Problem>) {
    let m = &c.mounting;
    let all = m
        .laser_offset_m
        .iter()
        .chain(&m.pivot_in_body_m)
        .chain(&m.mount_rpy_deg)
        .chain(std::iter::once(&m.range_offset_mm));
    if !all.into_iter().all(|v| v.is_finite()) {
        let msg = "mounting: laser_offset_m, range_offset_mm, pivot_in_body_m and mount_rpy_deg must be numbers";
        p.push(Problem::new("mounting", msg));
    }
}

/// What is wrong with a MAVLink port as written, if anything: a `udp:` or `udpin:` address must be
/// `HOST:PORT` with a port number (without one the link would retry it for ever).
pub fn mavlink_port_error(port: &str) -> Option<String> {
    let (scheme, addr) = ["udp:", "udpin:"]
        .into_iter()
        .find_map(|s| port.strip_prefix(s).map(|a| (s, a)))?;
    let ok = addr
        .rsplit_once(':')
        .is_some_and(|(host, p)| !host.is_empty() && p.parse::<u16>().is_ok_and(|p| p > 0));
    (!ok).then(|| {
        format!("{port}: expected {scheme}HOST:PORT with a port number 1..65535 (e.g. {scheme}127.0.0.1:14550)")
    })
}

#[cfg(test)]
mod tests {
    use super::mavlink_port_error;

    #[test]
    fn a_udp_port_needs_host_and_port() {
        for bad in [
            "udp:localhost",
            "udp:",
            "udpin::14550",
            "udp:host:0",
            "udp:host:x",
        ] {
            assert!(mavlink_port_error(bad).is_some(), "{bad}");
        }
        for good in [
            "udp:localhost:14550",
            "udpin:0.0.0.0:14550",
            "/dev/ttyS4",
            "",
        ] {
            assert_eq!(mavlink_port_error(good), None, "{good}");
        }
    }
}
