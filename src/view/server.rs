//! The HTTP server of the web view, on threads of the lowest priority (nice 19): one accepts
//! connections and reads their requests ([`super::conns`], which also holds the connection limits),
//! a few answer them ([`super::answer`]) from the slot the loop fills ([`super::publish`]). Nothing
//! here can make the loop wait.

use super::answer::Answerer;
use super::conns::{accept_and_read, ConnCounts, Job, Lanes, Limits};
use super::{Publisher, ViewConfig};
use crate::record::health::Health;
use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

pub use super::route::VIEWER_IDLE;

/// How often the answering threads look at the stop flag while no request comes.
const TICK: Duration = Duration::from_millis(100);
/// A request head must be complete this soon after the connection opened; idle and slow clients
/// are cut then (408).
pub const HEAD_TIMEOUT: Duration = Duration::from_secs(2);
/// An answer must be taken by the client within this; a client that does not read is cut then.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(3);
/// Connections waiting for their request head, per allowed viewer (plus [`SPARE`]).
const WAITING_PER_VIEWER: usize = 4;
/// Snapshot-answering threads per allowed viewer (a page has one snapshot in flight), plus
/// [`SPARE`] for scripts; as many requests again may queue for them, more get 503.
const SNAPSHOTS_PER_VIEWER: usize = 1;
/// Threads answering the page, `/status` and bad requests (quick answers, never held up by
/// snapshots); as many again may queue, more get 503.
const QUICK_THREADS: usize = 2;
/// Room for scripts (`curl .../status`) beside the pages.
const SPARE: usize = 2;
/// The answering threads' stacks (they format JSON and copy a JPEG: little).
const STACK_BYTES: usize = 256 * 1024;

/// The web view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address could not be listened on.
    #[error("view.listen {listen}: {message}")]
    Bind {
        /// The configured address.
        listen: String,
        /// Why (e.g. the address is in use).
        message: String,
    },
    /// The OS refused a thread.
    #[error("starting the live view's threads")]
    Thread(#[source] std::io::Error),
}

/// The running server; dropping it stops it.
pub struct ViewServer {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

/// What the server reads besides the slot.
pub struct Sources {
    /// The run's counters.
    pub health: Arc<Health>,
    /// The run's log directory (its file system's free space is shown; the LED sync's `sync.json`
    /// is read from it).
    pub log_dir: PathBuf,
    /// The log queue's capacity, records.
    pub log_queue: usize,
}

/// The connection limits for `max_viewers` pages, and how many threads answer snapshots.
pub fn limits(max_viewers: usize) -> (Limits, usize) {
    let lim = Limits {
        pending: max_viewers * WAITING_PER_VIEWER + SPARE,
        head_timeout: HEAD_TIMEOUT,
    };
    (lim, max_viewers * SNAPSHOTS_PER_VIEWER + SPARE)
}

impl ViewServer {
    /// Listens on `cfg.listen` and serves from threads of its own.
    ///
    /// # Errors
    /// [`ViewError::Bind`] when the address cannot be listened on, [`ViewError::Thread`] when no
    /// thread can be started.
    pub fn start(cfg: &ViewConfig, publisher: &Publisher, src: Sources) -> Result<Self, ViewError> {
        let bind = |e: std::io::Error| ViewError::Bind {
            listen: cfg.listen.clone(),
            message: e.to_string(),
        };
        let listener = TcpListener::bind(cfg.listen.as_str()).map_err(bind)?;
        listener.set_nonblocking(true).map_err(bind)?;
        let addr = listener.local_addr().map_err(bind)?;
        let (lim, snapshot_threads) = limits(cfg.max_viewers);
        let conns = Arc::new(ConnCounts::default());
        let answerer = Arc::new(Answerer::new(
            publisher.shared(),
            src,
            cfg.max_viewers,
            conns.clone(),
        ));
        let stop = Arc::new(AtomicBool::new(false));
        let mut server = ViewServer {
            addr,
            stop: stop.clone(),
            threads: Vec::new(),
        };
        let lanes = Lanes {
            quick: server.lane("live-view-quick", QUICK_THREADS, &answerer)?,
            frames: server.lane("live-view-frames", snapshot_threads, &answerer)?,
        };
        server.spawn("live-view", move || {
            accept_and_read(&listener, &lanes, &stop, lim, &conns)
        })?;
        Ok(server)
    }

    /// A queue of `threads` places answered by as many threads named `name`.
    fn lane(
        &mut self,
        name: &str,
        threads: usize,
        answerer: &Arc<Answerer>,
    ) -> Result<SyncSender<Job>, ViewError> {
        let (tx, rx) = sync_channel::<Job>(threads);
        let rx = Arc::new(Mutex::new(rx));
        for _ in 0..threads {
            let (rx, a, stop) = (rx.clone(), answerer.clone(), self.stop.clone());
            self.spawn(name, move || answer_jobs(&rx, &a, &stop))?;
        }
        Ok(tx)
    }

    fn spawn(&mut self, name: &str, f: impl FnOnce() + Send + 'static) -> Result<(), ViewError> {
        let t = std::thread::Builder::new()
            .name(name.into())
            .stack_size(STACK_BYTES)
            .spawn(move || {
                crate::os::lower_this_thread("live view");
                f()
            })
            .map_err(ViewError::Thread)?;
        self.threads.push(t);
        Ok(())
    }

    /// The address it listens on (the port chosen when `listen` asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for ViewServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// An answering thread: takes requests until the server stops.
fn answer_jobs(rx: &Mutex<Receiver<Job>>, a: &Answerer, stop: &AtomicBool) {
    loop {
        let job = match rx.lock() {
            Ok(r) => r.recv_timeout(TICK),
            Err(_) => return,
        };
        match job {
            Ok(job) => a.answer(job),
            Err(RecvTimeoutError::Timeout) if !stop.load(Ordering::Relaxed) => {}
            Err(_) => return,
        }
    }
}
