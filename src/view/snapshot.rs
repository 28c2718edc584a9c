//! `/snapshot.jpg`: the last frame copied for a viewer as a JPEG. A camera's MJPEG frame is sent as
//! it arrived; decoded pixels (YUYV from the camera, a replayed recording) are scaled down by
//! [`SCALE`] and encoded here, on the server's low-priority thread, once per frame copied: at most
//! once per [`MIN_FRAME_INTERVAL`] however many viewers ask. When only part of a frame was decoded
//! (the search window of an MJPEG frame decoded by libjpeg-turbo), the rest of the buffer holds an
//! older frame's pixels: those are not shown but painted [`STALE`] grey (the page says why).

use super::publish::{FrameCopy, PixelKind};
use crate::vision::image::{PixelFormat, Rect};
use crate::vision::lut::ColourSpace;
use std::time::Duration;

/// Decoded frames are sent at 1/SCALE of their width and height.
pub const SCALE: usize = 2;
/// The loop is asked for a frame at most this often, whatever the number of viewers (a few per
/// second is all a page needs).
pub const MIN_FRAME_INTERVAL: Duration = Duration::from_millis(200);
/// The colour of pixels not decoded this frame.
pub const STALE: [u8; 3] = [48, 48, 48];
/// JPEG quality of the encoded frames.
const QUALITY: u8 = 70;

/// A JPEG ready to send, and the size of the frame it shows.
#[derive(Debug, Clone, Default)]
pub struct Jpeg {
    /// The frame it was made from.
    pub frame: u64,
    /// The JPEG bytes.
    pub bytes: Vec<u8>,
    /// True when it was sent as the camera's own bytes (no re-encoding).
    pub forwarded: bool,
}

/// Why a snapshot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// Pixels that do not fill the frame's size (or a frame too small to scale down).
    #[error("a {w}x{h} {format:?} frame of {len} bytes")]
    Size {
        /// Width, px.
        w: usize,
        /// Height, px.
        h: usize,
        /// The pixels' format.
        format: PixelFormat,
        /// The bytes there are.
        len: usize,
    },
    /// The JPEG encoder failed.
    #[error("encoding the snapshot: {0}")]
    Encode(#[source] image::ImageError),
}

/// Makes the JPEG of a copied frame into `out` (its buffer reused).
///
/// # Errors
/// [`SnapshotError`] when the pixels do not match their size or the encoder fails.
pub fn jpeg_into(copy: &FrameCopy, out: &mut Jpeg) -> Result<(), SnapshotError> {
    out.frame = copy.latest.record.frame;
    out.bytes.clear();
    match copy.kind {
        PixelKind::Jpeg => {
            out.forwarded = true;
            out.bytes.extend_from_slice(&copy.data);
            Ok(())
        }
        PixelKind::Raw(format) => {
            out.forwarded = false;
            let (w, h) = (copy.latest.width, copy.latest.height);
            let rgb = scaled_rgb(&copy.data, w, h, format, copy.valid)?;
            let mut enc =
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out.bytes, QUALITY);
            enc.encode(
                &rgb,
                (w / SCALE) as u32,
                (h / SCALE) as u32,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(SnapshotError::Encode)
        }
    }
}

/// RGB at 1/[`SCALE`] size (every SCALE-th pixel of every SCALE-th row); outside `valid` (when
/// given), [`STALE`].
fn scaled_rgb(
    data: &[u8],
    w: usize,
    h: usize,
    format: PixelFormat,
    valid: Option<Rect>,
) -> Result<Vec<u8>, SnapshotError> {
    let row = format.row_bytes(w);
    if w < SCALE || h < SCALE || data.len() < row * h {
        let len = data.len();
        return Err(SnapshotError::Size { w, h, format, len });
    }
    let (ow, oh) = (w / SCALE, h / SCALE);
    let space = format.colour_space();
    let mut rgb = Vec::with_capacity(ow * oh * 3);
    for oy in 0..oh {
        let line = &data[oy * SCALE * row..][..row];
        for ox in 0..ow {
            let (x, y) = (ox * SCALE, oy * SCALE);
            if valid.is_some_and(|v| x < v.x || x >= v.x + v.w || y < v.y || y >= v.y + v.h) {
                rgb.extend(STALE);
                continue;
            }
            let c = channels(line, x, format);
            rgb.extend(rgb_of(space, c));
        }
    }
    Ok(rgb)
}

