//! Frames in memory: packed 8-bit pixels in the formats the camera and the decoders deliver.

/// How the bytes of an [`Image`] encode its pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFormat {
    /// 3 bytes per pixel, R G B.
    Rgb24,
    /// 3 bytes per pixel, Y Cb Cr, full range (JPEG/JFIF BT.601), as a JPEG decoder gives without colour conversion.
    YCbCr24,
    /// 4:2:2 packed Y0 U Y1 V, video range (BT.601 16-235/240), as V4L2 YUYV capture delivers.
    Yuyv,
}

impl PixelFormat {
    /// The colour space in which this format's pixels index a colour table.
    pub fn colour_space(self) -> super::lut::ColourSpace {
        use super::lut::ColourSpace;
        match self {
            PixelFormat::Rgb24 => ColourSpace::Rgb,
            PixelFormat::YCbCr24 => ColourSpace::YCbCrFull,
            PixelFormat::Yuyv => ColourSpace::YCbCrVideo,
        }
    }

    /// Bytes in one row of `width` pixels.
    pub fn row_bytes(self, width: usize) -> usize {
        match self {
            PixelFormat::Rgb24 | PixelFormat::YCbCr24 => width * 3,
            PixelFormat::Yuyv => width.div_ceil(2) * 4,
        }
    }
}

/// An owned frame: `height` rows of [`PixelFormat::row_bytes`] bytes, no padding.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixel layout.
    pub format: PixelFormat,
    /// The pixel bytes.
    pub data: Vec<u8>,
}

impl Image {
    /// Wraps pixel bytes, or returns `None` if their length does not match the size and format.
    pub fn from_raw(
        width: usize,
        height: usize,
        format: PixelFormat,
        data: Vec<u8>,
    ) -> Option<Self> {
        (width > 0 && height > 0 && data.len() == format.row_bytes(width) * height).then_some(
            Image {
                width,
                height,
                format,
                data,
            },
        )
    }

    /// The three colour channels of pixel `(x, y)`, in the format's own colour space.
    /// Out-of-range coordinates are clamped to the border.
    #[inline]
    pub fn channels(&self, x: usize, y: usize) -> [u8; 3] {
        let x = x.min(self.width - 1);
        let y = y.min(self.height - 1);
        match self.format {
            PixelFormat::Rgb24 | PixelFormat::YCbCr24 => {
                let o = (y * self.width + x) * 3;
                [self.data[o], self.data[o + 1], self.data[o + 2]]
            }
            PixelFormat::Yuyv => {
                let row = y * self.format.row_bytes(self.width);
                let m = row + (x & !1) * 2;
                [self.data[row + x * 2], self.data[m + 1], self.data[m + 3]]
            }
        }
    }

    /// The pixel as 8-bit RGB (converting from YCbCr when needed), for drawing and training.
    pub fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let c = self.channels(x, y);
        self.format
            .colour_space()
            .rgb_from_channels([c[0] as f64, c[1] as f64, c[2] as f64])
            .map(|v| v.round() as u8)
    }

    /// The whole frame converted to RGB, e.g. for writing an overlay.
    pub fn to_rgb(&self) -> Image {
        if self.format == PixelFormat::Rgb24 {
            return self.clone();
        }
        let mut data = Vec::with_capacity(self.width * self.height * 3);
        for y in 0..self.height {
            for x in 0..self.width {
                data.extend_from_slice(&self.rgb(x, y));
            }
        }
        Image {
            width: self.width,
            height: self.height,
            format: PixelFormat::Rgb24,
            data,
        }
    }
}

/// An axis-aligned rectangle in pixels of the full frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
}

impl Rect {
    /// The rectangle of `w` x `h` pixels whose top-left pixel is `(x, y)`.
    pub const fn new(x: usize, y: usize, w: usize, h: usize) -> Self {
        Rect { x, y, w, h }
    }

    /// The whole of a `width` x `height` frame.
    pub fn full(width: usize, height: usize) -> Self {
        Rect {
            x: 0,
            y: 0,
            w: width,
            h: height,
        }
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, other: &Rect) -> Rect {
        let (x0, y0) = (self.x.min(other.x), self.y.min(other.y));
        let x1 = (self.x + self.w).max(other.x + other.w);
        let y1 = (self.y + self.h).max(other.y + other.h);
        Rect {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: y1 - y0,
        }
    }

    /// The square of half-size `half` around `(cx, cy)`, clipped to a `width` x `height` frame.
    /// Returns `None` when nothing of it lies inside the frame (or the centre is not finite).
    pub fn around(cx: f32, cy: f32, half: f32, width: usize, height: usize) -> Option<Self> {
        if !(cx.is_finite() && cy.is_finite() && half.is_finite()) {
            return None;
        }
        let x0 = (cx - half).floor().max(0.0);
        let y0 = (cy - half).floor().max(0.0);
        let x1 = (cx + half).ceil().min(width as f32);
        let y1 = (cy + half).ceil().min(height as f32);
        (x1 > x0 + 1.0 && y1 > y0 + 1.0).then_some(Rect {
            x: x0 as usize,
            y: y0 as usize,
            w: (x1 - x0) as usize,
            h: (y1 - y0) as usize,
        })
    }
}
