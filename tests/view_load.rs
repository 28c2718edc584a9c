//! The web view under load, end to end on `balltrack run` (the bundled recording, the fake PWM
//! tree): a client holding 100 connections must not keep `/status` from answering, and neither four
//! pages nor that client may change what the loop logs or drops.

mod common;
mod view_run;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use view_run::{start_run, status, wait_status, RunOpts, ViewRun};

/// A status asked for during the flood must be answered within this (the server is at nice 19
/// beside a loop at 30 fps; on a loaded 2-core machine).
const STATUS_BOUND: Duration = Duration::from_millis(1500);

/// 100 connections from one client: a third send nothing, a third a snapshot request they never
/// read, a third half a request head.
fn flood(addr: SocketAddr) -> Vec<TcpStream> {
    (0..100)
        .filter_map(|i| {
            let mut c = TcpStream::connect(addr).ok()?;
            let _ = match i % 3 {
                0 => Ok(()),
                1 => write!(c, "GET /snapshot.jpg HTTP/1.1\r\nHost: x\r\n\r\n"),
                _ => write!(c, "GET /status HTTP/1.1\r\nHo"),
            };
            Some(c)
        })
        .collect()
}

/// A status over a fresh connection, with how long it took; code 0 when no answer came in `bound`.
fn timed_status(addr: SocketAddr, bound: Duration) -> (u16, Duration) {
    let t0 = Instant::now();
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_read_timeout(Some(bound)).unwrap();
    write!(c, "GET /status HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut raw = Vec::new();
    let _ = c.read_to_end(&mut raw);
    let code = String::from_utf8_lossy(&raw)
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (code, t0.elapsed())
}

/// A GET's status code; `None` when it failed (the run ended, say).
fn try_get(addr: SocketAddr, path: &str) -> Option<u16> {
    let mut c = TcpStream::connect(addr).ok()?;
    c.set_read_timeout(Some(Duration::from_secs(10))).ok()?;
    write!(c, "GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").ok()?;
    let mut raw = Vec::new();
    c.read_to_end(&mut raw).ok()?;
    String::from_utf8_lossy(&raw)
        .split(' ')
        .nth(1)?
        .parse()
        .ok()
}

/// The loop kept at least 70 % of the frame rate it had before (on x86_64; under qemu-arm the rate
/// is the emulator's, so there only the dropped frames and records are checked).
fn assert_pace(before_fps: f64, during_fps: f64, what: &str) {
    if cfg!(target_arch = "arm") {
        eprintln!(
            "NOTE: under qemu-arm the loop's pace {what} is not checked ({during_fps:.1} fps)"
        );
        return;
    }
    assert!(
        during_fps > 0.7 * before_fps,
        "the loop kept its pace ({before_fps:.1} fps before): {during_fps:.1} fps {what}"
    );
}

#[test]
fn status_answers_within_a_bound_during_a_100_connection_flood_and_the_loop_keeps_pace() {
    let run = start_run(RunOpts::default());
    let before = wait_status(run.addr, |s| {
        s["health"]["frames"].as_u64() > Some(10) && s["health"]["fps"].as_f64() > Some(0.0)
    });
    let pace = before["health"]["fps"].as_f64().unwrap();
    let f0 = before["health"]["frames"].as_u64().unwrap();
    let t0 = Instant::now();
    let held = flood(run.addr);
    assert_eq!(held.len(), 100, "the client holds 100 connections");
    // During the flood, the connections still held (past the server's 2 s head timeout too).
    let mut worst = Duration::ZERO;
    while t0.elapsed() < Duration::from_secs(4) {
        let (code, took) = timed_status(run.addr, STATUS_BOUND * 2);
        assert_eq!(code, 200, "status during the flood ({took:?})");
        worst = worst.max(took);
        std::thread::sleep(Duration::from_millis(200));
    }
    let during = status(run.addr);
    drop(held);
    assert!(
        worst < STATUS_BOUND,
        "the slowest status during the flood took {worst:?}"
    );
    let f1 = during["health"]["frames"].as_u64().unwrap();
    let rate = (f1 - f0) as f64 / t0.elapsed().as_secs_f64();
    assert_pace(pace, rate, "with 100 connections held open");
    assert_eq!(during["health"]["log_dropped"], 0, "{during}");
    assert_eq!(during["health"]["dropped_frames"], 0, "{during}");
    let v = &during["view"];
    assert!(
        v["shed"].as_u64() > Some(0),
        "connections past the limit closed: {during}"
    );
    assert!(v["timed_out"].as_u64() > Some(0), "idle ones cut: {during}");
}

/// What a run is watched by.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Load {
    Nobody,
    FourPages,
    Flood,
}

