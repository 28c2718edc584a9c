//! The flight loop in-process, on fakes and a manual clock: no camera, no sysfs, no serial port and
//! no real sleeps. Every wait below is for an event the fakes report (a PWM write, a laser command),
//! bounded only so that a broken build fails instead of hanging.

use super::*;
use crate::frames::{DecodeOptions, DecodeRequest, FrameError, SourceInfo};
use gimbal::clock::{ManualClock, ManualTime};
use gimbal::pwm::{MockPwm, PwmError};
use gimbal::rangefinder::protocol::{distance_packet, Command};
use gimbal::rangefinder::LaserConfig;
use std::collections::VecDeque;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Mutex;

/// What a test waits at most for an event that should come at once.
const EVENT_BOUND: Duration = Duration::from_secs(10);

/// A PWM output shared by every handle on it, as two handles on one sysfs channel are; reports each
/// duty written.
#[derive(Clone)]
struct SharedPwm {
    pwm: Arc<Mutex<MockPwm>>,
    duties: Sender<u64>,
}

impl SharedPwm {
    fn new() -> (SharedPwm, Receiver<u64>) {
        let (duties, rx) = channel();
        let pwm = Arc::new(Mutex::new(MockPwm::default()));
        (SharedPwm { pwm, duties }, rx)
    }

    fn duty(&self) -> u64 {
        self.pwm.lock().unwrap().duty_ns()
    }
}

impl PwmChannel for SharedPwm {
    fn configure(&mut self, period_ns: u64, duty_ns: u64) -> Result<(), PwmError> {
        self.pwm.lock().unwrap().configure(period_ns, duty_ns)
    }
    fn set_duty_ns(&mut self, duty_ns: u64) -> Result<(), PwmError> {
        let r = self.pwm.lock().unwrap().set_duty_ns(duty_ns);
        let _ = self.duties.send(duty_ns);
        r
    }
    fn set_enabled(&mut self, on: bool) -> Result<(), PwmError> {
        self.pwm.lock().unwrap().set_enabled(on)
    }
    fn period_ns(&self) -> u64 {
        self.pwm.lock().unwrap().period_ns()
    }
    fn duty_ns(&self) -> u64 {
        self.duty()
    }
}

/// What a scripted source does on a call.
#[derive(Debug, Clone, Copy)]
enum Cue {
    /// The next of the bundled sample's frames.
    Frame,
    /// The camera is away: an error item, as the capture path yields while it reconnects.
    Away,
}

/// A camera played from a script over the bundled sample's frames; ends with the script.
struct ScriptedCamera {
    frames: VecDeque<Frame>,
    script: VecDeque<Cue>,
    stats: CaptureStats,
}

impl ScriptedCamera {
    fn new(frames: &[Frame], script: &[Cue]) -> ScriptedCamera {
        ScriptedCamera {
            frames: frames.iter().cloned().collect(),
            script: script.iter().copied().collect(),
            stats: CaptureStats::default(),
        }
    }
}

impl FrameSource for ScriptedCamera {
    fn next_frame(&mut self, _req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        match self.script.pop_front()? {
            Cue::Frame => {
                self.stats.frames += 1;
                self.frames.pop_front().map(Ok)
            }
            Cue::Away => {
                self.stats.timeouts += 1;
                Some(Err(FrameError {
                    index: self.stats.frames,
                    source_name: "scripted".into(),
                    message: "camera away, reconnecting".into(),
                }))
            }
        }
    }
    fn info(&self) -> SourceInfo {
        SourceInfo {
            capture: Some(self.stats),
            ..SourceInfo::of_len(None)
        }
    }
}

/// A UT390B that never answers, unless given a reply; reports every command written to it.
struct FakeLaserPort {
    commands: Sender<Vec<u8>>,
    replies: Arc<Mutex<VecDeque<u8>>>,
}

impl Read for FakeLaserPort {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut r = self.replies.lock().unwrap();
        let n = buf.len().min(r.len());
        for b in buf.iter_mut().take(n) {
            *b = r.pop_front().unwrap_or(0);
        }
        Ok(n)
    }
}

