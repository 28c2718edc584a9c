//! What the MAVLink link costs the flight loop, per frame: `link_cost off|link [FRAMES]`.
//!
//! Runs the flight loop on the bundled sample (tests/data/sunny_sample, 41 frames), on mock servos
//! and no laser, and brackets each `Flight::step` with the qemu instruction counter's markers
//! (`scripts/link-cost.sh` runs it under `qemu-arm -cpu cortex-a8`). `off`: no link. `link`: the
//! real MAVLink device (`gimbal::mavlink::Mavlink`, its own reading thread) on an in-memory link in
//! lockstep with the loop, played by this program as the autopilot: a heartbeat every second,
//! ATTITUDE at 50 Hz, TIMESYNC requests answered with a fixed offset; the loop sends LANDING_TARGET
//! and DEBUG_VECT at the default `mavlink.send_hz`.
//!
//! Inside each bracket: the bytes the autopilot sent during the frame are handed to the link (a
//! UART driver's work), the device's thread decodes them and publishes, the loop steps (poll,
//! interpolation, columns, the ball queued); the thread's sending of what was queued falls in the
//! next bracket. The bracket waits until the thread is back in its read, so all of its work for the
//! frame is counted and none of it races the loop. What the autopilot does (encoding its messages,
//! decoding balltrack's) is outside the brackets. Time is a manual clock moved one frame period
//! (1/30 s) before each step, shared by the loop and the device.
//! Prints one letter per bracket (`F` a frame, `-` anything else) and, on stderr, what went out.

mod support;

use balltrack::config::Config;
use balltrack::flight::{Flight, Step};
use balltrack::frames::DecodeOptions;
use balltrack::icount as roi;
use gimbal::clock::{ManualClock, ManualTime, Timestamp};
use gimbal::mavlink::dialect::{
    MavAutopilot, MavMessage, MavType, ATTITUDE_DATA, HEARTBEAT_DATA, TIMESYNC_DATA,
};
use gimbal::mavlink::frame::{encode_into, FrameDecoder};
use gimbal::mavlink::{Link, MavHeader, Mavlink, MavlinkConfig};
use gimbal::pwm::MockPwm;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};

/// The frame period the clock moves by, µs (the sample is a 30 fps recording).
const FRAME_US: u64 = 33_333;
/// The autopilot's boot clock less the run's, µs.
const OFFSET_US: i64 = 5_000_000;
/// ATTITUDE period, ms (50 Hz).
const ATTITUDE_MS: u64 = 20;

/// The device's side of the lockstep link: a read first says the thread is idle (all it received
/// before is decoded and published), then waits for the next frame's bytes.
struct LockstepLink {
    bytes: Receiver<Vec<u8>>,
    idle: Sender<()>,
    sent: Arc<Mutex<Vec<Vec<u8>>>>,
}

impl Link for LockstepLink {
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let _ = self.idle.send(());
        let b = self
            .bytes
            .recv()
            .map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "autopilot gone"))?;
        let n = b.len().min(buf.len());
        buf[..n].copy_from_slice(&b[..n]);
        Ok(n)
    }

    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        self.sent.lock().unwrap().push(frame.to_vec());
        Ok(())
    }
}

/// The autopilot played by this program.
struct Autopilot {
    bytes: Option<Sender<Vec<u8>>>,
    idle: Receiver<()>,
    sent: Arc<Mutex<Vec<Vec<u8>>>>,
    decoder: FrameDecoder,
    next_attitude_ms: u64,
    out: Vec<u8>,
    received: Vec<gimbal::mavlink::frame::Received>,
    landing_targets: u64,
    debug_vects: u64,
}

impl Autopilot {
    fn queue(&mut self, m: &MavMessage) {
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        let mut v = Vec::new();
        encode_into(h, m, 2, &mut v);
        self.out.extend_from_slice(&v);
    }

    /// What it sends up to local time `now_us`, after reading what balltrack sent.
    fn prepare(&mut self, now_us: u64, frame: u64) {
        for b in std::mem::take(&mut *self.sent.lock().unwrap()) {
            self.decoder.feed(&b, &mut self.received);
        }
        for r in std::mem::take(&mut self.received) {
            match r.message {
                MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                    let sent_us = t.ts1 / 1000;
                    let tc1 = (sent_us + OFFSET_US) * 1000;
                    let answer = TIMESYNC_DATA {
                        tc1,
                        ts1: t.ts1,
                        ..Default::default()
                    };
                    self.queue(&MavMessage::TIMESYNC(answer));
                }
                MavMessage::LANDING_TARGET(_) => self.landing_targets += 1,
                MavMessage::DEBUG_VECT(_) => self.debug_vects += 1,
                _ => {}
            }
        }
        if frame.is_multiple_of(30) {
            self.queue(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                mavtype: MavType::MAV_TYPE_FIXED_WING,
                autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                ..Default::default()
            }));
        }
        let boot_ms = (now_us as i64 + OFFSET_US) as u64 / 1000;
        while self.next_attitude_ms <= boot_ms {
            let t = self.next_attitude_ms as f32 / 1000.0;
            self.queue(&MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: self.next_attitude_ms as u32,
                roll: 0.1 * t.sin(),
                pitch: 0.05,
                yaw: 1.2 + 0.01 * t,
                ..Default::default()
            }));
            self.next_attitude_ms += ATTITUDE_MS;
        }
    }

    /// Hands the frame's bytes to the link (inside the bracket).
    fn deliver(&mut self) {
        if let Some(tx) = &self.bytes {
            let _ = tx.send(std::mem::take(&mut self.out));
        }
    }

    /// Waits until the device's thread is back in its read.
    fn wait_idle(&self) {
        let _ = self.idle.recv();
    }
}

