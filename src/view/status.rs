//! `/status`: the run's health and the last frame's facts as one JSON object, for the page and for
//! scripts. Field names carry their units.

use super::publish::{Latest, SyncState};
use crate::record::health::Health;
use crate::vision::image::Rect;
use serde_json::{json, Value};

/// Figures the server measures or reads itself (not the loop).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Measured {
    /// Frames processed per second over the last second.
    pub fps: f64,
    /// The process's CPU use over the last second, % of one core.
    pub cpu_percent: f64,
    /// Free space on the log directory's file system, MB (none when it cannot be read).
    pub disk_free_mb: Option<u64>,
    /// Its size, MB.
    pub disk_total_mb: Option<u64>,
    /// The LED sync's result as the run wrote it (`sync.json`), once it is decided.
    pub led_sync: Option<Value>,
}

/// The server's own counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViewCounters {
    /// Pages open now.
    pub viewers: usize,
    /// The most allowed.
    pub max_viewers: usize,
    /// Requests answered with 4xx.
    pub bad_requests: u64,
    /// Requests refused with 503 (too many viewers, or too many snapshots being sent).
    pub refused: u64,
    /// Answers a client did not take (it went away mid-answer).
    pub client_gone: u64,
    /// Frames copied by the loop for viewers.
    pub frames_copied: u64,
    /// Frames whose facts the loop did not leave because the slot was busy.
    pub slot_busy: u64,
    /// Snapshots encoded here (decoded frames; camera JPEGs are forwarded).
    pub encoded: u64,
    /// Connections accepted.
    pub connections: u64,
    /// Connections waiting for their request head now.
    pub waiting: u64,
    /// Connections closed unanswered (too many waiting) or answered 503 (every thread busy).
    pub shed: u64,
    /// Clients cut for being idle or slow.
    pub timed_out: u64,
}

/// The log queue's figures (the loop drops a record rather than wait for a slow disk).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogFigures {
    /// The queue's capacity, records.
    pub capacity: usize,
}

/// A rectangle as `[x, y, w, h]`, px.
pub fn rect(r: Rect) -> Value {
    json!([r.x, r.y, r.w, r.h])
}

fn circle(x: Option<f32>, y: Option<f32>, r: Option<f32>) -> Value {
    match (x, y, r) {
        (Some(x), Some(y), Some(r)) => {
            json!({"x_px": short(x), "y_px": short(y), "r_px": short(r)})
        }
        _ => Value::Null,
    }
}

/// An `f32` as the number it prints as (21.71, not its f64 widening 21.709999084472656).
fn short(v: f32) -> Option<f64> {
    v.is_finite()
        .then(|| v.to_string().parse().unwrap_or(f64::from(v)))
}

