//! What every frame source shares: the frame, its errors, the source trait and the decode options.

use crate::vision::image::{Image, PixelFormat};
use std::path::PathBuf;

/// Default frame period when a source has no timestamps: 30 fps.
pub const DEFAULT_FRAME_US: i64 = 33_333;

/// One decoded frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// 0-based position in the source.
    pub index: u64,
    /// The file name (or `stream#N`) it came from.
    pub source: String,
    /// Capture time in microseconds (from the recording, else `index * frame period`).
    pub t_us: i64,
    /// The pixels.
    pub image: Image,
    /// The part of `image` that holds this frame's pixels, when only a region was decoded
    /// (see [`FrameSource::set_region_hint`]); `None` when all of it does.
    pub valid: Option<crate::vision::image::Rect>,
    /// Set when `image` is the frame at a reduced scale (see [`FrameSource::set_scale_hint`]): its
    /// full resolution is then decoded on request through [`FrameSource::full_res`].
    pub scaled: Option<Scaled>,
}

/// A frame decoded at 1/`scale` of its `width` x `height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scaled {
    /// 2, 4 or 8.
    pub scale: usize,
    /// The frame's full width.
    pub width: usize,
    /// The frame's full height.
    pub height: usize,
    /// The full-resolution rows the copy holds (first, one past the last): all of them, or the
    /// rows hinted by [`FrameSource::set_rows_hint`] widened to whole rows of the copy. The copy's
    /// other rows hold stale pixels.
    pub rows: (usize, usize),
}

impl Frame {
    /// A decoder's result (pixels and the region that holds them, or why not) as a source's item.
    pub fn from_decoded(
        index: u64,
        source: String,
        t_us: i64,
        decoded: Result<(Image, Option<crate::vision::image::Rect>), String>,
    ) -> Result<Frame, FrameError> {
        match decoded {
            Ok((image, valid)) => Ok(Frame {
                index,
                source,
                t_us,
                image,
                valid,
                scaled: None,
            }),
            Err(message) => Err(FrameError {
                index,
                source_name: source,
                message,
            }),
        }
    }
}

/// A frame that could not be read or decoded.
#[derive(Debug, Clone, thiserror::Error)]
#[error("frame {index} ({source_name}): {message}")]
pub struct FrameError {
    /// 0-based position in the source.
    pub index: u64,
    /// Its name.
    pub source_name: String,
    /// What went wrong.
    pub message: String,
}

/// Errors opening a source.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The path does not exist or cannot be read.
    #[error("cannot open input {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A directory with no .jpg/.jpeg/.png/.mjpeg files.
    #[error("no frames in {0} (looked for .jpg, .jpeg, .png, .mjpg and .mjpeg files)")]
    Empty(PathBuf),
}

/// An ordered supply of frames.
pub trait FrameSource {
    /// The next frame, an error for a frame that was skipped, or `None` at the end.
    fn next_frame(&mut self) -> Option<Result<Frame, FrameError>>;
    /// How many frames there are, when known.
    fn len_hint(&self) -> Option<usize>;
    /// Only this region of the next frame will be looked at (`None`: all of it). A source that can
    /// decode part of a frame (MJPEG with libjpeg-turbo) then decodes just that, and says so in
    /// [`Frame::valid`]; others ignore the hint.
    fn set_region_hint(&mut self, _region: Option<crate::vision::image::Rect>) {}
    /// When no region is hinted, the next frame may be decoded at 1/`scale` (1: whole). A source that
    /// can (MJPEG with libjpeg-turbo) then says so in [`Frame::scaled`] and decodes the frame's full
    /// resolution where asked through [`FrameSource::full_res`]; others ignore the hint.
    fn set_scale_hint(&mut self, _scale: usize) {}
    /// With a scale hinted, only these rows of the next frame (full-resolution rows: first, one
    /// past the last; `None`: all) are needed in its reduced-scale copy: a source that can decodes
    /// just those ([`Scaled::rows`]), others ignore the hint. One frame's hint: it is cleared once
    /// a frame has been decoded.
    fn set_rows_hint(&mut self, _rows: Option<(usize, usize)>) {}
    /// The last frame at full resolution, decoded a region at a time, when it was decoded at a
    /// reduced scale ([`Frame::scaled`]); `None` otherwise.
    fn full_res(&mut self) -> Option<&mut dyn crate::vision::detect::FullRes> {
        None
    }
    /// The decoder and how it decodes, for reports (`"none"` when frames are not compressed).
    fn decoder(&self) -> &'static str {
        "none"
    }
    /// Hands a frame's pixel buffer back once it has been processed, so the source can decode the next
    /// frame into it instead of allocating.
    fn recycle(&mut self, _image: Image) {}
    /// A camera's capture counters (frames, timeouts, disconnects, reopenings); `None` for files.
    fn capture_stats(&self) -> Option<gimbal::camera::CaptureStats> {
        None
    }
    /// Frames the source's own index lists but cannot deliver (a recording cut short); `None` when
    /// every listed frame is there.
    fn cut_short(&self) -> Option<CutShort> {
        None
    }
    /// The bytes of the frame last returned as they arrived, when the source keeps them (an MJPEG
    /// camera): the web view forwards them instead of encoding the pixels again.
    fn compressed(&self) -> Option<&[u8]> {
        None
    }
    /// How long the last [`FrameSource::next_frame`] waited for its device (a camera's next
    /// buffer) before it had the frame's bytes: time the loop was idle, not working. Sources that
    /// read files never wait.
    fn waited(&self) -> std::time::Duration {
        std::time::Duration::ZERO
    }
}

/// A source that holds fewer frames than its index lists: a recording whose `frames.bin` or
/// `index.csv` was cut off (a power cut while recording, a copy that stopped early).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cut short: {replayed} of the {indexed} frames its index lists are there to replay")]
pub struct CutShort {
    /// Frames that replay.
    pub replayed: usize,
    /// Frames the index lists (complete or not).
    pub indexed: usize,
}

/// The pixel format a source should decode into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeOptions {
    /// `Rgb24` or `YCbCr24` for JPEG input (`YCbCr24` skips colour conversion).
    pub format: PixelFormat,
    /// Frame period used for timestamps when the source has none.
    pub frame_us: i64,
}

impl Default for DecodeOptions {
    fn default() -> Self {
        DecodeOptions {
            format: PixelFormat::YCbCr24,
            frame_us: DEFAULT_FRAME_US,
        }
    }
}
