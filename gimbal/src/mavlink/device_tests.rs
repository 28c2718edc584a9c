//! The device against a scripted link: every fault case, and the clock through the thread.

use super::*;
use crate::clock::MonotonicClock;
use crate::mavlink::frame::FrameDecoder;
use crate::mavlink::link::{ScriptedLink, ScriptedPeer};
use crate::mavlink::OffsetSource;
use ::mavlink::dialects::common::{ATTITUDE_DATA, LOCAL_POSITION_NED_DATA, SYSTEM_TIME_DATA};
use std::time::Instant;

const WAIT: Duration = Duration::from_secs(5);

fn cfg() -> MavlinkConfig {
    MavlinkConfig {
        system_id: 1,
        timesync_ms: 20,
        heartbeat_ms: 50,
        silence_ms: 200,
        reopen_ms: 20,
        ..Default::default()
    }
}

fn frame(sys: u8, m: &MavMessage) -> Vec<u8> {
    let h = MavHeader {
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

fn attitude(ms: u32) -> MavMessage {
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: ms,
        roll: 0.25,
        ..Default::default()
    })
}

fn system_time(ms: u32) -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_boot_ms: ms,
        ..Default::default()
    })
}

/// A device on a scripted link that opens once; later opens fail as an unplugged device does.
fn start(c: MavlinkConfig) -> (Mavlink, ScriptedPeer, Arc<MonotonicClock>, Arc<Mutex<u32>>) {
    let (link, peer) = ScriptedLink::new(Duration::from_millis(5));
    let mut link = Some(link);
    let opens = Arc::new(Mutex::new(0u32));
    let counter = opens.clone();
    let opener: Opener = Box::new(move || {
        *counter.lock().unwrap() += 1;
        match link.take() {
            Some(l) => Ok(Box::new(l) as Box<dyn Link>),
            None => Err(io::Error::new(io::ErrorKind::NotFound, "no such device")),
        }
    });
    let clock = Arc::new(MonotonicClock::default());
    let dev = Mavlink::spawn(opener, clock.clone(), c).unwrap();
    (dev, peer, clock, opens)
}