/// Keeps `load` on the run until `done`; returns the requests answered 200.
fn apply(load: Load, addr: SocketAddr, done: Arc<AtomicBool>) -> Vec<std::thread::JoinHandle<u32>> {
    let answered = Arc::new(AtomicU32::new(0));
    let pages = match load {
        Load::Nobody => 0,
        Load::FourPages => 4,
        Load::Flood => 1,
    };
    (0..pages)
        .map(|id| {
            let (done, answered) = (done.clone(), answered.clone());
            std::thread::spawn(move || {
                while !done.load(Ordering::Relaxed) {
                    if load == Load::Flood {
                        // A fresh 100 every second (the server cuts idle ones after 2 s).
                        let held = flood(addr);
                        std::thread::sleep(Duration::from_secs(1));
                        drop(held);
                        continue;
                    }
                    for path in ["/status", "/snapshot.jpg"] {
                        let ok = try_get(addr, &format!("{path}?viewer={id:x}")) == Some(200);
                        answered.fetch_add(ok as u32, Ordering::Relaxed);
                    }
                    std::thread::sleep(Duration::from_millis(250));
                }
                answered.load(Ordering::Relaxed)
            })
        })
        .collect()
}

/// Runs two passes over the recording under `load`: the frames it logged (frames.csv's frame and
/// t_us), and its summary's frames, skipped frames and dropped records.
fn logged_under(load: Load) -> (Vec<String>, [u64; 3], u32) {
    let mut run: ViewRun = start_run(RunOpts {
        max_viewers: 4,
        loops: 2,
        laser: false,
    });
    let done = Arc::new(AtomicBool::new(false));
    let load_threads = apply(load, run.addr, done.clone());
    let t0 = Instant::now();
    while run.child.try_wait().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run never ended"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    done.store(true, Ordering::Relaxed);
    let answered = load_threads.into_iter().map(|t| t.join().unwrap()).sum();
    let said: Vec<String> = run.stderr.try_iter().collect();
    let summary = said
        .iter()
        .find_map(|l| {
            serde_json::from_str::<serde_json::Value>(l)
                .ok()?
                .get("summary")
                .cloned()
        })
        .unwrap_or_else(|| panic!("no summary: {said:?}"));
    let counts = ["frames", "skipped", "log_dropped"].map(|k| summary[k].as_u64().unwrap());
    let csv = std::fs::read_to_string(run.dir.path().join("logs/run-0001/frames.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // Which frames were logged: their index and capture time. (The records' other columns vary
    // from run to run even with nobody watching: the servos' motion is on the wall clock.)
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| ["frame", "t_us"].contains(&header[i]))
        .collect();
    let rows = std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter()
                .map(|&i| f.get(i).copied().unwrap_or(""))
                .collect::<Vec<_>>()
                .join(",")
        }))
        .collect();
    (rows, counts, answered)
}

#[test]
fn frames_logged_and_dropped_are_the_same_with_nobody_four_pages_or_a_100_connection_client() {
    let (alone, alone_counts, _) = logged_under(Load::Nobody);
    assert_eq!(
        alone_counts,
        [82, 0, 0],
        "two passes of 41 frames, none dropped"
    );
    assert_eq!(alone.len(), 1 + 82, "a header and a row per frame");
    for load in [Load::FourPages, Load::Flood] {
        let (rows, counts, answered) = logged_under(load);
        if load == Load::FourPages {
            assert!(answered > 20, "the pages were answered: {answered}");
        }
        assert_eq!(
            counts, alone_counts,
            "frames, skipped, log_dropped with {load:?}"
        );
        let differ: Vec<_> = rows.iter().zip(&alone).filter(|(a, b)| a != b).collect();
        assert!(
            rows.len() == alone.len() && differ.is_empty(),
            "with {load:?}: {} rows, {} differ from the run nobody watched, first (header {}):\n{:?}",
            rows.len(),
            differ.len(),
            alone[0],
            differ.first()
        );
    }
}
