//! What the flight knows of the ball before seeing it: its diameter and the range it is flown at.
//! Together with the camera's focal length they bound the radius it can have in the image, and a
//! laser distance says what radius it must have now.

use serde::{Deserialize, Serialize};

/// The ball's known size and the expected range band (config `[ball]`, `track --ball-diameter`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BallSize {
    /// The ball's diameter, metres.
    pub diameter_m: f64,
    /// The nearest and farthest range it is expected at, metres (e.g. the formation's baseline
    /// with a margin).
    pub range_m: [f64; 2],
}

/// A laser distance and a detection agree when the radius the distance implies is within this
/// factor of the detected one (either way): the UT390B and the fitted radius are each good to a
/// few per cent, a blurred or partly hidden ball's radius to some 20 %.
pub const RANGE_AGREEMENT: f64 = 1.5;

/// A `[ball]` figure that cannot be used; the message starts with its key.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BallSizeError {
    /// A diameter that is not a positive number.
    #[error("ball.diameter_m must be > 0, got {0}")]
    Diameter(f64),
    /// A range band that is not `0 < near <= far`.
    #[error("ball.range_m must be [near, far] with 0 < near <= far, got [{near}, {far}]")]
    Range {
        /// The near end, m.
        near: f64,
        /// The far end, m.
        far: f64,
    },
}

impl BallSize {
    /// Checks the numbers.
    ///
    /// # Errors
    /// [`BallSizeError`], naming the key.
    pub fn validate(&self) -> Result<(), BallSizeError> {
        let [near, far] = self.range_m;
        if !(self.diameter_m.is_finite() && self.diameter_m > 0.0) {
            return Err(BallSizeError::Diameter(self.diameter_m));
        }
        if !(near.is_finite() && far.is_finite() && near > 0.0 && far >= near) {
            return Err(BallSizeError::Range { near, far });
        }
        Ok(())
    }

    /// The radius in pixels of the ball at `range_m`, for a focal length of `focal_px` pixels.
    pub fn radius_at(&self, range_m: f64, focal_px: f64) -> f64 {
        focal_px * 0.5 * self.diameter_m / range_m.max(1e-6)
    }

    /// The radii the ball can have over its range band, smallest first, widened by 25 % either way
    /// for the fit's error and blur.
    pub fn radius_band(&self, focal_px: f64) -> (f32, f32) {
        let [near, far] = self.range_m;
        (
            (self.radius_at(far, focal_px) / 1.25) as f32,
            (self.radius_at(near, focal_px) * 1.25) as f32,
        )
    }

    /// Whether a detection of radius `r_px` agrees with a laser distance (see [`RANGE_AGREEMENT`]).
    pub fn range_consistent(&self, r_px: f64, distance_m: f64, focal_px: f64) -> bool {
        let implied = self.radius_at(distance_m, focal_px);
        let ratio = r_px / implied;
        (1.0 / RANGE_AGREEMENT..=RANGE_AGREEMENT).contains(&ratio)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BALL: BallSize = BallSize {
        diameter_m: 0.3,
        range_m: [5.0, 30.0],
    };

    #[test]
    fn the_band_spans_the_ranges_with_a_margin() {
        // 0.3 m at 30 m through a 1528 px lens: 7.6 px; at 5 m: 45.8 px.
        let (lo, hi) = BALL.radius_band(1528.0);
        assert!((lo - 7.64 / 1.25).abs() < 0.05, "{lo}");
        assert!((hi - 45.84 * 1.25).abs() < 0.1, "{hi}");
    }

    #[test]
    fn a_laser_distance_agrees_only_with_a_radius_near_the_one_it_implies() {
        let f = 1528.0;
        assert!(BALL.range_consistent(15.3, 15.0, f));
        assert!(BALL.range_consistent(11.0, 15.0, f));
        assert!(!BALL.range_consistent(40.0, 15.0, f));
        assert!(!BALL.range_consistent(5.0, 15.0, f));
        assert!(!BALL.range_consistent(f64::NAN, 15.0, f));
        assert!(!BALL.range_consistent(15.0, 0.0, f));
    }

    #[test]
    fn bad_numbers_are_refused_by_name() {
        let bad = BallSize {
            range_m: [10.0, 5.0],
            ..BALL
        };
        assert!(matches!(bad.validate(), Err(BallSizeError::Range { .. })));
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("ball.range_m"));
        let bad = BallSize {
            diameter_m: f64::NAN,
            ..BALL
        };
        assert!(matches!(bad.validate(), Err(BallSizeError::Diameter(_))));
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("ball.diameter_m"));
        assert!(BALL.validate().is_ok());
    }
}
