//! JPEG handling: the standard Huffman tables for camera frames that omit them, stream splitting,
//! and decoding (zune-jpeg) straight into RGB or, skipping colour conversion, YCbCr.

use crate::vision::image::{Image, PixelFormat};

/// The four DHT segments of ITU-T T.81 Annex K.3 (luminance and chrominance, DC and AC), which the UVC
/// MJPEG payload format says apply when a frame carries no DHT. Extracted from a JPEG encoded with the
/// standard tables (see `dht_insertion_restores_a_stripped_frame`).
pub const STANDARD_DHT: &[u8] = include_bytes!("std_dht.bin");

/// Why a frame could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JpegError {
    /// Nothing at all.
    #[error("empty frame")]
    Empty,
    /// Does not start with the JPEG SOI marker.
    #[error("not a JPEG (no SOI marker)")]
    NotJpeg,
    /// The marker structure ends before the image data.
    #[error("truncated JPEG: {0}")]
    Truncated(&'static str),
    /// The decoder rejected it.
    #[error("corrupt JPEG: {0}")]
    Corrupt(String),
}

/// True when the segments before the first SOS include a DHT. Returns the offset of SOS too.
fn scan_headers(data: &[u8]) -> Result<(bool, usize), JpegError> {
    if data.is_empty() {
        return Err(JpegError::Empty);
    }
    if data.len() < 4 || data[0] != 0xFF || data[1] != 0xD8 {
        return Err(JpegError::NotJpeg);
    }
    let mut i = 2;
    let mut has_dht = false;
    loop {
        // Skip fill bytes.
        while i < data.len() && data[i] == 0xFF && i + 1 < data.len() && data[i + 1] == 0xFF {
            i += 1;
        }
        if i + 4 > data.len() {
            return Err(JpegError::Truncated("headers end before the scan"));
        }
        if data[i] != 0xFF {
            return Err(JpegError::Corrupt(format!("expected a marker at byte {i}")));
        }
        let m = data[i + 1];
        match m {
            0xDA => return Ok((has_dht, i)),
            0xD9 => return Err(JpegError::Truncated("EOI before any scan")),
            0x01 | 0xD0..=0xD7 => {
                i += 2;
                continue;
            }
            0xC4 => has_dht = true,
            _ => {}
        }
        let len = ((data[i + 2] as usize) << 8) | data[i + 3] as usize;
        if len < 2 {
            return Err(JpegError::Corrupt(format!(
                "segment length {len} at byte {i}"
            )));
        }
        i += 2 + len;
    }
}

/// The frame with the standard Huffman tables spliced in before its first scan when it has none;
/// borrowed unchanged otherwise.
///
/// # Errors
/// [`JpegError`] when the marker structure is broken before the scan.
pub fn with_huffman_tables(data: &[u8]) -> Result<std::borrow::Cow<'_, [u8]>, JpegError> {
    let (has_dht, sos) = scan_headers(data)?;
    if has_dht {
        return Ok(std::borrow::Cow::Borrowed(data));
    }
    let mut out = Vec::with_capacity(data.len() + STANDARD_DHT.len());
    out.extend_from_slice(&data[..sos]);
    out.extend_from_slice(STANDARD_DHT);
    out.extend_from_slice(&data[sos..]);
    Ok(std::borrow::Cow::Owned(out))
}

/// The byte range of the first complete JPEG (SOI .. EOI inclusive) at or after `from`, walking the
/// marker segments so that markers inside headers (e.g. an EXIF thumbnail) do not end it early.
/// Returns `Err(start)` if a JPEG starts at `start` but its end is not in `data` (cut off).
pub fn next_jpeg(data: &[u8], from: usize) -> Option<Result<(usize, usize), usize>> {
    let start =
        (from..data.len().saturating_sub(1)).find(|&i| data[i] == 0xFF && data[i + 1] == 0xD8)?;
    let mut i = start + 2;
    // Header segments.
    loop {
        while i + 1 < data.len() && data[i] == 0xFF && data[i + 1] == 0xFF {
            i += 1;
        }
        if i + 4 > data.len() || data[i] != 0xFF {
            return Some(Err(start));
        }
        let m = data[i + 1];
        if m == 0xD9 {
            return Some(Ok((start, i + 2)));
        }
        if m == 0x01 || (0xD0..=0xD7).contains(&m) {
            i += 2;
            continue;
        }
        let len = ((data[i + 2] as usize) << 8) | data[i + 3] as usize;
        i += 2 + len;
        if m == 0xDA {
            // Entropy-coded data: ends at the first marker that is not a stuffed zero or a restart.
            while i + 1 < data.len() {
                if data[i] == 0xFF {
                    let n = data[i + 1];
                    if n == 0x00 || (0xD0..=0xD7).contains(&n) || n == 0xFF {
                        i += if n == 0xFF { 1 } else { 2 };
                        continue;
                    }
                    if n == 0xD9 {
                        return Some(Ok((start, i + 2)));
                    }
                    // Another segment (progressive scans, DHT between scans, ...).
                    break;
                }
                i += 1;
            }
            if i + 1 >= data.len() {
                return Some(Err(start));
            }
        }
    }
}

