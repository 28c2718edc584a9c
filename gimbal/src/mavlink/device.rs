//! The MAVLink device: a reading thread over a [`Link`], and the handle the flight loop reads.
//!
//! The thread owns the link. It sends a HEARTBEAT (as an onboard computer) and a TIMESYNC request
//! on their periods, answers the autopilot's TIMESYNC requests, decodes what arrives and publishes
//! it into a slot shared with the [`Mavlink`] handle: the status (copied out by [`Mavlink::status`]),
//! the ATTITUDE and LOCAL_POSITION_NED samples (bounded queues, [`Mavlink::drain_attitude`]) and the
//! events ([`Mavlink::take_events`]); [`Mavlink::try_poll`] takes all of it without waiting. The handle's calls only take the slot's lock, which the thread holds
//! for copies, never across a read or a write.

use super::attitude::AttitudeSample;
use super::frame::{encode_into, FrameDecoder, FrameStats, NeedsV2, Received};
use super::global::{GeoPoint, GlobalFrame, PositionFrom};
use super::link::Link;
use super::position::PositionSample;
use super::target::{Formation, TargetSample};
use super::timesync::{ClockEstimator, ClockOffset, Update};
use super::{LinkVersion, MavlinkConfig};
use crate::clock::{Clock, Timestamp};
use ::mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, GLOBAL_POSITION_INT_DATA,
    HEARTBEAT_DATA, TIMESYNC_DATA,
};
use ::mavlink::MavHeader;
use serde::Serialize;
use std::collections::{BTreeSet, VecDeque};
use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

/// balltrack's component id: MAV_COMP_ID_ONBOARD_COMPUTER.
pub const OWN_COMPONENT_ID: u8 = 191;
/// How long one read waits before the thread looks at its timers and its stop flag.
pub const READ_TIMEOUT: Duration = Duration::from_millis(10);
/// ATTITUDE samples kept for the flight loop (10 s at 50 Hz); older ones are dropped, counted.
pub const ATTITUDE_QUEUE: usize = 512;
/// LOCAL_POSITION_NED samples kept for the flight loop, as many as ATTITUDE; older ones are dropped,
/// counted.
pub const POSITION_QUEUE: usize = ATTITUDE_QUEUE;
/// Events kept until taken; beyond, dropped and counted.
pub const EVENT_QUEUE: usize = 1024;
/// Messages from the caller waiting to be sent; beyond, the oldest is dropped and counted.
pub const OUTBOX: usize = 16;
/// TIMESYNC requests remembered while awaiting their answers.
const PENDING_REQUESTS: usize = 8;
/// The span over which the ATTITUDE rate is measured, µs.
const RATE_SPAN_US: u64 = 2_000_000;

/// Opens the link; called again after it failed (or never opened), every `reopen_ms`.
pub type Opener = Box<dyn FnMut() -> io::Result<Box<dyn Link>> + Send>;

/// Fault counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Faults {
    /// Attempts to open the port that failed (absent device, no permission).
    pub open_failures: u64,
    /// Reads or writes that failed on an open port (unplugged); the port is then reopened.
    pub port_errors: u64,
    /// Times the link went silent (no heartbeat for `silence_ms`).
    pub silences: u64,
    /// Messages from a system id other than the autopilot's, ignored.
    pub wrong_system: u64,
    /// Messages before the autopilot's first heartbeat (when its system id is not configured), ignored.
    pub before_heartbeat: u64,
    /// TIMESYNC answers to no request of ours, ignored.
    pub stray_timesync: u64,
    /// Autopilot reboots (its boot time jumped back).
    pub reboots: u64,
    /// ATTITUDE samples dropped because the queue was full (nobody drained it).
    pub attitude_dropped: u64,
    /// LOCAL_POSITION_NED samples dropped because the queue was full.
    pub position_dropped: u64,
    /// Events dropped because nobody took them.
    pub events_dropped: u64,
    /// Messages from the caller dropped because the outbox was full (the link too slow for them).
    pub outbox_dropped: u64,
    /// Messages sent in MAVLink 1 that needed 2: an id over 255 (not sent) or set extension
    /// fields (sent without them).
    pub needs_v2: u64,
}

