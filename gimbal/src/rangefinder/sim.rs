//! A UT390B simulator on a pseudo-terminal: the device end of a pty pair, answering commands with the
//! real device's packets and text at its timing, with fault modes. The driver opens the other end by path,
//! exactly as it opens `/dev/ttyS1` on the board.

use super::protocol::{distance_packet, rapid_packet};
use super::tty::{pty_pair, Tty};
use crate::clock::{Clock, MonotonicClock, Timestamp};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What the simulated device does wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fault {
    /// Nothing.
    #[default]
    None,
    /// Random bytes between replies.
    Garbage,
    /// Every other packet has a wrong checksum.
    BadChecksum,
    /// Every shot is out of range.
    OutOfRange,
    /// Never answers.
    Silent,
    /// Closes the port after the given number of replies.
    CloseAfter(u32),
}

/// Simulator settings.
#[derive(Debug, Clone)]
pub struct SimSettings {
    /// Single-shot delay.
    pub single_delay: Duration,
    /// Rapid-fire period.
    pub rapid_period: Duration,
    /// Distances to report, in turn (mm).
    pub distances_mm: Vec<u32>,
    /// Fault mode.
    pub fault: Fault,
    /// Print the firmware's text lines around packets (fw 420xxx style).
    pub chatty: bool,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            single_delay: Duration::from_millis(1000),
            rapid_period: Duration::from_millis(300),
            distances_mm: vec![4321],
            fault: Fault::None,
            chatty: true,
        }
    }
}

/// A running simulator.
pub struct Simulator {
    path: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u32>>,
}

impl Simulator {
    /// Starts the simulator on a new pseudo-terminal; [`Simulator::path`] is the end to open.
    ///
    /// # Errors
    /// When no pseudo-terminal can be created.
    pub fn start(s: SimSettings) -> std::io::Result<Self> {
        let (master, path) = pty_pair(Duration::from_millis(10))?;
        let stop = Arc::new(AtomicBool::new(false));
        let st = stop.clone();
        let thread = std::thread::spawn(move || run(master, s, st));
        Ok(Simulator {
            path,
            stop,
            thread: Some(thread),
        })
    }

    /// The pseudo-terminal to open as the rangefinder port.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Stops the simulator; returns how many distances it sent.
    pub fn stop(mut self) -> u32 {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0)
    }
}

