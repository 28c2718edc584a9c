//! The log writer: a thread of its own behind a bounded queue, so a slow disk never stalls the loop.
//! A record that does not fit in the queue is counted (`log_dropped`), never silently lost; a write
//! that fails (a full disk) is counted (`log_errors`) and logging resumes when it can.

use crate::config::LogConfig;
use crate::record::health::Health;
use crate::record::sink::{FrameSink, Published};
use crate::record::{FrameRecord, LaserRecord};
use crate::telemetry::restamp::Stamp;
use crate::telemetry::{LogFormat, RotatingLog};
use gimbal::clock::Clock;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Bytes in the `log.rotate_mb` megabyte.
const BYTES_PER_MB: u64 = 1_000_000;

/// What the loop and the laser thread hand the logger.
// Records travel by value: boxing the frame record would allocate once per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum LogMsg {
    /// A frame's record, for `frames.csv`.
    Frame(FrameRecord),
    /// A laser reading, for `laser.csv`.
    Laser(LaserRecord),
    /// One JSON line for `mavlink.jsonl` (the link's events and figures; `[mavlink]` runs only).
    Mavlink(String),
    /// The LED sync was found: Pixhawk time zero on the frames' clock and on the run's clock, µs.
    /// The records already written get their Pixhawk time.
    Sync {
        /// On the frames' clock.
        frame_zero_us: f64,
        /// On the run's clock.
        mono_zero_us: f64,
    },
}

/// How the logs are written.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSettings {
    /// The run's log directory.
    pub dir: PathBuf,
    /// Flush and sync at least this often.
    pub flush: Duration,
    /// Start a new file beyond this size, bytes.
    pub rotate_bytes: u64,
    /// Keep this many files per log.
    pub keep_files: usize,
    /// Also write JSON lines.
    pub json_lines: bool,
}

impl LogSettings {
    /// The settings of `cfg` for the run directory `dir`.
    pub fn new(cfg: &LogConfig, dir: &Path) -> LogSettings {
        LogSettings {
            dir: dir.to_path_buf(),
            flush: Duration::from_millis(cfg.flush_ms),
            rotate_bytes: cfg.rotate_mb.max(1) * BYTES_PER_MB,
            keep_files: cfg.keep_files,
            json_lines: cfg.json_lines,
        }
    }
}

/// The sending end of the log queue; clones share the queue.
#[derive(Debug, Clone)]
pub struct LogQueue {
    tx: SyncSender<LogMsg>,
    health: Arc<Health>,
}

impl LogQueue {
    /// Queues a message without waiting; counts it as dropped when the queue is full.
    pub fn send(&self, m: LogMsg) {
        Health::count(&self.health.log_queued);
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = self.tx.try_send(m) {
            self.health.log_queued.fetch_sub(1, Ordering::Relaxed);
            Health::count(&self.health.log_dropped);
        }
    }

    /// Queues a message that must not be dropped, waiting for room.
    pub fn send_blocking(&self, m: LogMsg) {
        Health::count(&self.health.log_queued);
        if self.tx.send(m).is_err() {
            self.health.log_queued.fetch_sub(1, Ordering::Relaxed);
            Health::count(&self.health.log_dropped);
        }
    }
}

/// The log is the first sink of every frame: its record goes to `frames.csv`.
impl FrameSink for LogQueue {
    fn on_frame(&mut self, frame: &Published<'_>) {
        self.send(LogMsg::Frame(frame.record.clone()));
    }
}

/// Starts the logger on a thread of its own with a queue of `queue` messages. It returns when every
/// [`LogQueue`] is dropped, after writing what was queued and syncing.
pub fn spawn<C: Clock + 'static>(
    settings: LogSettings,
    queue: usize,
    health: Arc<Health>,
    clock: C,
) -> (LogQueue, JoinHandle<()>) {
    let (tx, rx) = sync_channel(queue);
    let h = health.clone();
    let thread = std::thread::spawn(move || {
        if let Some(mut sinks) = Sinks::open(&settings, &h) {
            sinks.drain(rx, settings.flush, &clock);
        } else {
            for _ in rx {
                h.log_queued.fetch_sub(1, Ordering::Relaxed);
            }
        }
    });
    (LogQueue { tx, health }, thread)
}

/// The open log files: CSV, and JSON lines too when asked for.
struct Sinks {
    frames: Vec<RotatingLog>,
    laser: Vec<RotatingLog>,
    /// `mavlink.jsonl`, opened at its first line.
    mavlink: Option<std::fs::File>,
    dir: PathBuf,
    health: Arc<Health>,
}

impl Sinks {
    fn open(s: &LogSettings, health: &Arc<Health>) -> Option<Sinks> {
        let mut formats = vec![LogFormat::Csv];
        if s.json_lines {
            formats.push(LogFormat::JsonLines);
        }
        let open = |stem: &str| -> Result<Vec<RotatingLog>, crate::telemetry::LogError> {
            formats
                .iter()
                .map(|&f| RotatingLog::create_as(f, &s.dir, stem, s.rotate_bytes, s.keep_files))
                .collect()
        };
        match (open("frames"), open("laser")) {
            (Ok(frames), Ok(laser)) => Some(Sinks {
                frames,
                laser,
                mavlink: None,
                dir: s.dir.clone(),
                health: health.clone(),
            }),
            (Err(e), _) | (_, Err(e)) => {
                eprintln!("balltrack: {}", crate::config::chain(&e));
                Health::count(&health.log_errors);
                None
            }
        }
    }

