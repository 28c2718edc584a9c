//! The camera's lens in the configuration (`[camera.lens]`): focal lengths and principal point as
//! calibrated at one image size, scaled to the size of the frames in use.

use crate::geometry::Intrinsics;
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics at a calibration size, px. Default: the Logitech C920 at 1920x1080
/// ([`Intrinsics::c920`]), so any capture size gets the C920's figures scaled to it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LensConfig {
    /// The image size the figures below were calibrated at, [width, height] px.
    pub size_px: [u32; 2],
    /// Focal lengths [fx, fy], px at `size_px`.
    pub focal_px: [f64; 2],
    /// Principal point [cx, cy], px at `size_px`.
    pub principal_px: [f64; 2],
}

impl Default for LensConfig {
    fn default() -> Self {
        let c = Intrinsics::c920(1920, 1080);
        LensConfig {
            size_px: [1920, 1080],
            focal_px: [c.fx, c.fy],
            principal_px: [c.cx, c.cy],
        }
    }
}

impl LensConfig {
    /// The intrinsics for frames of `width` x `height` px.
    pub fn at(&self, width: usize, height: usize) -> Intrinsics {
        let sx = width as f64 / self.size_px[0] as f64;
        let sy = height as f64 / self.size_px[1] as f64;
        Intrinsics {
            fx: self.focal_px[0] * sx,
            fy: self.focal_px[1] * sy,
            cx: self.principal_px[0] * sx,
            cy: self.principal_px[1] * sy,
        }
    }

    /// Checks the figures; the message names the key.
    ///
    /// # Errors
    /// [`LensError`], naming the key under `camera.lens`.
    pub fn validate(&self) -> Result<(), LensError> {
        let [w, h] = self.size_px;
        if w == 0 || h == 0 {
            return Err(LensError::Size { w, h });
        }
        let [fx, fy] = self.focal_px;
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(LensError::Focal { fx, fy });
        }
        let [cx, cy] = self.principal_px;
        if !((0.0..=w as f64).contains(&cx) && (0.0..=h as f64).contains(&cy)) {
            return Err(LensError::Principal { cx, cy, w, h });
        }
        Ok(())
    }
}

/// A `[camera.lens]` figure that cannot be used; the message starts with its key.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LensError {
    /// A calibration size of zero.
    #[error("camera.lens.size_px must be > 0, got {w}x{h}")]
    Size {
        /// Width, px.
        w: u32,
        /// Height, px.
        h: u32,
    },
    /// A focal length that is not a positive number.
    #[error("camera.lens.focal_px must be > 0, got [{fx}, {fy}]")]
    Focal {
        /// Horizontal, px.
        fx: f64,
        /// Vertical, px.
        fy: f64,
    },
    /// A principal point outside the calibration image.
    #[error("camera.lens.principal_px [{cx}, {cy}] is outside the {w}x{h} image")]
    Principal {
        /// Column, px.
        cx: f64,
        /// Row, px.
        cy: f64,
        /// The image's width, px.
        w: u32,
        /// Its height, px.
        h: u32,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_lens_is_the_c920_at_any_size_and_a_lens_of_ones_own_is_scaled() {
        for (w, h) in [(640, 480), (720, 480), (1920, 1080)] {
            assert_eq!(LensConfig::default().at(w, h), Intrinsics::c920(w, h));
        }
        let l = LensConfig {
            size_px: [640, 480],
            focal_px: [600.0, 610.0],
            principal_px: [320.0, 240.0],
        };
        let i = l.at(1280, 960);
        assert_eq!((i.fx, i.fy, i.cx, i.cy), (1200.0, 1220.0, 640.0, 480.0));
        assert!(l.validate().is_ok());
        let bad = LensConfig {
            focal_px: [f64::NAN, 600.0],
            ..l
        };
        let e = bad.validate().unwrap_err();
        assert!(matches!(e, LensError::Focal { .. }), "{e}");
        assert!(e.to_string().starts_with("camera.lens.focal_px"));
    }
}
