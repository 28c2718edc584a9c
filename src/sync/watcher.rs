//! The LED watcher of `run` and `sync`: takes the start-up's frames one at a time, keeping only each
//! block's brightness (not the frames), and decides once.

use super::{find_led_on, frame_period_us, region_luma, search, Exposure, LedSample, LedSync};
use crate::vision::image::{Image, Rect};

/// What the LED watcher decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LedOutcome {
    /// The LED came on in `roi`.
    Found {
        /// The region it was seen in.
        roi: Rect,
        /// When it came on, and Pixhawk time zero.
        sync: LedSync,
    },
    /// No LED-on step that can be trusted in the frames watched.
    NotFound {
        /// Why.
        why: &'static str,
    },
}

/// Watches the first frames of a run for the LED.
#[derive(Debug, Clone)]
pub struct LedWatcher {
    roi: Option<Rect>,
    block: usize,
    max_frames: usize,
    period_us: f64,
    exposure_us: Option<f64>,
    delay_us: f64,
    times: Vec<i64>,
    scene: Vec<f64>,
    /// Per block, per frame: (mean, brightest) luma.
    blocks: Vec<Vec<(f32, f32)>>,
    grid: Vec<Rect>,
    grid_w: usize,
    result: Option<LedOutcome>,
}

impl LedWatcher {
    /// Watches `max_frames` frames; the LED in `roi`, or searched on a grid of `block`-pixel blocks.
    /// `period_us` is the frame period when the frames' own timestamps cannot tell it (they are
    /// used when they can: a replay at another rate); `exposure_us` each frame's exposure (`None`:
    /// the whole period); `delay_us` Pixhawk log time zero after the LED lights.
    pub fn new(
        roi: Option<Rect>,
        block: usize,
        max_frames: usize,
        period_us: f64,
        exposure_us: Option<f64>,
        delay_us: f64,
    ) -> Self {
        LedWatcher {
            roi,
            block: block.max(4),
            max_frames,
            period_us,
            exposure_us,
            delay_us,
            times: Vec::new(),
            scene: Vec::new(),
            blocks: Vec::new(),
            grid: Vec::new(),
            grid_w: 1,
            result: None,
        }
    }

    /// Takes one frame; returns the outcome once, when the watched frames are all in.
    pub fn push(&mut self, t_us: i64, img: &Image) -> Option<LedOutcome> {
        if self.result.is_some() {
            return None;
        }
        if self.grid.is_empty() {
            self.lay_grid(img);
        }
        self.times.push(t_us);
        self.scene
            .push(region_luma(img, Rect::full(img.width, img.height)).0);
        for (k, r) in self.grid.iter().enumerate() {
            let (mean, peak) = region_luma(img, *r);
            self.blocks[k].push((mean as f32, peak as f32));
        }
        if self.times.len() < self.max_frames {
            return None;
        }
        self.finish()
    }

    fn lay_grid(&mut self, img: &Image) {
        let b = self.block;
        (self.grid, self.grid_w) = match self.roi {
            Some(r) => (vec![r], 1),
            None => (
                (0..img.height / b)
                    .flat_map(|j| (0..img.width / b).map(move |i| (i, j)))
                    .map(|(i, j)| Rect {
                        x: i * b,
                        y: j * b,
                        w: b,
                        h: b,
                    })
                    .collect(),
                (img.width / b).max(1),
            ),
        };
        self.blocks = vec![Vec::with_capacity(self.max_frames); self.grid.len()];
    }

    /// The exposure the frames were taken with: the period from their timestamps when they have
    /// some, else the configured one.
    pub fn exposure(&self) -> Exposure {
        let period = frame_period_us(&self.times).unwrap_or(self.period_us);
        Exposure::new(period, self.exposure_us)
    }

    /// Decides with the frames seen so far (when the input ends before `max_frames`); once only.
    pub fn finish(&mut self) -> Option<LedOutcome> {
        if self.result.is_some() {
            return None;
        }
        let series: Vec<Vec<LedSample>> = self.blocks.iter().map(|b| self.samples(b)).collect();
        let picked = match self.roi {
            Some(_) if !series.is_empty() => Ok(0),
            _ => search::search(&series, self.grid_w),
        };
        let outcome = match picked {
            Ok(k) => match find_led_on(&series[k], self.exposure(), self.delay_us) {
                Some(sync) => LedOutcome::Found {
                    roi: self.grid[k],
                    sync,
                },
                None => LedOutcome::NotFound {
                    why: "no clear LED-on step in the LED's region",
                },
            },
            Err(why) => LedOutcome::NotFound { why },
        };
        self.blocks.clear();
        self.result = Some(outcome);
        Some(outcome)
    }

    fn samples(&self, block: &[(f32, f32)]) -> Vec<LedSample> {
        block
            .iter()
            .zip(&self.times)
            .zip(&self.scene)
            .map(|((&(led, peak), &t_us), &scene)| LedSample {
                t_us,
                led: led as f64,
                scene,
                peak: peak as f64,
            })
            .collect()
    }
}