/// The device on a lockstep link, and the autopilot at its other end.
fn device(clock: ManualClock, cfg: &MavlinkConfig) -> (Mavlink, Autopilot) {
    let (btx, brx) = channel();
    let (itx, irx) = channel();
    let sent = Arc::new(Mutex::new(Vec::new()));
    let mut link = Some(LockstepLink {
        bytes: brx,
        idle: itx,
        sent: sent.clone(),
    });
    let opener: gimbal::mavlink::Opener = Box::new(move || {
        link.take()
            .map(|l| Box::new(l) as Box<dyn Link>)
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "opened once"))
    });
    let dev = Mavlink::spawn(opener, Arc::new(clock), cfg.clone()).expect("the device's thread");
    let start_ms = (OFFSET_US / 1000) as u64;
    let ap = Autopilot {
        bytes: Some(btx),
        idle: irx,
        sent,
        decoder: FrameDecoder::new(),
        next_attitude_ms: start_ms - start_ms % ATTITUDE_MS,
        out: Vec::new(),
        received: Vec::new(),
        landing_targets: 0,
        debug_vects: 0,
    };
    ap.wait_idle();
    (dev, ap)
}

fn flight(run_dir: PathBuf, clock: ManualClock) -> (Flight<MockPwm, ManualClock>, Config) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cfg = support::desk_config();
    cfg.mavlink.port = "lockstep".into();
    let source = balltrack::frames::open(
        &root.join("tests/data/sunny_sample"),
        DecodeOptions::default(),
    )
    .expect("the bundled sample");
    let parts = support::desk_parts(&cfg, source, clock, run_dir);
    (Flight::new(parts, &cfg).unwrap(), cfg)
}

fn run(
    f: &mut Flight<MockPwm, ManualClock>,
    time: &ManualTime,
    mut ap: Option<&mut Autopilot>,
    limit: u64,
) -> String {
    let (mut frames, mut kinds, mut steps) = (0u64, String::new(), 0u64);
    while frames < limit {
        let now_us = steps * FRAME_US;
        time.set(Timestamp::from_micros(now_us));
        if let Some(ap) = ap.as_deref_mut() {
            ap.prepare(now_us, steps);
        }
        roi::start();
        if let Some(ap) = ap.as_deref_mut() {
            ap.deliver();
            ap.wait_idle();
        }
        let step = f.step().unwrap();
        roi::stop();
        steps += 1;
        let (letter, more) = match step {
            Step::Frame(_) => ('F', true),
            Step::Skipped | Step::Dropped | Step::Reopening => ('-', true),
            Step::Done | Step::Stopped => ('-', false),
        };
        kinds.push(letter);
        frames += u64::from(letter == 'F');
        if !more {
            break;
        }
    }
    kinds
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_default();
    let limit: u64 = args.next().map_or(41, |n| n.parse().expect("FRAMES"));
    let run_dir = std::env::temp_dir().join(format!("link-cost-{}-{mode}", std::process::id()));
    std::fs::create_dir_all(&run_dir).unwrap();
    let (clock, time) = ManualClock::new();
    let (f, cfg) = flight(run_dir.clone(), clock.clone());
    let (kinds, ap) = match mode.as_str() {
        "off" => {
            let mut f = f;
            let k = run(&mut f, &time, None, limit);
            let _ = f.finish();
            (k, None)
        }
        "link" => {
            let (dev, mut ap) = device(clock, &cfg.mavlink);
            let mut f = f.with_autopilot(Box::new(dev), serde_json::json!({"event": "start"}));
            let k = run(&mut f, &time, Some(&mut ap), limit);
            eprintln!("loop: {:?}", f.link_counts());
            // The autopilot goes away first, so the device's thread leaves its read and can stop.
            ap.bytes = None;
            let _ = f.finish();
            (k, Some(ap))
        }
        other => {
            eprintln!("usage: link_cost off|link [FRAMES] (not {other:?})");
            std::process::exit(2);
        }
    };
    let _ = std::fs::remove_dir_all(&run_dir);
    println!("{kinds}");
    if let Some(mut ap) = ap {
        ap.prepare(0, 1);
        eprintln!(
            "link: the autopilot decoded {} LANDING_TARGET and {} DEBUG_VECT",
            ap.landing_targets, ap.debug_vects
        );
    }
}
