//! The autopilot link in the loop, in-process: the columns and the ball sent back with a fake
//! autopilot on a manual clock; the faults (absent, silent, garbage, wrong system id, a reboot
//! mid-flight) with the real device on a scripted link. Waits are for what the device reports,
//! bounded only so that a broken build fails instead of hanging.

use super::autopilot::{Autopilot, FakeAutopilot, FakeHandle};
use super::*;
use crate::frames::DecodeOptions;
use gimbal::clock::{ManualClock, MonotonicClock};
use gimbal::mavlink::attitude::AttitudeSample;
use gimbal::mavlink::dialect::{
    MavAutopilot, MavMessage, MavType, HEARTBEAT_DATA, SYSTEM_TIME_DATA,
};
use gimbal::mavlink::frame::encode_into;
use gimbal::mavlink::link::{ScriptedLink, ScriptedPeer};
use gimbal::mavlink::{ClockOffset, Link, LinkStatus, Mavlink, MavlinkConfig, OffsetSource};
use gimbal::pwm::MockPwm;
use std::time::Instant;

const BOUND: Duration = Duration::from_secs(10);
const OFFSET_US: i64 = 5_000_000_000;
const SAMPLE_FRAMES: usize = 41;

fn config(link: MavlinkConfig) -> Config {
    let mut cfg = Config::default();
    cfg.camera.input = sample_dir();
    cfg.camera.realtime = false;
    cfg.camera.loops = 1;
    cfg.detector.light_correction = false;
    cfg.sync.enabled = false;
    cfg.laser.mode = LaserMode::Off;
    cfg.pwm.watchdog_ms = 0;
    cfg.mavlink = link;
    cfg
}

fn sample_dir() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sunny_sample")
}

fn flight(cfg: &Config, dir: &std::path::Path) -> Flight<MockPwm, ManualClock> {
    flight_timed(cfg, dir).0
}

fn flight_timed(
    cfg: &Config,
    dir: &std::path::Path,
) -> (Flight<MockPwm, ManualClock>, gimbal::clock::ManualTime) {
    let (clock, time) = ManualClock::new();
    let model =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware/models/svm2015.json");
    let parts = Parts {
        source: crate::frames::open(&sample_dir(), DecodeOptions::default()).unwrap(),
        reopen: Box::new(|| Err("one pass".into())),
        servos: PanTilt {
            pan: Servo::new(MockPwm::default(), cfg.pan_servo.clone()).unwrap(),
            tilt: Servo::new(MockPwm::default(), cfg.tilt_servo.clone()).unwrap(),
        },
        watchdog_outputs: None,
        laser: None::<Ut390b<std::io::Cursor<Vec<u8>>>>,
        classifier: crate::config::load_classifier(Some(&model), None).unwrap(),
        verifier: Verifier::bundled(),
        clock,
        stop: Arc::new(AtomicBool::new(false)),
        run_dir: dir.to_path_buf(),
        heap_bytes: || 0,
    };
    (Flight::new(parts, cfg).unwrap(), time)
}

fn run_frames(f: &mut Flight<MockPwm, ManualClock>, n: usize) -> Vec<FrameRecord> {
    let mut out = Vec::new();
    while out.len() < n {
        match f.step().unwrap() {
            Step::Frame(r) => out.push(r),
            Step::Done | Step::Stopped => break,
            _ => {}
        }
    }
    out
}

fn csv_rows(dir: &std::path::Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let mut rd = csv::Reader::from_path(dir.join("frames.csv")).unwrap();
    let h = rd.headers().unwrap().clone();
    (h, rd.records().map(|r| r.unwrap()).collect())
}

/// frames.csv's rows, each a map from column name to value (columns are read by name).
fn named_rows(dir: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let (h, rows) = csv_rows(dir);
    rows.iter()
        .map(|r| {
            h.iter()
                .map(String::from)
                .zip(r.iter().map(String::from))
                .collect()
        })
        .collect()
}