impl Write for FakeLaserPort {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let _ = self.commands.send(b.to_vec());
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The first `n` frames of the bundled sample.
fn sample_frames(n: usize) -> Vec<Frame> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sunny_sample");
    let mut src = crate::frames::open(&dir, DecodeOptions::default()).unwrap();
    (0..n)
        .map(|_| src.next_frame(&DecodeRequest::WHOLE).unwrap().unwrap())
        .collect()
}

/// The 2015 model alone, no light correction: nothing left for the table thread, so the tracker's
/// output does not depend on when a thread gets to run.
fn test_config() -> Config {
    let mut cfg = Config::default();
    cfg.camera.realtime = false;
    cfg.camera.loops = 1;
    cfg.detector.light_correction = false;
    cfg.sync.enabled = false;
    cfg.laser.mode = LaserMode::Off;
    cfg.pwm.watchdog_ms = 0;
    cfg
}

fn classifier() -> Classifier {
    let model =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware/models/svm2015.json");
    crate::config::load_classifier(Some(&model), None).unwrap()
}

/// A flight on fakes, and the handles a test looks through.
struct Rig {
    flight: Flight<SharedPwm, ManualClock>,
    time: ManualTime,
    stop: Arc<AtomicBool>,
    pan: SharedPwm,
    tilt: SharedPwm,
    pan_duties: Receiver<u64>,
    tilt_duties: Receiver<u64>,
    dir: tempfile::TempDir,
    reopened: Arc<Mutex<u32>>,
}

fn rig(cfg: &Config, source: impl FrameSource + 'static, laser: Option<FakeLaserPort>) -> Rig {
    rig_timed(cfg, |_| source, laser)
}

/// [`rig`] with a source made from the rig's clock handle (a source that moves the time).
fn rig_timed<S: FrameSource + 'static>(
    cfg: &Config,
    source: impl FnOnce(ManualTime) -> S,
    laser: Option<FakeLaserPort>,
) -> Rig {
    let (clock, time) = ManualClock::new();
    let source = source(time.clone());
    let (pan, pan_duties) = SharedPwm::new();
    let (tilt, tilt_duties) = SharedPwm::new();
    let dir = tempfile::tempdir().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let reopened = Arc::new(Mutex::new(0));
    let reopen: SourceOpener = {
        let reopened = reopened.clone();
        let frames = sample_frames(3);
        Box::new(move || {
            *reopened.lock().unwrap() += 1;
            Ok(Box::new(ScriptedCamera::new(&frames, &[Cue::Frame; 3])) as Box<dyn FrameSource>)
        })
    };
    let parts = Parts {
        source: Box::new(source),
        reopen,
        servos: PanTilt {
            pan: Servo::new(pan.clone(), cfg.pan_servo.clone()).unwrap(),
            tilt: Servo::new(tilt.clone(), cfg.tilt_servo.clone()).unwrap(),
        },
        watchdog_outputs: Some(PanTilt {
            pan: pan.clone(),
            tilt: tilt.clone(),
        }),
        laser: laser.map(|p| Ut390b::new(p, cfg.laser.driver.clone())),
        classifier: classifier(),
        verifier: crate::vision::verifier::Verifier::bundled(),
        clock,
        stop: stop.clone(),
        run_dir: dir.path().to_path_buf(),
        heap_bytes: || 0,
    };
    Rig {
        flight: Flight::new(parts, cfg).unwrap(),
        time,
        stop,
        pan,
        tilt,
        pan_duties,
        tilt_duties,
        dir,
        reopened,
    }
}

fn park_ns(cfg: &Config) -> (u64, u64) {
    let (p, t) = (&cfg.pan_servo, &cfg.tilt_servo);
    (p.pulse_ns(p.park_deg), t.pulse_ns(t.park_deg))
}

fn frames_csv(dir: &std::path::Path) -> Vec<csv::StringRecord> {
    csv::Reader::from_path(dir.join("frames.csv"))
        .unwrap()
        .records()
        .map(|r| r.unwrap())
        .collect()
}

