//! The rangefinder thread: fires shots (gated on the loop's on-target flag in single mode), reads
//! the UT390B, hands every reading to the logger and the latest distance to the loop. The loop never
//! waits on it: a silent, noisy or closed port costs the vision nothing.

use super::health::Health;
use super::led::PixhawkZero;
use super::logger::{LogMsg, LogQueue};
use super::record::{LaserFix, LaserRecord};
use super::sleep_for;
use crate::config::LaserMode;
use gimbal::clock::{Clock, Timestamp};
use gimbal::rangefinder::protocol::Command;
use gimbal::rangefinder::{Reading, Ut390b};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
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
}

/// What the loop and the laser thread share: the loop's on-target flag one way, the latest distance
/// the other (a one-slot channel: only the newest matters).
#[derive(Debug, Clone, Default)]
pub struct LaserLink {
    on_target: Arc<AtomicBool>,
    latest: Arc<Mutex<Option<Distance>>>,
}

impl LaserLink {
    /// The loop says whether the gimbal points at the ball.
    pub fn set_on_target(&self, on: bool) {
        self.on_target.store(on, Ordering::Relaxed);
    }

    /// The latest distance and its age at `now`.
    pub fn latest(&self, now: Timestamp) -> Option<LaserFix> {
        let d = self.latest.lock().ok().and_then(|l| *l)?;
        Some(LaserFix {
            distance_mm: d.mm,
            age_ms: now.as_micros().saturating_sub(d.t.as_micros()) / 1000,
        })
    }

    fn on_target(&self) -> bool {
        self.on_target.load(Ordering::Relaxed)
    }

    fn store(&self, t_us: u64, mm: u32) {
        if let Ok(mut l) = self.latest.lock() {
            *l = Some(Distance {
                t: Timestamp::from_micros(t_us),
                mm,
            });
        }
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
                self.link.store(t_us, distance_mm);
            }
            let rec = LaserRecord::new(&r, |t| self.pixhawk.pixhawk_us(t));
            self.log.send(LogMsg::Laser(rec));
        }
        Ok(())
    }
}
