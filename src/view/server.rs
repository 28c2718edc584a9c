//! The HTTP server of the web view: tiny_http on one thread of the lowest priority (the threads
//! tiny_http starts for its connections inherit it). Requests are answered one at a time from the
//! slot the loop fills ([`super::publish`]); nothing here can make the loop wait.

use super::publish::Shared;
use super::route::{route, Route, Viewers};
use super::snapshot::{jpeg_into, Jpeg, MIN_FRAME_INTERVAL};
use super::status::{frame_value, status_value, LogFigures, Measured, ViewCounters};
use super::{LiveViewConfig, Publisher};
use crate::flight::health::{cpu_seconds, Health};
use gimbal::clock::{Clock, MonotonicClock, Timestamp};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use tiny_http::{Header, Request, Response, StatusCode};

pub use super::route::VIEWER_IDLE;

/// The page, embedded in the binary.
const PAGE: &str = include_str!("page.html");
/// How often the server looks at the stop flag and its figures while no request comes.
const TICK: Duration = Duration::from_millis(100);
/// The figures measured here (fps, CPU, disk) are refreshed this often.
const MEASURE_PERIOD: Duration = Duration::from_secs(1);
/// How long a snapshot request waits for the loop to copy a newer frame.
const SNAPSHOT_WAIT: Duration = Duration::from_millis(150);
/// Snapshots are written by threads of their own (a client that does not read must not stall the
/// server); at most this many per allowed viewer, plus a few for scripts, at once. More get 503.
const WRITERS_PER_VIEWER: usize = 2;
/// The lowest scheduling priority (nice 19).
const LOWEST_PRIORITY: i32 = 19;

/// The web view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address could not be listened on.
    #[error("live.listen {listen}: {message}")]
    Bind {
        /// The configured address.
        listen: String,
        /// Why (e.g. the address is in use).
        message: String,
    },
    /// The OS refused the thread.
    #[error("starting the live view's thread")]
    Thread(#[source] std::io::Error),
}

