//! The view's connections: one thread accepts them and reads their request heads, all at once with
//! `poll(2)` (a connection that has sent nothing costs a file descriptor, not a thread), and hands
//! each complete request to the answering threads. The limits that keep one client from starving
//! the others:
//!
//! * at most [`Limits::pending`] connections wait for their head; a new one past that closes the
//!   oldest waiting one (a flood cannot lock a newcomer out: a page's request comes at once);
//! * a head must be complete within [`Limits::head_timeout`] (idle and slow clients are cut, 408);
//! * a complete request that finds every answering thread busy and the queue full gets 503 at once;
//! * snapshots and everything else (the page, `/status`, 4xx answers) are answered by threads and
//!   queues of their own ([`Lanes`]): a flood of snapshot requests cannot hold up `/status`.

use super::http::{parse_head, Answer, Head};
use super::route::{route, Route};
use std::io::{ErrorKind, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::os::fd::AsFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::{Duration, Instant};

/// How often the thread looks at the stop flag when nothing happens.
const TICK: Duration = Duration::from_millis(100);

/// The limits on connections.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Connections waiting for their request head, at most.
    pub pending: usize,
    /// How long a connection may take to send its head.
    pub head_timeout: Duration,
}

/// A request read in full, or a head that was not one.
pub struct Job {
    /// The connection (blocking again), to answer on.
    pub stream: TcpStream,
    /// The head, or the 4xx status and why.
    pub head: Result<Head, (u16, &'static str)>,
}

/// Where complete requests go: two queues, each with answering threads of its own.
pub struct Lanes {
    /// The page, `/status` and the 4xx answers: quick to answer.
    pub quick: SyncSender<Job>,
    /// `/snapshot.jpg`: may wait for the loop's next frame and send a JPEG.
    pub frames: SyncSender<Job>,
}

impl Lanes {
    fn for_head(&self, head: &Result<Head, (u16, &'static str)>) -> &SyncSender<Job> {
        match head {
            Ok(h) if matches!(route(&h.method, &h.target), Route::Snapshot(_)) => &self.frames,
            _ => &self.quick,
        }
    }
}

/// The connection counters, shared with `/status`.
#[derive(Debug, Default)]
pub struct ConnCounts {
    /// Connections accepted.
    pub accepted: AtomicU64,
    /// Connections closed unanswered because too many were waiting (the oldest one goes), or
    /// answered 503 because every answering thread was busy.
    pub shed: AtomicU64,
    /// Clients cut for being idle or slow (a head not complete in time, an answer not taken in time).
    pub timed_out: AtomicU64,
    /// Connections waiting for their head now.
    pub waiting: AtomicU64,
}

struct Waiting {
    stream: TcpStream,
    buf: Vec<u8>,
    since: Instant,
}

/// Accepts and reads until `stop` is set (or the answering threads are gone).
pub fn accept_and_read(
    listener: &TcpListener,
    jobs: &Lanes,
    stop: &AtomicBool,
    lim: Limits,
    counts: &ConnCounts,
) {
    let mut waiting: Vec<Waiting> = Vec::with_capacity(lim.pending);
    while !stop.load(Ordering::Relaxed) {
        let due = waiting
            .first()
            .map(|w| (w.since + lim.head_timeout).saturating_duration_since(Instant::now()));
        poll_readable(listener, &waiting, due.map_or(TICK, |d| d.min(TICK)));
        accept_all(listener, &mut waiting, lim, counts);
        if !read_all(&mut waiting, jobs, lim, counts) {
            return;
        }
        counts
            .waiting
            .store(waiting.len() as u64, Ordering::Relaxed);
    }
}

/// Waits until the listener or a waiting connection has something to read, or `timeout`.
fn poll_readable(listener: &TcpListener, waiting: &[Waiting], timeout: Duration) {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    let mut fds: Vec<PollFd> = std::iter::once(listener.as_fd())
        .chain(waiting.iter().map(|w| w.stream.as_fd()))
        .map(|fd| PollFd::new(fd, PollFlags::POLLIN))
        .collect();
    let ms = timeout.as_millis().clamp(1, u128::from(u16::MAX)) as u16;
    // An error (EINTR) is a wake-up like any other: the caller looks at everything again.
    let _ = poll(&mut fds, PollTimeout::from(ms));
}

fn accept_all(listener: &TcpListener, waiting: &mut Vec<Waiting>, lim: Limits, c: &ConnCounts) {
    loop {
        let stream = match listener.accept() {
            Ok((s, _)) => s,
            Err(e) if e.kind() == ErrorKind::WouldBlock => return,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => {
                // Out of file descriptors, say: try again at the next tick.
                eprintln!("balltrack: live view: accept: {e}");
                return;
            }
        };
        c.accepted.fetch_add(1, Ordering::Relaxed);
        if stream.set_nonblocking(true).is_err() {
            continue;
        }
        let _ = stream.set_nodelay(true);
        if waiting.len() >= lim.pending.max(1) {
            // The oldest waiting connection makes room: closed without an answer.
            waiting.remove(0);
            c.shed.fetch_add(1, Ordering::Relaxed);
        }
        waiting.push(Waiting {
            stream,
            buf: Vec::new(),
            since: Instant::now(),
        });
    }
}

/// Reads what every waiting connection sent; hands on complete heads, cuts the late ones. False
/// when the answering threads are gone.
fn read_all(waiting: &mut Vec<Waiting>, jobs: &Lanes, lim: Limits, c: &ConnCounts) -> bool {
    let now = Instant::now();
    let mut alive = true;
    let mut i = 0;
    while i < waiting.len() {
        let w = &mut waiting[i];
        let head = match read_some(w) {
            Some(Ok(())) => parse_head(&w.buf),
            Some(Err(())) => {
                // The client closed or failed before its head was complete.
                waiting.swap_remove(i);
                continue;
            }
            None => Ok(None),
        };
        let head = match head {
            Ok(None) if now - w.since < lim.head_timeout => {
                i += 1;
                continue;
            }
            Ok(None) => {
                c.timed_out.fetch_add(1, Ordering::Relaxed);
                answer_now(
                    &mut w.stream,
                    &Answer::text(408, "request not sent in time"),
                );
                waiting.swap_remove(i);
                continue;
            }
            Ok(Some(h)) => Ok(h),
            Err(e) => Err(e),
        };
        alive &= hand_on(waiting.swap_remove(i).stream, head, jobs, c);
    }
    // Oldest first again (swap_remove reorders): the oldest is the one to close when full.
    waiting.sort_by_key(|w| w.since);
    alive
}

/// Reads what is there: `Some(Ok)` when bytes came, `None` when none yet, `Some(Err)` at the end.
fn read_some(w: &mut Waiting) -> Option<Result<(), ()>> {
    let mut chunk = [0u8; 1024];
    let mut got = None;
    loop {
        match w.stream.read(&mut chunk) {
            Ok(0) => return Some(Err(())),
            Ok(n) => {
                w.buf.extend_from_slice(&chunk[..n]);
                got = Some(Ok(()));
                if w.buf.len() > super::http::MAX_HEAD_BYTES {
                    return got;
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => return got,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(_) => return Some(Err(())),
        }
    }
}

/// Gives a complete request to its lane's answering threads, or answers 503 (all of them busy and
/// their queue full).
fn hand_on(
    stream: TcpStream,
    head: Result<Head, (u16, &'static str)>,
    jobs: &Lanes,
    c: &ConnCounts,
) -> bool {
    if stream.set_nonblocking(false).is_err() {
        return true;
    }
    match jobs.for_head(&head).try_send(Job { stream, head }) {
        Ok(()) => true,
        Err(TrySendError::Full(mut job)) => {
            c.shed.fetch_add(1, Ordering::Relaxed);
            answer_now(&mut job.stream, &Answer::text(503, "busy: try again"));
            true
        }
        Err(TrySendError::Disconnected(_)) => false,
    }
}

/// A short answer written without waiting (it fits in any socket buffer; a client that does not
/// read it loses it), then the connection is closed.
fn answer_now(stream: &mut TcpStream, a: &Answer) {
    let _ = stream.set_nonblocking(true);
    let _ = stream.write_all(&a.to_bytes(false));
    let _ = stream.shutdown(std::net::Shutdown::Write);
}
