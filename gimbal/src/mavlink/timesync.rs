//! The Pixhawk's boot clock on the run's monotonic clock, from TIMESYNC exchanges and SYSTEM_TIME.
//!
//! A TIMESYNC exchange: balltrack sends its time `t_send` (ns, in `ts1`, with `tc1 = 0`); the
//! autopilot answers with its boot time `tc1` and echoes `ts1`; the answer arrives at `t_recv`. The
//! autopilot read its clock somewhere between the two, so with the round trip `rtt = t_recv - t_send`
//! the offset `pixhawk - local` is `tc1 - (t_send + t_recv) / 2` within ±`rtt / 2`, whatever the
//! delays in each direction. The estimate is the exchange with the smallest round trip among the
//! recent ones (old exchanges are let go, since the two crystals drift apart by tens of ppm).
//!
//! Without TIMESYNC answers (ArduPilot of MAVLink 1 days, a port that does not answer), every
//! message stamped with the boot time (SYSTEM_TIME, ATTITUDE, LOCAL_POSITION_NED,
//! GLOBAL_POSITION_INT: `time_boot_ms`) bounds the offset from below: the message left the autopilot
//! after its stamp and arrived later, so `offset >= stamp - arrival`. The highest of these bounds over
//! the last [`ENVELOPE_WINDOW_US`] (the lower envelope of `arrival - stamp`) is the message that
//! travelled fastest. Above that bound the truth lies within the stamp's rounding (down to the
//! millisecond) and the fastest message's own delay, allowed [`MIN_DELAY_ALLOWANCE_US`]; the
//! estimate is the middle of that interval. Its uncertainty: half the interval, the spread of the
//! per-second best bounds under the highest (how sharply the envelope is pinned: a jittery link
//! whose best second is far above its typical one is not trusted to the best), and the drift the
//! two crystals may have made since the envelope's point was measured. A fixed minimum delay longer
//! than the allowance (a slow serial line's time on the wire: 36 bytes of ATTITUDE take 3 ms at
//! 115200 baud) sits in the estimate as a bias beyond its uncertainty, which TIMESYNC removes.
//!
//! SYSTEM_TIME alone (before the envelope has [`ENVELOPE_MIN`] points) is the coarsest source: its
//! one-way delay is bounded only by an allowance. The best source wins: TIMESYNC, then the boot
//! stamps' envelope, then SYSTEM_TIME; every one of them notices a reboot.
//!
//! A reboot: the autopilot's boot time jumps back, i.e. the offset falls by more than
//! [`REBOOT_JUMP_US`]; the estimator counts it and starts over.

use serde::Serialize;
use std::collections::VecDeque;

/// How many recent exchanges the estimate chooses from.
pub const WINDOW: usize = 8;
/// An offset this much below the current one means the autopilot restarted its clock, µs.
pub const REBOOT_JUMP_US: i64 = 1_000_000;
/// The one-way delay allowed for a SYSTEM_TIME message (its uncertainty adds 1 ms of rounding), µs.
pub const SYSTEM_TIME_DELAY_US: u64 = 20_000;
/// The span of boot stamps the envelope is taken over, µs.
pub const ENVELOPE_WINDOW_US: u64 = 10_000_000;
/// Boot stamps within the window before the envelope is an estimate.
pub const ENVELOPE_MIN: u32 = 8;
/// The relative drift of the two clocks allowed for the envelope point's age, ppm (crystals'
/// tolerances, both sides).
pub const ENVELOPE_DRIFT_PPM: u64 = 50;
/// The delay allowed for the fastest boot-stamped message, from its stamp to its arrival, µs.
pub const MIN_DELAY_ALLOWANCE_US: u64 = 1000;
/// Half the interval above the envelope the truth lies in (the stamp's 1 ms rounding and the
/// allowance), µs.
const ENVELOPE_HALF_US: u64 = (1000 + MIN_DELAY_ALLOWANCE_US) / 2;
/// The envelope's bins, µs: the best bound of each second is kept.
const BIN_US: u64 = 1_000_000;
/// The bins the window spans at most: one per second of it and the second it ends in.
const MAX_BINS: usize = (ENVELOPE_WINDOW_US / BIN_US) as usize + 1;

