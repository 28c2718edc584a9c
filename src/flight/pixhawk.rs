//! The autopilot link in the loop (`[mavlink]`): per frame, without waiting, it takes what the link
//! received (the Pixhawk clock estimate, ATTITUDE and LOCAL_POSITION_NED samples, fault events),
//! puts the frame on the Pixhawk's boot clock, interpolates the attitude and the vehicle's position
//! there, fills the link's columns of the frame's record, and at `send_hz` queues the ball for the
//! autopilot ([`super::ball_msg`]).
//!
//! The frame's local time: a camera stamps frames on the run's clock; a replay's stamps are the
//! recording's, put on the run's clock by where each pass started. Events and figures go to
//! `mavlink.jsonl` through the logger (and to stderr), so nothing here touches a file.

use super::autopilot::Autopilot;
use super::ball_msg::{self, BallReport};
use super::logger::{LogMsg, LogQueue};
use crate::geometry::Located;
use crate::record::FrameRecord;
use gimbal::mavlink::attitude::{Attitude, AttitudeHistory};
use gimbal::mavlink::position::PositionHistory;
use gimbal::mavlink::target::TargetSample;
use gimbal::mavlink::ClockReference;
use gimbal::mavlink::{ClockOffset, LinkStatus, MavlinkConfig, News, OffsetSource};
use serde::Serialize;

/// ATTITUDE (and LOCAL_POSITION_NED) samples kept for interpolation (20 s at 50 Hz).
const HISTORY: usize = 1000;

/// The loop's own counters of the link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LoopCounts {
    /// Frames whose poll found the device's slot busy (its news came with a later frame).
    pub polls_missed: u64,
    /// Frames put on the Pixhawk clock by the link.
    pub frames_timed: u64,
    /// Frames with the link's clock but no attitude around their time.
    pub frames_without_attitude: u64,
    /// Frames with an attitude but no LOCAL_POSITION_NED around their time (their inertial
    /// position takes the vehicle at the origin).
    pub frames_without_position: u64,
    /// Ball reports queued for sending.
    pub reports_sent: u64,
    /// Ball reports that could not be queued (the slot busy).
    pub reports_missed: u64,
}

/// What the link says about one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameLink {
    /// The frame's time on the run's clock, µs.
    pub local_us: u64,
    /// The clock estimate, when there is one.
    pub clock: Option<ClockOffset>,
    /// The attitude at the frame's Pixhawk time, and whether it was carried past the newest sample.
    pub attitude: Option<(Attitude, bool)>,
    /// The vehicle's position there (north, east, down from the autopilot's local origin, m), and
    /// whether it was carried past the newest sample by its velocity.
    pub vehicle_ned_m: Option<([f64; 3], bool)>,
    /// The other aircraft relative to this one, newest heard (`[cue] system_id`).
    pub target: Option<TargetSample>,
}

impl FrameLink {
    /// The frame's Pixhawk boot time, µs.
    pub fn pixhawk_us(&self) -> Option<i64> {
        self.clock.map(|c| c.pixhawk_us(self.local_us))
    }

    /// The attitude as `locate` takes it: roll, pitch, yaw in degrees.
    pub fn rpy_deg(&self) -> Option<[f64; 3]> {
        self.attitude.map(|(a, _)| {
            [
                a.roll_rad.to_degrees(),
                a.pitch_rad.to_degrees(),
                a.yaw_rad.to_degrees(),
            ]
        })
    }

    /// The vehicle's position, when the link gave one.
    pub fn ned_m(&self) -> Option<[f64; 3]> {
        self.vehicle_ned_m.map(|(p, _)| p)
    }
}

fn from(carried: bool) -> &'static str {
    if carried {
        "carried"
    } else {
        "interpolated"
    }
}

