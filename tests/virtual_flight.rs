//! The virtual flight (issue 23): the real onboard loop on a rendered camera that sees what the
//! gimbal points at, the virtual UT390B and a manual clock. Each test flies a bundled scenario (some
//! shortened, to keep CI within seconds) and checks its figures against thresholds set from what
//! was measured, with margin; the broken-loop tests show that the figures respond.

use balltrack::config::Config;
use balltrack::sim::figures::Figures;
use balltrack::sim::{bundled_scenarios, flight_config, fly, Scenario};

/// Measured 100 % over the shipped 8 s hover and its first 4 s (seeds 5, 11, 77; the old PI law
/// 98 %); a working loop must keep at least this.
const HOVER_ON_BALL: f64 = 0.95;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&bundled_scenarios().join(format!("{name}.toml"))).unwrap()
}

fn fly_it(s: &Scenario) -> (Figures, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().canonicalize().unwrap().join("run");
    let cfg = flight_config(s, &Config::default(), &run_dir);
    let out = fly(s, &cfg, &run_dir).unwrap();
    assert!(out.summary.parked, "{:?}", out.summary);
    (out.figures, dir)
}

/// Measured 98.3 % over the first 4 s of the shipped gusty flight (98.0-99.7 % over its full 10 s
/// with seeds 5, 23, 77 and 101); the target is 95 %.
const GUSTY_ON_BALL: f64 = 0.95;

fn short_gusty() -> Scenario {
    let mut s = scenario("gusty");
    s.duration_s = 4.0;
    s
}