/// Where an estimate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetSource {
    /// A TIMESYNC round trip.
    Timesync,
    /// SYSTEM_TIME's `time_boot_ms` (no TIMESYNC answer yet).
    SystemTime,
    /// The lower envelope of every boot-stamped message's delay (no TIMESYNC answer).
    BootStamps,
}

/// The Pixhawk's boot clock against the local monotonic clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ClockOffset {
    /// Pixhawk boot time minus local monotonic time, µs: `pixhawk_us = local_us + offset_us`.
    pub offset_us: i64,
    /// Half-width of the interval the true offset lies in, µs.
    pub uncertainty_us: u64,
    /// Local time of the measurement, µs.
    pub measured_at_us: u64,
    /// Its source.
    pub source: OffsetSource,
}

impl ClockOffset {
    /// A local monotonic time on the Pixhawk's boot clock, µs.
    pub fn pixhawk_us(&self, local_us: u64) -> i64 {
        local_us as i64 + self.offset_us
    }
}

/// What one observation did to the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    /// Taken into the estimate.
    Used,
    /// An answer to no request of ours (another node's, or one we already let go): ignored.
    Stray,
    /// The autopilot's clock went back: it rebooted. The estimate starts over from this observation.
    Reboot {
        /// How far the boot time went back, µs.
        jump_us: i64,
    },
}

/// The best lower bound of the offset within one second of arrivals.
#[derive(Debug, Clone, Copy)]
struct Bin {
    index: u64,
    /// `stamp - arrival`, µs.
    bound_us: i64,
    /// The arrival of that message, µs.
    at_us: u64,
    count: u32,
}

/// The lower envelope of `arrival - stamp` over the recent boot stamps.
#[derive(Debug, Default)]
struct Envelope {
    bins: VecDeque<Bin>,
}

impl Envelope {
    fn push(&mut self, bound_us: i64, at_us: u64) {
        let index = at_us / BIN_US;
        match self.bins.back_mut() {
            Some(b) if b.index == index => {
                b.count += 1;
                if bound_us >= b.bound_us {
                    (b.bound_us, b.at_us) = (bound_us, at_us);
                }
            }
            _ => self.bins.push_back(Bin {
                index,
                bound_us,
                at_us,
                count: 1,
            }),
        }
        let oldest = index.saturating_sub(ENVELOPE_WINDOW_US / BIN_US);
        while self.bins.front().is_some_and(|b| b.index < oldest) {
            self.bins.pop_front();
        }
    }

    /// The estimate at local time `now_us`, once there are enough points.
    fn offset(&self, now_us: u64) -> Option<ClockOffset> {
        let count: u32 = self.bins.iter().map(|b| b.count).sum();
        if count < ENVELOPE_MIN {
            return None;
        }
        let best = *self.bins.iter().max_by_key(|b| (b.bound_us, b.at_us))?;
        // On the stack: this runs for every boot-stamped message.
        let mut bounds = [i64::MAX; MAX_BINS];
        for (slot, b) in bounds.iter_mut().zip(&self.bins) {
            *slot = b.bound_us;
        }
        let bounds = &mut bounds[..self.bins.len().min(MAX_BINS)];
        bounds.sort_unstable();
        let median = *bounds.get(bounds.len() / 2)?;
        let spread = best.bound_us.saturating_sub(median).unsigned_abs();
        let age = now_us.saturating_sub(best.at_us);
        Some(ClockOffset {
            offset_us: best.bound_us + ENVELOPE_HALF_US as i64,
            uncertainty_us: ENVELOPE_HALF_US
                + spread
                + (age * ENVELOPE_DRIFT_PPM).div_ceil(1_000_000),
            measured_at_us: best.at_us,
            source: OffsetSource::BootStamps,
        })
    }
}

/// The estimator. Pure: the caller supplies every time.
#[derive(Debug, Default)]
pub struct ClockEstimator {
    exchanges: VecDeque<ClockOffset>,
    coarse: Option<ClockOffset>,
    envelope: Envelope,
    /// Local time of the latest observation, µs.
    latest_us: u64,
    reboots: u64,
}

impl ClockEstimator {
    /// No observation yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Reboots seen so far.
    pub fn reboots(&self) -> u64 {
        self.reboots
    }

