//! The one clock: monotonic time since the program started, injectable so replays and tests are
//! deterministic. Nothing else in balltrack reads the system clock.
//!
//! Every datum is stamped with a [`Timestamp`]: microseconds on the run's monotonic clock. Spans are
//! [`Duration`]s. [`MonotonicClock`] is the real clock; [`ManualClock`] moves only when its
//! [`ManualTime`] control handle says so, for tests that must not sleep.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A moment on the run's monotonic clock, µs since the clock's epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp(u64);

impl Timestamp {
    /// The clock's epoch.
    pub const ZERO: Timestamp = Timestamp(0);

    /// The moment `us` microseconds after the epoch.
    pub const fn from_micros(us: u64) -> Timestamp {
        Timestamp(us)
    }

    /// Microseconds since the epoch.
    pub const fn as_micros(self) -> u64 {
        self.0
    }

    /// The time since the epoch.
    pub const fn since_epoch(self) -> Duration {
        Duration::from_micros(self.0)
    }

    /// The time from `earlier` to `self`; zero when `earlier` is later.
    pub const fn saturating_since(self, earlier: Timestamp) -> Duration {
        Duration::from_micros(self.0.saturating_sub(earlier.0))
    }
}

impl std::ops::Add<Duration> for Timestamp {
    type Output = Timestamp;
    fn add(self, d: Duration) -> Timestamp {
        Timestamp(self.0.saturating_add(d.as_micros() as u64))
    }
}

impl std::ops::AddAssign<Duration> for Timestamp {
    fn add_assign(&mut self, d: Duration) {
        *self = *self + d;
    }
}

/// The span between two moments (zero when the right one is later).
impl std::ops::Sub for Timestamp {
    type Output = Duration;
    fn sub(self, earlier: Timestamp) -> Duration {
        self.saturating_since(earlier)
    }
}

/// A monotonic clock.
pub trait Clock: Send + Sync {
    /// Now.
    fn now(&self) -> Timestamp;

    /// Blocks until `now() >= t`. It may return earlier (as a condition variable may wake spuriously):
    /// a caller that must not act before `t` checks `now()` again.
    fn sleep_until(&self, t: Timestamp);
}

impl<C: Clock + ?Sized> Clock for Arc<C> {
    fn now(&self) -> Timestamp {
        (**self).now()
    }
    fn sleep_until(&self, t: Timestamp) {
        (**self).sleep_until(t)
    }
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
    fn now(&self) -> Timestamp {
        Timestamp(self.epoch.elapsed().as_micros() as u64)
    }

    fn sleep_until(&self, t: Timestamp) {
        let now = self.now();
        if t > now {
            std::thread::sleep(t - now);
        }
    }
}

/// How long a [`ManualClock`] sleeper waits, in real time, before it returns to let its caller look at
/// its stop flag (the manual time may never reach what it waits for).
const MANUAL_WAKE: Duration = Duration::from_millis(2);

#[derive(Debug, Default)]
struct ManualShared {
    us: AtomicU64,
    /// The deadlines of the threads sleeping on the clock now.
    sleepers: Mutex<Vec<Timestamp>>,
    /// Notified when the time moves.
    moved: Condvar,
    /// Notified when a thread starts sleeping.
    asleep: Condvar,
}

impl ManualShared {
    fn now(&self) -> Timestamp {
        Timestamp(self.us.load(Ordering::SeqCst))
    }

    fn sleepers(&self) -> std::sync::MutexGuard<'_, Vec<Timestamp>> {
        self.sleepers.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A clock that moves only when its [`ManualTime`] handle moves it; clones share the time. Sleeping
/// on it waits until the time has been moved far enough (or briefly, see [`Clock::sleep_until`]),
/// so a test decides exactly when a thread's timeout comes, without sleeping itself.
#[derive(Debug, Clone)]
pub struct ManualClock {
    shared: Arc<ManualShared>,
}

/// The control handle of a [`ManualClock`]: moves its time, and sees who sleeps on it.
#[derive(Debug, Clone)]
pub struct ManualTime {
    shared: Arc<ManualShared>,
}

impl ManualClock {
    /// A clock at [`Timestamp::ZERO`] and the handle that moves it.
    pub fn new() -> (ManualClock, ManualTime) {
        let shared = Arc::new(ManualShared::default());
        let time = ManualTime {
            shared: shared.clone(),
        };
        (ManualClock { shared }, time)
    }
}

impl ManualTime {
    /// Moves the clock forward by `d` and wakes its sleepers.
    pub fn advance(&self, d: Duration) {
        let _g = self.shared.sleepers();
        self.shared
            .us
            .fetch_add(d.as_micros() as u64, Ordering::SeqCst);
        self.shared.moved.notify_all();
    }

    /// Moves the clock to `t` (never backwards) and wakes its sleepers.
    pub fn set(&self, t: Timestamp) {
        let _g = self.shared.sleepers();
        self.shared.us.fetch_max(t.as_micros(), Ordering::SeqCst);
        self.shared.moved.notify_all();
    }

    /// The clock's time.
    pub fn now(&self) -> Timestamp {
        self.shared.now()
    }

    /// Waits until some thread sleeps on the clock until `deadline` or later: that thread has done
    /// everything it does before then. False when none does within `bound` of real time.
    pub fn wait_for_sleeper(&self, deadline: Timestamp, bound: Duration) -> bool {
        let give_up = Instant::now() + bound;
        let mut g = self.shared.sleepers();
        while !g.iter().any(|d| *d >= deadline) {
            let left = give_up.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            g = self
                .shared
                .asleep
                .wait_timeout(g, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        true
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Timestamp {
        self.shared.now()
    }

    fn sleep_until(&self, t: Timestamp) {
        let mut g = self.shared.sleepers();
        if self.shared.now() >= t {
            return;
        }
        g.push(t);
        self.shared.asleep.notify_all();
        let mut g = self
            .shared
            .moved
            .wait_timeout(g, MANUAL_WAKE)
            .unwrap_or_else(|e| e.into_inner())
            .0;
        if let Some(i) = g.iter().position(|d| *d == t) {
            g.swap_remove(i);
        }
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

    #[test]
    fn timestamps_add_durations_and_subtract_to_spans_never_below_zero() {
        let t = Timestamp::from_micros(1_000);
        assert_eq!((t + Duration::from_millis(2)).as_micros(), 3_000);
        assert_eq!(
            Timestamp::from_micros(5_000) - t,
            Duration::from_micros(4_000)
        );
        assert_eq!(t - Timestamp::from_micros(5_000), Duration::ZERO);
    }

    #[test]
    fn a_manual_clock_moves_only_by_its_handle_and_wakes_its_sleepers() {
        let (clock, time) = ManualClock::new();
        assert_eq!(clock.now(), Timestamp::ZERO);
        let sleeper = {
            let clock = clock.clone();
            std::thread::spawn(move || {
                let due = Timestamp::from_micros(10_000_000);
                while clock.now() < due {
                    clock.sleep_until(due);
                }
                clock.now()
            })
        };
        // Ten simulated seconds pass in one call; the sleeper wakes at once, with no real wait.
        assert!(time.wait_for_sleeper(Timestamp::from_micros(10_000_000), Duration::from_secs(10)));
        let t0 = Instant::now();
        time.advance(Duration::from_secs(10));
        assert_eq!(sleeper.join().unwrap().as_micros(), 10_000_000);
        assert!(t0.elapsed() < Duration::from_secs(1));
        time.set(Timestamp::from_micros(3));
        assert_eq!(clock.now().as_micros(), 10_000_000, "never backwards");
    }
}
