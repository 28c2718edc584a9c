//! The web view end to end: `balltrack run` on the bundled recording with the fake sysfs PWM tree
//! and the UT390B simulator, `[live]` on at 127.0.0.1:0. Plain HTTP first (status, snapshot, bad
//! requests, a client that opens 100 connections), then the page in a real headless Chromium.

mod common;
use common::s;
use gimbal::pwm::fake;
use gimbal::rangefinder::sim::{SimSettings, Simulator};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// A run of `balltrack run` with the view on, its stderr read in the background (a full pipe would
/// stall the run), and the laser simulator it talks to.
struct ViewRun {
    /// One run at a time: the server runs at nice 19, and runs of parallel tests (their loops,
    /// Chromium) beside it would starve it on a small machine.
    _one_at_a_time: std::sync::MutexGuard<'static, ()>,
    child: Child,
    addr: SocketAddr,
    _sim: Simulator,
    stderr: Receiver<String>,
    dir: tempfile::TempDir,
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

fn start_run(max_viewers: usize) -> ViewRun {
    let one = ONE_RUN.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("sys");
    fake::beaglebone(&root, fake::Naming::Beagle).unwrap();
    let sim = Simulator::start(SimSettings {
        single_delay: Duration::from_millis(30),
        ..Default::default()
    })
    .unwrap();
    let cfg = format!(
        "[camera]\ninput = \"{}\"\nrealtime = true\nloops = 0\n\n[pwm]\nroot = \"{}\"\n\n[laser]\nport = \"{}\"\nmode = \"single\"\ngate_on_target = false\nshot_timeout_ms = 500\n\n[log]\ndir = \"{}\"\n\n[sync]\nenabled = true\nled_roi = [0, 0, 16, 16]\n\n[live]\nenabled = true\nlisten = \"127.0.0.1:0\"\nmax_viewers = {max_viewers}\n",
        s(&common::sample()),
        s(&root),
        sim.path(),
        s(&dir.path().join("logs"))
    );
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

/// One HTTP/1.0-style GET (the connection closed after it): status, headers (lower-case names), body.
fn http(addr: SocketAddr, method: &str, path: &str) -> (u16, Vec<(String, String)>, Vec<u8>) {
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

fn status(addr: SocketAddr) -> serde_json::Value {
    let (code, _, body) = http(addr, "GET", "/status");
    assert_eq!(code, 200, "{}", String::from_utf8_lossy(&body));
    serde_json::from_slice(&body).unwrap()
}

/// Polls `/status` until `ok` holds (at most a minute).
fn wait_status(addr: SocketAddr, ok: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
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

#[test]
fn a_run_serves_status_and_snapshots_and_counts_bad_requests() {
    let run = start_run(4);
    let st = wait_status(run.addr, |s| {
        s["frame"]["laser"].is_object() && s["health"]["fps"].as_f64() > Some(5.0)
    });
    let f = &st["frame"];
    assert!(
        ["acquire", "track", "lost"].contains(&f["state"].as_str().unwrap()),
        "{st}"
    );
    assert_eq!(
        (f["width_px"].clone(), f["height_px"].clone()),
        (720.into(), 480.into())
    );
    assert!(st["health"]["disk_free_mb"].as_u64().is_some(), "{st}");
    let (code, headers, jpeg) = http(run.addr, "GET", "/snapshot.jpg");
    assert_eq!(code, 200);
    let facts: serde_json::Value = serde_json::from_str(
        &headers
            .iter()
            .find(|(k, _)| k == "x-balltrack-frame")
            .unwrap()
            .1,
    )
    .unwrap();
    assert!(facts["frame"].is_u64());
    let img = image::load_from_memory(&jpeg).unwrap();
    assert_eq!(
        (img.width(), img.height()),
        (360, 240),
        "a replayed frame is sent at half size"
    );
    // Bad requests: 4xx, counted; the page and status still answer.
    assert_eq!(http(run.addr, "POST", "/status").0, 405);
    assert_eq!(http(run.addr, "GET", "/servo?pan=10").0, 404);
    assert_eq!(http(run.addr, "GET", "/status?viewer=zz").0, 400);
    assert_eq!(status(run.addr)["view"]["bad_requests"], 3);
    let (code, _, page) = http(run.addr, "GET", "/");
    assert!(code == 200 && String::from_utf8_lossy(&page).contains("balltrack live view"));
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
fn four_pages_polling_neither_slow_the_loop_nor_drop_a_frame_or_a_record() {
    let run = start_run(4);
    let before = wait_status(run.addr, |s| {
        s["health"]["frames"].as_u64() > Some(10) && s["health"]["fps"].as_f64() > Some(0.0)
    });
    let pace = before["health"]["fps"].as_f64().unwrap();
    let f0 = before["health"]["frames"].as_u64().unwrap();
    let t0 = Instant::now();
    // Four pages, each asking for its status and a snapshot 4 times a second for 3 s, as page.html does.
    let pages: Vec<_> = (1..=4)
        .map(|id| {
            let addr = run.addr;
            std::thread::spawn(move || {
                let mut ok = 0;
                for _ in 0..12 {
                    ok += (http(addr, "GET", &format!("/status?viewer={id}")).0 == 200) as u32;
                    ok +=
                        (http(addr, "GET", &format!("/snapshot.jpg?viewer={id}")).0 == 200) as u32;
                    std::thread::sleep(Duration::from_millis(250));
                }
                ok
            })
        })
        .collect();
    let answered: u32 = pages.into_iter().map(|p| p.join().unwrap()).sum();
    assert_eq!(answered, 4 * 24, "every request of the four pages answered");
    let after = status(run.addr);
    let rate =
        (after["health"]["frames"].as_u64().unwrap() - f0) as f64 / t0.elapsed().as_secs_f64();
    assert_pace(pace, rate, "with 4 pages");
    assert_eq!(after["health"]["log_dropped"], 0, "{after}");
    assert_eq!(after["health"]["dropped_frames"], 0, "{after}");
    assert_eq!(after["view"]["viewers"], 4, "{after}");
    let (code, _, _) = http(run.addr, "GET", "/status?viewer=5");
    assert_eq!(code, 503, "a fifth page is refused");
}

#[test]
fn a_client_with_100_connections_neither_stops_the_loop_nor_the_view() {
    let run = start_run(4);
    let before = wait_status(run.addr, |s| {
        s["health"]["frames"].as_u64() > Some(10) && s["health"]["fps"].as_f64() > Some(0.0)
    });
    let pace = before["health"]["fps"].as_f64().unwrap();
    let t0 = Instant::now();
    // 100 connections held open, half of them sending nothing, half a request they never read.
    let mut held = Vec::new();
    for i in 0..100 {
        let mut c = TcpStream::connect(run.addr).unwrap();
        if i % 2 == 0 {
            let _ = write!(c, "GET /snapshot.jpg HTTP/1.1\r\nHost: x\r\n\r\n");
        }
        held.push(c);
    }
    // The loop's pace over the flood, from the frame counts before and after it (a status asked
    // for during the flood can wait: see the issue note; the loop must not).
    let f0 = before["health"]["frames"].as_u64().unwrap();
    std::thread::sleep(Duration::from_secs(3));
    drop(held);
    let after = status(run.addr);
    let f1 = after["health"]["frames"].as_u64().unwrap();
    let rate = (f1 - f0) as f64 / t0.elapsed().as_secs_f64();
    assert_pace(pace, rate, "with 100 connections held open");
    assert_eq!(after["health"]["log_dropped"], 0, "{after}");
    assert_eq!(after["health"]["dropped_frames"], 0, "{after}");
}

// ---------------------------------------------------------------------------------------------
// The page in headless Chromium.

/// Chromium, or why the browser test cannot run. With `CI` set a missing browser fails the test,
/// unless `.ci/run` said loudly that it could not install it (BALLTRACK_SKIP_BROWSER=1).
fn chromium() -> Option<PathBuf> {
    if cfg!(target_arch = "arm") {
        // The armv7 suite runs under qemu-user: the page is checked by the x86_64 suite.
        eprintln!("NOTE: the browser test runs in the x86_64 suite, not under qemu-arm");
        return None;
    }
    let p = std::env::var_os("BALLTRACK_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| "/usr/bin/chromium".into());
    if p.is_file() {
        return Some(p);
    }
    if std::env::var_os("CI").is_some() && std::env::var_os("BALLTRACK_SKIP_BROWSER").is_none() {
        panic!(
            "CI is set but {} is missing and .ci/run did not mark the browser test skipped",
            p.display()
        );
    }
    eprintln!(
        "SKIPPED: the browser test: no Chromium at {} (apt-get install chromium)",
        p.display()
    );
    None
}

/// Runs headless Chromium on `url` with `extra` (--dump-dom or --screenshot=FILE); its stdout.
fn browse(chrome: &Path, profile: &Path, url: &str, extra: &str) -> String {
    let out = std::process::Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1280,760",
            "--virtual-time-budget=3000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(extra)
        .arg(url)
        .output()
        .expect("run chromium");
    assert!(
        out.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The text of the element with this id in a dumped DOM.
fn text_of(dom: &str, id: &str) -> String {
    let start = dom
        .find(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no #{id}"));
    let rest = &dom[start..];
    let open = rest.find('>').unwrap() + 1;
    let close = rest[open..].find("</").unwrap();
    rest[open..open + close].to_string()
}

#[test]
fn the_page_in_headless_chromium_updates_and_its_circle_lies_on_the_ball() {
    let Some(chrome) = chromium() else { return };
    let run = start_run(4);
    wait_status(run.addr, |s| {
        s["frame"]["laser"].is_object() && s["frame"]["detection"].is_object()
    });
    let url = format!("http://{}/", run.addr);
    let profile = run.dir.path().join("chromium-profile");
    let first = browse(&chrome, &profile, &url, "--dump-dom");
    std::thread::sleep(Duration::from_millis(700));
    let second = browse(&chrome, &profile, &url, "--dump-dom");
    for dom in [&first, &second] {
        assert!(
            ["acquire", "track", "lost"].contains(&text_of(dom, "state").as_str()),
            "state: {dom}"
        );
        assert!(
            text_of(dom, "distance").ends_with("ms old"),
            "distance: {}",
            text_of(dom, "distance")
        );
        assert!(
            text_of(dom, "fps").parse::<f64>().unwrap() > 5.0,
            "fps: {}",
            text_of(dom, "fps")
        );
        assert!(text_of(dom, "p_ball").parse::<f64>().is_ok());
    }
    assert_ne!(
        text_of(&first, "frameno"),
        text_of(&second, "frameno"),
        "the page updates"
    );
    let shot = run.dir.path().join("view.png");
    browse(
        &chrome,
        &profile,
        &url,
        &format!("--screenshot={}", shot.display()),
    );
    if let Some(keep) = std::env::var_os("BALLTRACK_KEEP_SCREENSHOT") {
        std::fs::copy(&shot, keep).unwrap();
    }
    assert_circle_on_ball(&image::open(&shot).unwrap().to_rgb8());
}

/// The green detection circle's pixels in the screenshot: their centre and mean radius; inside it,
/// mostly ball pink.
fn assert_circle_on_ball(img: &image::RgbImage) {
    let green: Vec<(f64, f64)> = img
        .enumerate_pixels()
        // Only the frame (720x480 at the page's top left), not the legend beside it.
        .filter(|(x, y, p)| *x < 720 && *y < 480 && p[1] > 200 && p[0] < 90 && p[2] < 90)
        .map(|(x, y, _)| (x as f64, y as f64))
        .collect();
    assert!(
        green.len() > 30,
        "no detection circle drawn ({} green pixels)",
        green.len()
    );
    let n = green.len() as f64;
    let (cx, cy) = (
        green.iter().map(|p| p.0).sum::<f64>() / n,
        green.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let r = green
        .iter()
        .map(|p| ((p.0 - cx).powi(2) + (p.1 - cy).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    assert!(r > 3.0 && r < 80.0, "radius {r}");
    let (mut inside, mut pink) = (0, 0);
    for (x, y, p) in img.enumerate_pixels() {
        if ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt() < 0.6 * r {
            inside += 1;
            let [r, g, b] = p.0.map(i32::from);
            // The ball's pink (red well above green, above blue); the sky, wall and shirt are not.
            pink += (r > 100 && r - g > 40 && r > b) as usize;
        }
    }
    assert!(
        pink * 2 > inside,
        "the circle at ({cx:.0}, {cy:.0}) r {r:.0} holds {pink} pink pixels of {inside}"
    );
}
