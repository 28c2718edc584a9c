//! The web view end to end: `balltrack run` on the bundled recording with the fake sysfs PWM tree
//! and the UT390B simulator, `[view]` on at 127.0.0.1:0. Plain HTTP first (status, snapshot, bad
//! requests), then the page in a real headless Chromium. The load (4 pages, a 100-connection
//! client) is `tests/view_load.rs`.

mod common;
mod view_run;
use std::path::{Path, PathBuf};
use std::time::Duration;
use view_run::{http, snapshot, start_run, status, wait_status, RunOpts};

#[test]
fn a_run_serves_status_and_snapshots_and_counts_bad_requests() {
    let run = start_run(RunOpts::default());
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
    let (headers, jpeg) = snapshot(run.addr);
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
    // Four pages open; a fifth is refused.
    for id in 1..=4 {
        assert_eq!(
            http(run.addr, "GET", &format!("/status?viewer={id}")).0,
            200
        );
    }
    assert_eq!(
        http(run.addr, "GET", "/status?viewer=5").0,
        503,
        "a fifth page"
    );
    assert_eq!(status(run.addr)["view"]["viewers"], 4);
    let (code, _, page) = http(run.addr, "GET", "/");
    assert!(code == 200 && String::from_utf8_lossy(&page).contains("balltrack live view"));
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
    let run = start_run(RunOpts::default());
    // Until the LED sync has decided (`[sync] frames = 30`: the first second), so that its result
    // is on the page.
    wait_status(run.addr, |s| {
        s["frame"]["laser"].is_object()
            && s["frame"]["detection"].is_object()
            && s["health"]["led_sync"].is_object()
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
        // The log queue's depth, the camera's sequence gaps, the LED region and the sync's result.
        let log = text_of(dom, "log");
        assert!(
            log.contains(" queued, ") && log.contains(" dropped"),
            "log: {log}"
        );
        assert!(
            text_of(dom, "camera_gaps").parse::<u64>().is_ok(),
            "camera gaps"
        );
        let led = text_of(dom, "led_region");
        assert!(led.starts_with("0, 0, 16, 16 "), "LED region: {led}");
        let sync = text_of(dom, "sync");
        assert!(
            sync.starts_with("not found in ") || sync.starts_with("found: LED on in frame "),
            "the sync's result: {sync}"
        );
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
