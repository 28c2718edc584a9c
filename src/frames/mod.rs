//! Where frames come from: image files, a directory of them, an MJPEG stream file, or a recording.
//!
//! The types every source shares live in `source` (below the sources, which import them); [`open`]
//! sits above them all and picks one for a path.
//!
//! Every source yields [`Frame`]s in order; a frame that cannot be decoded is an `Err` item carrying its
//! index and name, so the caller can count it, log it and go on.

#[cfg(feature = "experimental")]
pub mod coefs;
#[cfg(feature = "experimental")]
pub mod dct;
pub mod jpeg;
mod mjpeg;
pub mod recording;
#[cfg(feature = "turbojpeg")]
mod restart;
mod source;
#[cfg(feature = "turbojpeg")]
pub mod turbo;

pub use mjpeg::MjpegDecoder;
pub use source::{
    CutShort, DecodeOptions, DecodeRequest, Frame, FrameError, FrameSource, Scaled, SourceError,
    SourceInfo, DEFAULT_FRAME_US,
};

use crate::vision::image::{Image, PixelFormat};
use std::path::{Path, PathBuf};

fn is_image_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("jpg" | "jpeg" | "png")
    )
}

fn is_mjpeg_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref(),
        Some("mjpg" | "mjpeg")
    )
}

/// Why the bytes of an image file could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    /// A PNG signature, but the decoder refused the rest.
    #[error("bad PNG: {0}")]
    Png(#[source] image::ImageError),
    /// A PNG of no pixels.
    #[error("empty PNG")]
    EmptyPng,
    /// Neither signature.
    #[error("not an image: neither a PNG nor a JPEG signature")]
    NotAnImage,
    /// A JPEG that does not decode.
    #[error(transparent)]
    Jpeg(#[from] jpeg::JpegError),
}

/// Decodes the bytes of an image file (JPEG or PNG).
///
/// # Errors
/// [`ImageFileError`]: why it could not be decoded.
pub fn decode_image_bytes(bytes: &[u8], format: PixelFormat) -> Result<Image, ImageFileError> {
    if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
            .map_err(ImageFileError::Png)?;
        let rgb = img.to_rgb8();
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let im = Image::from_raw(w, h, PixelFormat::Rgb24, rgb.into_raw())
            .ok_or(ImageFileError::EmptyPng)?;
        return Ok(match format {
            PixelFormat::YCbCr24 => convert_rgb(&im, PixelFormat::YCbCr24),
            _ => im,
        });
    }
    if !bytes.is_empty() && !bytes.starts_with(&[0xFF, 0xD8]) {
        return Err(ImageFileError::NotAnImage);
    }
    Ok(jpeg::decode(bytes, format)?)
}

/// Converts an RGB image into another format (for PNG input and for making YUYV test recordings).
pub fn convert_rgb(rgb: &Image, format: PixelFormat) -> Image {
    let space = format.colour_space();
    match format {
        PixelFormat::Rgb24 => rgb.clone(),
        PixelFormat::YCbCr24 => {
            let data = rgb
                .data
                .chunks_exact(3)
                .flat_map(|p| space.channels_from_rgb([p[0], p[1], p[2]]))
                .collect();
            Image {
                data,
                format,
                ..rgb.clone()
            }
        }
        PixelFormat::Yuyv => {
            let w = rgb.width;
            let mut data = Vec::with_capacity(PixelFormat::Yuyv.row_bytes(w) * rgb.height);
            for y in 0..rgb.height {
                for x in (0..w).step_by(2) {
                    let a = space.channels_from_rgb(rgb.rgb(x, y));
                    let b = space.channels_from_rgb(rgb.rgb((x + 1).min(w - 1), y));
                    let u = (a[1] as u16 + b[1] as u16).div_ceil(2) as u8;
                    let v = (a[2] as u16 + b[2] as u16).div_ceil(2) as u8;
                    data.extend_from_slice(&[a[0], u, b[0], v]);
                }
            }
            Image {
                width: w,
                height: rgb.height,
                format,
                data,
            }
        }
    }
}

/// Image files, in file-name order (a directory) or just one.
pub struct ImageFiles {
    files: Vec<PathBuf>,
    next: usize,
    opts: DecodeOptions,
}

impl ImageFiles {
    /// Lists the image files of a directory, sorted by name.
    ///
    /// # Errors
    /// [`SourceError`] if it cannot be listed or holds no image files.
    pub fn open_dir(dir: &Path, opts: DecodeOptions) -> Result<Self, SourceError> {
        let rd = std::fs::read_dir(dir).map_err(|source| SourceError::Io {
            path: dir.into(),
            source,
        })?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && is_image_file(p))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(SourceError::Empty(dir.into()));
        }
        Ok(ImageFiles {
            files,
            next: 0,
            opts,
        })
    }

    /// One image file.
    pub fn single(path: &Path, opts: DecodeOptions) -> Self {
        ImageFiles {
            files: vec![path.into()],
            next: 0,
            opts,
        }
    }

    /// The file names, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl FrameSource for ImageFiles {
    fn info(&self) -> SourceInfo {
        SourceInfo::of_len(Some(self.files.len()))
    }

    fn next_frame(&mut self, req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        let _ = req;
        let path = self.files.get(self.next)?.clone();
        let index = self.next as u64;
        self.next += 1;
        let source = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let err = |message: String| FrameError {
            index,
            source_name: source.clone(),
            message,
        };
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) => return Some(Err(err(format!("cannot read: {e}")))),
        };
        Some(Frame::from_decoded(
            index,
            source,
            index as i64 * self.opts.frame_us,
            decode_image_bytes(&bytes, self.opts.format)
                .map(|i| (i, None))
                .map_err(|e| e.to_string()),
        ))
    }
}