fn wait_for(dev: &Mavlink, what: &str, ok: impl Fn(&LinkStatus) -> bool) -> LinkStatus {
    let give_up = Instant::now() + WAIT;
    loop {
        let s = dev.status();
        if ok(&s) {
            return s;
        }
        assert!(Instant::now() < give_up, "never saw {what}: {s:#?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// What the device sent, decoded.
fn sent_messages(peer: &ScriptedPeer) -> Vec<MavMessage> {
    let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
    for f in peer.take_sent() {
        d.feed(&f, &mut out);
    }
    out.into_iter().map(|r| r.message).collect()
}

#[test]
fn an_absent_port_is_counted_said_once_and_retried_without_blocking() {
    let opener: Opener = Box::new(|| Err(io::Error::new(io::ErrorKind::NotFound, "gone")));
    let clock = Arc::new(MonotonicClock::default());
    let t0 = Instant::now();
    let dev = Mavlink::spawn(opener, clock, cfg()).unwrap();
    let s = wait_for(&dev, "three failed opens", |s| s.faults.open_failures >= 3);
    assert!(!s.open);
    let events = dev.take_events();
    let said = events
        .iter()
        .filter(|e| matches!(e, LinkEvent::OpenFailed { error, .. } if error.contains("gone")))
        .count();
    assert_eq!(said, 1, "{events:?}");
    let t = Instant::now();
    let _ = dev.status();
    assert!(t.elapsed() < Duration::from_millis(100));
    assert!(t0.elapsed() < WAIT);
}

#[test]
fn heartbeat_clock_and_attitude_come_through_the_thread() {
    let (dev, peer, clock, _) = start(cfg());
    let truth_us: i64 = 987_654_321;
    let give_up = Instant::now() + WAIT;
    let mut answered = 0;
    let mut ms = 1000;
    while answered < 5 {
        assert!(
            Instant::now() < give_up,
            "no TIMESYNC requests: {:?}",
            dev.status()
        );
        for m in sent_messages(&peer) {
            if let MavMessage::TIMESYNC(t) = m {
                // The autopilot reads its clock now: the truth on the local clock, plus the offset.
                let remote = (clock.now().as_micros() as i64 + truth_us) * 1000;
                peer.push(&frame(1, &timesync(remote, t.ts1)));
                answered += 1;
            }
        }
        peer.push(&frame(1, &heartbeat()));
        peer.push(&frame(1, &attitude(ms)));
        ms += 20;
        std::thread::sleep(Duration::from_millis(5));
    }
    let s = wait_for(&dev, "the clock", |s| s.timesync_answers >= 5);
    let c = s.clock.unwrap();
    assert_eq!(c.source, OffsetSource::Timesync);
    assert!(
        (c.offset_us - truth_us).abs() <= c.uncertainty_us as i64,
        "{c:?} against {truth_us}"
    );
    assert_eq!(s.system_id, Some(1));
    assert!(s.heartbeats >= 5 && !s.silent);
    assert!(s.attitudes >= 5 && s.attitude_hz > 0.0, "{s:?}");
    let mut samples = Vec::new();
    dev.drain_attitude(&mut samples);
    assert!(samples.len() >= 5);
    assert!(samples.iter().all(|a| (a.roll_rad - 0.25).abs() < 1e-6));
    std::thread::sleep(Duration::from_millis(120));
    let hb = sent_messages(&peer)
        .into_iter()
        .filter(|m| matches!(m, MavMessage::HEARTBEAT(h) if h.mavtype == MavType::MAV_TYPE_ONBOARD_CONTROLLER))
        .count();
    assert!(hb >= 1, "balltrack sends its own heartbeat");
}

#[test]
fn the_autopilots_timesync_request_is_answered_with_our_time() {
    let (dev, peer, clock, _) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    peer.push(&frame(1, &timesync(0, 42)));
    let give_up = Instant::now() + WAIT;
    loop {
        let answer = sent_messages(&peer).into_iter().find_map(|m| match m {
            MavMessage::TIMESYNC(t) if t.ts1 == 42 => Some(t.tc1),
            _ => None,
        });
        if let Some(tc1) = answer {
            let now_ns = clock.now().as_micros() as i64 * 1000;
            assert!(tc1 > 0 && tc1 <= now_ns, "{tc1} vs {now_ns}");
            break;
        }
        assert!(Instant::now() < give_up, "no answer: {:?}", dev.status());
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn silence_is_counted_once_and_the_heartbeat_after_it_is_said() {
    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    wait_for(&dev, "a heartbeat", |s| s.heartbeats == 1 && !s.silent);
    let s = wait_for(&dev, "silence", |s| s.silent);
    assert_eq!(s.faults.silences, 1);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(dev.status().faults.silences, 1, "one silence, counted once");
    peer.push(&frame(1, &heartbeat()));
    wait_for(&dev, "the heartbeat back", |s| {
        !s.silent && s.heartbeats == 2
    });
    let events = dev.take_events();
    let kinds: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Heartbeat { .. } => Some("heartbeat"),
            LinkEvent::Silent { .. } => Some("silent"),
            _ => None,
        })
        .collect();
    assert_eq!(kinds, vec!["heartbeat", "silent", "heartbeat"]);
}

#[test]
fn garbage_is_counted_and_the_frames_between_it_still_count() {
    let (dev, peer, _, _) = start(cfg());
    let noise: Vec<u8> = (0..500u32).map(|i| (i * 7919 % 251) as u8).collect();
    for _ in 0..3 {
        peer.push(&noise);
        peer.push(&frame(1, &heartbeat()));
    }
    let s = wait_for(&dev, "three heartbeats", |s| s.heartbeats == 3);
    assert!(s.frames.garbage_bytes >= 1000, "{:?}", s.frames);
}

#[test]
fn another_system_id_is_ignored_counted_and_said_once() {
    let (dev, peer, _, _) = start(cfg());
    for _ in 0..4 {
        peer.push(&frame(7, &heartbeat()));
        peer.push(&frame(7, &attitude(5)));
    }
    peer.push(&frame(1, &heartbeat()));
    let s = wait_for(&dev, "the right heartbeat", |s| s.heartbeats == 1);
    assert_eq!(s.faults.wrong_system, 8);
    assert_eq!(s.attitudes, 0);
    let wrong: Vec<_> = dev
        .take_events()
        .into_iter()
        .filter(|e| matches!(e, LinkEvent::WrongSystem { system_id: 7, .. }))
        .collect();
    assert_eq!(wrong.len(), 1);
}

#[test]
fn with_no_configured_id_the_first_autopilot_heartbeat_decides() {
    let (dev, peer, _, _) = start(MavlinkConfig {
        system_id: 0,
        ..cfg()
    });
    peer.push(&frame(3, &attitude(5)));
    peer.push(&frame(3, &heartbeat()));
    peer.push(&frame(4, &heartbeat()));
    let s = wait_for(&dev, "the lock", |s| s.faults.wrong_system == 1);
    assert_eq!(s.system_id, Some(3));
    assert_eq!(s.faults.before_heartbeat, 1);
}

#[test]
fn a_reboot_mid_flight_is_counted_and_keeps_what_was_already_taken() {
    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    peer.push(&frame(1, &system_time(600_000)));
    peer.push(&frame(1, &attitude(600_010)));
    wait_for(&dev, "the first boot", |s| {
        s.attitudes == 1 && s.clock.is_some()
    });
    let mut before = Vec::new();
    dev.drain_attitude(&mut before);
    let first_events = dev.take_events();
    peer.push(&frame(1, &system_time(1_500)));
    peer.push(&frame(1, &attitude(1_510)));
    let s = wait_for(&dev, "the reboot", |s| {
        s.faults.reboots == 1 && s.attitudes == 2
    });
    // The new boot's clock: 1.5 s after boot now, not 600 s.
    assert!(s.clock.unwrap().offset_us < 2_000_000, "{:?}", s.clock);
    let mut after = Vec::new();
    dev.drain_attitude(&mut after);
    assert_eq!((before.len(), before[0].boot), (1, 0));
    assert_eq!((after.len(), after[0].boot), (1, 1));
    assert!(first_events
        .iter()
        .any(|e| matches!(e, LinkEvent::Heartbeat { .. })));
    let reboot = dev
        .take_events()
        .into_iter()
        .any(|e| matches!(e, LinkEvent::Reboot { jump_us, .. } if jump_us > 590_000_000));
    assert!(reboot);
}

#[test]
fn a_port_that_fails_is_counted_and_reopened() {
    let (dev, peer, _, opens) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    wait_for(&dev, "a heartbeat", |s| s.heartbeats == 1);
    peer.fail(io::ErrorKind::BrokenPipe);
    let s = wait_for(&dev, "the failure", |s| {
        s.faults.port_errors == 1 && s.faults.open_failures >= 1
    });
    assert!(!s.open);
    assert_eq!(s.heartbeats, 1, "what came before the failure is kept");
    assert!(*opens.lock().unwrap() >= 2, "reopened");
    assert!(dev
        .take_events()
        .iter()
        .any(|e| matches!(e, LinkEvent::PortFailed { .. })));
}

#[test]
fn a_flooded_link_loses_no_frame_and_never_holds_up_the_reader_of_the_status() {
    let (dev, peer, _, _) = start(cfg());
    let one = frame(1, &heartbeat());
    let chunk: Vec<u8> = one.iter().copied().cycle().take(one.len() * 50).collect();
    let mut slowest = Duration::ZERO;
    for _ in 0..40 {
        peer.push(&chunk);
        let t = Instant::now();
        let _ = dev.status();
        slowest = slowest.max(t.elapsed());
    }
    let s = wait_for(&dev, "every heartbeat", |s| s.heartbeats == 2000);
    assert_eq!(s.frames.garbage_bytes, 0);
    assert!(
        slowest < Duration::from_millis(50),
        "status() took {slowest:?}"
    );
}

#[test]
fn attitude_nobody_drains_is_bounded_and_the_newest_kept() {
    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    let n = ATTITUDE_QUEUE as u32 + 88;
    for i in 0..n {
        peer.push(&frame(1, &attitude(1000 + i)));
    }
    let s = wait_for(&dev, "every attitude", |s| s.attitudes == u64::from(n));
    assert_eq!(s.faults.attitude_dropped, 88);
    let mut got = Vec::new();
    dev.drain_attitude(&mut got);
    assert_eq!(got.len(), ATTITUDE_QUEUE);
    assert_eq!(got.last().map(|a| a.time_boot_ms), Some(1000 + n - 1));
}

#[test]
fn a_reboot_shown_first_by_attitude_files_its_samples_under_the_new_boot() {
    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    peer.push(&frame(1, &system_time(600_000)));
    peer.push(&frame(1, &attitude(600_010)));
    wait_for(&dev, "the first boot", |s| {
        s.attitudes == 1 && s.clock.is_some()
    });
    peer.push(&frame(1, &attitude(1_510)));
    peer.push(&frame(1, &system_time(1_520)));
    peer.push(&frame(1, &attitude(1_530)));
    let s = wait_for(&dev, "the new boot", |s| s.attitudes == 3);
    assert_eq!(s.faults.reboots, 1, "one reboot, not one per source");
    let mut got = Vec::new();
    dev.drain_attitude(&mut got);
    let boots: Vec<_> = got.iter().map(|a| a.boot).collect();
    assert_eq!(boots, vec![0, 1, 1]);
}

fn position(ms: u32, north: f32) -> MavMessage {
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: ms,
        x: north,
        y: -3.0,
        z: -25.0,
        vx: 2.0,
        ..Default::default()
    })
}

#[test]
fn local_positions_are_queued_with_the_attitude_bounded_and_taken_by_one_poll() {
    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame(1, &heartbeat()));
    peer.push(&frame(1, &attitude(1000)));
    let n = POSITION_QUEUE as u32 + 5;
    for i in 0..n {
        peer.push(&frame(1, &position(1000 + i, i as f32)));
    }
    // Another system's position is not the vehicle's.
    peer.push(&frame(7, &position(5000, 99.0)));
    let s = wait_for(&dev, "every position", |s| {
        s.positions == u64::from(n) && s.faults.wrong_system >= 1
    });
    assert_eq!(s.faults.position_dropped, 5);
    let last = s.position.unwrap();
    assert_eq!(last.time_boot_ms, 1000 + n - 1);
    assert_eq!(last.ned_m, [f64::from(n - 1), -3.0, -25.0]);
    assert_eq!(last.velocity_m_s, [2.0, 0.0, 0.0]);
    let (mut status, mut news) = (LinkStatus::default(), News::default());
    let give_up = Instant::now() + WAIT;
    while !dev.try_poll(&mut status, &mut news) {
        assert!(Instant::now() < give_up, "the slot stayed busy");
    }
    assert_eq!(news.position.len(), POSITION_QUEUE);
    assert_eq!(news.attitude.len(), 1);
    assert_eq!(news.position[0].time_boot_ms, 1005, "the oldest dropped");
    assert_eq!(status.positions, u64::from(n));
}