fn jsonl(dir: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("mavlink.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A fake autopilot whose clock is `OFFSET_US` ahead of the run's, streaming `rpy` (rad) at 50 Hz
/// over the Pixhawk times `from_ms..to_ms`.
fn fake_with_attitude(rpy: [f64; 3], from_ms: u32, to_ms: u32) -> (FakeAutopilot, FakeHandle) {
    let (fake, h) = FakeAutopilot::new();
    h.set_status(LinkStatus {
        clock: Some(ClockOffset {
            offset_us: OFFSET_US,
            uncertainty_us: 300,
            measured_at_us: 0,
            source: OffsetSource::Timesync,
        }),
        heartbeats: 1,
        ..Default::default()
    });
    for ms in (from_ms..=to_ms).step_by(20) {
        h.push_attitude(AttitudeSample {
            t_local_us: 0,
            time_boot_ms: ms,
            pixhawk_us: i64::from(ms) * 1000,
            boot: 0,
            roll_rad: rpy[0],
            pitch_rad: rpy[1],
            yaw_rad: rpy[2],
            roll_rate_rad_s: 0.0,
            pitch_rate_rad_s: 0.0,
            yaw_rate_rad_s: 0.0,
        });
    }
    (fake, h)
}

/// The sample's frames 40 ms apart on the manual clock, with `fake` as the link: the records and
/// the loop's link counters.
fn fly_with(
    cfg: &Config,
    dir: &std::path::Path,
    fake: FakeAutopilot,
) -> (Vec<FrameRecord>, pixhawk::LoopCounts) {
    let (f, time) = flight_timed(cfg, dir);
    let mut f = f.with_autopilot(Box::new(fake), serde_json::json!({}));
    let mut recs = Vec::new();
    for _ in 0..SAMPLE_FRAMES {
        recs.extend(run_frames(&mut f, 1));
        time.advance(Duration::from_millis(40));
    }
    let counts = f.link_counts().unwrap();
    let _ = f.finish();
    (recs, counts)
}

#[test]
fn with_a_link_frames_carry_its_pixhawk_time_attitude_and_the_ball_in_the_vehicle_frame() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(MavlinkConfig {
        port: "scripted".into(),
        send_hz: 50.0,
        ..Default::default()
    });
    let rpy = [10f64.to_radians(), -5f64.to_radians(), 120f64.to_radians()];
    // The manual clock starts at 0: a replay's frames are placed from there, on its own stamps.
    let to_ms = (OFFSET_US / 1000) as u32 + 3000;
    let (fake, handle) = fake_with_attitude(rpy, (OFFSET_US / 1000) as u32 - 100, to_ms);
    let (recs, counts) = fly_with(&cfg, dir.path(), fake);
    let t0 = recs[0].t_us;
    let mut located = 0;
    for r in &recs {
        let want = OFFSET_US + r.t_us - t0;
        assert_eq!(r.link_pixhawk_us, Some(Some(want)), "frame {}", r.frame);
        assert_eq!(r.pixhawk_us, Some(want), "no LED: the link's time");
        assert_eq!(r.pixhawk_source, Some(Some("timesync")));
        assert!((r.yaw_deg.unwrap().unwrap() - 120.0).abs() < 1e-9);
        let Some(Some(n)) = r.north_m else { continue };
        // The same maths as `locate`, from the record's own camera-frame position.
        let cam =
            nalgebra::Vector3::new(r.cam_x_m.unwrap(), r.cam_y_m.unwrap(), r.cam_z_m.unwrap());
        let est = crate::geometry::Estimate {
            mean: cam,
            cov: nalgebra::Matrix3::identity(),
        };
        let deg = rpy.map(f64::to_degrees);
        let l = locate(est, r.pan_deg, r.tilt_deg, &cfg.mounting, deg, [0.0; 3]);
        assert!(
            (l.inertial.mean.x - n).abs() < 1e-9,
            "{} vs {n}",
            l.inertial.mean.x
        );
        assert!((l.inertial.mean.z - r.down_m.unwrap().unwrap()).abs() < 1e-9);
        located += 1;
    }
    assert!(located >= 20, "only {located} frames located");
    assert_eq!(counts.frames_without_attitude, 0, "{counts:?}");
    let sent = handle.take_sent();
    let targets: Vec<_> = sent
        .iter()
        .filter_map(|m| match m {
            MavMessage::LANDING_TARGET(t) => Some(t.clone()),
            _ => None,
        })
        .collect();
    assert!(targets.len() >= 20, "{} LANDING_TARGETs", targets.len());
    for t in &targets {
        let r = recs
            .iter()
            .find(|r| r.link_pixhawk_us == Some(Some(t.time_usec as i64)))
            .expect("a LANDING_TARGET stamped with a frame's Pixhawk time");
        let ax = r.cam_x_m.unwrap().atan2(r.cam_z_m.unwrap());
        assert!((f64::from(t.angle_x) - ax).abs() < 1e-6);
    }
    let (header, rows) = csv_rows(dir.path());
    assert_eq!(rows.len(), recs.len(), "every frame logged");
    for col in [
        "pixhawk_source",
        "link_pixhawk_us",
        "roll_deg",
        "north_m",
        "down_m",
    ] {
        assert!(header.iter().any(|h| h == col), "{col} in {header:?}");
    }
}

#[test]
fn without_a_link_the_frames_log_has_none_of_its_columns() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = flight(&config(MavlinkConfig::default()), dir.path());
    let n = run_frames(&mut f, 3).len();
    let _ = f.finish();
    let (header, rows) = csv_rows(dir.path());
    assert_eq!(rows.len(), n);
    assert_eq!(header.len(), 44, "{header:?}");
    assert_eq!(header.iter().next_back(), Some("cue_age_ms"));
    assert!(!header.iter().any(|c| c.starts_with("link_")), "{header:?}");
    assert!(!dir.path().join("mavlink.jsonl").exists());
}