/// An angle to the thousandth of a degree, far below what a servo resolves.
fn millideg(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn sync(l: &Latest) -> Value {
    let (state, zero) = match l.sync {
        SyncState::Off => ("off", None),
        SyncState::Watching => ("watching", None),
        SyncState::Found(z) => ("found", Some(z.round())),
        SyncState::NotFound => ("not found", None),
    };
    json!({"state": state, "pixhawk_zero_us": zero, "led_roi_px": l.led_roi.map(rect)})
}

/// What the page draws over the frame and shows beside it: the frame's facts.
pub fn frame_value(l: &Latest) -> Value {
    let r = &l.record;
    json!({
        "frame": r.frame, "t_us": r.t_us, "width_px": l.width, "height_px": l.height,
        "state": r.state, "p_ball": r.p_ball.and_then(short), "score": r.score.and_then(short),
        "detection": circle(r.raw_x, r.raw_y, r.raw_r),
        "estimate": circle(r.x, r.y, r.r),
        "searched_px": rect(l.searched),
        "gimbal": {"pan_deg": millideg(r.pan_deg), "tilt_deg": millideg(r.tilt_deg), "on_target": r.on_target == 1},
        "laser": r.distance_mm.map(|d| json!({"distance_mm": d, "age_ms": r.distance_age_ms})),
        "light": {"warm_cast": short(r.warm_cast), "gain": short(r.gain)},
        "sync": sync(l),
    })
}

/// The whole status object. `latest` is `None` until the first frame.
pub fn status_value(
    latest: Option<&Latest>,
    h: &Health,
    m: &Measured,
    log: LogFigures,
    v: &ViewCounters,
) -> Value {
    let g = Health::get;
    json!({
        "frame": latest.map(frame_value),
        "health": {
            "fps": (m.fps * 10.0).round() / 10.0, "cpu_percent": m.cpu_percent.round(),
            "frames": g(&h.frames), "detected": g(&h.detected),
            "dropped_frames": g(&h.skipped), "late_dropped": g(&h.late_dropped),
            "over_period": g(&h.over_period),
            "distances": g(&h.distances),
            "laser_errors": g(&h.laser_errors), "pwm_errors": g(&h.pwm_errors),
            "log_dropped": g(&h.log_dropped), "log_errors": g(&h.log_errors),
            "log_queued": g(&h.log_queued), "log_queue_capacity": log.capacity,
            "camera_gaps": g(&h.camera_gaps), "led_sync": m.led_sync,
            "disk_free_mb": m.disk_free_mb, "disk_total_mb": m.disk_total_mb,
        },
        "view": {
            "viewers": v.viewers, "max_viewers": v.max_viewers, "bad_requests": v.bad_requests,
            "refused": v.refused, "client_gone": v.client_gone, "frames_copied": v.frames_copied,
            "slot_busy": v.slot_busy, "encoded": v.encoded, "connections": v.connections,
            "waiting": v.waiting, "shed": v.shed, "timed_out": v.timed_out,
        },
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::record::{FrameFacts, LaserFix};
    use crate::tracking::{TrackResult, TrackState};
    use crate::vision::circle::Circle;
    use crate::vision::filter::BallState;

    fn track() -> &'static TrackResult {
        let c = Circle {
            x: 330.6,
            y: 128.8,
            r: 14.0,
            score: 0.8,
            support: 0.9,
            coverage: 0.9,
            fill: 0.9,
            ring: 0.1,
            pinkness: 1.0,
            purity: 0.9,
            roundness: 0.9,
            p_ball: 0.93,
        };
        let b = BallState {
            x: 331.0,
            y: 129.0,
            r: 14.0,
            vx: 0.0,
            vy: 0.0,
            vr: 0.0,
        };
        Box::leak(Box::new(TrackResult {
            state: TrackState::Track,
            raw: Some(c),
            filtered: Some(b),
            searched: Rect {
                x: 250,
                y: 50,
                w: 160,
                h: 160,
            },
            correction: Default::default(),
            p_ball: Some(0.93),
            best: Some(c),
            range_consistent: None,
        }))
    }

    /// The facts of a tracked frame with a laser distance, for tests.
    pub(crate) fn facts() -> FrameFacts<'static> {
        FrameFacts {
            frame: 7,
            t_us: 233_333,
            mono_us: 1,
            track: track(),
            pan_deg: 3.5,
            tilt_deg: -2.0,
            on_target: true,
            laser: Some(LaserFix {
                distance_mm: 12_345,
                age_ms: 40,
                on_target: true,
            }),
            mount_m: None,
            pixhawk_zero_us: None,
            position: None,
            cue: None,
        }
    }

    pub(crate) fn latest() -> Latest {
        Latest {
            record: crate::record::FrameRecord::new(&facts()),
            width: 720,
            height: 480,
            searched: Rect {
                x: 250,
                y: 50,
                w: 160,
                h: 160,
            },
            led_roi: Some(Rect {
                x: 0,
                y: 0,
                w: 16,
                h: 16,
            }),
            sync: SyncState::Watching,
        }
    }

    #[test]
    fn status_numbers_print_as_the_values_they_are() {
        // 330.6 and 0.93 as f32 widen to 330.6000061035156 and 0.9300000071525574.
        let text = frame_value(&latest()).to_string();
        assert!(text.contains("\"x_px\":330.6,"), "{text}");
        assert!(text.contains("\"p_ball\":0.93,"), "{text}");
        assert!(!text.contains("0000"), "{text}");
    }

    #[test]
    fn the_status_carries_every_figure_the_page_shows_with_units() {
        let h = Health::default();
        Health::count(&h.frames);
        Health::count(&h.skipped);
        h.log_queued.store(3, std::sync::atomic::Ordering::Relaxed);
        h.camera_gaps.store(5, std::sync::atomic::Ordering::Relaxed);
        let m = Measured {
            fps: 29.97,
            cpu_percent: 41.4,
            disk_free_mb: Some(900),
            disk_total_mb: Some(3600),
            led_sync: Some(json!({"led_roi": [4, 4, 8, 8], "led_frame": 12})),
        };
        let v = ViewCounters {
            viewers: 1,
            max_viewers: 4,
            bad_requests: 2,
            ..Default::default()
        };
        let s = status_value(Some(&latest()), &h, &m, LogFigures { capacity: 256 }, &v);
        let f = &s["frame"];
        assert_eq!(f["state"], "track");
        assert_eq!(
            f["p_ball"].as_f64().map(|p| (p * 1000.0).round()),
            Some(930.0)
        );
        assert_eq!(f["detection"]["x_px"].as_f64().map(f64::round), Some(331.0));
        assert_eq!(f["estimate"]["r_px"], 14.0);
        assert_eq!(f["searched_px"], json!([250, 50, 160, 160]));
        assert_eq!(f["gimbal"]["on_target"], true);
        assert_eq!(f["laser"], json!({"distance_mm": 12345, "age_ms": 40}));
        assert_eq!(f["light"], json!({"warm_cast": 0.0, "gain": 1.0}));
        assert_eq!(
            f["sync"],
            json!({"state": "watching", "pixhawk_zero_us": null, "led_roi_px": [0, 0, 16, 16]})
        );
        assert_eq!(s["health"]["fps"], 30.0);
        assert_eq!(s["health"]["cpu_percent"], 41.0);
        assert_eq!(
            (
                s["health"]["frames"].clone(),
                s["health"]["dropped_frames"].clone()
            ),
            (json!(1), json!(1))
        );
        assert_eq!(s["health"]["disk_free_mb"], 900);
        assert_eq!(s["health"]["log_queue_capacity"], 256);
        assert_eq!(
            (
                s["health"]["log_queued"].clone(),
                s["health"]["camera_gaps"].clone()
            ),
            (json!(3), json!(5))
        );
        assert_eq!(s["health"]["led_sync"]["led_roi"], json!([4, 4, 8, 8]));
        assert_eq!(s["view"]["bad_requests"], 2);
    }

    #[test]
    fn before_the_first_frame_the_frame_is_null_and_nothing_is_missing() {
        let s = status_value(
            None,
            &Health::default(),
            &Measured::default(),
            LogFigures::default(),
            &ViewCounters::default(),
        );
        assert!(s["frame"].is_null());
        assert!(s["health"]["disk_free_mb"].is_null());
        assert_eq!(s["health"]["frames"], 0);
    }
}