fn frame_v1(sys: u8, m: &MavMessage) -> Vec<u8> {
    let h = MavHeader {
        system_id: u32::from(sys),
        component_id: 1,
        sequence: 0,
    };
    let mut v = Vec::new();
    assert_eq!(encode_into(h, m, 1, &mut v), None);
    v
}

/// The versions of the frames the device sent from now until it has sent `n`, with their messages.
fn next_sent(peer: &ScriptedPeer, n: usize) -> Vec<(u8, MavMessage)> {
    let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
    let give_up = Instant::now() + WAIT;
    while out.len() < n {
        assert!(Instant::now() < give_up, "only {} frames sent", out.len());
        for f in peer.take_sent() {
            d.feed(&f, &mut out);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(d.stats().garbage_bytes, 0, "{:?}", d.stats());
    out.into_iter().map(|r| (r.version, r.message)).collect()
}

fn versions_said(dev: &Mavlink) -> Vec<u8> {
    let events = dev.take_events();
    events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Version { sending, .. } => Some(*sending),
            _ => None,
        })
        .collect()
}

#[test]
fn in_auto_balltrack_answers_in_the_version_of_the_autopilots_heartbeats() {
    let (dev, peer, _, _) = start(cfg());
    assert!(next_sent(&peer, 2).iter().all(|(v, _)| *v == 2), "2 first");
    peer.push(&frame_v1(1, &heartbeat()));
    wait_for(&dev, "the switch to 1", |s| {
        s.autopilot_version == Some(1) && s.sending_version == 1
    });
    // Everything encoded before the switch is out by now: what follows is all MAVLink 1.
    let _ = peer.take_sent();
    let sent = next_sent(&peer, 4);
    assert!(sent.iter().all(|(v, _)| *v == 1), "{sent:?}");
    let kinds = |m: &MavMessage| matches!(m, MavMessage::HEARTBEAT(_) | MavMessage::TIMESYNC(_));
    assert!(sent.iter().all(|(_, m)| kinds(m)), "{sent:?}");
    peer.push(&frame(1, &heartbeat()));
    let s = wait_for(&dev, "the switch back to 2", |s| s.sending_version == 2);
    assert_eq!(s.autopilot_version, Some(2));
    assert_eq!(versions_said(&dev), vec![1, 2], "each change said once");
    assert_eq!((s.frames.frames_v1, s.frames.frames_v2), (1, 1));
}

