//! The watchdog: the run loop beats a heartbeat as it passes each stage of a frame; a thread of its
//! own watches it and, when no beat has come for longer than the timeout (a camera driver stuck in a
//! dequeue, a decoder looping, a sysfs write that hangs), parks the servos through handles of its own
//! and says which stage was stuck. When beats come again it says so, and the loop takes over.

use gimbal::clock::Clock;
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
    pub fn beat(&self, now: Duration, stage: Stage) {
        self.stage.store(stage as u8, Ordering::Relaxed);
        self.last_us
            .store(now.as_micros() as u64, Ordering::Release);
    }

    /// The stage last entered.
    pub fn stage(&self) -> Stage {
        Stage::from_u8(self.stage.load(Ordering::Relaxed))
    }

    fn age(&self, now: Duration) -> Duration {
        let last = self.last_us.load(Ordering::Acquire);
        Duration::from_micros((now.as_micros() as u64).saturating_sub(last))
    }
}

/// What the watchdog does when it trips and when the loop recovers.
pub trait WatchdogActions: Send {
    /// No beat for `silent` while in `stage`: make things safe (park the servos).
    fn tripped(&mut self, stage: Stage, silent: Duration);
    /// Beats are coming again.
    fn recovered(&mut self, stage: Stage);
}

/// Watches `hb` until `stop` is set; returns how many times it tripped.
pub fn watch(
    hb: &Heartbeat,
    clock: &dyn Clock,
    timeout: Duration,
    stop: &AtomicBool,
    actions: &mut dyn WatchdogActions,
) -> u64 {
    let tick = (timeout / 4).clamp(Duration::from_millis(5), Duration::from_millis(100));
    let mut tripped = false;
    let mut trips = 0;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(tick);
        let age = hb.age(clock.now());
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
    use gimbal::clock::MonotonicClock;
    use std::sync::Mutex;

    #[derive(Clone, Default)]
    struct Log(Arc<Mutex<Vec<String>>>);

    impl WatchdogActions for Log {
        fn tripped(&mut self, stage: Stage, silent: Duration) {
            assert!(silent > Duration::from_millis(50));
            self.0
                .lock()
                .unwrap()
                .push(format!("trip {}", stage.name()));
        }
        fn recovered(&mut self, stage: Stage) {
            self.0
                .lock()
                .unwrap()
                .push(format!("back {}", stage.name()));
        }
    }

    #[test]
    fn a_stuck_stage_trips_once_naming_it_and_recovery_is_reported() {
        let clock: Arc<dyn Clock> = Arc::new(MonotonicClock::default());
        let hb = Arc::new(Heartbeat::default());
        let stop = Arc::new(AtomicBool::new(false));
        let log = Log::default();
        hb.beat(clock.now(), Stage::Capture);
        let dog = spawn(
            hb.clone(),
            clock.clone(),
            Duration::from_millis(50),
            stop.clone(),
            Box::new(log.clone()),
        );
        // A healthy loop: beats every 5 ms through every stage, for 200 ms.
        let stages = [Stage::Capture, Stage::Track, Stage::Control, Stage::Log];
        for i in 0..40 {
            hb.beat(clock.now(), stages[i % 4]);
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(log.0.lock().unwrap().is_empty(), "no trip while beating");
        // The tracker hangs for 300 ms.
        hb.beat(clock.now(), Stage::Track);
        std::thread::sleep(Duration::from_millis(300));
        for i in 0..20 {
            hb.beat(clock.now(), stages[i % 4]);
            std::thread::sleep(Duration::from_millis(5));
        }
        stop.store(true, Ordering::Relaxed);
        let trips = dog.join().unwrap();
        assert_eq!(trips, 1);
        let got = log.0.lock().unwrap().clone();
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0], "trip track");
        assert!(got[1].starts_with("back"), "{got:?}");
    }
}
