//! Samples on the Pixhawk's boot clock (ATTITUDE, LOCAL_POSITION_NED), kept in time order per boot
//! of the autopilot, and the two around a given Pixhawk time.

use std::collections::VecDeque;

/// A sample stamped by the autopilot (or by its log).
pub trait Timed: Copy {
    /// Its time, µs since the autopilot's boot.
    fn pixhawk_us(&self) -> i64;
    /// Which boot of the autopilot it belongs to.
    fn boot(&self) -> u32;
}

/// Why there is no sample at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NoSample {
    /// Before the first sample or after the last.
    #[error("no sample around that time")]
    OutOfRange,
    /// The samples around it are too far apart.
    #[error("the samples around that time are {gap_ms} ms apart")]
    Gap {
        /// Their distance, ms.
        gap_ms: u32,
    },
}

/// Where a time falls among the samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Around<S> {
    /// On a sample.
    At(S),
    /// Between `a` and `b`, at fraction `f` of the way from `a`.
    Between {
        /// The sample before.
        a: S,
        /// The sample after.
        b: S,
        /// In [0, 1).
        f: f64,
    },
    /// After the newest sample by `dt_us`.
    After {
        /// The newest sample.
        last: S,
        /// How long after it, µs (> 0).
        dt_us: i64,
    },
}

/// The recent samples of one boot, in Pixhawk time order.
#[derive(Debug, Clone)]
pub struct Timeline<S> {
    samples: VecDeque<S>,
    capacity: usize,
    max_gap_ms: u32,
    out_of_order: u64,
}

impl<S: Timed> Timeline<S> {
    /// Keeps up to `capacity` samples; refuses to interpolate across gaps over `max_gap_ms`.
    pub fn new(capacity: usize, max_gap_ms: u32) -> Self {
        Timeline {
            samples: VecDeque::with_capacity(capacity),
            capacity: capacity.max(2),
            max_gap_ms,
            out_of_order: 0,
        }
    }

    /// Samples refused as out of order (time going back within a boot).
    pub fn out_of_order(&self) -> u64 {
        self.out_of_order
    }

    /// Adds a sample; one of a new boot clears the older boot's samples.
    pub fn push(&mut self, s: S) {
        if let Some(last) = self.samples.back() {
            if s.boot() != last.boot() {
                self.samples.clear();
            } else if s.pixhawk_us() <= last.pixhawk_us() {
                self.out_of_order += 1;
                return;
            }
        }
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        self.samples.push_back(s);
    }

    /// Where `pixhawk_us` (µs since the autopilot's boot) falls: on a sample, between two no
    /// further apart than the allowed gap, or after the newest by at most `ahead_ms`.
    ///
    /// # Errors
    /// [`NoSample`] when the samples do not cover the time.
    pub fn around(&self, pixhawk_us: i64, ahead_ms: u32) -> Result<Around<S>, NoSample> {
        let i = self
            .samples
            .partition_point(|s| s.pixhawk_us() <= pixhawk_us);
        if i == 0 {
            return Err(NoSample::OutOfRange);
        }
        let a = self.samples[i - 1];
        if a.pixhawk_us() == pixhawk_us {
            return Ok(Around::At(a));
        }
        let Some(&b) = self.samples.get(i) else {
            let dt_us = pixhawk_us - a.pixhawk_us();
            return if dt_us <= i64::from(ahead_ms) * 1000 {
                Ok(Around::After { last: a, dt_us })
            } else {
                Err(NoSample::OutOfRange)
            };
        };
        let gap_us = b.pixhawk_us() - a.pixhawk_us();
        if gap_us > i64::from(self.max_gap_ms) * 1000 {
            let gap_ms = u32::try_from(gap_us / 1000).unwrap_or(u32::MAX);
            return Err(NoSample::Gap { gap_ms });
        }
        let f = (pixhawk_us - a.pixhawk_us()) as f64 / (b.pixhawk_us() - a.pixhawk_us()) as f64;
        Ok(Around::Between { a, b, f })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct S(u32, u32);

    impl Timed for S {
        fn pixhawk_us(&self) -> i64 {
            i64::from(self.0) * 1000
        }
        fn boot(&self) -> u32 {
            self.1
        }
    }

    #[test]
    fn a_time_is_placed_on_between_or_just_after_the_samples() {
        let mut t = Timeline::new(8, 100);
        t.push(S(1000, 0));
        t.push(S(1020, 0));
        assert_eq!(t.around(1_000_000, 0), Ok(Around::At(S(1000, 0))));
        let Ok(Around::Between { a, b, f }) = t.around(1_005_000, 0) else {
            panic!("{:?}", t.around(1_005_000, 0));
        };
        assert_eq!((a, b), (S(1000, 0), S(1020, 0)));
        assert!((f - 0.25).abs() < 1e-12);
        let after = t.around(1_030_000, 10);
        assert_eq!(
            after,
            Ok(Around::After {
                last: S(1020, 0),
                dt_us: 10_000
            })
        );
        assert_eq!(t.around(1_031_000, 10), Err(NoSample::OutOfRange));
        assert_eq!(t.around(999_000, 10), Err(NoSample::OutOfRange));
    }

    #[test]
    fn gaps_out_of_order_samples_and_reboots() {
        let mut t = Timeline::new(8, 100);
        t.push(S(1000, 0));
        t.push(S(1500, 0));
        t.push(S(1400, 0));
        assert_eq!(t.out_of_order(), 1);
        assert_eq!(t.around(1_200_000, 0), Err(NoSample::Gap { gap_ms: 500 }));
        t.push(S(10, 1));
        assert_eq!(t.around(1_500_000, 0), Err(NoSample::OutOfRange));
        assert_eq!(t.around(10_000, 0), Ok(Around::At(S(10, 1))));
    }
}