/// The running server; dropping it stops it.
pub struct ViewServer {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// What the server reads besides the slot.
pub struct Sources {
    /// The run's counters.
    pub health: Arc<Health>,
    /// The log directory (its file system's free space is shown).
    pub log_dir: PathBuf,
    /// The log queue's capacity, records.
    pub log_queue: usize,
}

impl ViewServer {
    /// Listens on `cfg.listen` and serves from a thread of its own.
    ///
    /// # Errors
    /// [`ViewError::Bind`] when the address cannot be listened on, [`ViewError::Thread`] when no
    /// thread can be started.
    pub fn start(
        cfg: &LiveViewConfig,
        publisher: &Publisher,
        src: Sources,
    ) -> Result<Self, ViewError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let (listen, max, shared, stop2) = (
            cfg.listen.clone(),
            cfg.max_viewers,
            publisher.shared(),
            stop.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("live-view".into())
            .spawn(move || {
                lower_priority();
                let server = match tiny_http::Server::http(listen.as_str()) {
                    Ok(s) => s,
                    Err(e) => {
                        let _ = tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let addr = server.server_addr().to_ip();
                let _ = tx.send(addr.ok_or_else(|| "not an IP address".to_string()));
                State::new(shared, src, Viewers::new(max)).serve(&server, &stop2);
            })
            .map_err(ViewError::Thread)?;
        let bind = |message| ViewError::Bind {
            listen: cfg.listen.clone(),
            message,
        };
        let addr = rx
            .recv()
            .map_err(|_| bind("the server thread ended".into()))?
            .map_err(bind)?;
        Ok(ViewServer {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    /// The address it listens on (the port chosen when `listen` asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for ViewServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Lowers the calling thread (on Linux a priority is a thread's, and threads it starts inherit it).
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority have no memory preconditions.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        if libc::setpriority(libc::PRIO_PROCESS, tid, LOWEST_PRIORITY) != 0 {
            eprintln!(
                "balltrack: live view: could not lower its priority: {}",
                std::io::Error::last_os_error()
            );
        }
    }
}

/// The server thread's state.
struct State {
    shared: Arc<Shared>,
    src: Sources,
    viewers: Viewers,
    counters: ViewCounters,
    clock: MonotonicClock,
    measured: Measured,
    last_measure: Option<(Timestamp, u64, f64)>,
    jpeg: Jpeg,
    /// Snapshot writers running now.
    writers: Arc<AtomicUsize>,
    /// Answers a client did not take, counted by the writers too.
    gone: Arc<AtomicU64>,
    /// When the loop was last asked for a frame.
    last_asked: Option<Timestamp>,
}

impl State {
    fn new(shared: Arc<Shared>, src: Sources, viewers: Viewers) -> State {
        let counters = ViewCounters {
            max_viewers: viewers.max(),
            ..Default::default()
        };
        State {
            shared,
            src,
            viewers,
            counters,
            clock: MonotonicClock::default(),
            measured: Measured::default(),
            last_measure: None,
            jpeg: Jpeg {
                frame: u64::MAX,
                ..Default::default()
            },
            last_asked: None,
            writers: Arc::default(),
            gone: Arc::default(),
        }
    }

    fn serve(mut self, server: &tiny_http::Server, stop: &AtomicBool) {
        while !stop.load(Ordering::Relaxed) {
            self.measure();
            match server.recv_timeout(TICK) {
                Ok(Some(req)) => self.answer(req),
                Ok(None) => {}
                Err(e) => {
                    eprintln!("balltrack: live view stopped: {e}");
                    return;
                }
            }
        }
    }

    /// Refreshes fps, CPU load and disk space once per [`MEASURE_PERIOD`].
    fn measure(&mut self) {
        let now = self.clock.now();
        let frames = Health::get(&self.src.health.frames);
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
        (self.measured.disk_free_mb, self.measured.disk_total_mb) = disk_mb(&self.src.log_dir);
        self.last_measure = Some((now, frames, cpu));
    }

    fn answer(&mut self, req: Request) {
        let r = route(req.method().as_str(), req.url());
        let viewer = match r {
            Route::Status(v) | Route::Snapshot(v) => v,
            _ => None,
        };
        if let Some(id) = viewer {
            if !self.viewers.admit(id, self.clock.now()) {
                self.counters.refused += 1;
                return self.send(req, text(503, "too many viewers: close another page first"));
            }
        }
        match r {
            Route::Page => {
                let page = Response::from_string(PAGE);
                self.send(req, with(page, "Content-Type", "text/html; charset=utf-8"))
            }
            Route::Status(_) => {
                let body = self.status().to_string();
                let json = Response::from_string(body);
                self.send(req, with(json, "Content-Type", "application/json"))
            }
            Route::Snapshot(_) => self.snapshot(req),
            Route::Bad(code, why) => {
                self.counters.bad_requests += 1;
                self.send(req, text(code, why))
            }
        }
    }

    fn status(&mut self) -> serde_json::Value {
        let s = &self.shared;
        self.counters.viewers = self.viewers.open(self.clock.now());
        self.counters.frames_copied = s.frames_copied.load(Ordering::Relaxed);
        self.counters.slot_busy = s.slot_busy.load(Ordering::Relaxed);
        self.counters.client_gone = self.gone.load(Ordering::Relaxed);
        let log = LogFigures {
            capacity: self.src.log_queue,
        };
        let latest = s.latest.lock().map(|l| l.clone()).unwrap_or(None);
        status_value(
            latest.as_ref(),
            &self.src.health,
            &self.measured,
            log,
            &self.counters,
        )
    }

    /// Asks the loop for a frame, waits a little for it, and answers with the newest JPEG there is.
    fn snapshot(&mut self, req: Request) {
        let copied = self.shared.frames_copied.load(Ordering::Relaxed);
        // However many viewers ask, the loop copies a frame at most once per MIN_FRAME_INTERVAL.
        let recent = self
            .last_asked
            .is_some_and(|t| self.clock.now() - t < MIN_FRAME_INTERVAL);
        if !recent {
            self.last_asked = Some(self.clock.now());
            self.shared.frame_wanted.store(true, Ordering::Relaxed);
            let due = self.clock.now() + SNAPSHOT_WAIT;
            while self.shared.frames_copied.load(Ordering::Relaxed) == copied
                && self.clock.now() < due
            {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let overlay = match self.fresh_jpeg() {
            Ok(o) => o,
            Err(why) => return self.send(req, text(503, why)),
        };
        // Sent with its length, never chunked: a client sees at once how much is coming.
        let resp = Response::from_data(self.jpeg.bytes.clone()).with_chunked_threshold(usize::MAX);
        let resp = with(resp, "Content-Type", "image/jpeg");
        let resp = with(resp, "Cache-Control", "no-store");
        let resp = with(resp, "X-Balltrack-Frame", &overlay);
        self.send_from_thread(req, resp)
    }

    /// The JPEG of the newest frame copied (made once per frame) and that frame's facts as JSON.
    fn fresh_jpeg(&mut self) -> Result<String, &'static str> {
        let shared = self.shared.clone();
        let slot = shared.frame.lock().map_err(|_| "no frame")?;
        let copy = slot.as_ref().ok_or("no frame yet")?;
        if copy.latest.record.frame != self.jpeg.frame {
            if let Err(e) = jpeg_into(copy, &mut self.jpeg) {
                self.jpeg.frame = u64::MAX;
                eprintln!("balltrack: live view: {e}");
                return Err("the frame could not be encoded");
            }
            if !self.jpeg.forwarded {
                self.counters.encoded += 1;
            }
        }
        Ok(frame_value(&copy.latest).to_string())
    }

    fn send<R: std::io::Read>(&mut self, req: Request, resp: Response<R>) {
        if req.respond(resp).is_err() {
            self.gone.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Writes a large answer from a thread of its own (which inherits the low priority), so that a
    /// client that does not read stalls only that thread; past the limit of writers, 503.
    fn send_from_thread(&mut self, req: Request, resp: Response<std::io::Cursor<Vec<u8>>>) {
        let limit = self.viewers.max() * WRITERS_PER_VIEWER + 4;
        if self.writers.load(Ordering::Relaxed) >= limit {
            self.counters.refused += 1;
            return self.send(req, text(503, "too many snapshots being sent"));
        }
        let (writers, gone) = (self.writers.clone(), self.gone.clone());
        writers.fetch_add(1, Ordering::Relaxed);
        let spawned = std::thread::Builder::new()
            .name("live-view-write".into())
            .spawn(move || {
                if req.respond(resp).is_err() {
                    gone.fetch_add(1, Ordering::Relaxed);
                }
                writers.fetch_sub(1, Ordering::Relaxed);
            });
        if spawned.is_err() {
            // The request went with the closure: tiny_http answers 500 when it is dropped.
            self.writers.fetch_sub(1, Ordering::Relaxed);
            self.counters.refused += 1;
        }
    }
}

/// `resp` with the header added (a value HTTP does not allow, never made here, is left out).
fn with<R: std::io::Read>(resp: Response<R>, name: &str, value: &str) -> Response<R> {
    match Header::from_bytes(name.as_bytes(), value.as_bytes()) {
        Ok(h) => resp.with_header(h),
        Err(()) => resp,
    }
}

fn text(code: u16, why: &str) -> Response<std::io::Cursor<Vec<u8>>> {
    let resp = Response::from_string(format!("{code}: {why}\n")).with_status_code(StatusCode(code));
    with(resp, "Content-Type", "text/plain; charset=utf-8")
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
