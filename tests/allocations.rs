//! Nothing is allocated per frame by the tracker once its buffers have grown: 100 TRACK frames and
//! 100 whole-frame (ACQUIRE) frames of the bundled sample, counted by a counting allocator on this
//! thread (decoding is outside the count: the frames are decoded first).

mod common;

use balltrack::frames::{self, DecodeOptions};
use balltrack::tracking::{TrackState, Tracker, TrackerConfig};
use balltrack::vision::detect::{Classifier, Detector, DetectorConfig, NoProbe};
use balltrack::vision::image::{Image, PixelFormat};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(|c| c.get())
}

fn frames(format: PixelFormat) -> Vec<Image> {
    let opts = DecodeOptions {
        format,
        ..Default::default()
    };
    let mut src = frames::open(&common::sample(), opts).unwrap();
    let mut out = Vec::new();
    while let Some(f) = src.next_frame(&balltrack::frames::DecodeRequest::WHOLE) {
        out.push(f.unwrap().image);
    }
    out
}

/// Allocations over `n` frames after a warm-up pass over all of them.
fn count(frames: &[Image], n: usize, stills: bool) -> (u64, usize) {
    let det = Detector::new(common::build_detector(), Classifier::bundled());
    let mut tracker = Tracker::new(det, TrackerConfig::default());
    tracker.detector().prepare(frames[0].format.colour_space());
    let run = |tracker: &mut Tracker, k: usize| {
        if stills {
            tracker.reset();
        }
        let res = tracker.process(&frames[k % frames.len()], &mut NoProbe);
        (res.state == TrackState::Track) as usize
    };
    for k in 0..2 * frames.len() {
        run(&mut tracker, k);
    }
    let before = allocations();
    let tracked: usize = (0..n).map(|k| run(&mut tracker, k)).sum();
    (allocations() - before, tracked)
}

#[test]
fn the_tracker_allocates_nothing_per_frame_once_warm() {
    for format in [PixelFormat::YCbCr24, PixelFormat::Yuyv] {
        let f = match format {
            PixelFormat::Yuyv => frames(PixelFormat::Rgb24)
                .iter()
                .map(|i| frames::convert_rgb(i, PixelFormat::Yuyv))
                .collect(),
            _ => frames(format),
        };
        let (track_allocs, tracked) = count(&f, 100, false);
        assert!(
            tracked >= 95,
            "{format:?}: only {tracked} of 100 frames in TRACK"
        );
        assert_eq!(
            track_allocs, 0,
            "{format:?}: allocations over 100 TRACK frames"
        );
        let (acquire_allocs, _) = count(&f, 100, true);
        assert_eq!(
            acquire_allocs, 0,
            "{format:?}: allocations over 100 ACQUIRE frames"
        );
    }
}

/// The web view's publisher after each of 100 frames: nothing allocated with nobody watching, and
/// nothing once its buffer has grown when a viewer asks for every frame.
#[test]
fn the_live_view_costs_the_loop_no_allocation_per_frame() {
    use balltrack::record::{FrameFacts, FrameRecord};
    use balltrack::view::{Published, Publisher};
    let f = frames(PixelFormat::YCbCr24);
    let det = Detector::new(DetectorConfig::default(), Classifier::bundled());
    let mut tracker = Tracker::new(det, TrackerConfig::default());
    let res = tracker.process(&f[0], &mut NoProbe);
    let facts = FrameFacts {
        frame: 0,
        t_us: 0,
        mono_us: 0,
        track: &res,
        pan_deg: 0.0,
        tilt_deg: 0.0,
        on_target: false,
        laser: None,
        mount_m: None,
        pixhawk_zero_us: None,
        position: None,
        cue: None,
    };
    let records: Vec<FrameRecord> = (0..f.len())
        .map(|i| {
            FrameRecord::new(&FrameFacts {
                frame: i as u64,
                ..facts
            })
        })
        .collect();
    let publisher = Publisher::new(&Default::default());
    let publish = |k: usize, wanted: bool| {
        if wanted {
            let flag = &publisher.shared().frame_wanted;
            flag.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        publisher.publish(&Published {
            record: &records[k % f.len()],
            image: &f[k % f.len()],
            valid: None,
            compressed: None,
            searched: res.searched,
            sync_zero_us: None,
        });
    };
    publish(0, true);
    for wanted in [false, true] {
        let before = allocations();
        (0..100).for_each(|k| publish(k, wanted));
        let n = allocations() - before;
        assert_eq!(
            n, 0,
            "allocations over 100 frames (a viewer asking: {wanted})"
        );
    }
    let copied = publisher
        .shared()
        .frames_copied
        .load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(copied, 101, "every frame asked for was copied");
}

/// A servo's duty write each frame on a sysfs tree: nothing allocated once configured (the path
/// joined once, the number formatted and read back on the stack), and every value reaches the file.
#[test]
fn servo_duty_writes_allocate_nothing() {
    use gimbal::pwm::{fake, PwmChannel, SysfsPwm};
    let t = tempfile::tempdir().unwrap();
    fake::beaglebone(t.path(), fake::Naming::Plain).unwrap();
    let wait = std::time::Duration::from_millis(100);
    let mut pwm = SysfsPwm::open(t.path(), "48302200", 0, wait).unwrap();
    pwm.configure(20_000_000, 1_500_000).unwrap();
    let duty = pwm.dir().join("duty_cycle");
    let before = allocations();
    for k in 0..100u64 {
        pwm.set_duty_ns(1_000_000 + k * 9_999).unwrap();
    }
    let allocs = allocations() - before;
    assert_eq!(allocs, 0, "allocations over 100 servo writes");
    let held = std::fs::read_to_string(&duty).unwrap();
    assert_eq!(held.trim(), (1_000_000 + 99 * 9_999).to_string());
}