#[test]
fn a_busy_link_never_holds_a_frame_up_its_news_comes_with_a_later_one() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(MavlinkConfig {
        port: "scripted".into(),
        ..Default::default()
    });
    let (fake, handle) = fake_with_attitude([0.0; 3], 0, 1);
    handle.set_busy(true);
    let mut f = flight(&cfg, dir.path()).with_autopilot(Box::new(fake), serde_json::json!({}));
    let recs = run_frames(&mut f, 5);
    assert_eq!(recs.len(), 5);
    assert!(recs.iter().all(|r| r.link_pixhawk_us == Some(None)));
    handle.set_busy(false);
    let later = run_frames(&mut f, 1);
    assert!(
        later[0].link_pixhawk_us.unwrap().is_some(),
        "the clock came with the next frame"
    );
    assert_eq!(f.link_counts().unwrap().polls_missed, 5);
    let _ = f.finish();
}

/// The real device, shared with the test so that it can wait on what the device saw.
struct SharedDevice(Arc<Mavlink>);

impl Autopilot for SharedDevice {
    fn poll(&mut self, status: &mut LinkStatus, news: &mut gimbal::mavlink::News) -> bool {
        self.0.try_poll(status, news)
    }
    fn send(&mut self, message: MavMessage) -> bool {
        self.0.try_send(message)
    }
}

fn link_cfg() -> MavlinkConfig {
    MavlinkConfig {
        port: "scripted".into(),
        system_id: 1,
        timesync_ms: 20,
        heartbeat_ms: 50,
        silence_ms: 100,
        reopen_ms: 20,
        ..Default::default()
    }
}

/// The device on a scripted link (or, with `absent`, on none that opens).
fn device(absent: bool) -> (Arc<Mavlink>, ScriptedPeer) {
    let (link, peer) = ScriptedLink::new(Duration::from_millis(5));
    let mut link = (!absent).then_some(link);
    let opener: gimbal::mavlink::Opener = Box::new(move || match link.take() {
        Some(l) => Ok(Box::new(l) as Box<dyn Link>),
        None => Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "no such device",
        )),
    });
    let clock = Arc::new(MonotonicClock::default());
    (
        Arc::new(Mavlink::spawn(opener, clock, link_cfg()).unwrap()),
        peer,
    )
}