/// Concatenated JPEG frames in one file, as V4L2 MJPEG capture delivers them.
pub struct MjpegFile {
    data: Vec<u8>,
    pos: usize,
    index: u64,
    opts: DecodeOptions,
    decoder: MjpegDecoder,
}

impl MjpegFile {
    /// Reads the whole stream file.
    ///
    /// # Errors
    /// [`SourceError::Io`] if it cannot be read.
    pub fn open(path: &Path, opts: DecodeOptions) -> Result<Self, SourceError> {
        let data = std::fs::read(path).map_err(|source| SourceError::Io {
            path: path.into(),
            source,
        })?;
        Ok(MjpegFile {
            data,
            pos: 0,
            index: 0,
            opts,
            decoder: MjpegDecoder::new(opts.format),
        })
    }

    /// A stream held in memory.
    pub fn from_bytes(data: Vec<u8>, opts: DecodeOptions) -> Self {
        MjpegFile {
            data,
            pos: 0,
            index: 0,
            opts,
            decoder: MjpegDecoder::new(opts.format),
        }
    }
}

impl FrameSource for MjpegFile {
    fn info(&self) -> SourceInfo {
        SourceInfo {
            decoder: self.decoder.describe(),
            ..SourceInfo::of_len(None)
        }
    }

    fn recycle(&mut self, image: Image) {
        self.decoder.recycle(image);
    }

    fn full_res(&mut self) -> Option<&mut dyn crate::vision::detect::FullRes> {
        self.decoder.full_res()
    }

    fn next_frame(&mut self, req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        self.decoder.request(req);
        let index = self.index;
        let source = format!("stream#{index}");
        match jpeg::next_jpeg(&self.data, self.pos)? {
            Ok((a, b)) => {
                self.pos = b;
                self.index += 1;
                let decoded = self
                    .decoder
                    .decode(&self.data[a..b])
                    .map_err(|e| e.to_string());
                let t_us = index as i64 * self.opts.frame_us;
                Some(
                    Frame::from_decoded(index, source, t_us, decoded).map(|mut f| {
                        f.scaled = self.decoder.scaled();
                        f
                    }),
                )
            }
            Err(start) => {
                // A frame cut off at the end of the stream: report it once, then stop.
                self.pos = self.data.len();
                self.index += 1;
                Some(Err(FrameError {
                    index,
                    source_name: source,
                    message: format!("truncated frame at byte {start} (stream ends mid-frame)"),
                }))
            }
        }
    }
}

/// Opens whatever `path` is: a recording (see [`crate::recording`]), a directory of images, an MJPEG stream (`.mjpg`/`.mjpeg`) or one image.
///
/// # Errors
/// [`SourceError`] if it does not exist or holds no frames.
pub fn open(path: &Path, opts: DecodeOptions) -> Result<Box<dyn FrameSource>, SourceError> {
    let meta = std::fs::metadata(path).map_err(|source| SourceError::Io {
        path: path.into(),
        source,
    })?;
    if meta.is_dir() && recording::is_recording(path) {
        let rec = recording::Recording::open(path, opts.format).map_err(|e| SourceError::Io {
            path: path.into(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()),
        })?;
        Ok(Box::new(rec))
    } else if meta.is_dir() {
        Ok(Box::new(ImageFiles::open_dir(path, opts)?))
    } else if is_mjpeg_file(path) {
        Ok(Box::new(MjpegFile::open(path, opts)?))
    } else {
        Ok(Box::new(ImageFiles::single(path, opts)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_label_their_output_format() {
        let rgb = Image::from_raw(
            4,
            2,
            PixelFormat::Rgb24,
            vec![
                200, 40, 150, 200, 40, 150, 10, 20, 30, 0, 0, 0, 1, 2, 3, 9, 8, 7, 50, 60, 70, 90,
                80, 70,
            ],
        )
        .unwrap();
        for f in [PixelFormat::Rgb24, PixelFormat::YCbCr24, PixelFormat::Yuyv] {
            let c = convert_rgb(&rgb, f);
            assert_eq!(c.format, f);
            assert_eq!(c.data.len(), f.row_bytes(4) * 2);
            let back = c.rgb(0, 0);
            assert!(
                back.iter()
                    .zip([200u8, 40, 150])
                    .all(|(a, b)| (*a as i32 - b as i32).abs() <= 12),
                "{f:?} {back:?}"
            );
        }
        // A PNG decodes into the requested format.
        let mut png = Vec::new();
        image::RgbImage::from_raw(4, 2, rgb.data.clone())
            .unwrap()
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let d = decode_image_bytes(&png, PixelFormat::YCbCr24).unwrap();
        assert_eq!(d.format, PixelFormat::YCbCr24);
        assert!(
            d.rgb(2, 0)
                .iter()
                .zip([10u8, 20, 30])
                .all(|(a, b)| (*a as i32 - b as i32).abs() <= 2),
            "{:?}",
            d.rgb(2, 0)
        );
    }
}