    /// Writes what comes until the channel closes, syncing at least every `flush`.
    fn drain<C: Clock>(&mut self, rx: Receiver<LogMsg>, flush: Duration, clock: &C) {
        let mut last_sync = clock.now();
        loop {
            let msg = rx.recv_timeout(flush);
            if msg.is_ok() {
                self.health.log_queued.fetch_sub(1, Ordering::Relaxed);
            }
            match msg {
                Ok(LogMsg::Frame(f)) => write_all(&mut self.frames, &f, &self.health),
                Ok(LogMsg::Laser(l)) => write_all(&mut self.laser, &l, &self.health),
                Ok(LogMsg::Mavlink(line)) => self.write_mavlink(&line),
                Ok(LogMsg::Sync {
                    frame_zero_us,
                    mono_zero_us,
                }) => self.restamp(frame_zero_us, mono_zero_us),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            if clock.now() - last_sync >= flush {
                self.sync();
                last_sync = clock.now();
            }
        }
        self.sync();
    }

    /// Records written before the sync get their Pixhawk time now, frames with `pixhawk_source`
    /// `led` when they have that column (`[mavlink]` runs); none is dropped.
    fn restamp(&mut self, frame_zero_us: f64, mono_zero_us: f64) {
        let stamp = |zero, mark| Stamp {
            src: "t_us",
            dst: "pixhawk_us",
            zero,
            mark,
        };
        let led = Some(("pixhawk_source", "led"));
        let nf = restamp_all(&mut self.frames, &stamp(frame_zero_us, led), &self.health);
        let nl = restamp_all(&mut self.laser, &stamp(mono_zero_us, None), &self.health);
        eprintln!("balltrack: {nf} frame and {nl} laser records re-stamped with Pixhawk time");
    }

    fn sync(&mut self) {
        for w in self.frames.iter_mut().chain(self.laser.iter_mut()) {
            count_error(w.sync(), &self.health);
        }
        if let Some(f) = &self.mavlink {
            count_error(f.sync_data(), &self.health);
        }
    }

    /// Appends a line to `mavlink.jsonl` (opening it first); a failure is counted.
    fn write_mavlink(&mut self, line: &str) {
        use std::io::Write;
        if self.mavlink.is_none() {
            let path = self.dir.join("mavlink.jsonl");
            let f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path);
            self.mavlink = count_error(f, &self.health);
        }
        if let Some(f) = self.mavlink.as_mut() {
            count_error(writeln!(f, "{line}"), &self.health);
        }
    }
}

/// A full disk: count it and keep going; what was synced stays readable.
fn count_error<T, E>(r: Result<T, E>, health: &Health) -> Option<T> {
    if r.is_err() {
        Health::count(&health.log_errors);
    }
    r.ok()
}

fn write_all<T: serde::Serialize>(sinks: &mut [RotatingLog], rec: &T, health: &Health) {
    for w in sinks {
        count_error(w.write(rec), health);
    }
}

/// Re-stamps every sink; returns how many records the last one re-stamped.
fn restamp_all(sinks: &mut [RotatingLog], stamp: &Stamp, health: &Health) -> usize {
    let mut n = 0;
    for w in sinks {
        if let Some(k) = count_error(w.restamp_with(stamp), health) {
            n = k;
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_that_does_not_fit_in_the_queue_is_counted_not_waited_for() {
        let health = Arc::new(Health::default());
        let (tx, rx) = sync_channel(2);
        let q = LogQueue {
            tx,
            health: health.clone(),
        };
        let sync = || LogMsg::Sync {
            frame_zero_us: 0.0,
            mono_zero_us: 0.0,
        };
        for _ in 0..5 {
            q.send(sync());
        }
        assert_eq!(Health::get(&health.log_dropped), 3);
        assert_eq!(Health::get(&health.log_queued), 2, "the queue's depth");
        assert_eq!(rx.try_iter().count(), 2, "the first two queued");
        drop(rx);
        q.send_blocking(sync());
        assert_eq!(Health::get(&health.log_dropped), 4, "no logger: counted");
    }

    #[test]
    fn the_logger_writes_what_was_queued_and_syncs_when_the_queue_closes() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = LogConfig {
            json_lines: true,
            ..LogConfig::default()
        };
        let health = Arc::new(Health::default());
        let (clock, _time) = gimbal::clock::ManualClock::new();
        let (q, thread) = spawn(LogSettings::new(&cfg, dir.path()), 8, health.clone(), clock);
        let reading = gimbal::rangefinder::Reading::Timeout { t_us: 42 };
        q.send(LogMsg::Laser(LaserRecord::new(&reading, |_| None)));
        drop(q);
        thread.join().unwrap();
        let csv = std::fs::read_to_string(dir.path().join("laser.csv")).unwrap();
        assert_eq!(
            csv,
            "t_us,kind,distance_mm,index,pixhawk_us\n42,timeout,,,\n"
        );
        let json = std::fs::read_to_string(dir.path().join("laser.jsonl")).unwrap();
        assert!(
            json.starts_with("{\"t_us\":42,\"kind\":\"timeout\""),
            "{json}"
        );
        assert_eq!(Health::get(&health.log_errors), 0);
    }
}