/// The link's state in the loop.
pub struct PixhawkLink {
    dev: Box<dyn Autopilot>,
    cfg: MavlinkConfig,
    /// Frames are stamped on the run's clock (a camera), not a recording's.
    on_run_clock: bool,
    /// The run's clock less the frames' for this pass of a replay, µs.
    replay_offset_us: Option<i64>,
    status: LinkStatus,
    news: News,
    history: AttitudeHistory,
    positions: PositionHistory,
    last_clock: Option<ClockOffset>,
    next_report_us: u64,
    counts: LoopCounts,
    log: LogQueue,
}

impl PixhawkLink {
    /// The link's state around the device `dev`; `start` is the first line of `mavlink.jsonl`.
    pub fn new(
        dev: Box<dyn Autopilot>,
        cfg: &MavlinkConfig,
        on_run_clock: bool,
        log: LogQueue,
        start: serde_json::Value,
    ) -> PixhawkLink {
        log.send_blocking(LogMsg::Mavlink(start.to_string()));
        PixhawkLink {
            dev,
            cfg: cfg.clone(),
            on_run_clock,
            replay_offset_us: None,
            status: LinkStatus::default(),
            news: News {
                attitude: Vec::with_capacity(gimbal::mavlink::device::ATTITUDE_QUEUE),
                position: Vec::with_capacity(gimbal::mavlink::device::POSITION_QUEUE),
                events: Vec::new(),
            },
            history: AttitudeHistory::new(HISTORY, cfg.attitude_gap_ms),
            positions: PositionHistory::new(HISTORY, cfg.attitude_gap_ms),
            last_clock: None,
            next_report_us: 0,
            counts: LoopCounts::default(),
            log,
        }
    }

    /// A new pass of the source: a replay's stamps start over.
    pub fn new_pass(&mut self) {
        self.replay_offset_us = None;
    }

    /// The loop's counters.
    pub fn counts(&self) -> LoopCounts {
        self.counts
    }

    /// Takes the link's news (never waiting) and places the frame captured at `t_us` (frames'
    /// clock), logged at `now_us` (run's clock), on the Pixhawk clock and attitude.
    pub fn frame(&mut self, t_us: i64, now_us: u64) -> FrameLink {
        self.poll();
        let local_us = if self.on_run_clock {
            t_us.max(0) as u64
        } else {
            let off = *self.replay_offset_us.get_or_insert(now_us as i64 - t_us);
            (t_us + off).max(0) as u64
        };
        let clock = self.status.clock;
        let gap_ms = self.cfg.attitude_gap_ms;
        let px = clock.map(|c| c.pixhawk_us(local_us));
        let attitude = px.and_then(|t| self.history.at_or_ahead(t, gap_ms).ok());
        let vehicle_ned_m = px.and_then(|t| self.positions.at_or_ahead(t, gap_ms).ok());
        if clock.is_some() {
            self.counts.frames_timed += 1;
            if attitude.is_none() {
                self.counts.frames_without_attitude += 1;
            } else if vehicle_ned_m.is_none() {
                self.counts.frames_without_position += 1;
            }
        }
        FrameLink {
            local_us,
            clock,
            attitude,
            vehicle_ned_m,
            target: self.status.target,
        }
    }

    fn poll(&mut self) {
        if !self.dev.poll(&mut self.status, &mut self.news) {
            self.counts.polls_missed += 1;
            return;
        }
        for s in self.news.attitude.drain(..) {
            self.history.push(s);
        }
        for p in self.news.position.drain(..) {
            self.positions.push(p);
        }
        for e in self.news.events.drain(..) {
            let line = serde_json::to_string(&e).unwrap_or_default();
            eprintln!("balltrack: mavlink: {line}");
            self.log.send(LogMsg::Mavlink(line));
        }
        if self.status.clock != self.last_clock {
            self.last_clock = self.status.clock;
            if let Some(c) = self.last_clock {
                let v = serde_json::json!({"event": "clock", "t_us": self.status.t_us, "clock": c});
                self.log.send(LogMsg::Mavlink(v.to_string()));
            }
        }
    }

