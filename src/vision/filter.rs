//! The IIR smoother on (x, y, r), made lag-free.
//!
//! The 2015 design filters `y[t] = a*y[t-1] + (1-a)*x[t]`. Applied to a moving ball that lags by about
//! one frame of motion. Here the same recursion runs against a constant-velocity prediction instead of
//! the previous output: `y[t] = a*p[t] + (1-a)*x[t]` with `p[t] = y[t-1] + v[t-1]`, so noise is smoothed
//! with the configured `a` while steady motion passes with no lag (an alpha-beta filter with
//! alpha = 1-a). A residual larger than `reset_frac * r` means the prediction is wrong (the ball
//! turned or a new ball was found), so the filter takes the measurement as it is.

use serde::{Deserialize, Serialize};

/// Filter settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// The IIR tap `a` (0 = no smoothing, 0.5 = the 2015 default).
    pub a: f32,
    /// Velocity gain (beta of the alpha-beta filter); `None` = critically damped for `a`.
    pub velocity_gain: Option<f32>,
    /// Residuals up to this fraction of the radius are treated as measurement noise and smoothed with
    /// the full tap `a`; beyond it the measurement's weight rises linearly to 1 at `reset_frac`.
    pub noise_frac: f32,
    /// A residual beyond this fraction of the radius re-seeds the filter from the measurement.
    pub reset_frac: f32,
    /// Missed frames the prediction coasts through before the state is dropped.
    pub max_coast_frames: u32,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            a: 0.5,
            velocity_gain: None,
            noise_frac: 0.05,
            reset_frac: 0.25,
            max_coast_frames: 5,
        }
    }
}

/// A filter setting out of its range; the message starts with its key under `filter`.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("filter.{field} must be {rule}, got {got}")]
pub struct FilterConfigError {
    /// The field (`a`, `reset_frac`).
    pub field: &'static str,
    /// The range it must be in.
    pub rule: &'static str,
    /// Its value.
    pub got: f32,
}

impl FilterConfig {
    /// Checks the ranges; names the bad field.
    ///
    /// # Errors
    /// [`FilterConfigError`], naming the field.
    pub fn validate(&self) -> Result<(), FilterConfigError> {
        let bad = |field, rule, got| Err(FilterConfigError { field, rule, got });
        if !(0.0..1.0).contains(&self.a) {
            return bad("a", "in 0..1", self.a);
        }
        if let Some(b) = self.velocity_gain {
            if !(0.0..=1.0).contains(&b) {
                return bad("velocity_gain", "in 0..1", b);
            }
        }
        if !(self.reset_frac.is_finite() && self.reset_frac > 0.0) {
            return bad("reset_frac", "> 0", self.reset_frac);
        }
        if !(self.noise_frac.is_finite()
            && self.noise_frac >= 0.0
            && self.noise_frac < self.reset_frac)
        {
            return bad("noise_frac", "in 0..reset_frac", self.noise_frac);
        }
        Ok(())
    }

    fn beta(&self) -> f32 {
        let alpha = 1.0 - self.a;
        self.velocity_gain.unwrap_or(alpha * alpha / (2.0 - alpha))
    }
}

/// Position, radius and their per-frame rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BallState {
    /// Centre column, px.
    pub x: f32,
    /// Centre row, px.
    pub y: f32,
    /// Radius, px.
    pub r: f32,
    /// Column velocity, px per frame.
    pub vx: f32,
    /// Row velocity, px per frame.
    pub vy: f32,
    /// Radius rate, px per frame.
    pub vr: f32,
}

impl BallState {
    /// The state one frame ahead.
    pub fn predicted(&self) -> BallState {
        self.predicted_after(1.0)
    }

    /// The state `frames` frame periods ahead (a fraction, or more than one when frames came late
    /// or were dropped).
    pub fn predicted_after(&self, frames: f32) -> BallState {
        BallState {
            x: self.x + self.vx * frames,
            y: self.y + self.vy * frames,
            r: (self.r + self.vr * frames).max(1.0),
            ..*self
        }
    }

    /// Speed in px per frame.
    pub fn speed(&self) -> f32 {
        self.vx.hypot(self.vy)
    }
}

/// The lag-free IIR filter.
#[derive(Debug, Clone, Default)]
pub struct BallFilter {
    cfg: FilterConfig,
    state: Option<BallState>,
    coasted: u32,
    /// Frame periods coasted since the last measurement.
    coasted_for: f32,
}

impl BallFilter {
    /// A filter with no state.
    pub fn new(cfg: FilterConfig) -> Self {
        BallFilter {
            cfg,
            state: None,
            coasted: 0,
            coasted_for: 0.0,
        }
    }

    /// The current estimate.
    pub fn state(&self) -> Option<BallState> {
        self.state
    }

    /// Frames coasted since the last measurement.
    pub fn coasted(&self) -> u32 {
        self.coasted
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.state = None;
        self.coasted = 0;
        self.coasted_for = 0.0;
    }

    /// Takes this frame's measurement, one frame period after the last frame, and returns the
    /// filtered estimate for this frame. Non-finite measurements are ignored (treated as a miss).
    pub fn update(&mut self, x: f32, y: f32, r: f32) -> BallState {
        self.update_after(x, y, r, 1.0)
    }