/// Steps until `n` frames are processed; returns their records.
fn frames(f: &mut Flight<SharedPwm, ManualClock>, n: usize) -> Vec<FrameRecord> {
    let mut out = Vec::new();
    while out.len() < n {
        match f.step().unwrap() {
            Step::Frame(r) => out.push(r),
            Step::Skipped | Step::Reopening => {}
            other => panic!("ended early: {other:?}"),
        }
    }
    out
}

#[test]
fn a_stop_request_parks_both_servos_and_every_frame_processed_is_logged() {
    let cfg = test_config();
    let src = ScriptedCamera::new(&sample_frames(12), &[Cue::Frame; 12]);
    let mut r = rig(&cfg, src, None);
    let recs = frames(&mut r.flight, 8);
    assert!(recs.iter().all(|x| x.detected == 1), "the ball is tracked");
    let (pan_park, tilt_park) = park_ns(&cfg);
    assert_ne!(r.pan.duty(), pan_park, "tracking moved the pan servo");
    // SIGTERM: the signal handler sets the flag.
    r.stop.store(true, Ordering::Relaxed);
    assert_eq!(r.flight.step().unwrap(), Step::Stopped);
    assert_eq!(r.flight.step().unwrap(), Step::Stopped, "and stays stopped");
    let s = r.flight.finish();
    assert!(s.parked);
    assert_eq!((r.pan.duty(), r.tilt.duty()), (pan_park, tilt_park));
    assert_eq!((s.frames, s.detected, s.skipped), (8, 8, 0));
    let logged = frames_csv(r.dir.path());
    assert_eq!(logged.len(), 8, "every record written, the logs closed");
    let first: Vec<&str> = logged[0].iter().take(5).collect();
    let want = recs[0].frame.to_string();
    assert_eq!(first[0], want);
    assert_eq!(first[3], recs[0].state);
}

#[test]
fn the_watchdog_parks_a_stuck_loop_through_its_own_handles_and_the_loop_takes_over() {
    let mut cfg = test_config();
    cfg.pwm.watchdog_ms = 400;
    let src = ScriptedCamera::new(&sample_frames(12), &[Cue::Frame; 12]);
    let mut r = rig(&cfg, src, None);
    // Eight frames (of the twelve scripted) take the pan well away from park whatever the law's gains.
    let before = frames(&mut r.flight, 8);
    let (pan_park, _) = park_ns(&cfg);
    assert_ne!(r.pan.duty(), pan_park);
    // What the servo may move in one frame (the sample's 30 fps).
    let slew_deg = cfg.pan_servo.max_slew_deg_s / 30.0 + 1e-6;
    let from_park = |deg: f64| (deg - cfg.pan_servo.park_deg).abs();
    assert!(
        from_park(before[7].pan_deg) > slew_deg,
        "premise: far from park"
    );
    assert!(
        !r.flight.health().watchdog_parked.load(Ordering::Relaxed),
        "no trip while beating"
    );
    while r.pan_duties.try_recv().is_ok() {}
    assert!(
        r.time.wait_for_sleeper(Timestamp::ZERO, EVENT_BOUND),
        "the watchdog watches"
    );
    // The loop hangs (nothing calls step) while a second passes.
    r.time.advance(Duration::from_secs(1));
    let parked = |duties: &Receiver<u64>, park: u64| {
        (0..1000)
            .map(|_| duties.recv_timeout(EVENT_BOUND).unwrap())
            .any(|d| d == park)
    };
    assert!(
        parked(&r.pan_duties, pan_park),
        "the watchdog wrote the park pulse"
    );
    assert!(parked(&r.tilt_duties, park_ns(&cfg).1), "tilt parked too");
    // It tells the loop right after the writes.
    let told = std::time::Instant::now();
    while !r.flight.health().watchdog_parked.load(Ordering::Relaxed) && told.elapsed() < EVENT_BOUND
    {
        std::thread::yield_now();
    }
    assert!(r.flight.health().watchdog_parked.load(Ordering::Relaxed));
    // Frames again: the loop takes over from the parked position and tracks.
    let recs = frames(&mut r.flight, 4);
    assert!(!r.flight.health().watchdog_parked.load(Ordering::Relaxed));
    assert!(recs.iter().all(|x| x.detected == 1));
    assert!(
        from_park(recs[0].pan_deg) <= slew_deg,
        "from park: {}",
        recs[0].pan_deg
    );
    r.stop.store(true, Ordering::Relaxed);
    r.flight.step().unwrap();
    assert_eq!(r.flight.finish().watchdog_trips, 1);
}