#[test]
fn a_set_version_holds_whatever_the_autopilot_speaks() {
    for (version, sends) in [(LinkVersion::V1, 1), (LinkVersion::V2, 2)] {
        let (dev, peer, _, _) = start(MavlinkConfig { version, ..cfg() });
        let other = if sends == 1 {
            frame(1, &heartbeat())
        } else {
            frame_v1(1, &heartbeat())
        };
        peer.push(&other);
        let s = wait_for(&dev, "the heartbeat", |s| s.heartbeats == 1);
        assert_eq!(
            (s.autopilot_version, s.sending_version),
            (Some(3 - sends), sends)
        );
        let _ = peer.take_sent();
        assert!(next_sent(&peer, 3).iter().all(|(v, _)| *v == sends));
        assert_eq!(versions_said(&dev), Vec::<u8>::new());
    }
}

/// `try_send` never waits (the frame loop must not), so it refuses while the link's thread holds
/// the lock; a test that needs every message queued offers it again.
fn send_when_free(dev: &Mavlink, message: MavMessage) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while !dev.try_send(message.clone()) {
        assert!(Instant::now() < deadline, "the link stayed locked for 5 s");
        std::thread::sleep(Duration::from_micros(200));
    }
}

#[test]
fn in_mavlink_1_what_needs_2_is_counted_and_said_once_per_message() {
    use ::mavlink::dialects::common::{LANDING_TARGET_DATA, ODOMETRY_DATA};
    let (dev, peer, _, _) = start(MavlinkConfig {
        version: LinkVersion::V1,
        ..cfg()
    });
    let target = MavMessage::LANDING_TARGET(LANDING_TARGET_DATA {
        angle_x: 0.25,
        x: 3.0,
        ..Default::default()
    });
    for _ in 0..3 {
        send_when_free(&dev, MavMessage::ODOMETRY(ODOMETRY_DATA::default()));
        send_when_free(&dev, target.clone());
    }
    let s = wait_for(&dev, "six sends", |s| s.faults.needs_v2 == 6);
    assert_eq!(s.sending_version, 1);
    let said: Vec<_> = dev
        .take_events()
        .into_iter()
        .filter_map(|e| match e {
            LinkEvent::NeedsV2 {
                message_id,
                dropped,
                ..
            } => Some((message_id, dropped)),
            _ => None,
        })
        .collect();
    assert_eq!(said, vec![(331, true), (149, false)]);
    let targets: Vec<_> = sent_messages(&peer)
        .into_iter()
        .filter(|m| !matches!(m, MavMessage::HEARTBEAT(_) | MavMessage::TIMESYNC(_)))
        .collect();
    assert_eq!(
        targets.len(),
        3,
        "the LANDING_TARGETs went, the ODOMETRYs did not"
    );
    assert!(targets.iter().all(|m| matches!(m,
        MavMessage::LANDING_TARGET(t) if t.angle_x == 0.25 && t.x == 0.0)));
}

