//! Shared by the web view's end-to-end tests: `balltrack run` on the bundled recording with the fake
//! sysfs PWM tree (and the UT390B simulator, when the laser is on), `[view]` on at 127.0.0.1:0, and
//! plain HTTP against it.
#![allow(dead_code)]

use crate::common::{self, s};
use gimbal::pwm::fake;
use gimbal::rangefinder::sim::{SimSettings, Simulator};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// How a run is set up.
#[derive(Debug, Clone, Copy)]
pub struct RunOpts {
    /// `[view] max_viewers`.
    pub max_viewers: usize,
    /// Passes over the recording (0: until killed).
    pub loops: u32,
    /// The laser (the simulator) on, or off for runs that must log the same records every time
    /// (and the colour table's light correction off then too: it is compiled on a thread of its
    /// own, and when it lands would depend on the machine).
    pub laser: bool,
}

impl Default for RunOpts {
    fn default() -> Self {
        RunOpts {
            max_viewers: 4,
            loops: 0,
            laser: true,
        }
    }
}

/// A run of `balltrack run` with the view on, its stderr read in the background (a full pipe would
/// stall the run), and the laser simulator it talks to.
pub struct ViewRun {
    /// One run at a time: the server runs at nice 19, and runs of parallel tests (their loops,
    /// Chromium) beside it would starve it on a small machine.
    _one_at_a_time: std::sync::MutexGuard<'static, ()>,
    pub child: Child,
    pub addr: SocketAddr,
    _sim: Option<Simulator>,
    pub stderr: Receiver<String>,
    pub dir: tempfile::TempDir,
}

impl Drop for ViewRun {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if std::thread::panicking() {
            // What the run said, to see why.
            let said: Vec<String> = self.stderr.try_iter().collect();
            eprintln!("run's stderr:\n{}", said.join("\n"));
        }
    }
}

static ONE_RUN: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn config(o: RunOpts, root: &str, logs: &str, sim: Option<&Simulator>) -> String {
    let laser = match sim {
        Some(sim) => format!(
            "port = \"{}\"\nmode = \"single\"\ngate_on_target = false\nshot_timeout_ms = 500",
            sim.path()
        ),
        None => "mode = \"off\"".into(),
    };
    format!(
        "[camera]\ninput = \"{}\"\nrealtime = true\ndrop_late = false\nloops = {}\n\n[pwm]\nroot = \"{root}\"\n\n[laser]\n{laser}\n\n[detector]\nlight_correction = {}\n\n[log]\ndir = \"{logs}\"\n\n[sync]\nenabled = true\nled_roi = [0, 0, 16, 16]\nframes = 30\n\n[view]\nenabled = true\nlisten = \"127.0.0.1:0\"\nmax_viewers = {}\n",
        s(&common::sample()),
        o.loops,
        o.laser,
        o.max_viewers
    )
}

/// Starts a run and waits until it says where the view listens.
pub fn start_run(o: RunOpts) -> ViewRun {
    let one = ONE_RUN.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("sys");
    fake::beaglebone(&root, fake::Naming::Beagle).unwrap();
    let sim = o.laser.then(|| {
        Simulator::start(SimSettings {
            single_delay: Duration::from_millis(30),
            ..Default::default()
        })
        .unwrap()
    });
    let cfg = config(o, s(&root), s(&dir.path().join("logs")), sim.as_ref());
    let cfg_path = dir.path().join("balltrack.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let mut child = common::command(
        env!("CARGO_BIN_EXE_balltrack"),
        &["run", "--config", s(&cfg_path)],
    )
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let (tx, rx) = channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let addr = wait_for_address(&rx);
    ViewRun {
        _one_at_a_time: one,
        child,
        addr,
        _sim: sim,
        stderr: rx,
        dir,
    }
}

/// The address `run` says the view listens on.
fn wait_for_address(rx: &Receiver<String>) -> SocketAddr {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(120) {
        let Ok(line) = rx.recv_timeout(Duration::from_secs(1)) else {
            continue;
        };
        if let Some(rest) = line.strip_prefix("balltrack: live view on http://") {
            return rest.trim_end_matches('/').parse().unwrap();
        }
    }
    panic!("run never said where the live view listens");
}

/// One GET (the connection closed after it): status, headers (lower-case names), body.
pub fn http(addr: SocketAddr, method: &str, path: &str) -> (u16, Vec<(String, String)>, Vec<u8>) {
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        c,
        "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    c.read_to_end(&mut raw).unwrap();
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a header");
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.lines();
    let code = lines
        .next()
        .unwrap()
        .split(' ')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let headers = lines
        .filter_map(|l| l.split_once(": "))
        .map(|(k, v)| (k.to_ascii_lowercase(), v.to_string()))
        .collect();
    (code, headers, raw[split + 4..].to_vec())
}

pub fn status(addr: SocketAddr) -> serde_json::Value {
    let (code, _, body) = http(addr, "GET", "/status");
    assert_eq!(code, 200, "{}", String::from_utf8_lossy(&body));
    serde_json::from_slice(&body).unwrap()
}

/// Polls `/status` until `ok` holds (at most a minute).
pub fn wait_status(addr: SocketAddr, ok: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let st = status(addr);
        if ok(&st) {
            return st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "status never got there: {st}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `GET /snapshot.jpg` until it is answered 200 (at most 30 s): a snapshot that finds no frame copied
/// within the server's short wait is answered `503 no frame yet`, and on a loaded machine the loop
/// can miss that wait. Panics with the last answer's body.
pub fn snapshot(addr: SocketAddr) -> (Vec<(String, String)>, Vec<u8>) {
    let t0 = Instant::now();
    loop {
        let (code, headers, body) = http(addr, "GET", "/snapshot.jpg");
        if code == 200 {
            return (headers, body);
        }
        assert!(
            code == 503 && t0.elapsed() < Duration::from_secs(30),
            "snapshot answered {code}: {}",
            String::from_utf8_lossy(&body)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}