/// Lets the laser thread run its pass at the manual time `at` (it sleeps until then, after the
/// pass before), and waits until that pass is done (it sleeps again, until the next).
fn laser_pass_at(time: &ManualTime, at: Duration) {
    time.set(Timestamp::ZERO + at);
    let next = Timestamp::ZERO + at + laser::POLL_PERIOD;
    assert!(
        time.wait_for_sleeper(next, EVENT_BOUND),
        "the pass at {at:?} is done"
    );
}

fn laser_config(shot_timeout_ms: u64) -> Config {
    let mut cfg = test_config();
    cfg.laser.mode = LaserMode::Single;
    cfg.laser.driver = LaserConfig {
        shot_timeout_ms,
        retries: 0,
        gate_on_target: false,
        ..LaserConfig::default()
    };
    cfg
}

#[test]
fn a_laser_that_never_answers_logs_a_timeout_and_the_loop_never_waits_for_it() {
    let cfg = laser_config(500);
    let (tx, commands) = channel();
    let port = FakeLaserPort {
        commands: tx,
        replies: Default::default(),
    };
    let src = ScriptedCamera::new(&sample_frames(12), &[Cue::Frame; 12]);
    let mut r = rig(&cfg, src, Some(port));
    laser_pass_at(&r.time, Duration::ZERO);
    let shot = Command::SingleShot.bytes().to_vec();
    assert_eq!(
        commands.try_recv().ok(),
        Some(shot.clone()),
        "a shot at once"
    );
    // Frames flow while the shot is outstanding.
    let before = frames(&mut r.flight, 3);
    assert!(before.iter().all(|x| x.distance_mm.is_none()));
    laser_pass_at(&r.time, Duration::from_millis(400));
    assert!(commands.try_recv().is_err(), "still waiting for the reply");
    laser_pass_at(&r.time, Duration::from_millis(600));
    // Timed out: reported, and the next pass fires again.
    laser_pass_at(&r.time, Duration::from_millis(605));
    assert_eq!(
        commands.try_recv().ok(),
        Some(shot),
        "fired again after the timeout"
    );
    frames(&mut r.flight, 3);
    r.stop.store(true, Ordering::Relaxed);
    r.flight.step().unwrap();
    let s = r.flight.finish();
    assert_eq!((s.frames, s.distances), (6, 0));
    let off = Command::LaserOff.bytes().to_vec();
    assert_eq!(
        commands.try_iter().last(),
        Some(off),
        "laser switched off at the end"
    );
    let laser = std::fs::read_to_string(r.dir.path().join("laser.csv")).unwrap();
    let lines: Vec<&str> = laser.lines().collect();
    assert_eq!(lines.len(), 2, "{laser}");
    assert_eq!(lines[1], "600000,timeout,,,", "stamped on the manual clock");
}

#[test]
fn a_distance_reaches_the_frame_records_with_its_age() {
    let cfg = laser_config(2500);
    let (tx, _commands) = channel();
    let replies: Arc<Mutex<VecDeque<u8>>> = Default::default();
    let port = FakeLaserPort {
        commands: tx,
        replies: replies.clone(),
    };
    let src = ScriptedCamera::new(&sample_frames(6), &[Cue::Frame; 6]);
    let mut r = rig(&cfg, src, Some(port));
    laser_pass_at(&r.time, Duration::ZERO);
    let packet = distance_packet(5123);
    // Stamped at its first byte: the arrival less its transmission time (10 bits a byte at 115200 baud).
    let tx_us = packet.len() as u64 * 10 * 1_000_000 / 115_200;
    replies.lock().unwrap().extend(packet);
    laser_pass_at(&r.time, Duration::from_millis(30));
    r.time.set(Timestamp::from_micros(100_000));
    let rec = frames(&mut r.flight, 1).remove(0);
    assert_eq!(rec.distance_mm, Some(5123));
    assert_eq!(
        rec.distance_age_ms,
        Some((100_000 - (30_000 - tx_us)) / 1000)
    );
    r.stop.store(true, Ordering::Relaxed);
    r.flight.step().unwrap();
    assert_eq!(r.flight.finish().distances, 1);
}

