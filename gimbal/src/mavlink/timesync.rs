//! The Pixhawk's boot clock on the run's monotonic clock, from TIMESYNC exchanges and SYSTEM_TIME.
//!
//! A TIMESYNC exchange: balltrack sends its time `t_send` (ns, in `ts1`, with `tc1 = 0`); the
//! autopilot answers with its boot time `tc1` and echoes `ts1`; the answer arrives at `t_recv`. The
//! autopilot read its clock somewhere between the two, so with the round trip `rtt = t_recv - t_send`
//! the offset `pixhawk - local` is `tc1 - (t_send + t_recv) / 2` within ±`rtt / 2`, whatever the
//! delays in each direction. The estimate is the exchange with the smallest round trip among the
//! recent ones (old exchanges are let go, since the two crystals drift apart by tens of ppm).
//!
//! SYSTEM_TIME's `time_boot_ms` is a coarser source (1 ms steps, one-way delay unknown): it is used
//! only until a TIMESYNC answer has come, and for noticing a reboot.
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

/// Where an estimate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetSource {
    /// A TIMESYNC round trip.
    Timesync,
    /// SYSTEM_TIME's `time_boot_ms` (no TIMESYNC answer yet).
    SystemTime,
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

/// The estimator. Pure: the caller supplies every time.
#[derive(Debug, Default)]
pub struct ClockEstimator {
    exchanges: VecDeque<ClockOffset>,
    coarse: Option<ClockOffset>,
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

    /// The best estimate: the recent TIMESYNC exchange with the smallest round trip, else the last
    /// SYSTEM_TIME.
    pub fn offset(&self) -> Option<ClockOffset> {
        let best = self.exchanges.iter().min_by_key(|o| o.uncertainty_us);
        best.copied().or(self.coarse)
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
        let update = self.check_reboot(o.offset_us);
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
        let update = self.check_reboot(o.offset_us);
        self.coarse = Some(o);
        update
    }

    /// Starts over if `offset_us` says the boot time went back.
    fn check_reboot(&mut self, offset_us: i64) -> Update {
        let Some(cur) = self.offset() else {
            return Update::Used;
        };
        let slack = (cur.uncertainty_us + SYSTEM_TIME_DELAY_US) as i64;
        let jump_us = cur.offset_us - offset_us;
        if jump_us > REBOOT_JUMP_US + slack {
            self.reboots += 1;
            self.exchanges.clear();
            self.coarse = None;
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
