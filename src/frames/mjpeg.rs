//! The MJPEG payload decoder shared by MJPEG files, recordings and the live camera.

use super::jpeg::{self, JpegError};
use super::source::{DecodeRequest, Scaled};
#[cfg(feature = "turbojpeg")]
use super::turbo;
use crate::vision::image::{Image, PixelFormat, Rect};

/// Decodes MJPEG payloads: with libjpeg-turbo (feature `turbojpeg`) only the hinted region, into a
/// recycled full-size RGB buffer, or, hinted a scale and no region, the whole frame at that scale
/// with its full resolution decoded later where asked ([`crate::vision::detect::FullRes`]);
/// otherwise whole, with zune-jpeg.
pub struct MjpegDecoder {
    format: PixelFormat,
    region: Option<Rect>,
    spare: Option<Image>,
    #[cfg(feature = "turbojpeg")]
    turbo: Option<turbo::TurboDecoder>,
    /// The last frame's scale, when it was decoded at one.
    scaled: Option<Scaled>,
    #[cfg(feature = "turbojpeg")]
    at_scale: AtScale,
}

/// What decoding at a reduced scale keeps.
#[cfg(feature = "turbojpeg")]
struct AtScale {
    /// The scale the next frame may be decoded at when no region is hinted (1: whole).
    scale: usize,
    /// The rows of the next frame the reduced-scale copy needs (`None`: all).
    rows: Option<(usize, usize)>,
    /// A recycled buffer for the reduced-scale copies.
    spare_copy: Option<Image>,
    /// The last reduced-scale frame's payload.
    payload: Vec<u8>,
    /// Its full-resolution buffer.
    full: Image,
}

#[cfg(feature = "turbojpeg")]
fn empty_rgb() -> Image {
    Image {
        width: 0,
        height: 0,
        format: PixelFormat::Rgb24,
        data: Vec::new(),
    }
}

impl MjpegDecoder {
    /// A decoder; without libjpeg-turbo, frames decode into `format` (`Rgb24` or `YCbCr24`).
    pub fn new(format: PixelFormat) -> Self {
        MjpegDecoder {
            format,
            region: None,
            spare: None,
            #[cfg(feature = "turbojpeg")]
            turbo: turbo::TurboDecoder::new().ok(),
            scaled: None,
            #[cfg(feature = "turbojpeg")]
            at_scale: AtScale {
                scale: 1,
                rows: None,
                spare_copy: None,
                payload: Vec::new(),
                full: empty_rgb(),
            },
        }
    }

    /// Which decoder decodes the frames, and how.
    pub fn describe(&self) -> &'static str {
        #[cfg(feature = "turbojpeg")]
        if self.turbo.is_some() {
            return "libjpeg-turbo: TRACK decodes its window, ACQUIRE a DCT-scaled frame (only its band's rows when searched in bands) and its candidates' regions, or at full resolution only its band's rows";
        }
        "zune-jpeg: whole frames (every ACQUIRE band frame too)"
    }

    /// Decodes one payload: the image and the part of it that was decoded (`None` = all). After a
    /// reduced-scale decode, [`MjpegDecoder::scaled`] says so and the image is the small copy.
    ///
    /// # Errors
    /// [`JpegError`]: why the payload is not a usable JPEG.
    pub fn decode(&mut self, payload: &[u8]) -> Result<(Image, Option<Rect>), JpegError> {
        self.scaled = None;
        #[cfg(feature = "turbojpeg")]
        if let Some(t) = self.turbo.as_mut() {
            let region = self.region.take();
            let a = &mut self.at_scale;
            let rows = a.rows.take();
            if region.is_none() && a.scale > 1 {
                let mut copy = a.spare_copy.take().unwrap_or_else(empty_rgb);
                let (width, height, rows) =
                    t.decode_scaled_rows(payload, a.scale, rows, &mut copy)?;
                a.payload.clear();
                a.payload.extend_from_slice(payload);
                if a.full.width != width || a.full.height != height {
                    a.full = Image {
                        width,
                        height,
                        format: PixelFormat::Rgb24,
                        data: vec![0; width * height * 3],
                    };
                }
                self.scaled = Some(Scaled {
                    scale: a.scale,
                    width,
                    height,
                    rows,
                });
                return Ok((copy, None));
            }
            let mut img = self.spare.take().unwrap_or_else(empty_rgb);
            // A band frame of the sweep at full resolution: only its rows.
            let r = match (region, rows) {
                (None, Some(rows)) => t.decode_rows(payload, rows, &mut img)?,
                _ => t.decode_region(payload, region, &mut img)?,
            };
            let valid = (r != Rect::full(img.width, img.height)).then_some(r);
            return Ok((img, valid));
        }
        self.region = None;
        jpeg::decode(payload, self.format).map(|i| (i, None))
    }

    /// The last frame's scale and full size, when it was decoded at a reduced scale.
    pub fn scaled(&self) -> Option<Scaled> {
        self.scaled
    }

    /// How the next [`MjpegDecoder::decode`] decodes (see [`DecodeRequest`]): its region, and its
    /// scale (2, 4 or 8; anything else decodes whole) and rows where libjpeg-turbo can.
    pub fn request(&mut self, req: &DecodeRequest) {
        self.region = req.region;
        self.set_scale(req.scale);
        self.set_rows(req.rows);
    }

    fn set_scale(&mut self, scale: usize) {
        #[cfg(feature = "turbojpeg")]
        {
            self.at_scale.scale = if [2, 4, 8].contains(&scale) { scale } else { 1 };
        }
        #[cfg(not(feature = "turbojpeg"))]
        let _ = scale;
    }

    fn set_rows(&mut self, rows: Option<(usize, usize)>) {
        #[cfg(feature = "turbojpeg")]
        {
            self.at_scale.rows = rows.filter(|(y0, y1)| y0 < y1);
        }
        #[cfg(not(feature = "turbojpeg"))]
        let _ = rows;
    }

    /// See [`super::FrameSource::recycle`].
    pub fn recycle(&mut self, image: Image) {
        #[cfg(feature = "turbojpeg")]
        if self.scaled.is_some() {
            self.at_scale.spare_copy = Some(image);
            return;
        }
        self.spare = Some(image);
    }

    /// See [`super::FrameSource::full_res`].
    pub fn full_res(&mut self) -> Option<&mut dyn crate::vision::detect::FullRes> {
        #[cfg(feature = "turbojpeg")]
        if self.scaled.is_some() && self.turbo.is_some() {
            return Some(self);
        }
        None
    }
}

#[cfg(feature = "turbojpeg")]
impl crate::vision::detect::FullRes for MjpegDecoder {
    fn full(&self) -> &Image {
        &self.at_scale.full
    }

    fn decode_regions(
        &mut self,
        regions: &[Rect],
    ) -> Result<(), crate::vision::detect::RegionDecodeError> {
        use crate::vision::detect::RegionDecodeError;
        let (Some(t), Some(_)) = (self.turbo.as_mut(), self.scaled) else {
            return Err(RegionDecodeError::NotScaled);
        };
        let a = &mut self.at_scale;
        for r in regions {
            t.decode_region(&a.payload, Some(*r), &mut a.full)
                .map_err(|e| RegionDecodeError::Decoder(Box::new(e)))?;
        }
        Ok(())
    }
}
