//! The rangefinder thread: fires shots (gated on the loop's on-target flag in single mode), reads
//! the UT390B, hands every reading to the logger and the latest distance to the loop. The loop never
//! waits on it: a silent, noisy or closed port costs the vision nothing.

use super::led::PixhawkZero;
use super::logger::{LogMsg, LogQueue};
use super::sleep_for;
use crate::config::LaserMode;
use crate::record::health::Health;
use crate::record::{LaserFix, LaserRecord};
use gimbal::clock::{Clock, Timestamp};
use gimbal::rangefinder::protocol::Command;
use gimbal::rangefinder::{Reading, Ut390b};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The port is read this often.
pub const POLL_PERIOD: Duration = Duration::from_millis(5);
/// After a port failure (unplugged, closed), the next try comes this much later.
pub const PORT_RETRY: Duration = Duration::from_millis(500);

/// A distance as the laser thread last read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Distance {
    t: Timestamp,
    mm: u32,
    /// Whether the gimbal pointed at the ball all through the shot ([`LaserLink::held_since`]).
    on_target: bool,
}

/// How long a shot is taken to last before its first reading (later ones last from the reading
/// before): the UT390B's single shot takes about a second.
pub const FIRST_SHOT: Duration = Duration::from_millis(1500);

/// No on-target stretch in progress.
const OFF: u64 = u64::MAX;

/// What the loop and the laser thread share: the loop's on-target flag one way, the latest distance
/// the other (a one-slot channel: only the newest matters).
#[derive(Debug, Clone)]
pub struct LaserLink {
    on_target: Arc<AtomicBool>,
    /// Since when (µs, run's clock) the gimbal has pointed at the ball without a break, [`OFF`]
    /// while it does not.
    on_since_us: Arc<AtomicU64>,
    latest: Arc<Mutex<Option<Distance>>>,
}

impl Default for LaserLink {
    fn default() -> Self {
        LaserLink {
            on_target: Arc::default(),
            on_since_us: Arc::new(AtomicU64::new(OFF)),
            latest: Arc::default(),
        }
    }
}

impl LaserLink {
    /// The loop says whether the gimbal points at the ball at `now`.
    pub fn set_on_target(&self, on: bool, now: Timestamp) {
        self.on_target.store(on, Ordering::Relaxed);
        if !on {
            self.on_since_us.store(OFF, Ordering::Relaxed);
        } else {
            let _ = self.on_since_us.compare_exchange(
                OFF,
                now.as_micros(),
                Ordering::Relaxed,
                Ordering::Relaxed,
            );
        }
    }

    /// Whether the gimbal has pointed at the ball without a break since `t` (and still does).
    pub fn held_since(&self, t: Timestamp) -> bool {
        let since = self.on_since_us.load(Ordering::Relaxed);
        since != OFF && since <= t.as_micros()
    }

    /// The latest distance, its age at `now`, and whether it was measured on target.
    pub fn latest(&self, now: Timestamp) -> Option<LaserFix> {
        let d = self.latest.lock().ok().and_then(|l| *l)?;
        Some(LaserFix {
            distance_mm: d.mm,
            age_ms: now.as_micros().saturating_sub(d.t.as_micros()) / 1000,
            on_target: d.on_target,
        })
    }

    fn on_target(&self) -> bool {
        self.on_target.load(Ordering::Relaxed)
    }

    /// Keeps a distance read at `t_us` whose shot began at `shot_from`: it counts as measured on
    /// target only when the gimbal held the ball all through the shot.
    fn store(&self, t_us: u64, mm: u32, shot_from: Timestamp) {
        let on_target = self.held_since(shot_from);
        if let Ok(mut l) = self.latest.lock() {
            *l = Some(Distance {
                t: Timestamp::from_micros(t_us),
                mm,
                on_target,
            });
        }
    }

    /// When the shot that ends with a reading at `t_us` began: the reading before, or
    /// [`FIRST_SHOT`] earlier for the first.
    fn shot_start(&self, t_us: u64) -> Timestamp {
        let before = self.latest.lock().ok().and_then(|l| *l).map(|d| d.t);
        before.unwrap_or_else(|| {
            Timestamp::from_micros(t_us.saturating_sub(FIRST_SHOT.as_micros() as u64))
        })
    }
}