#[test]
fn a_camera_that_goes_away_is_skipped_meanwhile_and_the_ball_is_tracked_again() {
    let cfg = test_config();
    let mut script = vec![Cue::Frame; 5];
    script.extend([Cue::Away; 20]);
    script.extend([Cue::Frame; 5]);
    let src = ScriptedCamera::new(&sample_frames(10), &script);
    let mut r = rig(&cfg, src, None);
    let mut steps = Vec::new();
    loop {
        match r.flight.step().unwrap() {
            Step::Done => break,
            s => steps.push(s),
        }
    }
    let skipped = steps.iter().filter(|s| **s == Step::Skipped).count();
    let recs: Vec<&FrameRecord> = steps
        .iter()
        .filter_map(|s| match s {
            Step::Frame(r) => Some(r),
            _ => None,
        })
        .collect();
    assert_eq!((skipped, recs.len()), (20, 10));
    assert!(recs[5..].iter().all(|x| x.detected == 1), "tracked again");
    let s = r.flight.finish();
    assert_eq!((s.frames, s.skipped), (10, 20));
    let cam = s.camera.expect("the camera's counters");
    assert_eq!((cam.frames, cam.timeouts), (10, 20));
    assert_eq!(
        *r.reopened.lock().unwrap(),
        0,
        "loops = 1: no second replay"
    );
}

#[test]
fn a_source_that_ends_is_opened_again_for_each_replay_asked_for() {
    let mut cfg = test_config();
    cfg.camera.loops = 3;
    let src = ScriptedCamera::new(&sample_frames(3), &[Cue::Frame; 3]);
    let mut r = rig(&cfg, src, None);
    let mut replays = 0;
    let mut n = 0;
    loop {
        match r.flight.step().unwrap() {
            Step::Frame(_) => n += 1,
            Step::Reopening => replays += 1,
            Step::Done => break,
            s => panic!("{s:?}"),
        }
    }
    assert_eq!((n, replays), (9, 2));
    assert_eq!(*r.reopened.lock().unwrap(), 2);
    assert_eq!(r.flight.step().unwrap(), Step::Done);
    assert_eq!(r.flight.finish().frames, 9);
}

#[test]
fn the_frame_interval_comes_from_the_timestamps() {
    let mut p = Pass::new(Timestamp::ZERO);
    assert_eq!(p.frame_dt(0), DEFAULT_FRAME_DT_S, "the first frame");
    assert!((p.frame_dt(33_333) - 0.033_333).abs() < 1e-9);
    assert!(
        (p.frame_dt(100_000) - 0.066_667).abs() < 1e-9,
        "one frame dropped"
    );
    assert_eq!(p.frame_dt(100_000), DEFAULT_FRAME_DT_S, "no time passed");
    assert_eq!(
        p.frame_dt(1_200_000),
        DEFAULT_FRAME_DT_S,
        "a pause is not a frame period"
    );
}

#[test]
fn a_dropped_frame_gives_the_servos_the_time_that_really_passed() {
    let mut cfg = test_config();
    // A slow servo: slew-limited on every frame while the ball is off centre.
    cfg.pan_servo.max_slew_deg_s = 30.0;
    let mut frames_in = sample_frames(8);
    frames_in.remove(3);
    let src = ScriptedCamera::new(&frames_in, &[Cue::Frame; 7]);
    let mut r = rig(&cfg, src, None);
    let recs = frames(&mut r.flight, 7);
    let mut last = (0, cfg.pan_servo.park_deg);
    for rec in &recs {
        let dt = (rec.t_us - last.0) as f64 / 1e6;
        let dt = if rec.frame == 0 {
            DEFAULT_FRAME_DT_S
        } else {
            dt
        };
        let moved = (rec.pan_deg - last.1).abs();
        assert!(
            (moved - 30.0 * dt).abs() < 1e-6,
            "frame {}: moved {moved} in {dt} s",
            rec.frame
        );
        last = (rec.t_us, rec.pan_deg);
    }
    assert_eq!(recs[3].frame, 4, "frame 3 was dropped");
    r.stop.store(true, Ordering::Relaxed);
    r.flight.step().unwrap();
    r.flight.finish();
}

