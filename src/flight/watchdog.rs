//! The watchdog: the run loop beats a heartbeat as it passes each stage of a frame; a thread of its
//! own watches it and, when no beat has come for longer than the timeout (a camera driver stuck in a
//! dequeue, a decoder looping, a sysfs write that hangs), parks the servos through handles of its own
//! and says which stage was stuck. When beats come again it says so, and the loop takes over.

use gimbal::clock::{Clock, Timestamp};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The stages of one pass of the run loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Stage {
    /// Waiting for the camera and decoding.
    Capture = 0,
    /// The tracker (vision).
    Track = 1,
    /// The pointing law and the servo writes.
    Control = 2,
    /// Handing the record to the logger.
    Log = 3,
}

impl Stage {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Capture => "capture",
            Stage::Track => "track",
            Stage::Control => "control",
            Stage::Log => "log",
        }
    }

    fn from_u8(v: u8) -> Stage {
        match v {
            1 => Stage::Track,
            2 => Stage::Control,
            3 => Stage::Log,
            _ => Stage::Capture,
        }
    }
}

/// What the loop beats: the time of the last beat and the stage it entered.
#[derive(Debug, Default)]
pub struct Heartbeat {
    last_us: AtomicU64,
    stage: AtomicU8,
}

impl Heartbeat {
    /// Records that the loop entered `stage` at `now` (on the watchdog's clock).
    pub fn beat(&self, now: Timestamp, stage: Stage) {
        self.stage.store(stage as u8, Ordering::Relaxed);
        self.last_us.store(now.as_micros(), Ordering::Release);
    }

    /// The stage last entered.
    pub fn stage(&self) -> Stage {
        Stage::from_u8(self.stage.load(Ordering::Relaxed))
    }

    fn age(&self, now: Timestamp) -> Duration {
        now - Timestamp::from_micros(self.last_us.load(Ordering::Acquire))
    }
}

/// What the watchdog does when it trips and when the loop recovers.
pub trait WatchdogActions: Send {
    /// No beat for `silent` while in `stage`: make things safe (park the servos).
    fn tripped(&mut self, stage: Stage, silent: Duration);
    /// Beats are coming again.
    fn recovered(&mut self, stage: Stage);
}

/// The watchdog looks this many times per timeout...
const CHECKS_PER_TIMEOUT: u32 = 4;
/// ...but not more often than this...
const MIN_TICK: Duration = Duration::from_millis(5);
/// ...nor less often than this.
const MAX_TICK: Duration = Duration::from_millis(100);

/// Watches `hb` until `stop` is set; returns how many times it tripped.
pub fn watch(
    hb: &Heartbeat,
    clock: &dyn Clock,
    timeout: Duration,
    stop: &AtomicBool,
    actions: &mut dyn WatchdogActions,
) -> u64 {
    let tick = (timeout / CHECKS_PER_TIMEOUT).clamp(MIN_TICK, MAX_TICK);
    let mut tripped = false;
    let mut trips = 0;
    let mut next = clock.now() + tick;
    while !stop.load(Ordering::Relaxed) {
        clock.sleep_until(next);
        let now = clock.now();
        if now < next {
            continue;
        }
        next = now + tick;
        let age = hb.age(now);
        if !tripped && age > timeout {
            tripped = true;
            trips += 1;
            actions.tripped(hb.stage(), age);
        } else if tripped && age <= timeout {
            tripped = false;
            actions.recovered(hb.stage());
        }
    }
    trips
}

/// Starts [`watch`] on a thread of its own.
pub fn spawn(
    hb: Arc<Heartbeat>,
    clock: Arc<dyn Clock>,
    timeout: Duration,
    stop: Arc<AtomicBool>,
    mut actions: Box<dyn WatchdogActions>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || watch(&hb, clock.as_ref(), timeout, &stop, actions.as_mut()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gimbal::clock::{ManualClock, ManualTime};
    use std::sync::mpsc::{channel, Receiver, Sender};

    /// Sends what the watchdog does to the test.
    struct Events(Sender<String>);

    impl WatchdogActions for Events {
        fn tripped(&mut self, stage: Stage, silent: Duration) {
            let _ = self
                .0
                .send(format!("trip {} {}", stage.name(), silent.as_millis()));
        }
        fn recovered(&mut self, stage: Stage) {
            let _ = self.0.send(format!("back {}", stage.name()));
        }
    }

    fn next(rx: &Receiver<String>) -> String {
        // A bound for a broken build, not a wait the test relies on: the event comes at once.
        rx.recv_timeout(Duration::from_secs(10))
            .unwrap_or_else(|_| "nothing".into())
    }

    /// Moves the manual time in `steps` of `step`, beating through every stage at each.
    fn healthy(
        hb: &Heartbeat,
        clock: &ManualClock,
        time: &ManualTime,
        steps: usize,
        step: Duration,
    ) {
        let stages = [Stage::Capture, Stage::Track, Stage::Control, Stage::Log];
        for i in 0..steps {
            time.advance(step);
            hb.beat(clock.now(), stages[i % 4]);
        }
    }

    #[test]
    fn a_stuck_stage_trips_once_naming_it_and_recovery_is_reported() {
        let (clock, time) = ManualClock::new();
        let hb = Arc::new(Heartbeat::default());
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = channel();
        hb.beat(clock.now(), Stage::Capture);
        let dog = spawn(
            hb.clone(),
            Arc::new(clock.clone()),
            Duration::from_millis(50),
            stop.clone(),
            Box::new(Events(tx)),
        );
        assert!(
            time.wait_for_sleeper(Timestamp::ZERO, Duration::from_secs(10)),
            "watching"
        );
        // A healthy loop: beats every 5 ms (of manual time) through every stage, for 200 ms.
        healthy(&hb, &clock, &time, 40, Duration::from_millis(5));
        // The tracker hangs for 300 ms.
        hb.beat(clock.now(), Stage::Track);
        time.advance(Duration::from_millis(300));
        let trip = next(&rx);
        assert!(trip.starts_with("trip track "), "{trip}");
        let silent: u64 = trip.rsplit(' ').next().unwrap().parse().unwrap();
        assert!(silent > 50, "{trip}");
        healthy(&hb, &clock, &time, 20, Duration::from_millis(5));
        assert!(next(&rx).starts_with("back"));
        stop.store(true, Ordering::Relaxed);
        assert_eq!(dog.join().unwrap(), 1, "tripped once");
        assert!(rx.try_recv().is_err(), "nothing else happened");
    }

    #[test]
    fn a_loop_that_beats_in_time_never_trips() {
        let (clock, time) = ManualClock::new();
        let hb = Heartbeat::default();
        let stop = AtomicBool::new(false);
        let (tx, rx) = channel();
        hb.beat(clock.now(), Stage::Capture);
        std::thread::scope(|s| {
            let dog = s.spawn(|| {
                let mut events = Events(tx);
                watch(&hb, &clock, Duration::from_millis(50), &stop, &mut events)
            });
            // Beats 40 ms apart (within the 50 ms timeout) for 4 s of manual time.
            healthy(&hb, &clock, &time, 100, Duration::from_millis(40));
            stop.store(true, Ordering::Relaxed);
            assert_eq!(dog.join().unwrap(), 0);
        });
        assert!(rx.try_recv().is_err());
    }
}
