//! The web view in-process: the server on 127.0.0.1:0 and its limits on a slot filled by hand (the
//! flight loop feeding it on fakes is tested in tests/view_loop.rs).

use super::server::{self, Sources};
use super::*;
use crate::config::{Config, LaserMode};
use crate::record::health::Health;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::time::Duration;

/// A GET over a fresh connection: status code, the `X-Balltrack-Frame` header, body.
fn get(addr: SocketAddr, path: &str) -> (u16, Option<String>, Vec<u8>) {
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(
        c,
        "GET {path} HTTP/1.1\r\nHost: t\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    c.read_to_end(&mut raw).unwrap();
    let end = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
    let head = String::from_utf8_lossy(&raw[..end]).into_owned();
    let code = head.split(' ').nth(1).unwrap().parse().unwrap();
    let frame = head
        .lines()
        .find_map(|l| l.strip_prefix("X-Balltrack-Frame: ").map(str::to_string));
    (code, frame, raw[end + 4..].to_vec())
}

fn config() -> Config {
    let mut cfg = Config::default();
    cfg.camera.realtime = false;
    cfg.camera.loops = 1;
    cfg.detector.light_correction = false;
    cfg.sync.enabled = false;
    cfg.laser.mode = LaserMode::Off;
    cfg.pwm.watchdog_ms = 0;
    cfg.view = ViewConfig {
        enabled: true,
        listen: "127.0.0.1:0".into(),
        max_viewers: 2,
    };
    cfg
}

/// A slot with one frame in it, as the loop leaves it (decoded YCbCr pixels: encoded on request).
fn filled_slot(cfg: &Config) -> Publisher {
    let p = Publisher::new(&cfg.sync);
    let record = crate::record::FrameRecord::new(&status::tests::facts());
    let data: Vec<u8> = (0..720 * 480 * 3).map(|i| (i * 7 % 251) as u8).collect();
    let image = crate::vision::image::Image::from_raw(
        720,
        480,
        crate::vision::image::PixelFormat::YCbCr24,
        data,
    )
    .unwrap();
    let searched = crate::vision::image::Rect {
        x: 0,
        y: 0,
        w: 720,
        h: 480,
    };
    let published = Published {
        record: &record,
        image: &image,
        valid: None,
        compressed: None,
        searched,
        sync_zero_us: None,
    };
    p.publish(&published);
    p.shared()
        .frame_wanted
        .store(true, std::sync::atomic::Ordering::Relaxed);
    p.publish(&published);
    p
}

#[test]
fn more_viewers_than_allowed_get_503_and_a_client_gone_mid_answer_is_harmless() {
    let cfg = config();
    let dir = tempfile::tempdir().unwrap();
    let publisher = filled_slot(&cfg);
    let health = Arc::new(Health::default());
    let sources = Sources {
        health,
        log_dir: dir.path().into(),
        log_queue: 8,
    };
    let server = ViewServer::start(&cfg.view, &publisher, sources).unwrap();
    let addr = server.addr();
    assert_eq!(get(addr, "/status?viewer=a1").0, 200);
    assert_eq!(get(addr, "/snapshot.jpg?viewer=b2").0, 200);
    // Under emulation (qemu, a loaded machine) encoding a snapshot can take longer than a place is
    // kept idle: both pages ask again, quickly, before the third comes.
    assert_eq!(get(addr, "/status?viewer=b2").0, 200);
    assert_eq!(get(addr, "/status?viewer=a1").0, 200);
    let (code, _, why) = get(addr, "/status?viewer=c3");
    assert_eq!(code, 503, "a third page with max_viewers = 2");
    assert!(String::from_utf8_lossy(&why).contains("too many viewers"));
    assert_eq!(
        get(addr, "/status?viewer=a1").0,
        200,
        "an open page keeps its place"
    );
    // Clients that ask for a snapshot and go away before the answer, ten times.
    for _ in 0..10 {
        let mut c = TcpStream::connect(addr).unwrap();
        write!(c, "GET /snapshot.jpg HTTP/1.1\r\nHost: t\r\n\r\n").unwrap();
        drop(c);
    }
    // The ten may hold every snapshot thread for a moment (a snapshot past those and their queue
    // gets "503 busy"), but status has threads of its own: it answers at once.
    let (code, _, body) = get(addr, "/status");
    assert_eq!(code, 200, "the server still answers");
    let st: serde_json::Value = serde_json::from_slice(&body).unwrap();
    // The third page, and any of the ten past the limit of snapshot writers at once.
    assert!(st["view"]["refused"].as_u64() >= Some(1), "{st}");
    assert_eq!(st["view"]["viewers"], 2);
    assert_eq!(
        st["view"]["encoded"], 1,
        "one frame, encoded once however often asked"
    );
    // The ten abandoned snapshots may still hold the snapshot threads for a while (seconds under
    // qemu-arm): until they are done a snapshot gets "503 busy", then it is answered again.
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    let jpeg = loop {
        let (code, _, body) = get(addr, "/snapshot.jpg");
        if code == 200 {
            break body;
        }
        assert_eq!(code, 503, "{}", String::from_utf8_lossy(&body));
        assert!(
            std::time::Instant::now() < deadline,
            "snapshots still refused 30 s after the abandoned ones"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(image::load_from_memory(&jpeg).unwrap().width(), 360);
}

#[test]
fn a_port_in_use_is_a_clear_error_naming_the_key() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let mut cfg = config();
    cfg.view.listen = taken.local_addr().unwrap().to_string();
    let sources = Sources {
        health: Arc::default(),
        log_dir: ".".into(),
        log_queue: 1,
    };
    let e = ViewServer::start(&cfg.view, &Publisher::new(&cfg.sync), sources)
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(
        msg.starts_with("view.listen 127.0.0.1:") && msg.to_lowercase().contains("in use"),
        "{msg}"
    );
}

/// A GET that must be answered within `bound`: its status code and how long it took.
fn timed_get(addr: SocketAddr, path: &str, bound: Duration) -> (u16, Duration) {
    let t0 = std::time::Instant::now();
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_read_timeout(Some(bound)).unwrap();
    write!(c, "GET {path} HTTP/1.1\r\nHost: t\r\n\r\n").unwrap();
    let mut raw = Vec::new();
    let _ = c.read_to_end(&mut raw);
    (code_of(&raw), t0.elapsed())
}

/// The status code of an answer's bytes, 0 when there is none.
fn code_of(answer: &[u8]) -> u16 {
    String::from_utf8_lossy(answer)
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

/// The server on a slot filled by hand (its publisher kept beside it), logs under `dir`.
fn server_on_slot(cfg: &Config, dir: &std::path::Path) -> (Publisher, ViewServer) {
    let publisher = filled_slot(cfg);
    let sources = Sources {
        health: Arc::default(),
        log_dir: dir.into(),
        log_queue: 8,
    };
    let server = ViewServer::start(&cfg.view, &publisher, sources).unwrap();
    (publisher, server)
}

/// Sends `request` as it is on a fresh connection: the status code of the answer.
fn send_raw(addr: SocketAddr, request: &[u8]) -> u16 {
    let mut c = TcpStream::connect(addr).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    c.write_all(request).unwrap();
    let mut raw = Vec::new();
    let _ = c.read_to_end(&mut raw);
    code_of(&raw)
}

#[test]
fn bad_requests_over_a_socket_get_their_4xx_and_are_counted() {
    let cfg = config();
    let dir = tempfile::tempdir().unwrap();
    let (_publisher, server) = server_on_slot(&cfg, dir.path());
    let addr = server.addr();
    let many_headers = format!(
        "GET /status HTTP/1.1\r\n{}\r\n",
        "X-A: 1\r\n".repeat(super::http::MAX_HEADERS + 1)
    );
    let bad: [(&[u8], u16); 7] = [
        (b"hello\r\n\r\n", 400),
        (b"GET /status HTTP/2.0\r\n\r\n", 400),
        (b"GET /status HTTP/1.1\r\nno colon here\r\n\r\n", 400),
        (b"\xff\xfe /status HTTP/1.1\r\n\r\n", 400),
        (many_headers.as_bytes(), 431),
        (b"POST /status HTTP/1.1\r\nHost: t\r\n\r\n", 405),
        (b"GET /servo?pan=10 HTTP/1.1\r\nHost: t\r\n\r\n", 404),
    ];
    for (request, code) in bad {
        let got = send_raw(addr, request);
        assert_eq!(got, code, "{}", String::from_utf8_lossy(request));
    }
    let (code, _, body) = get(addr, "/status");
    assert_eq!(code, 200, "the server still answers after them");
    let st: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(st["view"]["bad_requests"], bad.len() as u64, "{st}");
}

#[test]
fn status_answers_within_a_bound_while_a_client_holds_100_connections_and_idle_ones_are_cut() {
    let cfg = config();
    let dir = tempfile::tempdir().unwrap();
    let (_publisher, server) = server_on_slot(&cfg, dir.path());
    let addr = server.addr();
    // The flood: 100 connections held open, a third sending nothing, a third a snapshot request
    // never read, a third half a request head and then nothing.
    let mut held = Vec::new();
    for i in 0..100 {
        let mut c = TcpStream::connect(addr).unwrap();
        match i % 3 {
            0 => {}
            1 => write!(c, "GET /snapshot.jpg HTTP/1.1\r\nHost: x\r\n\r\n").unwrap(),
            _ => write!(c, "GET /status HTTP/1.1\r\nHo").unwrap(),
        }
        held.push(c);
    }
    // During the flood (the connections still held), status answers, each within the bound.
    let bound = Duration::from_millis(1000);
    let t0 = std::time::Instant::now();
    let mut worst = Duration::ZERO;
    while t0.elapsed() < server::HEAD_TIMEOUT + Duration::from_millis(1500) {
        let (code, took) = timed_get(addr, "/status", bound);
        assert_eq!(code, 200, "status during the flood, after {took:?}");
        worst = worst.max(took);
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(worst < bound, "the slowest status took {worst:?}");
    let (_, _, body) = get(addr, "/status");
    let st: serde_json::Value = serde_json::from_slice(&body).unwrap();
    let v = &st["view"];
    assert!(v["connections"].as_u64() >= Some(100), "{st}");
    // Past the connections allowed to wait, the oldest were closed; the idle and half-sent ones
    // left were cut when their time was up.
    assert!(v["shed"].as_u64() > Some(0), "{st}");
    assert!(v["timed_out"].as_u64() > Some(0), "{st}");
    assert!(
        v["waiting"].as_u64() <= Some(server::limits(cfg.view.max_viewers).0.pending as u64),
        "{st}"
    );
    drop(held);
}
