//! The one clock: monotonic time since the program started, injectable so replays and tests are
//! deterministic. Nothing else in balltrack reads the system clock.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A monotonic clock.
pub trait Clock: Send + Sync {
    /// Time since the clock's epoch.
    fn now(&self) -> Duration;
}

/// The system's monotonic clock (CLOCK_MONOTONIC on Linux, the clock V4L2 stamps frames with).
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    epoch: Instant,
    epoch_kernel_us: u64,
}

impl Default for MonotonicClock {
    fn default() -> Self {
        MonotonicClock {
            epoch: Instant::now(),
            epoch_kernel_us: kernel_monotonic_us(),
        }
    }
}

impl MonotonicClock {
    /// A kernel CLOCK_MONOTONIC time (as V4L2 stamps buffers), µs, on this clock.
    pub fn from_kernel_us(&self, t_us: u64) -> i64 {
        t_us as i64 - self.epoch_kernel_us as i64
    }
}

/// CLOCK_MONOTONIC now, µs: the time base of V4L2 buffer timestamps (and of [`Instant`] on Linux).
pub fn kernel_monotonic_us() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000 + t.tv_nsec() as u64 / 1000)
        .unwrap_or(0)
}

impl Clock for MonotonicClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }
}

/// A clock that moves only when told to; clones share the time.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    us: Arc<AtomicU64>,
}

impl ManualClock {
    /// Moves the clock forward.
    pub fn advance(&self, d: Duration) {
        self.us.fetch_add(d.as_micros() as u64, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        Duration::from_micros(self.us.load(Ordering::SeqCst))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_timestamps_map_onto_the_clock() {
        let c = MonotonicClock::default();
        std::thread::sleep(Duration::from_millis(20));
        let on_clock = c.from_kernel_us(kernel_monotonic_us());
        let now = c.now().as_micros() as i64;
        assert!((on_clock - now).abs() < 5_000, "{on_clock} vs {now}");
        assert!(on_clock >= 20_000);
    }
}