    /// [`BallFilter::update`] for a frame taken `frames` frame periods after the last one (from
    /// the frames' timestamps: a dropped frame makes it 2), so velocities stay per frame period.
    pub fn update_after(&mut self, x: f32, y: f32, r: f32, frames: f32) -> BallState {
        let dt = if frames.is_finite() && frames > 0.0 {
            frames
        } else {
            1.0
        };
        if !(x.is_finite() && y.is_finite() && r.is_finite()) {
            self.miss_after(dt);
            return self.state.unwrap_or(BallState {
                x: 0.0,
                y: 0.0,
                r: 0.0,
                vx: 0.0,
                vy: 0.0,
                vr: 0.0,
            });
        }
        let alpha = 1.0 - self.cfg.a;
        let beta = self.cfg.beta();
        let next = match self.state {
            None => BallState {
                x,
                y,
                r,
                vx: 0.0,
                vy: 0.0,
                vr: 0.0,
            },
            Some(s) => {
                // Coasted frames advanced the state already; the velocity is per frame period.
                let p = s.predicted_after(dt);
                let (ex, ey, er) = (x - p.x, y - p.y, r - p.r);
                let e = ex.hypot(ey);
                let (e0, e1) = (
                    self.cfg.noise_frac * r.max(1.0),
                    self.cfg.reset_frac * r.max(1.0),
                );
                // Noise-sized residuals get the configured tap; larger ones mean the ball moved
                // differently from the prediction, and the measurement gets more weight.
                let alpha = alpha + (1.0 - alpha) * ((e - e0) / (e1 - e0)).clamp(0.0, 1.0);
                if e > e1 {
                    let n = self.coasted_for + dt;
                    let (vx, vy) = if self.coasted <= 1 {
                        ((x - s.x) / n, (y - s.y) / n)
                    } else {
                        (0.0, 0.0)
                    };
                    BallState {
                        x,
                        y,
                        r,
                        vx,
                        vy,
                        vr: 0.0,
                    }
                } else {
                    BallState {
                        x: p.x + alpha * ex,
                        y: p.y + alpha * ey,
                        r: p.r + alpha * er,
                        vx: s.vx + beta * ex / dt,
                        vy: s.vy + beta * ey / dt,
                        vr: s.vr + beta * er / dt,
                    }
                }
            }
        };
        self.state = Some(next);
        self.coasted = 0;
        self.coasted_for = 0.0;
        next
    }

    /// A frame without a measurement: the state coasts on its velocity, and is dropped after
    /// `max_coast_frames`.
    pub fn miss(&mut self) {
        self.miss_after(1.0);
    }

    /// [`BallFilter::miss`] for a frame taken `frames` frame periods after the last one.
    pub fn miss_after(&mut self, frames: f32) {
        let dt = if frames.is_finite() && frames > 0.0 {
            frames
        } else {
            1.0
        };
        if let Some(s) = self.state {
            self.coasted += 1;
            self.coasted_for += dt;
            if self.coasted > self.cfg.max_coast_frames {
                self.reset();
            } else {
                self.state = Some(s.predicted_after(dt));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_frame_does_not_skew_the_velocity() {
        // 8 px per frame period; the frame at period 6 is dropped.
        let run = |timed: bool| {
            let mut f = BallFilter::new(FilterConfig::default());
            let mut last = 0.0f32;
            let mut s = None;
            for k in [0, 1, 2, 3, 4, 5, 7] {
                let t = k as f32;
                let dt = if timed { t - last } else { 1.0 };
                s = Some(f.update_after(100.0 + 8.0 * t, 50.0, 10.0, dt));
                last = t;
            }
            s.unwrap()
        };
        let timed = run(true);
        assert!((timed.vx - 8.0).abs() < 0.3, "{timed:?}");
        assert!((timed.x - (100.0 + 56.0)).abs() < 0.5, "{timed:?}");
        // Counting frames instead, the skipped period reads as a jump of twice the speed.
        let counted = run(false);
        assert!(
            (counted.vx - 8.0).abs() > 1.0 || (counted.x - 156.0).abs() > 1.0,
            "{counted:?}"
        );
    }

    #[test]
    fn constant_velocity_has_no_lag() {
        let mut f = BallFilter::new(FilterConfig::default());
        let mut last = None;
        for t in 0..40 {
            let x = 100.0 + 8.0 * t as f32;
            last = Some((x, f.update(x, 50.0, 10.0)));
        }
        let (x, s) = last.unwrap();
        assert!((s.x - x).abs() < 0.05, "lag {}", x - s.x);
        assert!((s.vx - 8.0).abs() < 0.05);
    }

    #[test]
    fn plain_iir_would_lag_but_noise_is_still_halved() {
        // Stationary ball with alternating +-1 px noise: the output varies less than the input.
        let mut f = BallFilter::new(FilterConfig::default());
        let mut spread: f32 = 0.0;
        for t in 0..60 {
            let z = 200.0 + if t % 2 == 0 { 1.0 } else { -1.0 };
            let s = f.update(z, 100.0, 10.0);
            if t > 20 {
                spread = spread.max((s.x - 200.0).abs());
            }
        }
        assert!(spread < 0.75, "spread {spread}");
    }

    #[test]
    fn a_jump_reseeds() {
        let mut f = BallFilter::new(FilterConfig::default());
        for _ in 0..10 {
            f.update(100.0, 100.0, 10.0);
        }
        let s = f.update(300.0, 100.0, 10.0);
        assert_eq!(s.x, 300.0);
    }

    #[test]
    fn nan_is_a_miss() {
        let mut f = BallFilter::new(FilterConfig::default());
        f.update(10.0, 10.0, 5.0);
        f.update(f32::NAN, 10.0, 5.0);
        assert_eq!(f.coasted(), 1);
        assert!(f.state().unwrap().x.is_finite());
    }
}