impl Drop for Simulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(mut port: Tty, s: SimSettings, stop: Arc<AtomicBool>) -> u32 {
    let mut buf = [0u8; 64];
    let mut cmd = Vec::new();
    let (mut sent, mut replies, mut k) = (0u32, 0u32, 0usize);
    // Replies are due at times on the clock, not after a count of loop turns: a turn takes as long
    // as the read waits plus whatever else happens, so counted turns ran the device slow.
    let clock = MonotonicClock::default();
    let mut shot_due: Option<Timestamp> = None;
    let mut rapid: Option<(Timestamp, u16)> = None;
    let idle = Duration::from_millis(10);
    let mut rng = 0x2545_F491_4F6C_DD1Du64;
    while !stop.load(Ordering::SeqCst) {
        // Commands from the host: collect `*...#`. The read waits up to the port's timeout.
        match port.read(&mut buf) {
            Ok(n) => {
                for &b in &buf[..n] {
                    if b == b'*' {
                        cmd.clear();
                    }
                    cmd.push(b);
                    if b == b'#' {
                        let now = clock.now();
                        match &cmd[..] {
                            b"*00004#" => shot_due = Some(now + s.single_delay),
                            b"*00084553#" => rapid = Some((now + s.rapid_period, 2)),
                            b"*00001#" => rapid = None,
                            _ => {}
                        }
                        if s.fault != Fault::Silent {
                            let _ = port.write_all(b"*00026062#");
                        }
                        cmd.clear();
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            // No host on the line (a pty master reads EIO until the other end is opened): the read
            // did not wait, so wait here.
            Err(_) => std::thread::sleep(idle),
        }
        if s.fault == Fault::Silent {
            continue;
        }
        let mut reply: Option<(Vec<u8>, bool)> = None;
        let now = clock.now();
        if shot_due.is_some_and(|t| now >= t) {
            shot_due = None;
            reply = Some(packet(&s, &mut k, None, &mut replies));
        }
        if let Some((t, idx)) = rapid.as_mut() {
            if now >= *t {
                // The next one a period after this one was due, so the rate does not drift.
                *t += s.rapid_period.max(idle);
                let i = *idx;
                *idx = if *idx >= 99 { 2 } else { *idx + 1 };
                reply = Some(packet(&s, &mut k, Some(i), &mut replies));
            }
        }
        if let Some((r, valid)) = reply {
            if let Fault::CloseAfter(n) = s.fault {
                if replies > n {
                    return sent; // dropping the master closes the line
                }
            }
            if s.fault == Fault::Garbage {
                let junk: Vec<u8> = (0..24)
                    .map(|_| {
                        rng ^= rng << 13;
                        rng ^= rng >> 7;
                        rng ^= rng << 17;
                        (rng & 0xFF) as u8
                    })
                    .collect();
                let _ = port.write_all(&junk);
                let _ = port.write_all(b"\n");
            }
            sent += valid as u32;
            let _ = port.write_all(&r);
            let _ = port.flush();
        }
    }
    sent
}

/// One reply, and whether it carries a valid distance.
fn packet(
    s: &SimSettings,
    k: &mut usize,
    index: Option<u16>,
    replies: &mut u32,
) -> (Vec<u8>, bool) {
    *replies += 1;
    if s.fault == Fault::OutOfRange {
        return (b"OUT_RAN dist = 30\r\n".to_vec(), false);
    }
    let mm = s
        .distances_mm
        .get(*k % s.distances_mm.len().max(1))
        .copied()
        .unwrap_or(0);
    *k += 1;
    let mut p = match index {
        Some(i) => rapid_packet(i, mm),
        None => distance_packet(mm),
    };
    let corrupt = s.fault == Fault::BadChecksum && (*replies).is_multiple_of(2);
    if corrupt {
        // Corrupt the checksum digit.
        let n = p.len();
        p[n - 2] = if p[n - 2] == b'9' { b'0' } else { p[n - 2] + 1 };
    }
    if s.chatty && index.is_none() {
        let mut out =
            format!("Dist: {mm},curtemp =22\r\nV2.0\r\n\r\nnDist: {mm},tempDv=0 \r\n").into_bytes();
        out.extend_from_slice(&p);
        return (out, !corrupt);
    }
    (p, !corrupt)
}

#[cfg(test)]
mod tests {
    use super::super::{open_port, LaserConfig, Reading, Ut390b};
    use super::*;
    use crate::clock::{Clock, MonotonicClock, Timestamp};

    fn cfg() -> LaserConfig {
        LaserConfig {
            shot_timeout_ms: 400,
            retries: 1,
            baud: 115_200,
            gate_on_target: false,
        }
    }

    fn settings(fault: Fault) -> SimSettings {
        SimSettings {
            single_delay: Duration::from_millis(40),
            rapid_period: Duration::from_millis(30),
            distances_mm: vec![1127, 3192, 25_000, 605],
            fault,
            chatty: true,
        }
    }

    /// Fires `n` single shots one after another over the pty; returns the readings.
    fn shots(fault: Fault, n: usize) -> (Vec<Reading>, super::super::LineStats, u32) {
        let sim = Simulator::start(settings(fault)).unwrap();
        let port = open_port(sim.path()).unwrap();
        let mut laser = Ut390b::new(port, cfg());
        let clock = MonotonicClock::default();
        let mut out = Vec::new();
        let deadline = Timestamp::ZERO + Duration::from_secs(6);
        while out.len() < n && clock.now() < deadline {
            let now = clock.now();
            laser.trigger(now).unwrap();
            match laser.poll(now) {
                Ok(r) => out.extend(r),
                Err(_) => break,
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let stats = laser.stats();
        drop(laser);
        (out, stats, sim.stop())
    }

    fn distances(r: &[Reading]) -> Vec<u32> {
        r.iter()
            .filter_map(|r| {
                if let Reading::Distance { distance_mm, .. } = r {
                    Some(*distance_mm)
                } else {
                    None
                }
            })
            .collect()
    }

    #[test]
    fn clean_line_every_shot_read_in_order_with_rising_timestamps() {
        let (r, stats, sent) = shots(Fault::None, 4);
        assert_eq!(distances(&r), vec![1127, 3192, 25_000, 605], "{r:?}");
        assert_eq!(sent, 4);
        let ts: Vec<u64> = r
            .iter()
            .map(|r| {
                if let Reading::Distance { t_us, .. } = r {
                    *t_us
                } else {
                    0
                }
            })
            .collect();
        assert!(ts.windows(2).all(|w| w[1] > w[0]), "{ts:?}");
        assert_eq!(stats.bad_frames, 0);
    }

    #[test]
    fn garbage_on_the_line_loses_and_invents_nothing() {
        let (r, _stats, sent) = shots(Fault::Garbage, 4);
        let d = distances(&r);
        assert_eq!(d.len() as u32, sent.min(4), "{r:?}");
        assert_eq!(d, vec![1127, 3192, 25_000, 605][..d.len()].to_vec());
    }

    #[test]
    fn bad_checksums_are_rejected_and_the_shot_retried() {
        let (r, stats, _) = shots(Fault::BadChecksum, 3);
        let d = distances(&r);
        assert!(stats.bad_frames >= 1, "{stats:?}");
        // The corrupted replies (the 2nd, 4th...) carried 3192 and 605: never reported.
        assert!(!d.contains(&3192) && !d.contains(&605), "{d:?}");
        assert!(d.contains(&1127) && d.contains(&25_000), "{r:?}");
    }

    #[test]
    fn out_of_range_and_silence_are_readings_not_distances() {
        let (r, _, _) = shots(Fault::OutOfRange, 2);
        assert!(
            r.iter().all(|r| matches!(r, Reading::OutOfRange { .. })),
            "{r:?}"
        );
        let (r, stats, _) = shots(Fault::Silent, 1);
        assert!(matches!(r[..], [Reading::Timeout { .. }]), "{r:?}");
        assert_eq!(stats.timeouts, 2, "one retry, then given up");
    }

    #[test]
    fn a_port_that_closes_keeps_what_came_before() {
        let (r, _, _) = shots(Fault::CloseAfter(1), 3);
        assert_eq!(distances(&r).first(), Some(&1127), "{r:?}");
    }

    #[test]
    fn rapid_fire_streams_indexed_readings() {
        let sim = Simulator::start(settings(Fault::None)).unwrap();
        let mut laser = Ut390b::new(open_port(sim.path()).unwrap(), cfg());
        laser
            .send(super::super::protocol::Command::RapidStart)
            .unwrap();
        let clock = MonotonicClock::default();
        let mut got = Vec::new();
        while got.len() < 5 && clock.now() < Timestamp::ZERO + Duration::from_secs(3) {
            got.extend(laser.poll(clock.now()).unwrap());
            std::thread::sleep(Duration::from_millis(5));
        }
        laser
            .send(super::super::protocol::Command::RapidStop)
            .unwrap();
        let idx: Vec<u16> = got
            .iter()
            .filter_map(|r| {
                if let Reading::Distance { index, .. } = r {
                    *index
                } else {
                    None
                }
            })
            .collect();
        assert!(
            idx.len() >= 5 && idx.windows(2).all(|w| w[1] == w[0] + 1),
            "{got:?}"
        );
    }
}
