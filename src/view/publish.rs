//! The loop's side of the web view: a slot it leaves each frame's facts in, never waiting and never
//! allocating, and the frame's pixels when (and only when) a viewer asked for them.

use crate::config::SyncConfig;
use crate::record::sink::{FrameSink, Published};
use crate::record::FrameRecord;
use crate::vision::image::{PixelFormat, Rect};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Where the LED sync stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SyncState {
    /// `[sync] enabled = false`.
    Off,
    /// Still watching the first frames for the LED.
    Watching,
    /// Found: Pixhawk time zero on the frames' clock, µs.
    Found(f64),
    /// Every frame to watch was watched and no LED was found.
    NotFound,
}

/// One frame's facts for the page: fixed size, copied into the slot without allocating.
#[derive(Debug, Clone, PartialEq)]
pub struct Latest {
    /// The record as logged.
    pub record: FrameRecord,
    /// The frame's size, px.
    pub width: usize,
    /// The frame's size, px.
    pub height: usize,
    /// The region searched, px.
    pub searched: Rect,
    /// The LED region, px (when configured).
    pub led_roi: Option<Rect>,
    /// The LED sync.
    pub sync: SyncState,
}

/// How a frame's pixels were kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelKind {
    /// A JPEG as the camera sent it.
    Jpeg,
    /// Decoded pixels of this layout.
    Raw(PixelFormat),
}

/// A frame copied for a viewer, with the facts drawn over it.
#[derive(Debug, Clone)]
pub struct FrameCopy {
    /// The facts of the same frame.
    pub latest: Latest,
    /// How `data` holds the pixels.
    pub kind: PixelKind,
    /// The bytes (kept between copies: the buffer only grows).
    pub data: Vec<u8>,
    /// The part of a raw frame that holds this frame's pixels (`None`: all).
    pub valid: Option<Rect>,
}

/// The slot, shared by the loop and the server.
#[derive(Debug, Default)]
pub struct Shared {
    /// The last frame's facts.
    pub latest: Mutex<Option<Latest>>,
    /// The last frame copied for a viewer.
    pub frame: Mutex<Option<FrameCopy>>,
    /// Set by the server when a viewer wants a frame; cleared by the loop once it copied one.
    pub frame_wanted: AtomicBool,
    /// Frames copied for viewers.
    pub frames_copied: AtomicU64,
    /// Frames whose facts were not left because the server held the slot.
    pub slot_busy: AtomicU64,
    /// Frames published (the LED sync watches as many frames from the start, whatever the passes
    /// over a recording).
    published: AtomicU64,
    /// The sync settings, for the sync state and the LED region.
    sync: SyncConfig,
}

/// The loop's handle on the slot.
#[derive(Debug, Clone)]
pub struct Publisher {
    shared: Arc<Shared>,
}

impl Publisher {
    /// A new, empty slot; `sync` is the run's LED sync section.
    pub fn new(sync: &SyncConfig) -> Publisher {
        Publisher {
            shared: Arc::new(Shared {
                sync: sync.clone(),
                ..Shared::default()
            }),
        }
    }

    /// The slot, for the server.
    pub fn shared(&self) -> Arc<Shared> {
        self.shared.clone()
    }

    /// After a frame: leaves its facts, and its pixels when a viewer asked. Never waits: when the
    /// server holds the slot, this frame is skipped (counted).
    pub fn publish(&self, p: &Published<'_>) {
        let s = &*self.shared;
        let seen = s.published.fetch_add(1, Ordering::Relaxed);
        let Ok(mut latest) = s.latest.try_lock() else {
            s.slot_busy.fetch_add(1, Ordering::Relaxed);
            return;
        };
        let facts = s.facts(p, seen);
        match latest.as_mut() {
            Some(l) => l.clone_from(&facts),
            None => *latest = Some(facts.clone()),
        }
        drop(latest);
        if s.frame_wanted.load(Ordering::Relaxed) {
            if let Ok(mut slot) = s.frame.try_lock() {
                copy_frame(&mut slot, facts, p);
                s.frame_wanted.store(false, Ordering::Relaxed);
                s.frames_copied.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

impl FrameSink for Publisher {
    fn on_frame(&mut self, frame: &Published<'_>) {
        self.publish(frame);
    }
}

impl Shared {
    fn facts(&self, p: &Published<'_>, seen: u64) -> Latest {
        Latest {
            record: p.record.clone(),
            width: p.image.width,
            height: p.image.height,
            searched: p.searched,
            led_roi: self.sync.led_roi.map(|[x, y, w, h]| Rect { x, y, w, h }),
            sync: self.sync_state(seen, p.sync_zero_us),
        }
    }

    /// `seen`: frames published before this one.
    fn sync_state(&self, seen: u64, zero_us: Option<f64>) -> SyncState {
        match zero_us {
            Some(z) => SyncState::Found(z),
            None if !self.sync.enabled => SyncState::Off,
            None if seen + 1 < self.sync.frames as u64 => SyncState::Watching,
            None => SyncState::NotFound,
        }
    }
}

/// Copies the frame's bytes into the slot, reusing its buffer.
fn copy_frame(slot: &mut Option<FrameCopy>, latest: Latest, p: &Published<'_>) {
    let (kind, bytes, valid) = match p.compressed {
        Some(jpeg) => (PixelKind::Jpeg, jpeg, None),
        None => (PixelKind::Raw(p.image.format), &p.image.data[..], p.valid),
    };
    let copy = slot.get_or_insert_with(|| FrameCopy {
        latest: latest.clone(),
        kind,
        data: Vec::new(),
        valid,
    });
    copy.latest = latest;
    copy.kind = kind;
    copy.valid = valid;
    copy.data.clear();
    copy.data.extend_from_slice(bytes);
}
