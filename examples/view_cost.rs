//! What the web view costs the flight loop, per frame: `view_cost RECORDING off|idle|viewer|viewers4
//! FRAMES`.
//!
//! Runs the flight loop on a recording played as a camera (the fake device: MJPEG frames keep their
//! bytes, YUYV frames are raw), on mock servos and no laser, and brackets each `step()` with the
//! qemu instruction counter's markers (`scripts/view-cost.sh` runs it under `qemu-arm -cpu
//! cortex-a8`). Modes: `off` (no view), `idle` (the view on, nobody watching), `viewer` (one page:
//! every 7th frame, about 4 a second at 30 fps, a snapshot is asked for and the server's work for
//! it, the JPEG and the status JSON, is done inside the same bracket, as it shares the one core;
//! `viewers4`: four pages, which the server serves from the same one frame copy and JPEG, with four
//! status JSONs and four copies of the JPEG's bytes).
//! A camera never ends, so it stops after FRAMES frames. Prints one letter per bracket, in order (`F` a frame, `-` anything else), for matching the counter's
//! log.

mod support;

use balltrack::capture::{CameraSource, ReplayOpener};
use balltrack::config::Config;
use balltrack::flight::{Flight, Step};
use balltrack::icount as roi;
use balltrack::view::snapshot::{jpeg_into, Jpeg};
use balltrack::view::status::{status_value, LogFigures, Measured, ViewCounters};
use balltrack::view::Publisher;
use gimbal::camera::Capture;
use gimbal::clock::{ManualClock, MonotonicClock};
use gimbal::pwm::MockPwm;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// A page asks for a snapshot every this many frames (250 ms polling at 30 fps, rounded up).
const VIEWER_EVERY: u64 = 7;

fn flight(dir: PathBuf, run_dir: PathBuf) -> (Flight<MockPwm, ManualClock>, Config) {
    let cfg = support::desk_config();
    let clock = MonotonicClock::default();
    let mode = ReplayOpener::mode_of(&dir).expect("a recording (balltrack convert)");
    let opener = ReplayOpener::new(dir, clock.clone());
    let cap = Capture::open(opener, mode, Duration::from_millis(500), 4).expect("replay");
    let parts = support::desk_parts(
        &cfg,
        Box::new(CameraSource::new(cap, clock)),
        ManualClock::new().0,
        run_dir,
    );
    (Flight::new(parts, &cfg).unwrap(), cfg)
}

/// The server's work for `pages` pages asking for a snapshot and a status, done here: one JPEG
/// (made once per frame however many ask), then per page its bytes and a status.
fn serve_once(
    publisher: &Publisher,
    jpeg: &mut Jpeg,
    health: &balltrack::record::health::Health,
    pages: usize,
) {
    let shared = publisher.shared();
    if let Some(copy) = shared.frame.lock().unwrap().as_ref() {
        jpeg_into(copy, jpeg).unwrap();
    }
    for _ in 0..pages {
        std::hint::black_box(jpeg.bytes.clone());
        let latest = shared.latest.lock().unwrap().clone();
        let s = status_value(
            latest.as_ref(),
            health,
            &Measured::default(),
            LogFigures::default(),
            &ViewCounters::default(),
        );
        std::hint::black_box(s.to_string());
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (Some(dir), Some(mode), Some(Ok(limit))) = (
        args.next(),
        args.next(),
        args.next().map(|n| n.parse::<u64>()),
    ) else {
        eprintln!("usage: view_cost RECORDING off|idle|viewer|viewers4 FRAMES");
        std::process::exit(2);
    };
    let run_dir = std::env::temp_dir().join(format!("view-cost-{}", std::process::id()));
    std::fs::create_dir_all(&run_dir).unwrap();
    let (f, cfg) = flight(dir.into(), run_dir.clone());
    let health = f.shared_health();
    let publisher = Publisher::new(&cfg.sync);
    let mut f = match mode.as_str() {
        "off" => f,
        "idle" | "viewer" | "viewers4" => f.with_sink(publisher.clone()),
        other => panic!("mode {other}: off, idle, viewer or viewers4"),
    };
    let pages = match mode.as_str() {
        "viewer" => 1,
        "viewers4" => 4,
        _ => 0,
    };
    let viewer = pages > 0;
    let (mut frames, mut jpeg, mut kinds) = (0u64, Jpeg::default(), String::new());
    while frames < limit {
        let asks = viewer && frames % VIEWER_EVERY == 0;
        roi::start();
        if asks {
            publisher
                .shared()
                .frame_wanted
                .store(true, Ordering::Relaxed);
        }
        let step = f.step().unwrap();
        if asks {
            serve_once(&publisher, &mut jpeg, &health, pages);
        }
        roi::stop();
        kinds.push(if matches!(step, Step::Frame(_)) {
            'F'
        } else {
            '-'
        });
        match step {
            Step::Frame(_) => frames += 1,
            Step::Skipped | Step::Dropped | Step::Reopening => {}
            Step::Done | Step::Stopped => break,
        }
    }
    let _ = f.finish();
    let _ = std::fs::remove_dir_all(&run_dir);
    println!("{kinds}");
    eprintln!("{mode}: {frames} frames");
}