#[test]
fn a_camera_unplugged_and_back_through_the_capture_path_is_reopened_and_tracked_again() {
    use gimbal::camera::{Capture, MockOpener, MockStep, Mode};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sunny_sample");
    let jpeg = |k: u32| std::fs::read(dir.join(format!("frame_{k:04}.jpg"))).unwrap();
    let frame = |k: u32| MockStep::Frame {
        sequence: k,
        t_us: 5_000_000 + k as u64 * 33_333,
        payload: jpeg(k),
    };
    let mut before: Vec<MockStep> = (0..5).map(frame).collect();
    before.push(MockStep::Gone);
    let after: Vec<MockStep> = (5..10).map(frame).collect();
    let opener = MockOpener {
        // Open; then unplugged: not there at the first try, back at the second.
        opens: vec![Some((None, before)), None, Some((None, after))].into(),
    };
    let mode = Mode {
        format: gimbal::camera::CameraFormat::Mjpeg,
        width: 720,
        height: 480,
        fps: 30.0,
    };
    let cap = Capture::open(opener, mode, Duration::from_millis(1), 1).unwrap();
    let src = crate::capture::CameraSource::new(cap, gimbal::clock::MonotonicClock::default());
    let cfg = test_config();
    let mut r = rig(&cfg, src, None);
    let (mut recs, mut skipped) = (Vec::new(), 0);
    while recs.len() < 10 {
        match r.flight.step().unwrap() {
            Step::Frame(x) => recs.push(x),
            Step::Skipped => skipped += 1,
            s => panic!("{s:?}"),
        }
        assert!(skipped < 100, "never came back");
    }
    assert_eq!(
        skipped, 3,
        "the call that lost it, the failed reopen, the reopen"
    );
    assert!(recs[5..].iter().all(|x| x.detected == 1), "tracked again");
    r.stop.store(true, Ordering::Relaxed);
    r.flight.step().unwrap();
    let s = r.flight.finish();
    let cam = s.camera.expect("the capture counters");
    assert_eq!((cam.frames, cam.disconnects, cam.reopens), (10, 1, 1));
    assert_eq!((s.frames, s.skipped), (10, 3));
}

#[test]
fn a_replay_at_its_own_pace_drops_the_frames_it_is_too_late_for_and_counts_them() {
    let mut cfg = test_config();
    cfg.camera.realtime = true;
    let frames = sample_frames(6);
    let t: Vec<i64> = frames.iter().map(|f| f.t_us).collect();
    let src = ScriptedCamera::new(&frames, &[Cue::Frame; 6]);
    let mut r = rig(&cfg, src, None);
    // The clock is where each frame is due (on the recording's own timestamps), except that after
    // frame 0 the loop stalls until 1 ms past frame 3's due time.
    let due = |i: usize| Timestamp::from_micros((t[i] - t[0]) as u64);
    let mut steps = Vec::new();
    r.time.set(due(0));
    steps.push(r.flight.step().unwrap());
    r.time.set(due(3) + Duration::from_millis(1));
    for _ in 1..4 {
        steps.push(r.flight.step().unwrap());
    }
    r.time.set(due(4));
    steps.push(r.flight.step().unwrap());
    let kinds: Vec<String> = steps
        .iter()
        .map(|s| match s {
            Step::Frame(rec) => format!("frame {}", rec.frame),
            other => format!("{other:?}"),
        })
        .collect();
    // Frames 1 and 2 came when the next frame was due already: dropped. Frame 3 is 1 ms late,
    // within a frame's gap: processed, and so is frame 4, on time.
    assert_eq!(
        kinds,
        ["frame 0", "Dropped", "Dropped", "frame 3", "frame 4"],
        "{:?}",
        t
    );
    assert_eq!(Health::get(&r.flight.health().late_dropped), 2);
    let s = r.flight.finish();
    assert_eq!((s.frames, s.late_dropped, s.skipped), (3, 2, 0));
}