fn wait_for(dev: &Mavlink, what: &str, ok: impl Fn(&LinkStatus) -> bool) {
    let give_up = Instant::now() + BOUND;
    while !ok(&dev.status()) {
        assert!(Instant::now() < give_up, "no {what}: {:?}", dev.status());
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn bytes(sys: u8, m: &MavMessage) -> Vec<u8> {
    let h = gimbal::mavlink::MavHeader {
        system_id: u32::from(sys),
        component_id: 1,
        sequence: 0,
    };
    let mut v = Vec::new();
    encode_into(h, m, 2, &mut v);
    v
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        ..Default::default()
    })
}

fn system_time(ms: u32) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_boot_ms: ms,
        ..Default::default()
    })
}

/// Runs all the sample's frames with `dev` as the link; the frames log's rows and mavlink.jsonl.
fn fault_run(
    dev: &Arc<Mavlink>,
) -> (
    Vec<std::collections::HashMap<String, String>>,
    Vec<serde_json::Value>,
) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(link_cfg());
    let shared = Box::new(SharedDevice(dev.clone()));
    let mut f =
        flight(&cfg, dir.path()).with_autopilot(shared, serde_json::json!({"event": "start"}));
    let n = run_frames(&mut f, SAMPLE_FRAMES).len();
    assert_eq!(n, SAMPLE_FRAMES, "the loop went on through the fault");
    let _ = f.finish();
    let rows = named_rows(dir.path());
    assert_eq!(rows.len(), n, "every frame logged");
    (rows, jsonl(dir.path()))
}

fn has_event(lines: &[serde_json::Value], name: &str) -> bool {
    lines.iter().any(|l| l["event"] == name)
}

fn final_faults(lines: &[serde_json::Value]) -> serde_json::Value {
    let last = lines.last().expect("a final line");
    assert_eq!(last["event"], "final");
    last["status"]["faults"].clone()
}

#[test]
fn an_absent_link_is_counted_and_logged_and_the_frames_go_on_without_its_columns() {
    let (dev, _peer) = device(true);
    wait_for(&dev, "open failure", |s| s.faults.open_failures >= 1);
    let (rows, lines) = fault_run(&dev);
    assert!(has_event(&lines, "open_failed"), "{lines:?}");
    assert!(final_faults(&lines)["open_failures"].as_u64() >= Some(1));
    assert!(
        rows.iter().all(|r| r["pixhawk_source"].is_empty()),
        "no Pixhawk source"
    );
}

#[test]
fn a_silent_link_is_counted_and_logged() {
    let (dev, _peer) = device(false);
    wait_for(&dev, "silence", |s| s.faults.silences >= 1);
    let (_, lines) = fault_run(&dev);
    assert!(has_event(&lines, "silent"), "{lines:?}");
    assert!(final_faults(&lines)["silences"].as_u64() >= Some(1));
}

#[test]
fn garbage_on_the_link_is_counted_and_the_messages_around_it_still_count() {
    let (dev, peer) = device(false);
    let garbage: Vec<u8> = (0..4000u32).map(|i| (i * 7919 % 251) as u8).collect();
    peer.push(&garbage);
    peer.push(&bytes(1, &heartbeat()));
    wait_for(&dev, "heartbeat after garbage", |s| s.heartbeats >= 1);
    let (_, lines) = fault_run(&dev);
    let last = lines.last().unwrap();
    assert!(
        last["status"]["frames"]["garbage_bytes"].as_u64() > Some(0),
        "{last}"
    );
    assert!(has_event(&lines, "heartbeat"));
}

