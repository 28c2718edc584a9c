//! Overlays of a virtual flight: a rendered frame with the truth and what the loop made of it drawn
//! on, written as JPEG beside the run's logs. White circle: the ball where it really was; green
//! circle: the detection; yellow dot: the filtered estimate; red cross: where the laser really
//! pointed at the middle of the exposure.

use super::world::FrameTruth;
use crate::control::Intrinsics;
use crate::output::draw;
use crate::record::FrameRecord;
use std::path::{Path, PathBuf};

/// Why an overlay could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OverlayError {
    /// The pixels are not `w` x `h` RGB.
    #[error("overlay buffer: {len} bytes are not a {w}x{h} RGB frame")]
    Buffer {
        /// The buffer's length.
        len: usize,
        /// The frame's width, px.
        w: usize,
        /// Its height, px.
        h: usize,
    },
    /// The JPEG could not be encoded or written.
    #[error("{}: {source}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The encoder's or the OS's error.
        source: image::ImageError,
    },
}

/// Colours of the marks.
const TRUTH_RGB: [u8; 3] = [255, 255, 255];
const DETECTION_RGB: [u8; 3] = [0, 255, 0];
const FILTERED_RGB: [u8; 3] = [255, 255, 0];
const BEAM_RGB: [u8; 3] = [255, 0, 0];

/// Draws the marks on `rgb` (`w` x `h`) and writes `dir/frame_NNNNN.jpg`.
///
/// # Errors
/// [`OverlayError`]: the pixels are not `w` x `h`, or the file cannot be written.
pub fn write(
    dir: &Path,
    rgb: Vec<u8>,
    [w, h]: [usize; 2],
    rec: &FrameRecord,
    truth: &FrameTruth,
    beam_deg: [f64; 2],
) -> Result<(), OverlayError> {
    let len = rgb.len();
    let mut img = image::RgbImage::from_raw(w as u32, h as u32, rgb)
        .ok_or(OverlayError::Buffer { len, w, h })?;
    if let Some([x, y, r]) = truth.ball_px {
        draw::circle(&mut img, x, y, r + 2.0, TRUTH_RGB);
    }
    if let (Some(x), Some(y), Some(r)) = (rec.raw_x, rec.raw_y, rec.raw_r) {
        draw::circle(&mut img, x as f64, y as f64, r as f64, DETECTION_RGB);
    }
    if let (Some(x), Some(y)) = (rec.x, rec.y) {
        draw::circle(&mut img, x as f64, y as f64, 1.5, FILTERED_RGB);
    }
    let (bx, by) = Intrinsics::c920(w, h).pixel_from_angles(beam_deg[0], beam_deg[1]);
    draw::cross(&mut img, bx, by, 4, BEAM_RGB);
    let path = dir.join(format!("frame_{:05}.jpg", rec.frame));
    img.save_with_format(&path, image::ImageFormat::Jpeg)
        .map_err(|source| OverlayError::Write { path, source })
}
