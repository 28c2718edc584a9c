//! Where the loop hands each frame after it is tracked and logged: one trait for every consumer
//! of a frame (the web view today), so that the loop knows none of them by name.

use super::FrameRecord;
use crate::vision::image::{Image, Rect};

/// What the loop hands over after a frame (all borrowed: nothing is copied unless a sink needs it).
#[derive(Debug, Clone, Copy)]
pub struct Published<'a> {
    /// The frame's record, as logged.
    pub record: &'a FrameRecord,
    /// Its pixels as decoded.
    pub image: &'a Image,
    /// The part of `image` that was decoded (`None`: all of it).
    pub valid: Option<Rect>,
    /// The frame's bytes as they arrived, when the source has them (an MJPEG camera).
    pub compressed: Option<&'a [u8]>,
    /// The region searched.
    pub searched: Rect,
    /// Pixhawk time zero on the frames' clock once the LED sync found it, µs.
    pub sync_zero_us: Option<f64>,
}

/// A consumer of every frame the loop processes. It runs on the loop's thread, so it must never
/// wait: a sink that cannot keep up drops or counts, it does not block.
pub trait FrameSink: Send {
    /// Takes one frame's record and pixels.
    fn on_frame(&mut self, frame: &Published<'_>);
}