#[test]
fn messages_from_another_system_id_are_counted_logged_and_not_used() {
    let (dev, peer) = device(false);
    peer.push(&bytes(9, &heartbeat()));
    peer.push(&bytes(9, &system_time(1_000_000)));
    wait_for(&dev, "wrong system", |s| s.faults.wrong_system >= 2);
    let (rows, lines) = fault_run(&dev);
    assert!(has_event(&lines, "wrong_system"), "{lines:?}");
    assert!(final_faults(&lines)["wrong_system"].as_u64() >= Some(2));
    assert!(
        rows.iter().all(|r| r["link_pixhawk_us"].is_empty()),
        "no clock from system 9"
    );
}

#[test]
fn an_autopilot_reboot_mid_flight_is_counted_and_what_was_logged_before_stays() {
    let (dev, peer) = device(false);
    peer.push(&bytes(1, &heartbeat()));
    peer.push(&bytes(1, &system_time(600_000)));
    wait_for(&dev, "clock", |s| s.clock.is_some());
    let dir = tempfile::tempdir().unwrap();
    let shared = Box::new(SharedDevice(dev.clone()));
    let mut f =
        flight(&config(link_cfg()), dir.path()).with_autopilot(shared, serde_json::json!({}));
    let before = run_frames(&mut f, 20);
    // The boot clock jumps back by ten minutes: a reboot.
    peer.push(&bytes(1, &system_time(2_000)));
    wait_for(&dev, "reboot", |s| s.faults.reboots == 1);
    let after = run_frames(&mut f, SAMPLE_FRAMES);
    let _ = f.finish();
    let px = |r: &FrameRecord| r.link_pixhawk_us.flatten().unwrap();
    assert!(before.iter().all(|r| px(r) > 500_000_000));
    assert!(
        after.iter().all(|r| px(r) < 100_000_000),
        "the new boot's clock"
    );
    let rows = named_rows(dir.path());
    assert_eq!(
        rows.len(),
        before.len() + after.len(),
        "nothing logged is lost"
    );
    for (row, rec) in rows.iter().zip(&before) {
        assert_eq!(row["link_pixhawk_us"], px(rec).to_string());
    }
    let lines = jsonl(dir.path());
    assert!(has_event(&lines, "reboot"), "{lines:?}");
    assert_eq!(final_faults(&lines)["reboots"], 1);
}

/// A vehicle moving north at `v` m/s from (`n0`, -7, -30) m, as LOCAL_POSITION_NED at 50 Hz over
/// the Pixhawk times `from_ms..to_ms`.
fn push_positions(h: &FakeHandle, n0: f64, v: f64, from_ms: u32, to_ms: u32) {
    for ms in (from_ms..=to_ms).step_by(20) {
        let dt = f64::from(ms - from_ms) / 1000.0;
        h.push_position(gimbal::mavlink::position::PositionSample {
            t_local_us: 0,
            time_boot_ms: ms,
            pixhawk_us: i64::from(ms) * 1000,
            boot: 0,
            ned_m: [n0 + v * dt, -7.0, -30.0],
            velocity_m_s: [v, 0.0, 0.0],
        });
    }
}

#[test]
fn with_local_position_the_inertial_columns_are_the_vehicle_position_plus_the_relative_ball() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(MavlinkConfig {
        port: "scripted".into(),
        ..Default::default()
    });
    let from_ms = (OFFSET_US / 1000) as u32 - 100;
    let to_ms = from_ms + 3000;
    let (fake, handle) = fake_with_attitude([0.0, 0.0, 90f64.to_radians()], from_ms, to_ms);
    let (n0, v) = (40.0, 3.0);
    push_positions(&handle, n0, v, from_ms, to_ms);
    let (recs, counts) = fly_with(&cfg, dir.path(), fake);
    assert_eq!(counts.frames_without_position, 0, "{counts:?}");
    let mut placed = 0;
    for r in &recs {
        let (Some(Some(vn)), Some(Some(n))) = (r.vehicle_n_m, r.north_m) else {
            assert_eq!(r.position_from, Some(None), "no ball, no position used");
            continue;
        };
        let px = r.link_pixhawk_us.flatten().unwrap();
        let t = (px - i64::from(from_ms) * 1000) as f64 / 1e6;
        let north = n0 + v * t;
        assert!((n - (vn + north)).abs() < 1e-6, "{n} vs {vn} + {north}");
        let (ve, e) = (
            r.vehicle_e_m.flatten().unwrap(),
            r.east_m.flatten().unwrap(),
        );
        assert!((e - (ve - 7.0)).abs() < 1e-9);
        let (vd, d) = (
            r.vehicle_d_m.flatten().unwrap(),
            r.down_m.flatten().unwrap(),
        );
        assert!((d - (vd - 30.0)).abs() < 1e-9);
        assert_eq!(r.position_from, Some(Some("interpolated")));
        placed += 1;
    }
    assert!(placed >= 20, "only {placed} frames placed");
    let (header, rows) = csv_rows(dir.path());
    let i = header.iter().position(|h| h == "position_from").unwrap();
    let n = rows.iter().filter(|r| &r[i] == "interpolated").count();
    assert_eq!(n, placed, "the log says it too");
}