/// What the link sees, at one moment.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkStatus {
    /// Local time of this status, µs.
    pub t_us: u64,
    /// Whether the port is open.
    pub open: bool,
    /// The autopilot's system id (configured, or taken from its first heartbeat).
    pub system_id: Option<u8>,
    /// The MAVLink version of the autopilot's last heartbeat.
    pub autopilot_version: Option<u8>,
    /// The MAVLink version balltrack sends in now.
    pub sending_version: u8,
    /// Heartbeats received from it.
    pub heartbeats: u64,
    /// Local time of the last one, µs.
    pub last_heartbeat_us: Option<u64>,
    /// No heartbeat for `silence_ms` (counted from the start when none has come yet).
    pub silent: bool,
    /// The Pixhawk boot clock's offset, when known.
    pub clock: Option<ClockOffset>,
    /// TIMESYNC requests sent.
    pub timesync_sent: u64,
    /// TIMESYNC answers taken into the estimate.
    pub timesync_answers: u64,
    /// ATTITUDE messages received.
    pub attitudes: u64,
    /// Their rate over the last 2 s, Hz.
    pub attitude_hz: f64,
    /// The latest one.
    pub attitude: Option<AttitudeSample>,
    /// Position samples taken (LOCAL_POSITION_NED, else GLOBAL_POSITION_INT in a local frame).
    pub positions: u64,
    /// GLOBAL_POSITION_INT messages received (used only without LOCAL_POSITION_NED).
    pub global_positions: u64,
    /// Where the positions come from.
    pub position_from: Option<PositionFrom>,
    /// The latest one.
    pub position: Option<PositionSample>,
    /// GLOBAL_POSITION_INT messages from the other aircraft (`target_system_id`).
    pub target_positions: u64,
    /// The newest of them relative to this vehicle (none before a fix of both).
    pub target: Option<TargetSample>,
    /// The framing counters.
    pub frames: FrameStats,
    /// The fault counters.
    pub faults: Faults,
}

/// Something the log should say, once, when it happens.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum LinkEvent {
    /// The port opened.
    Opened {
        /// Local time, µs.
        t_us: u64,
    },
    /// Opening failed (said once until the port opens again).
    OpenFailed {
        /// Local time, µs.
        t_us: u64,
        /// The OS error.
        error: String,
    },
    /// The open port failed; it will be reopened.
    PortFailed {
        /// Local time, µs.
        t_us: u64,
        /// The OS error.
        error: String,
    },
    /// The first heartbeat from the autopilot (or the first after silence).
    Heartbeat {
        /// Local time, µs.
        t_us: u64,
        /// Its system id.
        system_id: u8,
    },
    /// No heartbeat for `silence_ms`.
    Silent {
        /// Local time, µs.
        t_us: u64,
    },
    /// Messages from another system id (said once per id).
    WrongSystem {
        /// Local time, µs.
        t_us: u64,
        /// The id heard.
        system_id: u8,
    },
    /// A message that MAVLink 1 cannot carry whole (said once per message id and kind).
    NeedsV2 {
        /// Local time, µs.
        t_us: u64,
        /// The message id.
        message_id: u32,
        /// True: its id is over 255 and it was not sent; false: sent without its extensions.
        dropped: bool,
    },
    /// The version balltrack sends in changed (to the one of the autopilot's heartbeats).
    Version {
        /// Local time, µs.
        t_us: u64,
        /// The version now sent.
        sending: u8,
    },
    /// The positions' source (or the origin of GLOBAL_POSITION_INT's local frame) changed.
    PositionFrom {
        /// Local time, µs.
        t_us: u64,
        /// The new source.
        from: PositionFrom,
    },
    /// The autopilot rebooted.
    Reboot {
        /// Local time, µs.
        t_us: u64,
        /// How far its boot time went back, µs.
        jump_us: i64,
    },
}