/// True when the data ends with the EOI marker, allowing up to 64 bytes of zero or 0xFF padding after it
/// (some cameras pad their payloads).
pub fn ends_with_eoi(data: &[u8]) -> bool {
    let mut end = data.len();
    let stop = data.len().saturating_sub(64);
    while end > stop
        && (data[end - 1] == 0 || (data[end - 1] == 0xFF && end >= 2 && data[end - 2] != 0xFF))
    {
        end -= 1;
    }
    end >= 2 && data[end - 2] == 0xFF && data[end - 1] == 0xD9
}

/// Decodes a JPEG into `format` (`Rgb24` or `YCbCr24`; the latter skips the decoder's colour conversion).
///
/// # Errors
/// [`JpegError`] for empty, non-JPEG, truncated or corrupt data. Never panics.
pub fn decode(data: &[u8], format: PixelFormat) -> Result<Image, JpegError> {
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let fixed = with_huffman_tables(data)?;
    // The decoder fills a frame cut short with grey; a cut frame is an error here, never a picture.
    // FF D9 cannot occur inside entropy-coded data, so a frame that ends with it (bar padding) is whole.
    if !ends_with_eoi(&fixed) {
        return Err(JpegError::Truncated(
            "no end-of-image marker: the frame was cut off",
        ));
    }
    let cs = match format {
        PixelFormat::YCbCr24 => ColorSpace::YCbCr,
        _ => ColorSpace::RGB,
    };
    let opts = DecoderOptions::default()
        .jpeg_set_out_colorspace(cs)
        .set_strict_mode(true);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(std::io::Cursor::new(&fixed[..]), opts);
    // A greyscale JPEG decodes to its one channel (expanded below): the decoder has no mapping from
    // luma to YCbCr.
    let headers = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| dec.decode_headers()))
        .map_err(|_| JpegError::Corrupt("decoder panicked".into()))?;
    headers.map_err(|e| JpegError::Corrupt(format!("{e:?}")))?;
    if dec.input_colorspace() == Some(ColorSpace::Luma) {
        dec.set_options(opts.jpeg_set_out_colorspace(ColorSpace::Luma));
    }
    let pixels = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| dec.decode()))
        .map_err(|_| JpegError::Corrupt("decoder panicked".into()))?
        .map_err(|e| JpegError::Corrupt(format!("{e:?}")))?;
    let info = dec.info().ok_or(JpegError::Truncated("no frame header"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let fmt = if cs == ColorSpace::YCbCr {
        PixelFormat::YCbCr24
    } else {
        PixelFormat::Rgb24
    };
    if pixels.len() == w * h {
        // Greyscale JPEG: expand to three channels.
        let data = match fmt {
            PixelFormat::YCbCr24 => pixels.iter().flat_map(|&v| [v, 128, 128]).collect(),
            _ => pixels.iter().flat_map(|&v| [v, v, v]).collect(),
        };
        return Image::from_raw(w, h, fmt, data).ok_or(JpegError::Corrupt("bad size".into()));
    }
    Image::from_raw(w, h, fmt, pixels)
        .ok_or_else(|| JpegError::Corrupt(format!("unexpected output size for {w}x{h}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_jpeg() -> Vec<u8> {
        let mut img = image::RgbImage::new(48, 32);
        for (x, y, p) in img.enumerate_pixels_mut() {
            *p = image::Rgb([(x * 5) as u8, (y * 7) as u8, 200 - (x + y) as u8]);
        }
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
            .encode_image(&img)
            .unwrap();
        out
    }

    fn strip_dht(data: &[u8]) -> Vec<u8> {
        let mut out = data[..2].to_vec();
        let mut i = 2;
        loop {
            let m = data[i + 1];
            if m == 0xDA {
                out.extend_from_slice(&data[i..]);
                return out;
            }
            let len = ((data[i + 2] as usize) << 8) | data[i + 3] as usize;
            if m != 0xC4 {
                out.extend_from_slice(&data[i..i + 2 + len]);
            }
            i += 2 + len;
        }
    }

    #[test]
    fn dht_insertion_restores_a_stripped_frame() {
        let j = sample_jpeg();
        let stripped = strip_dht(&j);
        assert!(stripped.len() < j.len());
        assert!(!scan_headers(&stripped).unwrap().0);
        let a = decode(&j, PixelFormat::Rgb24).unwrap();
        let b = decode(&stripped, PixelFormat::Rgb24).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        assert_eq!(
            decode(&[], PixelFormat::Rgb24).unwrap_err(),
            JpegError::Empty
        );
        assert_eq!(
            decode(b"hello world", PixelFormat::Rgb24).unwrap_err(),
            JpegError::NotJpeg
        );
        let j = sample_jpeg();
        for cut in [3, 10, 100, j.len() / 2, j.len() - 3] {
            assert!(
                decode(&j[..cut], PixelFormat::Rgb24).is_err(),
                "cut at {cut} decoded"
            );
        }
        let mut garbage = j.clone();
        for b in garbage.iter_mut().skip(200).step_by(3) {
            *b = 0x5A;
        }
        let _ = decode(&garbage, PixelFormat::Rgb24); // must not panic; may or may not decode
    }

    #[test]
    fn a_greyscale_jpeg_decodes_to_grey_in_either_format() {
        let img = image::GrayImage::from_fn(40, 24, |x, y| image::Luma([(x * 6 + y) as u8]));
        let mut j = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut j, 95)
            .encode_image(&img)
            .unwrap();
        for format in [PixelFormat::Rgb24, PixelFormat::YCbCr24] {
            let d = decode(&j, format).unwrap_or_else(|e| panic!("{format:?}: {e}"));
            assert_eq!((d.width, d.height, d.format), (40, 24, format));
            for (x, y) in [(0, 0), (20, 12), (39, 23)] {
                let want = img.get_pixel(x as u32, y as u32)[0] as i32;
                let c = d.channels(x, y);
                let grey = match format {
                    PixelFormat::YCbCr24 => [c[0], 128, 128] == c,
                    _ => c[0] == c[1] && c[1] == c[2],
                };
                assert!(
                    grey && (c[0] as i32 - want).abs() <= 3,
                    "{format:?} {c:?} vs {want}"
                );
            }
        }
    }

    #[test]
    fn ycbcr_output_matches_rgb_after_conversion() {
        let j = sample_jpeg();
        let rgb = decode(&j, PixelFormat::Rgb24).unwrap();
        let ycc = decode(&j, PixelFormat::YCbCr24).unwrap();
        assert_eq!(ycc.format, PixelFormat::YCbCr24);
        let mut worst = 0i32;
        for y in 0..rgb.height {
            for x in 0..rgb.width {
                let a = rgb.rgb(x, y);
                let b = ycc.rgb(x, y);
                for k in 0..3 {
                    worst = worst.max((a[k] as i32 - b[k] as i32).abs());
                }
            }
        }
        assert!(worst <= 4, "worst channel difference {worst}");
    }

    #[test]
    fn stream_splitting_finds_each_frame_and_reports_a_cut() {
        let j = sample_jpeg();
        let mut s = b"junk".to_vec();
        s.extend_from_slice(&j);
        s.extend_from_slice(&j);
        s.extend_from_slice(&j[..j.len() / 2]);
        let a = next_jpeg(&s, 0).unwrap().unwrap();
        assert_eq!(a, (4, 4 + j.len()));
        let b = next_jpeg(&s, a.1).unwrap().unwrap();
        assert_eq!(&s[b.0..b.1], &j[..]);
        assert_eq!(next_jpeg(&s, b.1).unwrap(), Err(b.1));
    }
}
