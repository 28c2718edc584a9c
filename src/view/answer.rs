//! Answering one request: the page, `/status`, `/snapshot.jpg` or a 4xx, from the slot the loop
//! fills. Runs on the server's answering threads (nice 19); the state they share is behind short
//! locks, and none is held while a snapshot waits for the loop or an answer is written.

use super::conns::{ConnCounts, Job};
use super::http::Answer;
use super::publish::{Shared, SyncState};
use super::route::{route, Route, Viewers};
use super::server::{Sources, WRITE_TIMEOUT};
use super::snapshot::{jpeg_into, Jpeg, MIN_FRAME_INTERVAL};
use super::status::{frame_value, rect, status_value, LogFigures, Measured, ViewCounters};
use crate::record::health::{cpu_seconds, Health};
use gimbal::clock::{Clock, MonotonicClock, Timestamp};
use std::io::{ErrorKind, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The page, embedded in the binary.
const PAGE: &str = include_str!("page.html");
/// The figures measured here (fps, CPU, disk) are refreshed at most this often.
const MEASURE_PERIOD: Duration = Duration::from_secs(1);
/// How long a snapshot request waits for the loop to copy a newer frame.
const SNAPSHOT_WAIT: Duration = Duration::from_millis(150);

/// The answering threads' shared state.
pub struct Answerer {
    shared: Arc<Shared>,
    src: Sources,
    clock: MonotonicClock,
    conns: Arc<ConnCounts>,
    bad_requests: AtomicU64,
    refused: AtomicU64,
    client_gone: AtomicU64,
    encoded: AtomicU64,
    inner: Mutex<Inner>,
    jpeg: Mutex<Jpeg>,
}

/// What changes with the requests.
struct Inner {
    viewers: Viewers,
    measured: Measured,
    last_measure: Option<(Timestamp, u64, f64)>,
    /// When the loop was last asked for a frame.
    last_asked: Option<Timestamp>,
}

impl Answerer {
    /// Answers from `shared` for at most `max_viewers` pages.
    pub fn new(
        shared: Arc<Shared>,
        src: Sources,
        max_viewers: usize,
        conns: Arc<ConnCounts>,
    ) -> Answerer {
        Answerer {
            shared,
            src,
            clock: MonotonicClock::default(),
            conns,
            bad_requests: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            client_gone: AtomicU64::new(0),
            encoded: AtomicU64::new(0),
            inner: Mutex::new(Inner {
                viewers: Viewers::new(max_viewers),
                measured: Measured::default(),
                last_measure: None,
                last_asked: None,
            }),
            jpeg: Mutex::new(Jpeg {
                frame: u64::MAX,
                ..Default::default()
            }),
        }
    }

    /// Answers one request and closes its connection; a client that does not take the answer
    /// within [`WRITE_TIMEOUT`] is cut (counted).
    pub fn answer(&self, job: Job) {
        let Job { mut stream, head } = job;
        let (answer, head_only) = match head {
            Ok(h) => (self.route(&h.method, &h.target), h.method == "HEAD"),
            Err((code, why)) => {
                self.bad_requests.fetch_add(1, Ordering::Relaxed);
                (Answer::text(code, why), false)
            }
        };
        let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
        match stream.write_all(&answer.to_bytes(head_only)) {
            Ok(()) => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                self.conns.timed_out.fetch_add(1, Ordering::Relaxed);
            }
            Err(_) => {
                self.client_gone.fetch_add(1, Ordering::Relaxed);
            }
        }
        let _ = stream.shutdown(std::net::Shutdown::Write);
    }

    fn route(&self, method: &str, target: &str) -> Answer {
        let r = route(method, target);
        if let Route::Status(Some(id)) | Route::Snapshot(Some(id)) = r {
            let admitted = match self.inner.lock() {
                Ok(mut i) => i.viewers.admit(id, self.clock.now()),
                Err(_) => false,
            };
            if !admitted {
                self.refused.fetch_add(1, Ordering::Relaxed);
                return Answer::text(503, "too many viewers: close another page first");
            }
        }
        match r {
            Route::Page => Answer {
                code: 200,
                content_type: "text/html; charset=utf-8",
                headers: Vec::new(),
                body: PAGE.as_bytes().to_vec(),
            },
            Route::Status(_) => Answer {
                code: 200,
                content_type: "application/json",
                headers: vec![("Cache-Control", "no-store".into())],
                body: self.status().to_string().into_bytes(),
            },
            Route::Snapshot(_) => self.snapshot(),
            Route::Bad(code, why) => {
                self.bad_requests.fetch_add(1, Ordering::Relaxed);
                Answer::text(code, why)
            }
        }
    }

    fn status(&self) -> serde_json::Value {
        let latest = self.shared.latest.lock().map(|l| l.clone()).unwrap_or(None);
        let Ok(mut inner) = self.inner.lock() else {
            return serde_json::Value::Null;
        };
        let now = self.clock.now();
        inner.measure(now, &self.src);
        if latest
            .as_ref()
            .is_some_and(|l| matches!(l.sync, SyncState::Found(_) | SyncState::NotFound))
            && inner.measured.led_sync.is_none()
        {
            inner.measured.led_sync = read_sync(&self.src.log_dir);
        }
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        let counters = ViewCounters {
            viewers: inner.viewers.open(now),
            max_viewers: inner.viewers.max(),
            bad_requests: g(&self.bad_requests),
            refused: g(&self.refused),
            client_gone: g(&self.client_gone),
            frames_copied: g(&self.shared.frames_copied),
            slot_busy: g(&self.shared.slot_busy),
            encoded: g(&self.encoded),
            connections: g(&self.conns.accepted),
            waiting: g(&self.conns.waiting),
            shed: g(&self.conns.shed),
            timed_out: g(&self.conns.timed_out),
        };
        let log = LogFigures {
            capacity: self.src.log_queue,
        };
        status_value(
            latest.as_ref(),
            &self.src.health,
            &inner.measured,
            log,
            &counters,
        )
    }

    /// Asks the loop for a frame, waits a little for it, and answers with the newest JPEG there is.
    fn snapshot(&self) -> Answer {
        let copied = self.shared.frames_copied.load(Ordering::Relaxed);
        // However many viewers ask, the loop copies a frame at most once per MIN_FRAME_INTERVAL.
        let ask = self.inner.lock().is_ok_and(|mut i| {
            let now = self.clock.now();
            let recent = i.last_asked.is_some_and(|t| now - t < MIN_FRAME_INTERVAL);
            if !recent {
                i.last_asked = Some(now);
            }
            !recent
        });
        if ask {
            self.shared.frame_wanted.store(true, Ordering::Relaxed);
            let due = self.clock.now() + SNAPSHOT_WAIT;
            while self.shared.frames_copied.load(Ordering::Relaxed) == copied
                && self.clock.now() < due
            {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        match self.fresh_jpeg() {
            Ok((bytes, facts)) => Answer {
                code: 200,
                content_type: "image/jpeg",
                headers: vec![
                    ("Cache-Control", "no-store".into()),
                    ("X-Balltrack-Frame", facts),
                ],
                body: bytes,
            },
            Err(why) => Answer::text(503, why),
        }
    }

    /// The JPEG of the newest frame copied (made once per frame) and that frame's facts as JSON,
    /// with the part of it decoded this frame (`decoded_px`; none: all of it).
    fn fresh_jpeg(&self) -> Result<(Vec<u8>, String), &'static str> {
        let slot = self.shared.frame.lock().map_err(|_| "no frame")?;
        let copy = slot.as_ref().ok_or("no frame yet")?;
        let mut jpeg = self.jpeg.lock().map_err(|_| "no frame")?;
        if copy.latest.record.frame != jpeg.frame {
            if let Err(e) = jpeg_into(copy, &mut jpeg) {
                jpeg.frame = u64::MAX;
                eprintln!("balltrack: live view: {e}");
                return Err("the frame could not be encoded");
            }
            if !jpeg.forwarded {
                self.encoded.fetch_add(1, Ordering::Relaxed);
            }
        }
        let mut facts = frame_value(&copy.latest);
        facts["decoded_px"] = match (copy.kind, copy.valid) {
            (super::publish::PixelKind::Raw(_), Some(v)) => rect(v),
            _ => serde_json::Value::Null,
        };
        Ok((jpeg.bytes.clone(), facts.to_string()))
    }
}

impl Inner {
    /// Refreshes fps, CPU load and disk space, at most once per [`MEASURE_PERIOD`] (over the time
    /// since the last refresh).
    fn measure(&mut self, now: Timestamp, src: &Sources) {
        let frames = Health::get(&src.health.frames);
        let cpu = cpu_seconds().unwrap_or(0.0);
        match self.last_measure {
            Some((t, _, _)) if now - t < MEASURE_PERIOD => return,
            Some((t, f, c)) => {
                let span = (now - t).as_secs_f64();
                self.measured.fps = (frames - f) as f64 / span;
                self.measured.cpu_percent = (cpu - c) / span * 100.0;
            }
            None => {}
        }
        (self.measured.disk_free_mb, self.measured.disk_total_mb) = disk_mb(&src.log_dir);
        self.last_measure = Some((now, frames, cpu));
    }
}

/// The LED sync's result as the run wrote it (`sync.json` in the run's directory): the LED region
/// found, the LED frame, its on-time and uncertainty, Pixhawk time zero; or that none was found.
fn read_sync(run_dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(run_dir.join("sync.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("sync").cloned()
}

/// Free and total space of the file system holding `dir`, MB.
fn disk_mb(dir: &Path) -> (Option<u64>, Option<u64>) {
    use std::os::unix::ffi::OsStrExt;
    let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) else {
        return (None, None);
    };
    // SAFETY: `c` is a NUL-terminated path and `st` a properly sized out-parameter.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return (None, None);
    }
    let mb = |blocks: u64| blocks.saturating_mul(st.f_frsize as u64) >> 20;
    (Some(mb(st.f_bavail as u64)), Some(mb(st.f_blocks as u64)))
}
