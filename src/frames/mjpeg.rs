//! The MJPEG payload decoder shared by MJPEG files, recordings and the live camera.

use super::jpeg;
#[cfg(feature = "turbojpeg")]
use super::turbo;
use crate::vision::image::{Image, PixelFormat};

/// Decodes MJPEG payloads: with libjpeg-turbo (feature `turbojpeg`) only the hinted region, into a
/// recycled full-size RGB buffer; otherwise whole, with zune-jpeg.
pub struct MjpegDecoder {
    format: PixelFormat,
    region: Option<crate::vision::image::Rect>,
    spare: Option<Image>,
    #[cfg(feature = "turbojpeg")]
    turbo: Option<turbo::TurboDecoder>,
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
        }
    }

    /// Decodes one payload: the image and the part of it that was decoded (`None` = all).
    ///
    /// # Errors
    /// A message saying why the payload is not a usable JPEG.
    pub fn decode(
        &mut self,
        payload: &[u8],
    ) -> Result<(Image, Option<crate::vision::image::Rect>), String> {
        #[cfg(feature = "turbojpeg")]
        if let Some(t) = self.turbo.as_mut() {
            let mut img = self.spare.take().unwrap_or(Image {
                width: 0,
                height: 0,
                format: PixelFormat::Rgb24,
                data: Vec::new(),
            });
            let r = t
                .decode_region(payload, self.region.take(), &mut img)
                .map_err(|e| e.to_string())?;
            let valid = (r != crate::vision::image::Rect::full(img.width, img.height)).then_some(r);
            return Ok((img, valid));
        }
        self.region = None;
        jpeg::decode(payload, self.format)
            .map(|i| (i, None))
            .map_err(|e| e.to_string())
    }

    /// See [`super::FrameSource::set_region_hint`].
    pub fn set_region_hint(&mut self, region: Option<crate::vision::image::Rect>) {
        self.region = region;
    }

    /// See [`super::FrameSource::recycle`].
    pub fn recycle(&mut self, image: Image) {
        self.spare = Some(image);
    }
}