fn global(ms: u32, lat_e7: i32) -> MavMessage {
    use ::mavlink::dialects::common::GLOBAL_POSITION_INT_DATA;
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: ms,
        lat: lat_e7,
        lon: 85_456_000,
        alt: 548_000,
        vx: 500,
        ..Default::default()
    })
}

fn positions_said(dev: &Mavlink) -> Vec<PositionFrom> {
    let events = dev.take_events();
    events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::PositionFrom { from, .. } => Some(*from),
            _ => None,
        })
        .collect()
}

#[test]
fn global_positions_go_about_the_first_fix_then_home_and_give_way_to_local_position_ned() {
    use ::mavlink::dialects::common::HOME_POSITION_DATA;
    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame_v1(1, &heartbeat()));
    peer.push(&frame_v1(1, &global(1000, 473_977_000)));
    let s = wait_for(&dev, "the first fix", |s| s.positions == 1);
    assert_eq!(s.position_from, Some(PositionFrom::FirstFix));
    assert_eq!(s.position.unwrap().ned_m, [0.0, 0.0, 0.0]);
    assert_eq!(s.position.unwrap().velocity_m_s, [5.0, 0.0, 0.0]);
    // Home 0.001° south and 60 m below the fix: the vehicle 111 m north of it, 60 m up.
    let home = MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: 473_967_000,
        longitude: 85_456_000,
        altitude: 488_000,
        ..Default::default()
    });
    peer.push(&frame_v1(1, &home));
    peer.push(&frame_v1(1, &global(1100, 473_977_000)));
    let s = wait_for(&dev, "about home", |s| s.positions == 2);
    assert_eq!(s.position_from, Some(PositionFrom::HomePosition));
    let ned = s.position.unwrap().ned_m;
    assert!(
        (ned[0] - 111.2).abs() < 0.1 && ned[1].abs() < 1e-6,
        "{ned:?}"
    );
    assert!((ned[2] + 60.0).abs() < 0.01, "{ned:?}");
    peer.push(&frame(1, &position(1200, 7.0)));
    peer.push(&frame_v1(1, &global(1300, 473_987_000)));
    let s = wait_for(&dev, "the global one counted", |s| s.global_positions == 3);
    assert_eq!(
        s.positions, 3,
        "the last GLOBAL_POSITION_INT is not a sample"
    );
    assert_eq!(s.position_from, Some(PositionFrom::LocalPositionNed));
    assert_eq!(s.position.unwrap().ned_m, [7.0, -3.0, -25.0]);
    use PositionFrom::*;
    assert_eq!(
        positions_said(&dev),
        vec![FirstFix, HomePosition, LocalPositionNed]
    );
}