#[test]
fn frames_restamped_with_the_led_time_say_so_in_pixhawk_source() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(MavlinkConfig {
        port: "scripted".into(),
        ..Default::default()
    });
    // A link with no clock yet: the first frames know no Pixhawk time at all.
    let (fake, handle) = FakeAutopilot::new();
    let mut f = flight(&cfg, dir.path()).with_autopilot(Box::new(fake), serde_json::json!({}));
    let before = run_frames(&mut f, 5);
    assert!(before.iter().all(|r| r.pixhawk_source == Some(None)));
    // The LED is seen: the logger re-stamps what it wrote.
    let zero_us = -1_000_000.0;
    f.outputs.log.send_blocking(LogMsg::Sync {
        frame_zero_us: zero_us,
        mono_zero_us: zero_us,
    });
    // Then the link's clock comes: later frames carry its time, and say so.
    handle.set_status(LinkStatus {
        clock: Some(ClockOffset {
            offset_us: OFFSET_US,
            uncertainty_us: 300,
            measured_at_us: 0,
            source: OffsetSource::Timesync,
        }),
        ..Default::default()
    });
    let after = run_frames(&mut f, 3);
    let _ = f.finish();
    let (header, rows) = csv_rows(dir.path());
    assert_eq!(rows.len(), before.len() + after.len());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (src, px, t) = (col("pixhawk_source"), col("pixhawk_us"), col("t_us"));
    for row in &rows[..before.len()] {
        let want = (row[t].parse::<f64>().unwrap() - zero_us).round() as i64;
        assert_eq!(row[px].parse::<i64>().unwrap(), want, "re-stamped");
        assert_eq!(&row[src], "led", "{row:?}");
    }
    for row in &rows[before.len()..] {
        assert_eq!(&row[src], "timesync", "{row:?}");
    }
}

/// The vision loop with the link flooded all through the run (a thread of its own pushing garbage
/// and ATTITUDE at thousands a second): every frame stepped and logged, no record dropped, and the
/// flood reached the device. Counts, not times: the instruction cost is scripts/link-cost.sh's.
#[test]
fn a_flooded_link_costs_the_loop_no_frame_and_no_record() {
    let (dev, peer) = device(false);
    peer.push(&bytes(1, &heartbeat()));
    let stop = Arc::new(AtomicBool::new(false));
    let flooder = {
        let (peer, stop) = (peer.clone(), stop.clone());
        std::thread::spawn(move || {
            let garbage: Vec<u8> = (0..300u32).map(|i| (i * 7919 % 251) as u8).collect();
            let mut ms = 1000;
            while !stop.load(Ordering::Relaxed) {
                for _ in 0..20 {
                    let m = MavMessage::ATTITUDE(gimbal::mavlink::dialect::ATTITUDE_DATA {
                        time_boot_ms: ms,
                        ..Default::default()
                    });
                    peer.push(&bytes(1, &m));
                    ms += 1;
                }
                peer.push(&garbage);
                std::thread::sleep(Duration::from_millis(1));
            }
        })
    };
    wait_for(&dev, "the flood", |s| s.attitudes >= 40);
    let before = dev.status();
    let dir = tempfile::tempdir().unwrap();
    let shared = Box::new(SharedDevice(dev.clone()));
    let mut f =
        flight(&config(link_cfg()), dir.path()).with_autopilot(shared, serde_json::json!({}));
    let n = run_frames(&mut f, SAMPLE_FRAMES).len();
    let summary = f.finish();
    stop.store(true, Ordering::Relaxed);
    flooder.join().unwrap();
    let after = dev.status();
    assert_eq!((n, summary.frames), (SAMPLE_FRAMES, SAMPLE_FRAMES as u64));
    assert_eq!(summary.log_dropped, 0, "{summary:?}");
    let (_, rows) = csv_rows(dir.path());
    assert_eq!(rows.len(), SAMPLE_FRAMES, "every frame logged");
    assert!(after.attitudes > before.attitudes, "{before:?} {after:?}");
    assert!(after.frames.garbage_bytes > before.frames.garbage_bytes);
}