    /// The best estimate: the recent TIMESYNC exchange with the smallest round trip, else the
    /// boot stamps' envelope, else the last SYSTEM_TIME.
    pub fn offset(&self) -> Option<ClockOffset> {
        let best = self.exchanges.iter().min_by_key(|o| o.uncertainty_us);
        best.copied()
            .or_else(|| self.envelope.offset(self.latest_us))
            .or(self.coarse)
    }

    /// A TIMESYNC answer: our request's send time `sent_us` (echoed in `ts1`), the autopilot's time
    /// `remote_ns` (`tc1`), and when the answer arrived, `recv_us`, all on their clocks.
    pub fn on_timesync(&mut self, sent_us: u64, remote_ns: i64, recv_us: u64) -> Update {
        if recv_us < sent_us || remote_ns < 0 {
            return Update::Stray;
        }
        let rtt = recv_us - sent_us;
        let mid = sent_us as i64 + (rtt / 2) as i64;
        let o = ClockOffset {
            offset_us: remote_ns / 1000 - mid,
            uncertainty_us: rtt.div_ceil(2),
            measured_at_us: recv_us,
            source: OffsetSource::Timesync,
        };
        let update = self.check_reboot(self.offset(), o.offset_us);
        self.latest_us = self.latest_us.max(recv_us);
        self.exchanges.push_back(o);
        while self.exchanges.len() > WINDOW {
            self.exchanges.pop_front();
        }
        update
    }

    /// A SYSTEM_TIME (or any message's `time_boot_ms`) that arrived at `recv_us`.
    pub fn on_boot_ms(&mut self, time_boot_ms: u32, recv_us: u64) -> Update {
        // It was sent up to the allowed delay before it arrived, and rounded down by up to 1 ms.
        let half = (SYSTEM_TIME_DELAY_US + 1000) / 2;
        let o = ClockOffset {
            offset_us: i64::from(time_boot_ms) * 1000 + half as i64 - recv_us as i64,
            uncertainty_us: half,
            measured_at_us: recv_us,
            source: OffsetSource::SystemTime,
        };
        let update = self.check_reboot(self.offset(), o.offset_us);
        self.push_stamp(time_boot_ms, recv_us);
        self.coarse = Some(o);
        update
    }

    /// Any message's `time_boot_ms` that arrived at `recv_us`, for the envelope (a stamp of 0, which
    /// some senders use for "no time", is ignored).
    pub fn on_boot_stamp(&mut self, time_boot_ms: u32, recv_us: u64) -> Update {
        if time_boot_ms == 0 {
            return Update::Used;
        }
        // Against the stamps' own estimate: a reboot shows in them whatever TIMESYNC says.
        let stamps = self.envelope.offset(self.latest_us).or(self.coarse);
        let bound_us = i64::from(time_boot_ms) * 1000 - recv_us as i64;
        let update = self.check_reboot(stamps, bound_us);
        self.push_stamp(time_boot_ms, recv_us);
        update
    }

    fn push_stamp(&mut self, time_boot_ms: u32, recv_us: u64) {
        if time_boot_ms != 0 {
            let bound_us = i64::from(time_boot_ms) * 1000 - recv_us as i64;
            self.latest_us = self.latest_us.max(recv_us);
            self.envelope.push(bound_us, recv_us);
        }
    }