/// The other aircraft's GLOBAL_POSITION_INT, over MAVLink 1 as the 2015 Pixhawks send it, is the
/// cue's: placed relative to ours, not counted as a wrong system; without `target_system_id` it is
/// another system's message as before.
#[test]
fn the_target_aircrafts_position_is_taken_relative_to_ours() {
    let mut c = cfg();
    c.target_system_id = 2;
    let (dev, peer, _, _) = start(c);
    peer.push(&frame_v1(1, &heartbeat()));
    peer.push(&frame_v1(2, &heartbeat()));
    peer.push(&frame_v1(2, &global(900, 473_979_000)));
    let s = wait_for(&dev, "the target counted", |s| s.target_positions == 1);
    assert_eq!(s.target, None, "no fix of our own yet");
    peer.push(&frame_v1(1, &global(1000, 473_977_000)));
    peer.push(&frame_v1(2, &global(1000, 473_979_000)));
    let s = wait_for(&dev, "the target placed", |s| s.target.is_some());
    assert_eq!(s.faults.wrong_system, 0, "{:?}", s.faults);
    let t = s.target.unwrap();
    // 0.0002 degrees north at 47.4 degrees: 22.24 m, less what we flew north at 5 m/s meanwhile.
    let flown = 5.0 * (t.t_us - s.position.unwrap().t_local_us) as f64 / 1e6;
    assert!((t.rel_ned_m[0] + flown - 22.24).abs() < 0.05, "{t:?}");
    // The earth curves 0.04 mm away over 22 m.
    assert!(
        t.rel_ned_m[1].abs() < 1e-6 && t.rel_ned_m[2].abs() < 1e-3,
        "{t:?}"
    );
    assert_eq!(t.rel_vel_m_s, [0.0; 3], "both fly north at 5 m/s");
    assert_eq!(s.positions, 1, "the target's fix is not our position");

    let (dev, peer, _, _) = start(cfg());
    peer.push(&frame_v1(1, &heartbeat()));
    peer.push(&frame_v1(1, &global(1000, 473_977_000)));
    peer.push(&frame_v1(2, &global(1000, 473_979_000)));
    let s = wait_for(&dev, "the other system counted", |s| {
        s.faults.wrong_system == 1
    });
    assert_eq!((s.target_positions, s.target), (0, None));
}