fn short_hover() -> Scenario {
    let mut s = scenario("hover");
    s.duration_s = 4.0;
    s
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn in_a_hover_the_loop_holds_the_laser_on_the_ball_and_logs_only_hits() {
    let (f, dir) = fly_it(&short_hover());
    eprintln!("{}", serde_json::to_string(&f).unwrap());
    assert_eq!((f.frames, f.processed, f.lost), (120, 120, 0), "{f:?}");
    assert!(f.on_ball_once_acquired >= HOVER_ON_BALL, "{f:?}");
    assert!(f.time_to_on_target_s.is_some_and(|t| t <= 0.5), "{f:?}");
    assert!(
        f.error_deg.p90 < 0.5,
        "the ball's radius is 0.57 deg: {f:?}"
    );
    assert!(f.false_detections <= 1 && f.missed_detections <= 6, "{f:?}");
    let l = f.laser;
    assert!(
        l.on_ball >= 8 && l.within_5cm * 10 >= l.on_ball * 9,
        "{l:?}"
    );
    assert!(
        l.logged_on_target >= 6 && l.logged_on_target_not_hit == 0,
        "{l:?}"
    );
    // The run's logs are there, as `run`'s are, with the truth beside them.
    for log in ["frames.csv", "laser.csv", "truth.csv"] {
        let text = std::fs::read_to_string(dir.path().join("run").join(log)).unwrap();
        assert!(text.lines().count() > 5, "{log}: {text}");
    }
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn a_controller_that_does_not_move_or_a_servo_that_lags_fails_the_hover_figure() {
    let mut still = short_hover();
    still.controller.max_rate_deg_s = 0.0;
    let (f, _d) = fly_it(&still);
    assert!(f.on_ball_once_acquired < HOVER_ON_BALL, "{f:?}");
    let mut laggy = short_hover();
    laggy.servo.tau_s = 0.4;
    laggy.servo.slew_deg_s = 15.0;
    laggy.servo.backlash_deg = 1.5;
    let (f, _d) = fly_it(&laggy);
    assert!(f.on_ball_once_acquired < HOVER_ON_BALL, "{f:?}");
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn at_30_deg_s_with_gusts_the_laser_stays_on_the_ball_and_a_law_blind_to_the_lags_loses_it() {
    let (f, _d) = fly_it(&short_gusty());
    eprintln!("{}", serde_json::to_string(&f).unwrap());
    assert!(f.on_ball_once_acquired >= GUSTY_ON_BALL, "{f:?}");
    assert!(f.time_to_on_target_s.is_some_and(|t| t <= 0.5), "{f:?}");
    // The ball's angular radius is 0.46 deg at 15 m: the residual must be well inside it.
    assert!(f.error_deg.p90 < 0.4, "{f:?}");
    assert!(f.detection_error_deg.p90 < 0.1, "{f:?}");
    assert_eq!(f.laser.logged_on_target_not_hit, 0, "{f:?}");
    assert!(f.laser.logged_on_target >= 4, "{f:?}");
    // Wear: measured 2 pan and 8 tilt reversals in these 4 s (the old law: 12 and 14 in 10 s).
    assert!(f.servo_reversals.iter().all(|&n| n <= 20), "{f:?}");
    // The same law told there is no camera latency and no servo lag chases the ball from behind.
    let mut blind = short_gusty();
    blind.duration_s = 2.0;
    blind.controller.latency_s = 0.0;
    blind.controller.servo_tau_s = 0.0;
    let (f, _d) = fly_it(&blind);
    assert!(f.on_ball_once_acquired < 0.5, "{f:?}");
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn the_ball_leaving_the_view_is_not_invented_on_clutter_and_is_reacquired() {
    let (f, _d) = fly_it(&scenario("out_of_view"));
    eprintln!("{}", serde_json::to_string(&f).unwrap());
    // 2 s away, with the gimbal holding and then returning to park over the background.
    assert!(
        f.visible + 50 <= f.processed,
        "the ball must really leave: {f:?}"
    );
    assert_eq!(f.detections_while_absent, 0, "{f:?}");
    assert!(f.false_detections <= 1, "{f:?}");
    assert_eq!(f.claimed_on_target_off_ball, 0, "{f:?}");
    assert!(!f.reacquire_frames.is_empty(), "{f:?}");
    assert!(
        f.reacquire_frames
            .iter()
            .all(|n| n.is_some_and(|n| n <= 15)),
        "{f:?}"
    );
}

/// The same flight with the formation's cue (the target's GPS, 5 Hz, 1.5 m of noise, 0.2 s late):
/// while the ball is beyond the gimbal's reach the gimbal waits at the edge on its side, so the
/// beam is on it within a few frames of its return within reach; nothing is reported while it is
/// away.
#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn with_the_formations_cue_the_beam_is_on_the_ball_soon_after_it_is_back_within_reach() {
    let cued = scenario("out_of_view_cued");
    assert!(cued.target.gps.is_some());
    let (f, dir) = fly_it(&cued);
    eprintln!("{}", serde_json::to_string(&f).unwrap());
    assert!(
        f.visible + 50 <= f.processed,
        "the ball must really leave: {f:?}"
    );
    assert!(
        !f.reach_frames.is_empty(),
        "it must leave the gimbal's reach: {f:?}"
    );
    assert!(
        f.reach_frames.iter().all(|n| n.is_some_and(|n| n <= 5)),
        "{f:?}"
    );
    assert_eq!(f.detections_while_absent, 0, "{f:?}");
    assert_eq!(f.claimed_on_target_off_ball, 0, "{f:?}");
    // The cue's columns are logged, and say where the ball must be.
    let text = std::fs::read_to_string(dir.path().join("run/frames.csv")).unwrap();
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let h = rd.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (cx, sigma) = (col("cue_x"), col("cue_sigma_px"));
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    let cued_rows = rows.iter().filter(|r| !r[cx].is_empty()).count();
    assert!(
        cued_rows * 10 >= rows.len() * 9,
        "{cued_rows} of {} frames cued",
        rows.len()
    );
    assert!(rows
        .iter()
        .filter(|r| !r[sigma].is_empty())
        .all(|r| r[sigma].parse::<f64>().unwrap() > 0.0));
}

/// The same flight over a real photograph of red and pink things (a fig on a red bowl, from the
/// corpus's test split): while the ball is away the camera looks at them, and nothing is reported.
#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn over_pink_clutter_nothing_is_reported_while_the_ball_is_away() {
    let (f, _d) = fly_it(&scenario("pink_clutter"));
    eprintln!("{}", serde_json::to_string(&f).unwrap());
    assert!(
        f.visible + 50 <= f.processed,
        "the ball must really leave: {f:?}"
    );
    assert_eq!(f.detections_while_absent, 0, "{f:?}");
    assert_eq!(f.false_detections, 0, "{f:?}");
    assert_eq!(f.claimed_on_target_off_ball, 0, "{f:?}");
    assert!(
        f.reacquire_frames
            .iter()
            .all(|n| n.is_some_and(|n| n <= 15)),
        "{f:?}"
    );
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn the_same_scenario_and_seed_fly_the_same_flight() {
    let mut s = short_hover();
    s.duration_s = 2.0;
    let (a, da) = fly_it(&s);
    let (b, db) = fly_it(&s);
    let frames = |d: &tempfile::TempDir| std::fs::read(d.path().join("run/frames.csv")).unwrap();
    assert!(
        frames(&da) == frames(&db),
        "frames.csv differs between two runs"
    );
    let strip = |f: Figures| Figures {
        wall_s: 0.0,
        render_ms_per_frame: 0.0,
        loop_ms_per_frame: 0.0,
        ..f
    };
    assert_eq!(strip(a), strip(b));
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn a_distance_counts_as_the_ball_s_only_when_the_gimbal_held_the_ball_through_its_shot() {
    // Measured with the default laser.max_age_ms (1500): when a distance counted as on target
    // whenever the current frame was, 9 of 14 such distances were misses on the gusty flight and 4
    // of 23 on the out-of-view one. Now a distance counts only when the gimbal pointed at the ball
    // without a break from the reading before to this one.
    let fly_default = |name: &str| {
        let s = scenario(name);
        let dir = tempfile::tempdir().unwrap();
        let run_dir = dir.path().canonicalize().unwrap().join("run");
        let cfg = flight_config(&s, &Config::default(), &run_dir);
        fly(&s, &cfg, &run_dir).unwrap().figures.laser
    };
    let gusty = fly_default("gusty");
    assert_eq!(gusty.logged_on_target_not_hit, 0, "{gusty:?}");
    let away = fly_default("out_of_view");
    assert_eq!(away.logged_on_target_not_hit, 0, "{away:?}");
    assert!(away.logged_on_target >= 10, "hits are still used: {away:?}");
}

#[test]
#[cfg_attr(
    target_arch = "arm",
    ignore = "renders every frame: minutes under qemu-arm; the virtual flight is a desktop tool and runs natively"
)]
fn balltrack_sim_flies_a_scenario_file_prints_json_figures_and_leaves_its_logs() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(bundled_scenarios().join("hover.toml")).unwrap();
    let file = dir.path().join("short.toml");
    std::fs::write(&file, text.replace("duration_s = 8.0", "duration_s = 1.0")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_balltrack"))
        .args(["sim", "--json", "--scenario"])
        .arg(&file)
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let f: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(f["frames"], 30, "{f}");
    assert!(f["on_ball_once_acquired"].as_f64().unwrap() > 0.5, "{f}");
    let run = dir.path().join("sim-logs/run-0001");
    assert!(run.join("frames.csv").exists() && run.join("truth.csv").exists());
    // Every 10th frame's overlay (the default).
    for k in [0, 10, 20] {
        let o = run.join(format!("overlays/frame_{k:05}.jpg"));
        let img = image::open(&o).unwrap();
        assert_eq!((img.width(), img.height()), (640, 480), "{}", o.display());
    }
    // A key the scenario does not have is an error naming it.
    std::fs::write(&file, "duration = 3\n").unwrap();
    let err = Scenario::load(&file).unwrap_err().to_string();
    assert!(err.contains("duration"), "{err}");
}
