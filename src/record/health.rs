//! The run's counters, shared by the loop and its threads, and the once-a-second health line.

use gimbal::clock::Timestamp;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// How often the loop prints its health line.
pub const HEALTH_PERIOD: Duration = Duration::from_secs(1);

/// Counters, shared by the threads.
#[derive(Debug, Default)]
pub struct Health {
    /// Frames processed.
    pub frames: AtomicU64,
    /// Frames the source could not deliver or decode.
    pub skipped: AtomicU64,
    /// Frames of a replay at the recording's pace dropped because the loop was behind.
    pub late_dropped: AtomicU64,
    /// Frames whose work (decoding, tracking, pointing, logging; not the waits for the camera or
    /// for a replay's pace) took longer than one frame period (`camera.fps`): the loop fell behind.
    pub over_period: AtomicU64,
    /// Frames with a detection.
    pub detected: AtomicU64,
    /// Laser distances read.
    pub distances: AtomicU64,
    /// Laser port and command failures.
    pub laser_errors: AtomicU64,
    /// Records that did not fit in the log queue.
    pub log_dropped: AtomicU64,
    /// Frames whose servo writes failed.
    pub pwm_errors: AtomicU64,
    /// Log writes that failed (a full disk).
    pub log_errors: AtomicU64,
    /// Messages in the log queue now: queued by the loop, not yet taken by the log writer.
    pub log_queued: AtomicU64,
    /// Frames the camera's driver dropped (gaps in its sequence numbers), as the capture counts them.
    pub camera_gaps: AtomicU64,
    /// Set by the watchdog when it parked the servos, cleared by the loop when it takes over again.
    pub watchdog_parked: AtomicBool,
}

impl Health {
    /// Adds one to a counter.
    pub fn count(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }

    /// A counter's value.
    pub fn get(counter: &AtomicU64) -> u64 {
        counter.load(Ordering::Relaxed)
    }
}

/// Prints the health line (fps, CPU, counters) once every [`HEALTH_PERIOD`].
#[derive(Debug)]
pub struct HealthMeter {
    last: Timestamp,
    cpu_at_last: f64,
    frames_at_last: u64,
    heap_bytes: fn() -> usize,
}

impl HealthMeter {
    /// Starts measuring at `now`; `heap_bytes` reports the program's peak heap.
    pub fn new(now: Timestamp, heap_bytes: fn() -> usize) -> HealthMeter {
        HealthMeter {
            last: now,
            cpu_at_last: cpu_seconds().unwrap_or(0.0),
            frames_at_last: 0,
            heap_bytes,
        }
    }

    /// After a frame processed in tracker state `state`: prints the line when it is due.
    pub fn tick(&mut self, now: Timestamp, h: &Health, state: &str) {
        if now - self.last < HEALTH_PERIOD {
            return;
        }
        let f = Health::get(&h.frames);
        let span = (now - self.last).as_secs_f64();
        let fps = (f - self.frames_at_last) as f64 / span;
        let cpu = cpu_seconds().unwrap_or(self.cpu_at_last);
        let load = ((cpu - self.cpu_at_last) / span * 100.0).round();
        self.cpu_at_last = cpu;
        let g = Health::get;
        eprintln!(
            "{}",
            serde_json::json!({"health": {"fps": (fps * 10.0).round() / 10.0, "cpu_percent": load, "frames": f, "skipped": g(&h.skipped), "late_dropped": g(&h.late_dropped),
                "over_period": g(&h.over_period), "camera_gaps": g(&h.camera_gaps), "detected": g(&h.detected), "state": state, "distances": g(&h.distances),
                "laser_errors": g(&h.laser_errors), "log_dropped": g(&h.log_dropped),
                "pwm_errors": g(&h.pwm_errors), "heap_bytes": (self.heap_bytes)()}})
        );
        self.last = now;
        self.frames_at_last = f;
    }
}

/// CPU time used by this process so far, seconds (utime + stime from /proc/self/stat).
pub fn cpu_seconds() -> Option<f64> {
    /// utime and stime are the 14th and 15th fields of `stat`: the 12th and 13th after the command.
    const UTIME_AFTER_COMM: usize = 11;
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name in parentheses.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let u = f.get(UTIME_AFTER_COMM)?.parse::<f64>().ok()?;
    let s = f.get(UTIME_AFTER_COMM + 1)?.parse::<f64>().ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    Some((u + s) / hz)
}