    /// Starts over if `offset_us` says the boot time went back from the estimate `cur`.
    fn check_reboot(&mut self, cur: Option<ClockOffset>, offset_us: i64) -> Update {
        let Some(cur) = cur else {
            return Update::Used;
        };
        let slack = (cur.uncertainty_us + SYSTEM_TIME_DELAY_US) as i64;
        let jump_us = cur.offset_us - offset_us;
        if jump_us > REBOOT_JUMP_US + slack {
            self.reboots += 1;
            self.exchanges.clear();
            self.coarse = None;
            self.envelope = Envelope::default();
            Update::Reboot { jump_us }
        } else {
            Update::Used
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Pixhawk's clock (ns) at local time `local_us`: `offset_us` ahead, running `drift_ppm` fast.
    fn remote_ns(local_us: u64, offset_us: i64, drift_ppm: f64) -> i64 {
        let t = local_us as f64 * (1.0 + drift_ppm * 1e-6);
        ((t + offset_us as f64) * 1000.0) as i64
    }

    #[test]
    fn a_symmetric_round_trip_gives_the_offset_within_half_of_it() {
        let mut e = ClockEstimator::new();
        let truth = 123_456_789;
        // Sent at 1 s, read by the autopilot 300 µs later, answered 500 µs after that.
        let r = remote_ns(1_000_300, truth, 0.0);
        assert_eq!(e.on_timesync(1_000_000, r, 1_000_800), Update::Used);
        let o = e.offset().unwrap();
        assert_eq!(o.uncertainty_us, 400);
        assert!((o.offset_us - truth).abs() <= 400, "{o:?}");
        assert_eq!(o.source, OffsetSource::Timesync);
    }

    #[test]
    fn the_shortest_recent_round_trip_wins() {
        let mut e = ClockEstimator::new();
        let truth = -5_000_000;
        for (i, rtt) in [9000u64, 1200, 5000, 7000].into_iter().enumerate() {
            let sent = 10_000_000 * (i as u64 + 1);
            // The autopilot reads its clock at the very end: the worst case for the midpoint.
            e.on_timesync(sent, remote_ns(sent + rtt, truth, 0.0), sent + rtt);
        }
        let o = e.offset().unwrap();
        assert_eq!(o.uncertainty_us, 600);
        assert!((o.offset_us - truth).abs() <= 600);
    }

    #[test]
    fn old_exchanges_leave_the_window_so_drift_is_followed() {
        let mut e = ClockEstimator::new();
        let (truth, drift) = (2_000_000, 200.0);
        // One excellent exchange early, then WINDOW ordinary ones 10 s apart.
        e.on_timesync(0, remote_ns(5, truth, drift), 10);
        let mut last = 0;
        for i in 1..=WINDOW as u64 {
            let sent = i * 10_000_000;
            let mid = sent + 250;
            e.on_timesync(sent, remote_ns(mid, truth, drift), sent + 500);
            last = mid;
        }
        let o = e.offset().unwrap();
        let now_truth = remote_ns(last, truth, drift) / 1000 - last as i64;
        assert!(
            o.uncertainty_us >= 250,
            "the early exchange should be gone: {o:?}"
        );
        assert!(
            (o.offset_us - now_truth).abs() <= 20_000,
            "{o:?} vs {now_truth}"
        );
    }

    #[test]
    fn an_answer_from_before_its_request_is_stray() {
        let mut e = ClockEstimator::new();
        assert_eq!(e.on_timesync(2_000, 1_000_000, 1_000), Update::Stray);
        assert!(e.offset().is_none());
    }

    #[test]
    fn system_time_serves_until_timesync_answers() {
        let mut e = ClockEstimator::new();
        e.on_boot_ms(60_000, 10_000_000);
        let coarse = e.offset().unwrap();
        assert_eq!(coarse.source, OffsetSource::SystemTime);
        // Sent 10 ms before it arrived: the Pixhawk read 60.010 s when we read 10 s.
        let truth = 50_000_000 + 10_000;
        assert!((coarse.offset_us - truth).abs() <= coarse.uncertainty_us as i64);
        e.on_timesync(11_000_000, remote_ns(11_000_100, truth, 0.0), 11_000_200);
        assert_eq!(e.offset().unwrap().source, OffsetSource::Timesync);
    }

    /// A deterministic jitter in [0, max_us): a linear congruential sequence.
    fn jitter(i: u64, max_us: u64) -> u64 {
        (i.wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407)
            >> 33)
            % max_us
    }

    #[test]
    fn boot_stamps_with_jitter_give_the_offset_within_their_stated_uncertainty() {
        let mut e = ClockEstimator::new();
        let (truth, drift) = (7_654_321i64, 40.0);
        // ATTITUDE at 50 Hz for 12 s, each stamped when read and delayed by 0.2 to 8.2 ms.
        let mut worst = 0i64;
        for i in 0..600u64 {
            let sent = 1_000_000 + i * 20_000;
            let stamp_ms = (remote_ns(sent, truth, drift) / 1_000_000) as u32;
            let recv = sent + 200 + jitter(i, 8000);
            e.on_boot_stamp(stamp_ms, recv);
            if i < ENVELOPE_MIN as u64 - 1 {
                assert!(e.offset().is_none());
                continue;
            }
            let o = e.offset().unwrap();
            assert_eq!(o.source, OffsetSource::BootStamps);
            let now_truth = remote_ns(recv, truth, drift) / 1000 - recv as i64;
            let err = o.offset_us - now_truth;
            if i > 100 {
                worst = worst.max(err.abs());
                assert!(
                    err.abs() <= o.uncertainty_us as i64 + 200,
                    "{i}: {err} {o:?}"
                );
            }
        }
        assert!(worst <= 1000, "worst {worst} us");
    }

    #[test]
    fn the_envelope_beats_system_time_and_timesync_beats_the_envelope() {
        let mut e = ClockEstimator::new();
        let truth = 3_000_000i64;
        e.on_boot_ms(((10_000_000 + truth) / 1000) as u32, 10_002_000);
        assert_eq!(e.offset().unwrap().source, OffsetSource::SystemTime);
        for i in 1..=ENVELOPE_MIN as u64 {
            let t = 10_000_000 + i * 100_000;
            e.on_boot_stamp(((t as i64 + truth) / 1000) as u32, t + 300 + i * 50);
        }
        let o = e.offset().unwrap();
        assert_eq!(o.source, OffsetSource::BootStamps);
        assert!(
            (o.offset_us - truth).abs() <= o.uncertainty_us as i64,
            "{o:?}"
        );
        let r = remote_ns(12_000_100, truth, 0.0);
        e.on_timesync(12_000_000, r, 12_000_200);
        assert_eq!(e.offset().unwrap().source, OffsetSource::Timesync);
    }

    #[test]
    fn old_boot_stamps_leave_the_envelope_and_its_age_widens_the_uncertainty() {
        let mut e = ClockEstimator::new();
        let slow = |e: &mut ClockEstimator, t: u64| e.on_boot_stamp(((t - 5000) / 1000) as u32, t);
        // One message that travelled fast, then slow ones only, for longer than the window.
        e.on_boot_stamp(1000, 1_000_000);
        for i in 1..=40u64 {
            slow(&mut e, 1_000_000 + i * 500_000);
        }
        let o = e.offset().unwrap();
        let half = ENVELOPE_HALF_US as i64;
        assert_eq!(o.offset_us, -5000 + half, "the fast one has left: {o:?}");
        assert_eq!(o.uncertainty_us, ENVELOPE_HALF_US, "{o:?}");
        // Another fast one: the estimate, and as it ages, its uncertainty grows.
        e.on_boot_stamp(21_000, 21_000_000);
        let fresh = e.offset().unwrap();
        assert_eq!(fresh.offset_us, half);
        for i in 1..=10u64 {
            slow(&mut e, 21_000_000 + i * 500_000);
        }
        let aged = e.offset().unwrap();
        assert_eq!(aged.offset_us, half);
        let drift = 5_000_000 * ENVELOPE_DRIFT_PPM / 1_000_000;
        assert_eq!(
            aged.uncertainty_us,
            fresh.uncertainty_us + drift,
            "{fresh:?} {aged:?}"
        );
    }

    #[test]
    fn a_boot_time_that_jumps_back_is_a_reboot_and_the_estimate_starts_over() {
        let mut e = ClockEstimator::new();
        e.on_timesync(1_000_000, remote_ns(1_000_100, 300_000_000, 0.0), 1_000_200);
        e.on_boot_ms(301_000, 1_000_500);
        assert_eq!(e.reboots(), 0);
        // Rebooted: 2 s after boot at local 400 s.
        let r = e.on_boot_ms(2_000, 400_000_000);
        assert!(
            matches!(r, Update::Reboot { jump_us } if jump_us > 290_000_000),
            "{r:?}"
        );
        assert_eq!(e.reboots(), 1);
        let o = e.offset().unwrap();
        assert_eq!(o.source, OffsetSource::SystemTime);
        assert!((o.offset_us - (2_000_000 - 400_000_000)).abs() <= o.uncertainty_us as i64);
        // The next exchange on the new clock is no second reboot.
        let u = e.on_timesync(
            401_000_000,
            remote_ns(401_000_100, -398_000_000, 0.0),
            401_000_200,
        );
        assert_eq!(u, Update::Used);
        assert_eq!(e.reboots(), 1);
    }
}