/// What the link received since the flight loop last took it.
#[derive(Debug, Default)]
pub struct News {
    /// ATTITUDE samples, in arrival order.
    pub attitude: Vec<AttitudeSample>,
    /// LOCAL_POSITION_NED samples, in arrival order.
    pub position: Vec<PositionSample>,
    /// Events, in order.
    pub events: Vec<LinkEvent>,
}

#[derive(Debug, Default)]
struct Shared {
    status: LinkStatus,
    attitude: VecDeque<AttitudeSample>,
    position: VecDeque<PositionSample>,
    events: Vec<LinkEvent>,
    outbox: VecDeque<MavMessage>,
    outbox_dropped: u64,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The device handle. Dropping it stops the thread.
pub struct Mavlink {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Mavlink {
    /// Starts the reading thread. It opens the link itself (and reopens it after a failure), so an
    /// absent device is a counted fault, not an error here.
    ///
    /// # Errors
    /// The thread could not be spawned.
    pub fn spawn(opener: Opener, clock: Arc<dyn Clock>, cfg: MavlinkConfig) -> io::Result<Mavlink> {
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let mut reader = Reader::new(opener, clock, cfg, shared.clone());
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("mavlink".into())
            .spawn(move || reader.run(&flag))?;
        Ok(Mavlink {
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// What the link sees now.
    pub fn status(&self) -> LinkStatus {
        lock(&self.shared).status.clone()
    }

    /// The events since the last call.
    pub fn take_events(&self) -> Vec<LinkEvent> {
        std::mem::take(&mut lock(&self.shared).events)
    }

    /// Moves the ATTITUDE samples received since the last call onto `out`.
    pub fn drain_attitude(&self, out: &mut Vec<AttitudeSample>) {
        out.extend(lock(&self.shared).attitude.drain(..));
    }

    /// The flight loop's call, which never waits: when the reading thread is not inside the slot
    /// right now, copies the status into `status`, moves the samples and events received since the
    /// last call onto `news`, and returns true; else leaves both alone and returns false (nothing
    /// is lost: the next call gets it).
    pub fn try_poll(&self, status: &mut LinkStatus, news: &mut News) -> bool {
        let Ok(mut s) = self.shared.try_lock() else {
            return false;
        };
        status.clone_from(&s.status);
        news.attitude.extend(s.attitude.drain(..));
        news.position.extend(s.position.drain(..));
        news.events.append(&mut s.events);
        true
    }

    /// Queues a message for the reading thread to send (with balltrack's ids) within one read
    /// timeout; never waits. Returns false when the slot was busy (the message is not queued); a
    /// full outbox drops its oldest message, counted in `faults.outbox_dropped`.
    pub fn try_send(&self, message: MavMessage) -> bool {
        let Ok(mut s) = self.shared.try_lock() else {
            return false;
        };
        if s.outbox.len() >= OUTBOX {
            s.outbox.pop_front();
            s.outbox_dropped += 1;
        }
        s.outbox.push_back(message);
        true
    }
}

impl Drop for Mavlink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The reading thread's state.
struct Reader {
    opener: Opener,
    clock: Arc<dyn Clock>,
    cfg: MavlinkConfig,
    shared: Arc<Mutex<Shared>>,
    link: Option<Box<dyn Link>>,
    decoder: FrameDecoder,
    estimator: ClockEstimator,
    status: LinkStatus,
    /// Send times (µs) of the TIMESYNC requests awaiting answers.
    pending: VecDeque<u64>,
    attitude_times: VecDeque<u64>,
    wrong_ids: BTreeSet<u8>,
    /// The messages already said to need MAVLink 2 (id, and whether they were dropped).
    needs_v2_said: BTreeSet<(u32, bool)>,
    open_failed_said: bool,
    next_open_us: u64,
    next_heartbeat_us: u64,
    next_timesync_us: u64,
    started_us: u64,
    sequence: u8,
    received: Vec<Received>,
    global: GlobalFrame,
    formation: Formation,
    out: Vec<u8>,
    events: Vec<LinkEvent>,
    attitude: Vec<AttitudeSample>,
    position: Vec<PositionSample>,
}

impl Reader {
    fn new(
        opener: Opener,
        clock: Arc<dyn Clock>,
        cfg: MavlinkConfig,
        shared: Arc<Mutex<Shared>>,
    ) -> Reader {
        let started_us = clock.now().as_micros();
        let status = LinkStatus {
            system_id: (cfg.system_id != 0).then_some(cfg.system_id),
            sending_version: if cfg.version == LinkVersion::V1 { 1 } else { 2 },
            ..Default::default()
        };
        Reader {
            opener,
            clock,
            cfg,
            shared,
            link: None,
            decoder: FrameDecoder::new(),
            estimator: ClockEstimator::new(),
            status,
            pending: VecDeque::new(),
            attitude_times: VecDeque::new(),
            wrong_ids: BTreeSet::new(),
            needs_v2_said: BTreeSet::new(),
            open_failed_said: false,
            next_open_us: 0,
            next_heartbeat_us: 0,
            next_timesync_us: 0,
            started_us,
            sequence: 0,
            received: Vec::new(),
            global: GlobalFrame::new(),
            formation: Formation::new(),
            out: Vec::with_capacity(300),
            events: Vec::new(),
            attitude: Vec::new(),
            position: Vec::new(),
        }
    }

    fn now_us(&self) -> u64 {
        self.clock.now().as_micros()
    }

    fn run(&mut self, stop: &AtomicBool) {
        let mut buf = [0u8; 2048];
        while !stop.load(Ordering::SeqCst) {
            if self.link.is_none() && !self.try_open() {
                self.publish();
                let t = self.clock.now() + READ_TIMEOUT;
                self.clock.sleep_until(t);
                continue;
            }
            self.send_due();
            self.send_outbox();
            let got = match self.link.as_mut() {
                Some(l) => l.recv(&mut buf),
                None => Ok(0),
            };
            match got {
                Ok(n) => {
                    let t = self.now_us();
                    self.on_bytes(&buf[..n], t);
                }
                Err(e) => self.port_failed(&e),
            }
            self.check_silence();
            self.publish();
        }
    }

    /// Opens the link if it is time to try; true when it is open.
    fn try_open(&mut self) -> bool {
        let now = self.now_us();
        if now < self.next_open_us {
            return false;
        }
        match (self.opener)() {
            Ok(link) => {
                self.link = Some(link);
                self.open_failed_said = false;
                self.status.open = true;
                self.events.push(LinkEvent::Opened { t_us: now });
                true
            }
            Err(e) => {
                self.status.faults.open_failures += 1;
                if !self.open_failed_said {
                    self.open_failed_said = true;
                    let error = e.to_string();
                    self.events.push(LinkEvent::OpenFailed { t_us: now, error });
                }
                self.next_open_us = now + self.cfg.reopen_ms * 1000;
                false
            }
        }
    }

    fn port_failed(&mut self, e: &io::Error) {
        let now = self.now_us();
        self.status.faults.port_errors += 1;
        self.status.open = false;
        self.link = None;
        self.pending.clear();
        let error = e.to_string();
        self.events.push(LinkEvent::PortFailed { t_us: now, error });
        self.next_open_us = now + self.cfg.reopen_ms * 1000;
    }

    fn send(&mut self, message: &MavMessage) {
        let header = MavHeader {
            system_id: u32::from(self.cfg.own_system_id),
            component_id: OWN_COMPONENT_ID,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let version = self.status.sending_version;
        if let Some(n) = encode_into(header, message, version, &mut self.out) {
            self.needs_v2(n);
        }
        if self.out.is_empty() {
            return;
        }
        let failed = match self.link.as_mut() {
            Some(l) => l.send(&self.out).err(),
            None => None,
        };
        if let Some(e) = failed {
            self.port_failed(&e);
        }
    }

    fn needs_v2(&mut self, n: NeedsV2) {
        self.status.faults.needs_v2 += 1;
        let (message_id, dropped) = match n {
            NeedsV2::MessageId(id) => (id, true),
            NeedsV2::Extensions(id) => (id, false),
        };
        if self.needs_v2_said.insert((message_id, dropped)) {
            let t_us = self.now_us();
            self.events.push(LinkEvent::NeedsV2 {
                t_us,
                message_id,
                dropped,
            });
        }
    }

    fn send_due(&mut self) {
        let now = self.now_us();
        if now >= self.next_heartbeat_us {
            self.next_heartbeat_us = now + self.cfg.heartbeat_ms * 1000;
            self.send(&own_heartbeat());
        }
        if self.link.is_some() && self.now_us() >= self.next_timesync_us {
            let sent = self.now_us();
            self.next_timesync_us = sent + self.cfg.timesync_ms * 1000;
            self.send(&timesync(0, sent as i64 * 1000));
            self.pending.push_back(sent);
            while self.pending.len() > PENDING_REQUESTS {
                self.pending.pop_front();
            }
            self.status.timesync_sent += 1;
        }
    }

    /// Sends what the caller queued (taken out of the slot first: no lock across a write).
    fn send_outbox(&mut self) {
        let queued = std::mem::take(&mut lock(&self.shared).outbox);
        for m in &queued {
            if self.link.is_none() {
                break;
            }
            self.send(m);
        }
    }

    fn on_bytes(&mut self, bytes: &[u8], t_us: u64) {
        if bytes.is_empty() {
            return;
        }
        let mut received = std::mem::take(&mut self.received);
        self.decoder.feed(bytes, &mut received);
        for r in received.drain(..) {
            self.on_message(r, t_us);
        }
        self.received = received;
        self.status.frames = self.decoder.stats();
    }

    /// Whether a message from `sys` is the autopilot's; counts and reports it when not.
    fn is_autopilot(&mut self, sys: u8, message: &MavMessage, t_us: u64) -> bool {
        if self.status.system_id.is_none() {
            if let MavMessage::HEARTBEAT(h) = message {
                if h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID {
                    self.status.system_id = Some(sys);
                    return true;
                }
            }
            self.status.faults.before_heartbeat += 1;
            return false;
        }
        if self.status.system_id == Some(sys) {
            return true;
        }
        self.status.faults.wrong_system += 1;
        if self.wrong_ids.insert(sys) {
            let ev = LinkEvent::WrongSystem {
                t_us,
                system_id: sys,
            };
            self.events.push(ev);
        }
        false
    }

    fn on_message(&mut self, r: Received, t_us: u64) {
        let sys = u8::try_from(r.header.system_id).unwrap_or(u8::MAX);
        if sys != 0 && sys == self.cfg.target_system_id {
            self.on_target(&r.message, t_us);
            return;
        }
        if !self.is_autopilot(sys, &r.message, t_us) {
            return;
        }
        match r.message {
            MavMessage::HEARTBEAT(_) => self.on_heartbeat(sys, r.version, t_us),
            MavMessage::TIMESYNC(ts) => self.on_timesync(ts.tc1, ts.ts1, t_us),
            MavMessage::SYSTEM_TIME(st) => {
                let u = self.estimator.on_boot_ms(st.time_boot_ms, t_us);
                self.on_clock_update(u, t_us);
            }
            MavMessage::ATTITUDE(a) => self.on_attitude(AttitudeSample::new(&a, t_us), t_us),
            MavMessage::LOCAL_POSITION_NED(p) => {
                self.on_boot_stamp(p.time_boot_ms, t_us);
                self.position_from(PositionFrom::LocalPositionNed, t_us);
                self.on_position(PositionSample::new(&p, t_us));
            }
            MavMessage::GLOBAL_POSITION_INT(g) => self.on_global(&g, t_us),
            MavMessage::HOME_POSITION(h) => {
                let at = GeoPoint::new(h.latitude, h.longitude, h.altitude);
                self.offer_origin(at, PositionFrom::HomePosition, t_us);
            }
            MavMessage::GPS_GLOBAL_ORIGIN(o) => {
                let at = GeoPoint::new(o.latitude, o.longitude, o.altitude);
                self.offer_origin(at, PositionFrom::GpsGlobalOrigin, t_us);
            }
            _ => {}
        }
    }

    /// A GLOBAL_POSITION_INT: a clock stamp always, a position sample only while the autopilot
    /// sends no LOCAL_POSITION_NED (its own local frame is the one to keep).
    fn on_global(&mut self, g: &GLOBAL_POSITION_INT_DATA, t_us: u64) {
        self.on_boot_stamp(g.time_boot_ms, t_us);
        self.status.global_positions += 1;
        self.formation.own(g, t_us);
        if self.status.position_from == Some(PositionFrom::LocalPositionNed) {
            return;
        }
        if let Some(p) = self.global.sample(g, t_us) {
            if let Some((_, from)) = self.global.origin() {
                self.position_from(from, t_us);
            }
            self.on_position(p);
        }
    }

    /// A message of the other aircraft: its GLOBAL_POSITION_INT, relative to ours, is the cue's
    /// (its other messages, its heartbeat included, are not the autopilot's and not counted as
    /// faults).
    fn on_target(&mut self, message: &MavMessage, t_us: u64) {
        if let MavMessage::GLOBAL_POSITION_INT(g) = message {
            self.status.target_positions += 1;
            if let Some(s) = self.formation.target(g, t_us) {
                self.status.target = Some(s);
            }
        }
    }

    fn on_position(&mut self, mut p: PositionSample) {
        p.boot = self.estimator.reboots() as u32;
        self.status.positions += 1;
        self.status.position = Some(p);
        self.position.push(p);
    }

    /// An origin for GLOBAL_POSITION_INT's frame; reported when positions come from it now.
    fn offer_origin(&mut self, at: GeoPoint, from: PositionFrom, t_us: u64) {
        let took = self.global.set_origin(at, from);
        let global = self
            .status
            .position_from
            .is_some_and(|f| f != PositionFrom::LocalPositionNed);
        if took && global {
            self.position_from(from, t_us);
        }
    }

    fn position_from(&mut self, from: PositionFrom, t_us: u64) {
        if self.status.position_from != Some(from) {
            self.status.position_from = Some(from);
            self.events.push(LinkEvent::PositionFrom { t_us, from });
        }
    }

    fn on_heartbeat(&mut self, sys: u8, version: u8, t_us: u64) {
        self.status.autopilot_version = Some(version);
        if self.cfg.version == LinkVersion::Auto && self.status.sending_version != version {
            self.status.sending_version = version;
            let ev = LinkEvent::Version {
                t_us,
                sending: version,
            };
            self.events.push(ev);
        }
        let first = self.status.heartbeats == 0 || self.status.silent;
        self.status.heartbeats += 1;
        self.status.last_heartbeat_us = Some(t_us);
        self.status.silent = false;
        if first {
            let ev = LinkEvent::Heartbeat {
                t_us,
                system_id: sys,
            };
            self.events.push(ev);
        }
    }

    fn on_timesync(&mut self, tc1: i64, ts1: i64, t_us: u64) {
        if tc1 == 0 {
            // The autopilot asks our time: answer with it, echoing its own.
            let now = self.now_us() as i64 * 1000;
            self.send(&timesync(now, ts1));
            return;
        }
        let sent_us = (ts1 / 1000) as u64;
        let Some(i) = self.pending.iter().position(|&s| s == sent_us) else {
            self.status.faults.stray_timesync += 1;
            return;
        };
        self.pending.remove(i);
        match self.estimator.on_timesync(sent_us, tc1, t_us) {
            Update::Stray => self.status.faults.stray_timesync += 1,
            u => {
                self.status.timesync_answers += 1;
                self.on_clock_update(u, t_us);
            }
        }
    }

    fn on_clock_update(&mut self, u: Update, t_us: u64) {
        if let Update::Reboot { jump_us } = u {
            self.status.faults.reboots = self.estimator.reboots();
            self.events.push(LinkEvent::Reboot { t_us, jump_us });
        }
        self.status.clock = self.estimator.offset();
    }

    /// A boot stamp for the clock; a reboot it shows is seen before its sample is filed.
    fn on_boot_stamp(&mut self, time_boot_ms: u32, t_us: u64) {
        let u = self.estimator.on_boot_stamp(time_boot_ms, t_us);
        self.on_clock_update(u, t_us);
    }

    fn on_attitude(&mut self, mut a: AttitudeSample, t_us: u64) {
        self.on_boot_stamp(a.time_boot_ms, t_us);
        a.boot = self.estimator.reboots() as u32;
        self.status.attitudes += 1;
        self.status.attitude = Some(a);
        self.attitude.push(a);
        self.attitude_times.push_back(t_us);
        while self
            .attitude_times
            .front()
            .is_some_and(|&t| t + RATE_SPAN_US < t_us)
        {
            self.attitude_times.pop_front();
        }
        let n = self.attitude_times.len();
        let span = t_us.saturating_sub(self.attitude_times.front().copied().unwrap_or(t_us));
        self.status.attitude_hz = if n >= 2 && span > 0 {
            (n - 1) as f64 * 1e6 / span as f64
        } else {
            0.0
        };
    }

    fn check_silence(&mut self) {
        let now = self.now_us();
        let since = self.status.last_heartbeat_us.unwrap_or(self.started_us);
        if !self.status.silent && now.saturating_sub(since) > self.cfg.silence_ms * 1000 {
            self.status.silent = true;
            self.status.faults.silences += 1;
            self.events.push(LinkEvent::Silent { t_us: now });
        }
    }

    /// Copies the status, samples and events into the shared slot.
    fn publish(&mut self) {
        self.status.t_us = self.now_us();
        let mut s = lock(&self.shared);
        let faults = &mut self.status.faults;
        faults.attitude_dropped += bounded(&mut s.attitude, &mut self.attitude, ATTITUDE_QUEUE);
        faults.position_dropped += bounded(&mut s.position, &mut self.position, POSITION_QUEUE);
        for e in self.events.drain(..) {
            if s.events.len() >= EVENT_QUEUE {
                self.status.faults.events_dropped += 1;
            } else {
                s.events.push(e);
            }
        }
        self.status.faults.outbox_dropped = s.outbox_dropped;
        s.status.clone_from(&self.status);
    }
}

/// Moves `new` onto the back of `queue`, dropping the oldest beyond `cap`; returns how many it dropped.
fn bounded<T>(queue: &mut VecDeque<T>, new: &mut Vec<T>, cap: usize) -> u64 {
    queue.extend(new.drain(..));
    let over = queue.len().saturating_sub(cap);
    queue.drain(..over);
    over as u64
}

fn own_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn timesync(tc1: i64, ts1: i64) -> MavMessage {
    MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1,
        ts1,
        ..Default::default()
    })
}

impl LinkStatus {
    /// Its time on the local clock.
    pub fn at(&self) -> Timestamp {
        Timestamp::from_micros(self.t_us)
    }
}

#[cfg(test)]
#[path = "device_tests.rs"]
mod tests;