/// What the laser thread needs besides its device.
pub struct LaserThread<C: Clock> {
    /// Single shots or rapid fire.
    pub mode: LaserMode,
    /// The run's clock.
    pub clock: C,
    /// Set when the run stops.
    pub stop: Arc<AtomicBool>,
    /// Shared with the loop.
    pub link: LaserLink,
    /// Where readings go.
    pub log: LogQueue,
    /// Pixhawk time, once known.
    pub pixhawk: PixhawkZero,
    /// The counters.
    pub health: Arc<Health>,
}

impl<C: Clock + 'static> LaserThread<C> {
    /// Starts reading `dev` on a thread of its own until `stop`; the laser is switched off at the end.
    pub fn spawn<P: Read + Write + Send + 'static>(self, dev: Ut390b<P>) -> JoinHandle<()> {
        std::thread::spawn(move || self.run(dev))
    }

    fn run<P: Read + Write>(self, mut dev: Ut390b<P>) {
        if self.mode == LaserMode::Rapid && dev.send(Command::RapidStart).is_err() {
            Health::count(&self.health.laser_errors);
        }
        while !self.stop.load(Ordering::Relaxed) {
            let now = self.clock.now();
            let wait = match self.pass(&mut dev, now) {
                Ok(()) => POLL_PERIOD,
                Err(e) => {
                    // The port failed (unplugged, closed): count it, keep the vision running, retry slowly.
                    Health::count(&self.health.laser_errors);
                    eprintln!("balltrack: laser: {e}");
                    PORT_RETRY + POLL_PERIOD
                }
            };
            sleep_for(&self.clock, wait, &self.stop);
        }
        let _ = dev.send(if self.mode == LaserMode::Rapid {
            Command::RapidStop
        } else {
            Command::LaserOff
        });
    }

    /// One look at the port: a shot when due, then whatever has arrived.
    fn pass<P: Read + Write>(
        &self,
        dev: &mut Ut390b<P>,
        now: Timestamp,
    ) -> Result<(), gimbal::rangefinder::LaserError> {
        if self.mode == LaserMode::Single && dev.trigger_when(now, self.link.on_target()).is_err() {
            Health::count(&self.health.laser_errors);
        }
        for r in dev.poll(now)? {
            if let Reading::Distance {
                t_us, distance_mm, ..
            } = r
            {
                Health::count(&self.health.distances);
                let from = self.link.shot_start(t_us);
                self.link.store(t_us, distance_mm, from);
            }
            let rec = LaserRecord::new(&r, |t| self.pixhawk.pixhawk_us(t));
            self.log.send(LogMsg::Laser(rec));
        }
        Ok(())
    }
}

#[cfg(test)]
mod link_tests {
    use super::*;

    fn at(ms: u64) -> Timestamp {
        Timestamp::from_micros(ms * 1000)
    }

    #[test]
    fn a_distance_is_on_target_only_when_the_ball_was_held_through_its_shot() {
        let link = LaserLink::default();
        link.set_on_target(true, at(100));
        link.set_on_target(true, at(133));
        // First reading: its shot is taken to have begun FIRST_SHOT before, when the gimbal was not on.
        link.store(1_000_000, 5000, link.shot_start(1_000_000));
        assert!(!link.latest(at(1000)).unwrap().on_target);
        // The next one's shot began at the reading before (1 s), all of it on target.
        link.store(1_300_000, 5100, link.shot_start(1_300_000));
        let fix = link.latest(at(1400)).unwrap();
        assert!(fix.on_target && fix.distance_mm == 5100 && fix.age_ms == 100);
        // One frame off target in the middle of the next shot: not the ball's distance.
        link.set_on_target(false, at(1450));
        link.set_on_target(true, at(1483));
        link.store(1_600_000, 9000, link.shot_start(1_600_000));
        assert!(!link.latest(at(1600)).unwrap().on_target);
        assert!(link.held_since(at(1483)) && !link.held_since(at(1482)));
    }
}
