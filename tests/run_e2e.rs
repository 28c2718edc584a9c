//! End-to-end: `balltrack run` on the bundled recording with the fake sysfs PWM tree and the UT390B
//! simulator on a pseudo-terminal: the real drivers, with mocks only where the hardware would be.

mod common;
use common::{balltrack, s};
use gimbal::pwm::fake;
use gimbal::rangefinder::sim::{SimSettings, Simulator};
use std::path::Path;
use std::time::Duration;

fn config(dir: &Path, laser_port: &str, realtime: bool, loops: u32) -> std::path::PathBuf {
    let root = dir.join("sys");
    fake::beaglebone(&root, fake::Naming::Beagle).unwrap();
    let cfg = format!(
        "[camera]\ninput = \"{}\"\nrealtime = {realtime}\nloops = {loops}\n\n[pwm]\nroot = \"{}\"\n\n[laser]\nport = \"{laser_port}\"\nmode = \"single\"\n# A replayed recording does not follow the gimbal, so the laser is not gated on target here.\ngate_on_target = false\nshot_timeout_ms = 500\n\n[log]\ndir = \"{}\"\nflush_ms = 200\n",
        s(&common::sample()),
        s(&root),
        s(&dir.join("logs"))
    );
    let p = dir.join("balltrack.toml");
    std::fs::write(&p, cfg).unwrap();
    p
}

fn duty(dir: &Path, pan: bool) -> u64 {
    let p = if pan { "sys/devices/platform/ocp/48302000.epwmss/48302200.pwm/pwm/pwmchip4/pwm-4:0/duty_cycle" } else { "sys/devices/platform/ocp/48300000.epwmss/48300200.pwm/pwm/pwmchip1/pwm-1:1/duty_cycle" };
    std::fs::read_to_string(dir.join(p)).unwrap().trim().parse().unwrap()
}

fn rows(p: &Path) -> Vec<csv::StringRecord> {
    csv::Reader::from_path(p).unwrap().records().map(|r| r.unwrap()).collect()
}

#[test]
fn a_run_logs_every_frame_moves_the_servos_reads_the_laser_and_parks() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulator::start(SimSettings { single_delay: Duration::from_millis(30), distances_mm: vec![5000, 5100], ..Default::default() }).unwrap();
    let cfg = config(dir.path(), sim.path(), false, 1);
    let (code, _, err) = balltrack(&["config", "check", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    // Replaying as fast as possible is quicker than the laser: slow it to about 60 fps so some shots land.
    let cfg_text = std::fs::read_to_string(&cfg).unwrap().replace("realtime = false", "realtime = true");
    std::fs::write(&cfg, cfg_text).unwrap();
    let (code, _, err) = balltrack(&["run", "--config", s(&cfg)]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("\"parked\":true"), "{err}");
    let run = dir.path().join("logs/run-0001");
    let frames = rows(&run.join("frames.csv"));
    assert_eq!(frames.len(), 41, "a record per frame");
    let detected = frames.iter().filter(|r| &r[4] == "1").count();
    assert!(detected >= 40, "{detected}");
    // The ball sits left of the aim point (x < cx) at the start: pan must have gone left, i.e. the pan
    // pulse shortened, within the first frames.
    let pan: Vec<f64> = frames.iter().map(|r| r[12].parse().unwrap()).collect();
    let x0: f64 = frames[0][5].parse().unwrap();
    assert!(x0 < 362.0, "premise: ball left of centre, x {x0}");
    assert!(pan[10] < -0.5, "pan followed the ball: {:?}", &pan[..12]);
    let laser = rows(&run.join("laser.csv"));
    let dist: Vec<&csv::StringRecord> = laser.iter().filter(|r| &r[1] == "distance").collect();
    assert!(!dist.is_empty(), "distances logged: {laser:?}");
    assert!(dist.iter().all(|r| &r[2] == "5000" || &r[2] == "5100"), "no invented distances");
    assert!(dist.windows(2).all(|w| w[1][0].parse::<u64>().unwrap() > w[0][0].parse::<u64>().unwrap()));
    assert_eq!(duty(dir.path(), true), 1_500_000, "pan parked at the end");
    assert_eq!(duty(dir.path(), false), 1_500_000, "tilt parked at the end");
}

#[test]
fn sigterm_mid_run_parks_the_servos_and_keeps_the_logs_up_to_the_signal() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulator::start(SimSettings { single_delay: Duration::from_millis(30), ..Default::default() }).unwrap();
    let cfg = config(dir.path(), sim.path(), true, 0);
    let bin = env!("CARGO_BIN_EXE_balltrack");
    let mut child = common::command(bin, &["run", "--config", s(&cfg)]).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let frames_csv = dir.path().join("logs/run-0001/frames.csv");
    // Wait until it has logged a while (the replay runs at 30 fps, forever).
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_secs(60) {
        if std::fs::read_to_string(&frames_csv).map(|t| t.lines().count()).unwrap_or(0) > 25 {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    // The servos moved off centre before the signal.
    assert_ne!(duty(dir.path(), true), 1_500_000);
    let pid = child.id() as i32;
    // SAFETY: sending a signal to our own child.
    unsafe extern "C" {
        fn kill(pid: i32, sig: i32) -> i32;
    }
    assert_eq!(unsafe { kill(pid, 15) }, 0);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("\"parked\":true"), "{err}");
    assert_eq!(duty(dir.path(), true), 1_500_000);
    let text = std::fs::read_to_string(&frames_csv).unwrap();
    assert!(text.ends_with('\n'), "the last record is complete");
    let n = rows(&frames_csv).len();
    assert!(n > 25, "{n} records");
    // Every record the run counted was written.
    let summary = err.lines().find(|l| l.contains("\"summary\"")).unwrap_or_default();
    let logged: u64 = summary.split("\"frames\":").nth(1).and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next()).and_then(|v| v.parse().ok()).unwrap_or(0);
    assert_eq!(n as u64, logged, "{err}");
}