/// `[cue] system_id`: the other aircraft's position the link heard is the frames' cue, from the
/// frame after it was heard until it is `max_age_ms` old; with no formation configured, no cue
/// after that. frames.csv says where each cue came from and how old it was.
#[test]
fn the_target_heard_on_the_link_cues_the_frames_until_it_is_stale() {
    use gimbal::mavlink::target::TargetSample;
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(MavlinkConfig {
        port: "scripted".into(),
        ..Default::default()
    });
    cfg.cue.enabled = true;
    cfg.cue.system_id = 2;
    let from_ms = (OFFSET_US / 1000) as u32 - 100;
    let (fake, handle) = fake_with_attitude([0.0; 3], from_ms, from_ms + 3000);
    let mut status = LinkStatus {
        target: Some(TargetSample {
            t_us: 0,
            rel_ned_m: [15.0, 0.0, 0.0],
            rel_vel_m_s: [0.0; 3],
        }),
        ..Default::default()
    };
    status.clock = Some(ClockOffset {
        offset_us: OFFSET_US,
        uncertainty_us: 300,
        measured_at_us: 0,
        source: OffsetSource::Timesync,
    });
    handle.set_status(status);
    let (recs, _) = fly_with(&cfg, dir.path(), fake);
    let max_age = cfg.cue.max_age_ms;
    for (k, r) in recs.iter().enumerate() {
        // Frame k is recorded at 40 k ms on the manual clock, the fix heard at 0.
        let age = 40 * k as u64;
        if k == 0 || age > max_age {
            assert_eq!((r.cue_source, r.cue_x), (None, None), "frame {k}");
            continue;
        }
        assert_eq!(
            (r.cue_source, r.cue_age_ms),
            (Some("mavlink"), Some(age)),
            "frame {k}"
        );
        // 15 m straight ahead of a level vehicle heading north, seen from the gimbal's angles
        // before this frame's command.
        let before = &recs[k - 1];
        let fix = crate::geometry::cue::CueFix {
            rel_ned_m: [15.0, 0.0, 0.0],
            sigma_m: 0.0,
            age_ms: age,
            source: crate::geometry::cue::CueSource::Mavlink,
        };
        let want = crate::geometry::cue::view(
            &fix,
            [0.0; 3],
            (before.pan_deg, before.tilt_deg),
            &cfg.mounting,
            &cfg.camera.lens.at(720, 480),
            None,
            cfg.cue.pose_sigma(),
        )
        .unwrap();
        assert!(
            (f64::from(r.cue_x.unwrap()) - want.x).abs() < 0.01,
            "frame {k}: {want:?}"
        );
        assert!(
            (f64::from(r.cue_y.unwrap()) - want.y).abs() < 0.01,
            "frame {k}: {want:?}"
        );
    }
    let rows = named_rows(dir.path());
    let cued = rows.iter().filter(|r| r["cue_source"] == "mavlink").count();
    assert_eq!(cued as u64, max_age / 40, "{} rows", rows.len());
}