/// The three channels of pixel `x` of a row.
fn channels(line: &[u8], x: usize, format: PixelFormat) -> [u8; 3] {
    match format {
        PixelFormat::Rgb24 | PixelFormat::YCbCr24 => {
            [line[3 * x], line[3 * x + 1], line[3 * x + 2]]
        }
        PixelFormat::Yuyv => {
            // Y0 U Y1 V: two pixels share the chroma.
            let pair = &line[(x / 2) * 4..][..4];
            [pair[(x % 2) * 2], pair[1], pair[3]]
        }
    }
}

fn rgb_of(space: ColourSpace, c: [u8; 3]) -> [u8; 3] {
    let f = space.rgb_from_channels([c[0] as f64, c[1] as f64, c[2] as f64]);
    f.map(|v| v.round().clamp(0.0, 255.0) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::view::publish::{FrameCopy, Latest, SyncState};

    fn copy(kind: PixelKind, w: usize, h: usize, data: Vec<u8>) -> FrameCopy {
        let record = crate::record::FrameRecord::new(&crate::view::status::tests::facts());
        FrameCopy {
            latest: Latest {
                record,
                width: w,
                height: h,
                searched: Rect { x: 0, y: 0, w, h },
                led_roi: None,
                sync: SyncState::Off,
            },
            kind,
            data,
            valid: None,
        }
    }

    #[test]
    fn a_camera_jpeg_is_forwarded_byte_for_byte() {
        let bytes = vec![0xFF, 0xD8, 1, 2, 3, 0xFF, 0xD9];
        let mut out = Jpeg::default();
        jpeg_into(&copy(PixelKind::Jpeg, 720, 480, bytes.clone()), &mut out).unwrap();
        assert!(out.forwarded);
        assert_eq!(out.bytes, bytes);
    }

    #[test]
    fn yuyv_is_encoded_at_half_size_with_its_colours() {
        // 640x480 YUYV, all one pink-ish colour (video range).
        let (w, h) = (640, 480);
        let px = [120u8, 150, 120, 200];
        let data: Vec<u8> = px.iter().copied().cycle().take(w * h * 2).collect();
        let mut out = Jpeg::default();
        jpeg_into(
            &copy(PixelKind::Raw(PixelFormat::Yuyv), w, h, data),
            &mut out,
        )
        .unwrap();
        assert!(!out.forwarded);
        let img = image::load_from_memory(&out.bytes).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (320, 240));
        let p = img.get_pixel(160, 120).0;
        let want = rgb_of(ColourSpace::YCbCrVideo, [120, 150, 200]);
        for (a, b) in p.iter().zip(want) {
            assert!((*a as i32 - b as i32).abs() <= 6, "{p:?} vs {want:?}");
        }
    }

    #[test]
    fn pixels_outside_the_part_decoded_this_frame_are_not_shown_but_marked_stale() {
        // A 720x480 frame whose buffer is pink from an older frame, with this frame's grey
        // decoded only in the search window, as a window decode of MJPEG leaves it.
        let (w, h) = (720, 480);
        let win = Rect {
            x: 300,
            y: 100,
            w: 160,
            h: 120,
        };
        let mut data = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let inside = x >= win.x && x < win.x + win.w && y >= win.y && y < win.y + win.h;
                // YCbCr (full range): pink outside, mid grey inside.
                data.extend(if inside {
                    [128, 128, 128]
                } else {
                    [120, 150, 200]
                });
            }
        }
        let mut c = copy(PixelKind::Raw(PixelFormat::YCbCr24), w, h, data);
        c.valid = Some(win);
        let mut out = Jpeg::default();
        jpeg_into(&c, &mut out).unwrap();
        let img = image::load_from_memory(&out.bytes).unwrap().to_rgb8();
        let near = |p: [u8; 3], q: [u8; 3]| p.iter().zip(q).all(|(a, b)| a.abs_diff(b) <= 8);
        for (x, y) in [(10, 10), (340, 20), (100, 200), (350, 230)] {
            let p = img.get_pixel(x, y).0;
            assert!(near(p, STALE), "({x}, {y}) outside the window: {p:?}");
        }
        let inside = img.get_pixel(190, 80).0;
        assert!(near(inside, [128, 128, 128]), "inside: {inside:?}");
    }

    #[test]
    fn pixels_that_do_not_fill_their_size_are_an_error_not_a_panic() {
        let mut out = Jpeg::default();
        let short = copy(PixelKind::Raw(PixelFormat::YCbCr24), 720, 480, vec![0; 100]);
        let e = jpeg_into(&short, &mut out).unwrap_err();
        assert!(matches!(e, SnapshotError::Size { len: 100, .. }), "{e}");
        assert!(e.to_string().contains("720x480"));
    }
}
