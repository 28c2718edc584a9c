//! The web view fed by the flight loop on fakes (a mock MJPEG camera, mock PWM outputs, a manual
//! clock) with the server on 127.0.0.1:0: the loop and the view meet only here, through the
//! loop's frame sinks, since neither module imports the other.

use balltrack::config::{Config, LaserMode};
use balltrack::flight::{Flight, PanTilt, Parts, SourceOpener, Step};
use balltrack::view::server::Sources;
use balltrack::view::{Publisher, ViewConfig, ViewServer};
use gimbal::camera::MockStep;
use gimbal::clock::{ManualClock, MonotonicClock};
use gimbal::pwm::MockPwm;
use gimbal::servo::Servo;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

fn sample_jpeg(i: usize) -> Vec<u8> {
    let p = format!(
        "{}/tests/data/sunny_sample/frame_{i:04}.jpg",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read(p).unwrap()
}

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

/// The flight loop on a mock MJPEG camera delivering frames 0..n of the bundled sample.
fn flight(cfg: &Config, n: usize, dir: &std::path::Path) -> Flight<MockPwm, ManualClock> {
    let steps = (0..n)
        .map(|i| MockStep::Frame {
            sequence: i as u32,
            t_us: 1_000_000 + i as u64 * 33_333,
            payload: sample_jpeg(i),
        })
        .collect();
    let source = Box::new(balltrack::capture::mjpeg_test_camera(
        steps,
        &MonotonicClock::default(),
    ));
    let reopen: SourceOpener = Box::new(|| Err("no second replay".into()));
    let model =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware/models/svm2015.json");
    let parts = Parts {
        source,
        reopen,
        servos: PanTilt {
            pan: Servo::new(MockPwm::default(), cfg.pan_servo.clone()).unwrap(),
            tilt: Servo::new(MockPwm::default(), cfg.tilt_servo.clone()).unwrap(),
        },
        watchdog_outputs: None,
        laser: None::<gimbal::rangefinder::Ut390b<std::io::Cursor<Vec<u8>>>>,
        classifier: balltrack::config::load_classifier(Some(&model), None).unwrap(),
        verifier: balltrack::vision::verifier::Verifier::bundled(),
        clock: ManualClock::new().0,
        stop: Arc::new(AtomicBool::new(false)),
        run_dir: dir.to_path_buf(),
        heap_bytes: || 0,
    };
    Flight::new(parts, cfg).unwrap()
}

#[test]
fn the_loop_on_fakes_serves_its_status_and_forwards_the_camera_jpeg_untouched() {
    let cfg = config();
    let dir = tempfile::tempdir().unwrap();
    let publisher = Publisher::new(&cfg.sync);
    let f = flight(&cfg, 12, dir.path());
    let sources = Sources {
        health: f.shared_health(),
        log_dir: dir.path().into(),
        log_queue: cfg.log.queue,
    };
    let server = ViewServer::start(&cfg.view, &publisher, sources).unwrap();
    let mut f = f.with_sink(publisher.clone());
    for _ in 0..5 {
        assert!(matches!(f.step().unwrap(), Step::Frame(_)));
    }
    let (code, _, body) = get(server.addr(), "/status");
    assert_eq!(code, 200);
    let st: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(st["frame"]["frame"], 4, "{st}");
    assert_eq!(st["health"]["frames"], 5);
    assert!(
        st["frame"]["detection"]["x_px"]
            .as_f64()
            .is_some_and(|x| (x - 330.0).abs() < 30.0),
        "{st}"
    );
    // A snapshot asked for while the loop runs: the loop copies the next frame's camera bytes.
    let addr = server.addr();
    let asked = std::thread::spawn(move || get(addr, "/snapshot.jpg?viewer=1"));
    while !asked.is_finished() {
        f.step().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    let (code, facts, jpeg) = asked.join().unwrap();
    assert_eq!(code, 200);
    let facts: serde_json::Value = serde_json::from_str(&facts.unwrap()).unwrap();
    let i = facts["frame"].as_u64().unwrap() as usize;
    assert!(i >= 5, "a frame after the request: {facts}");
    let sent = sample_jpeg(i);
    assert!(
        jpeg == sent,
        "frame {i} is forwarded byte for byte ({} of {} bytes)",
        jpeg.len(),
        sent.len()
    );
    assert_eq!(facts["state"], st["frame"]["state"]);
    drop(server);
    let _ = f.finish();
}