/// A camera whose frames each take a wait for the device, then decoding time, on the manual clock.
struct SlowCamera {
    inner: ScriptedCamera,
    time: ManualTime,
    /// (wait, decode) of each frame.
    costs: VecDeque<(Duration, Duration)>,
    waited: Duration,
}

impl FrameSource for SlowCamera {
    fn next_frame(&mut self, req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        let (wait, decode) = self.costs.pop_front()?;
        self.time.advance(wait);
        self.waited = wait;
        self.time.advance(decode);
        self.inner.next_frame(req)
    }
    fn info(&self) -> SourceInfo {
        SourceInfo {
            waited: self.waited,
            ..SourceInfo::of_len(None)
        }
    }
}

#[test]
fn frames_whose_work_takes_longer_than_a_frame_period_are_counted_but_waits_are_not() {
    let cfg = test_config();
    let ms = Duration::from_millis;
    // At 30 fps: a long wait for the camera and a short decode; a decode longer than the
    // period; a short one.
    let costs = [(ms(80), ms(5)), (ms(0), ms(40)), (ms(20), ms(10))];
    let mut r = rig_timed(
        &cfg,
        |time| SlowCamera {
            inner: ScriptedCamera::new(&sample_frames(3), &[Cue::Frame; 3]),
            time,
            costs: costs.into(),
            waited: Duration::ZERO,
        },
        None,
    );
    assert_eq!(cfg.camera.fps, 30);
    for _ in 0..3 {
        assert!(matches!(r.flight.step().unwrap(), Step::Frame(_)));
    }
    assert_eq!(Health::get(&r.flight.health().over_period), 1);
    let s = r.flight.finish();
    assert_eq!((s.frames, s.over_period), (3, 1));
}

#[test]
fn a_replay_as_fast_as_possible_drops_nothing_however_late() {
    let cfg = test_config();
    let src = ScriptedCamera::new(&sample_frames(4), &[Cue::Frame; 4]);
    let mut r = rig(&cfg, src, None);
    for _ in 0..4 {
        // Each frame comes ten seconds after the one before: far behind any pace.
        r.time.advance(Duration::from_secs(10));
        assert!(matches!(r.flight.step().unwrap(), Step::Frame(_)));
    }
    assert_eq!(Health::get(&r.flight.health().late_dropped), 0);
}

#[test]
fn the_pacer_opens_the_source_again_for_each_replay_and_starts_each_pass_afresh() {
    let mut cfg = test_config();
    cfg.camera.loops = 2;
    let clip = sample_frames(2);
    let again = clip.clone();
    let reopen: SourceOpener = Box::new(move || {
        Ok(Box::new(ScriptedCamera::new(&again, &[Cue::Frame; 2])) as Box<dyn FrameSource>)
    });
    let first = Box::new(ScriptedCamera::new(&clip, &[Cue::Frame; 2]));
    let (clock, _time) = ManualClock::new();
    let shared = (clock, Arc::new(AtomicBool::new(false)), Arc::default());
    let mut feed = Pacer::new(first, reopen, &cfg.camera, shared);
    let (mut passes, mut got) = (0, Vec::new());
    while feed.ended().is_none() {
        feed.begin_pass(|| passes += 1).unwrap();
        got.push(match feed.next(&DecodeRequest::WHOLE, false) {
            Paced::Frame(f) => format!("frame {}", f.frame.index),
            Paced::NoFrame(step) => format!("{step:?}"),
        });
    }
    assert_eq!(passes, 2);
    let want = [
        "frame 0",
        "frame 1",
        "Reopening",
        "frame 0",
        "frame 1",
        "Done",
    ];
    assert_eq!(got, want);
    assert_eq!(feed.ended(), Some(Step::Done));
}
