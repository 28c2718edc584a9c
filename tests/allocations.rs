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
    while let Some(f) = src.next_frame() {
        out.push(f.unwrap().image);
    }
    out
}

/// Allocations over `n` frames after a warm-up pass over all of them.
fn count(frames: &[Image], n: usize, stills: bool) -> (u64, usize) {
    let det = Detector::new(DetectorConfig::default(), Classifier::bundled());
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
