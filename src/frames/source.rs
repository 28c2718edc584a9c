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
    /// (see [`DecodeRequest::region`]); `None` when all of it does.
    pub valid: Option<crate::vision::image::Rect>,
    /// Set when `image` is the frame at a reduced scale (see [`DecodeRequest::scale`]): its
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
    /// rows asked for in [`DecodeRequest::rows`] widened to whole rows of the copy. The copy's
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

/// What the tracker wants decoded of the next frame, from its state: one value per frame, handed
/// to [`FrameSource::next_frame`]. A source that cannot decode part of a frame, or at a reduced
/// scale, decodes it whole and says so in [`Frame::valid`] and [`Frame::scaled`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeRequest {
    /// Only this region will be looked at (`None`: all of it). A source that can (MJPEG with
    /// libjpeg-turbo) decodes just that, and says so in [`Frame::valid`].
    pub region: Option<crate::vision::image::Rect>,
    /// With no region, the frame may be decoded at 1/`scale` (1: whole; else 2, 4 or 8). A source
    /// that can says so in [`Frame::scaled`] and decodes the full resolution where asked through
    /// [`FrameSource::full_res`].
    pub scale: usize,
    /// With a scale, only these rows (full-resolution rows: first, one past the last; `None`: all)
    /// are needed in the reduced-scale copy ([`Scaled::rows`]); without one, only these rows of
    /// the frame at full resolution.
    pub rows: Option<(usize, usize)>,
}

impl DecodeRequest {
    /// The whole frame at full resolution: what is asked when nothing is known of the frame yet
    /// (its size included), and when every pixel is needed.
    pub const WHOLE: DecodeRequest = DecodeRequest {
        region: None,
        scale: 1,
        rows: None,
    };
}

impl Default for DecodeRequest {
    fn default() -> Self {
        DecodeRequest::WHOLE
    }
}

/// What a source says about itself and its last frame, for reports and the loop's counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceInfo {
    /// How many frames there are, when known.
    pub len: Option<usize>,
    /// The decoder and how it decodes (`"none"` when frames are not compressed).
    pub decoder: &'static str,
    /// A camera's capture counters (frames, timeouts, disconnects, reopenings); `None` for files.
    pub capture: Option<gimbal::camera::CaptureStats>,
    /// Frames the source's own index lists but cannot deliver (a recording cut short); `None` when
    /// every listed frame is there.
    pub cut_short: Option<CutShort>,
    /// How long the last [`FrameSource::next_frame`] waited for its device (a camera's next
    /// buffer) before it had the frame's bytes: time the loop was idle, not working. Sources that
    /// read files never wait.
    pub waited: std::time::Duration,
    /// The frames' size, px, when it is known before the first frame (a recording's header, a
    /// camera's mode): the first frame can then be decoded as the tracker plans the others.
    pub frame_size: Option<(usize, usize)>,
}

impl SourceInfo {
    /// A source of `len` frames (when known) that are not compressed, never waits and is whole.
    pub fn of_len(len: Option<usize>) -> Self {
        SourceInfo {
            len,
            decoder: "none",
            capture: None,
            cut_short: None,
            waited: std::time::Duration::ZERO,
            frame_size: None,
        }
    }
}

/// An ordered supply of frames.
pub trait FrameSource {
    /// The next frame, decoded as `req` asks where the source can, an error for a frame that was
    /// skipped, or `None` at the end.
    fn next_frame(&mut self, req: &DecodeRequest) -> Option<Result<Frame, FrameError>>;
    /// What the source says about itself and its last frame.
    fn info(&self) -> SourceInfo;
    /// The last frame at full resolution, decoded a region at a time, when it was decoded at a
    /// reduced scale ([`Frame::scaled`]); `None` otherwise.
    fn full_res(&mut self) -> Option<&mut dyn crate::vision::detect::FullRes> {
        None
    }
    /// Hands a frame's pixel buffer back once it has been processed, so the source can decode the next
    /// frame into it instead of allocating.
    fn recycle(&mut self, _image: Image) {}
    /// The bytes of the frame last returned as they arrived, when the source keeps them (an MJPEG
    /// camera): the web view forwards them instead of encoding the pixels again.
    fn compressed(&self) -> Option<&[u8]> {
        None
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