    /// Fills the link's columns of `rec` (and `pixhawk_us` when the link is the source), with the
    /// LED's Pixhawk time zero (frames' clock) when known and the ball located with the attitude.
    pub fn fill(
        &self,
        rec: &mut FrameRecord,
        f: &FrameLink,
        led_zero_us: Option<f64>,
        located: Option<&Located>,
    ) {
        let link_us = f.pixhawk_us();
        let led_us = rec.pixhawk_us;
        let link_first = self.cfg.clock_reference == ClockReference::Mavlink;
        let use_link = link_us.is_some() && (link_first || led_zero_us.is_none());
        if use_link {
            rec.pixhawk_us = link_us;
        }
        rec.pixhawk_source = Some(match (use_link, led_us.is_some(), f.clock) {
            (true, _, Some(c)) => Some(source_name(c.source)),
            (false, true, _) => Some("led"),
            _ => None,
        });
        rec.link_pixhawk_us = Some(link_us);
        rec.link_uncertainty_us = Some(f.clock.map(|c| c.uncertainty_us));
        rec.led_minus_link_us = Some(led_us.zip(link_us).map(|(l, k)| l - k));
        let rpy = f.rpy_deg();
        rec.roll_deg = Some(rpy.map(|a| a[0]));
        rec.pitch_deg = Some(rpy.map(|a| a[1]));
        rec.yaw_deg = Some(rpy.map(|a| a[2]));
        rec.attitude_from = Some(f.attitude.map(|(_, carried)| from(carried)));
        let placed = located.filter(|_| f.attitude.is_some());
        let moved = f.vehicle_ned_m.filter(|_| placed.is_some());
        rec.position_from = Some(moved.map(|(_, carried)| from(carried)));
        let v = |i: usize| Some(placed.map(|l| l.vehicle.mean[i]));
        let n = |i: usize| Some(placed.map(|l| l.inertial.mean[i]));
        (rec.vehicle_n_m, rec.vehicle_e_m, rec.vehicle_d_m) = (v(0), v(1), v(2));
        (rec.north_m, rec.east_m, rec.down_m) = (n(0), n(1), n(2));
    }

    /// Queues the ball for the autopilot when a report is due (`send_hz`) at `now_us`.
    pub fn report(&mut self, now_us: u64, f: &FrameLink, ball: Option<BallReport>) {
        let Some(ball) = ball else { return };
        if self.cfg.send_hz <= 0.0 || now_us < self.next_report_us {
            return;
        }
        self.next_report_us = now_us + (1e6 / self.cfg.send_hz) as u64;
        let time_us = f.pixhawk_us().map_or(f.local_us, |t| t.max(0) as u64);
        let time_boot_ms = (time_us / 1000) as u32;
        let mut all = true;
        for m in ball_msg::messages(&ball, time_us, time_boot_ms, self.cfg.position_as) {
            all &= self.dev.send(m);
        }
        if all {
            self.counts.reports_sent += 1;
        } else {
            self.counts.reports_missed += 1;
        }
    }

    /// The run is over: the last news, then the link's figures as the last line of `mavlink.jsonl`.
    pub fn finish(&mut self) {
        self.poll();
        let v = serde_json::json!({
            "event": "final",
            "status": self.status,
            "loop": self.counts,
            "attitude_out_of_order": self.history.out_of_order(),
            "position_out_of_order": self.positions.out_of_order(),
        });
        eprintln!(
            "balltrack: mavlink: {} heartbeats, {} reboots, {} frames on the link's clock ({} without attitude), {} ball reports sent",
            self.status.heartbeats,
            self.status.faults.reboots,
            self.counts.frames_timed,
            self.counts.frames_without_attitude,
            self.counts.reports_sent
        );
        self.log.send_blocking(LogMsg::Mavlink(v.to_string()));
    }
}

fn source_name(s: OffsetSource) -> &'static str {
    match s {
        OffsetSource::Timesync => "timesync",
        OffsetSource::SystemTime => "system_time",
        OffsetSource::BootStamps => "boot_stamps",
    }
}
