//! A C-SVC solver for the RBF kernel over RGB colours: sequential minimal optimisation with
//! second-order working-set selection (Fan, Chen and Lin, JMLR 2005, the method libsvm and so
//! scikit-learn's `SVC` use), so a model trained here matches one trained there.
//!
//! The dual problem solved is
//!
//! ```text
//! minimise 1/2 a'Qa - sum(a)   subject to   sum(y_i a_i) = 0,   0 <= a_i <= C_i
//! ```
//!
//! with `Q_ij = y_i y_j exp(-gamma |x_i - x_j|^2)`. Every sample has its own bound `C_i`, which is how
//! a deduplicated colour seen `k` times is trained exactly as `k` copies of it would be (the copies'
//! multipliers only ever matter through their sum), and how classes are balanced.
//!
//! Kernel rows are computed on demand and kept in a cache of bounded size, so memory stays within a
//! budget on the board whatever the number of samples.

/// One training sample: a colour in `[0, 1]^3`, its label and its box bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// R, G, B in `[0, 1]`.
    pub x: [f32; 3],
    /// `true` for ball (label +1), `false` for background (-1).
    pub ball: bool,
    /// The upper bound of this sample's multiplier (C times its weight).
    pub c: f64,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// RBF width.
    pub gamma: f64,
    /// Stopping tolerance on the maximal KKT violation (libsvm's `-e`, default 1e-3).
    pub eps: f64,
    /// Give up after this many iterations (the solution is then reported as not converged).
    pub max_iter: usize,
    /// Bytes of kernel rows to keep.
    pub cache_bytes: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            gamma: 4.0,
            eps: 1e-3,
            max_iter: 10_000_000,
            cache_bytes: 64 << 20,
        }
    }
}

/// The solved dual.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The multiplier of every sample (zero for non-support vectors).
    pub alpha: Vec<f64>,
    /// The threshold: `f(x) = sum_i y_i a_i K(x_i, x) - rho`.
    pub rho: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// False when `max_iter` was reached first.
    pub converged: bool,
}

/// Kernel rows on demand, least-recently-used rows evicted beyond the budget.
struct KernelCache<'a> {
    samples: &'a [Sample],
    gamma: f32,
    rows: Vec<Option<Box<[f32]>>>,
    last_use: Vec<u64>,
    cached: Vec<usize>,
    capacity: usize,
    clock: u64,
}

impl<'a> KernelCache<'a> {
    fn new(samples: &'a [Sample], gamma: f64, cache_bytes: usize) -> Self {
        let n = samples.len();
        let capacity = (cache_bytes / (4 * n.max(1))).max(2);
        KernelCache {
            samples,
            gamma: gamma as f32,
            rows: vec![None; n],
            last_use: vec![0; n],
            cached: Vec::new(),
            capacity,
            clock: 0,
        }
    }

    /// Makes row `i` resident, evicting the least recently used row if the cache is full.
    fn load(&mut self, i: usize) {
        self.clock += 1;
        self.last_use[i] = self.clock;
        if self.rows[i].is_some() {
            return;
        }
        if self.cached.len() >= self.capacity {
            let (slot, _) = self
                .cached
                .iter()
                .enumerate()
                .min_by_key(|(_, &r)| self.last_use[r])
                .unwrap_or((0, &0));
            let old = self.cached.swap_remove(slot);
            self.rows[old] = None;
        }
        let xi = self.samples[i].x;
        let g = self.gamma;
        let row: Box<[f32]> = self
            .samples
            .iter()
            .map(|s| {
                let d = [s.x[0] - xi[0], s.x[1] - xi[1], s.x[2] - xi[2]];
                (-g * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])).exp()
            })
            .collect();
        self.rows[i] = Some(row);
        self.cached.push(i);
    }

    fn row(&self, i: usize) -> &[f32] {
        self.rows[i].as_deref().unwrap_or(&[])
    }
}

/// The smallest curvature used for a pair (libsvm's TAU): identical colours give a zero denominator.
const TAU: f64 = 1e-12;

/// Solves the C-SVC dual for these samples.
///
/// Both classes must be present and every `c` positive; the caller checks that and says so in its
/// own words.
pub fn solve(samples: &[Sample], opts: &SolverOptions) -> Solution {
    let n = samples.len();
    let y: Vec<f64> = samples
        .iter()
        .map(|s| if s.ball { 1.0 } else { -1.0 })
        .collect();
    let c: Vec<f64> = samples.iter().map(|s| s.c).collect();
    let mut alpha = vec![0.0f64; n];
    // Gradient of the objective, Q a - e; a = 0 at the start.
    let mut grad = vec![-1.0f64; n];
    let mut cache = KernelCache::new(samples, opts.gamma, opts.cache_bytes);
    let up = |t: usize, a: &[f64]| if y[t] > 0.0 { a[t] < c[t] } else { a[t] > 0.0 };
    let low = |t: usize, a: &[f64]| if y[t] > 0.0 { a[t] > 0.0 } else { a[t] < c[t] };

    let mut iterations = 0;
    let mut converged = false;
    while iterations < opts.max_iter {
        // i: the most violating sample of the "up" set, by -y G.
        let mut g_max = f64::NEG_INFINITY;
        let mut i = usize::MAX;
        for t in 0..n {
            if up(t, &alpha) && -y[t] * grad[t] >= g_max {
                g_max = -y[t] * grad[t];
                i = t;
            }
        }
        if i == usize::MAX {
            converged = true;
            break;
        }
        cache.load(i);
        // j: of the "low" set, the one giving the largest second-order decrease with i.
        let mut g_max2 = f64::NEG_INFINITY;
        let mut j = usize::MAX;
        let mut best = f64::INFINITY;
        {
            let ki = cache.row(i);
            for t in 0..n {
                if !low(t, &alpha) {
                    continue;
                }
                let v = y[t] * grad[t];
                g_max2 = g_max2.max(v);
                let b = g_max + v;
                if b > 0.0 {
                    // K_ii = K_tt = 1 for the RBF kernel.
                    let a = (2.0 - 2.0 * ki[t] as f64).max(TAU);
                    let obj = -(b * b) / a;
                    if obj <= best {
                        best = obj;
                        j = t;
                    }
                }
            }
        }
        if g_max + g_max2 < opts.eps || j == usize::MAX {
            converged = true;
            break;
        }
        iterations += 1;
        cache.load(j);
        cache.load(i); // keep i resident: loading j may have evicted it
        let kij = cache.row(i)[j] as f64;
        let (old_i, old_j) = (alpha[i], alpha[j]);
        let quad = (2.0 - 2.0 * kij).max(TAU);
        let (ai, aj) = step_pair(
            y[i] != y[j],
            (old_i, old_j),
            (grad[i], grad[j]),
            (c[i], c[j]),
            quad,
        );
        alpha[i] = ai;
        alpha[j] = aj;
        let (di, dj) = ((ai - old_i) * y[i], (aj - old_j) * y[j]);
        let (ki, kj) = (cache.row(i), cache.row(j));
        for t in 0..n {
            // Q_it = y_i y_t K_it.
            grad[t] += y[t] * (ki[t] as f64 * di + kj[t] as f64 * dj);
        }
    }

    Solution {
        rho: threshold(&y, &c, &alpha, &grad),
        alpha,
        iterations,
        converged,
    }
}

/// The analytic step of the pair (i, j) of SMO: the new multipliers, clipped to their box `0..=c`
/// along the line that keeps `y_i a_i + y_j a_j` fixed (`opposite`: `y_i != y_j`).
fn step_pair(
    opposite: bool,
    (old_i, old_j): (f64, f64),
    (gi, gj): (f64, f64),
    (ci, cj): (f64, f64),
    quad: f64,
) -> (f64, f64) {
    let (mut ai, mut aj) = (old_i, old_j);
    if opposite {
        let delta = (-gi - gj) / quad;
        let diff = ai - aj;
        ai += delta;
        aj += delta;
        if diff > 0.0 {
            if aj < 0.0 {
                aj = 0.0;
                ai = diff;
            }
        } else if ai < 0.0 {
            ai = 0.0;
            aj = -diff;
        }
        if diff > ci - cj {
            if ai > ci {
                ai = ci;
                aj = ci - diff;
            }
        } else if aj > cj {
            aj = cj;
            ai = cj + diff;
        }
    } else {
        let delta = (gi - gj) / quad;
        let sum = ai + aj;
        ai -= delta;
        aj += delta;
        if sum > ci {
            if ai > ci {
                ai = ci;
                aj = sum - ci;
            }
        } else if aj < 0.0 {
            aj = 0.0;
            ai = sum;
        }
        if sum > cj {
            if aj > cj {
                aj = cj;
                ai = sum - cj;
            }
        } else if ai < 0.0 {
            ai = 0.0;
            aj = sum;
        }
    }
    (ai, aj)
}

/// The threshold from the KKT conditions: the mean of `y G` over free multipliers, or the middle of
/// the feasible interval when none is free.
fn threshold(y: &[f64], c: &[f64], alpha: &[f64], grad: &[f64]) -> f64 {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut sum, mut free) = (0.0, 0usize);
    for t in 0..y.len() {
        let yg = y[t] * grad[t];
        let at_upper = alpha[t] >= c[t];
        let at_lower = alpha[t] <= 0.0;
        if at_upper {
            if y[t] < 0.0 {
                hi = hi.min(yg);
            } else {
                lo = lo.max(yg);
            }
        } else if at_lower {
            if y[t] > 0.0 {
                hi = hi.min(yg);
            } else {
                lo = lo.max(yg);
            }
        } else {
            sum += yg;
            free += 1;
        }
    }
    if free > 0 {
        sum / free as f64
    } else {
        (lo + hi) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: [f32; 3], ball: bool) -> Sample {
        Sample { x, ball, c: 10.0 }
    }

    fn decision(samples: &[Sample], sol: &Solution, gamma: f64, x: [f32; 3]) -> f64 {
        samples
            .iter()
            .zip(&sol.alpha)
            .map(|(s, a)| {
                let d2: f32 = (0..3).map(|k| (s.x[k] - x[k]).powi(2)).sum();
                let y = if s.ball { 1.0 } else { -1.0 };
                y * a * (-gamma * d2 as f64).exp()
            })
            .sum::<f64>()
            - sol.rho
    }

    #[test]
    fn separates_two_clusters_and_satisfies_the_equality_constraint() {
        let mut v = Vec::new();
        for k in 0..20 {
            let e = k as f32 * 0.005;
            v.push(s([0.9 - e, 0.2 + e, 0.6], true));
            v.push(s([0.3 + e, 0.5, 0.8 - e], false));
        }
        let opts = SolverOptions::default();
        let sol = solve(&v, &opts);
        assert!(sol.converged);
        let sum: f64 = v
            .iter()
            .zip(&sol.alpha)
            .map(|(s, a)| if s.ball { *a } else { -a })
            .sum();
        assert!(sum.abs() < 1e-9, "sum y a = {sum}");
        assert!(sol
            .alpha
            .iter()
            .zip(&v)
            .all(|(a, s)| *a >= 0.0 && *a <= s.c));
        for p in &v {
            let f = decision(&v, &sol, opts.gamma, p.x);
            assert_eq!(f > 0.0, p.ball, "{p:?} f = {f}");
        }
        assert!(decision(&v, &sol, opts.gamma, [0.95, 0.15, 0.6]) > 0.0);
        assert!(decision(&v, &sol, opts.gamma, [0.25, 0.5, 0.85]) < 0.0);
    }

    #[test]
    fn a_tiny_cache_gives_the_same_solution() {
        let mut v = Vec::new();
        for k in 0..30 {
            let t = k as f32 / 30.0;
            v.push(s([t, 1.0 - t, 0.5], t > 0.5));
        }
        let big = solve(&v, &SolverOptions::default());
        let small = solve(
            &v,
            &SolverOptions {
                cache_bytes: 1,
                ..SolverOptions::default()
            },
        );
        assert_eq!(big.iterations, small.iterations);
        for (a, b) in big.alpha.iter().zip(&small.alpha) {
            assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn a_weighted_sample_equals_its_copies() {
        // Three copies of a colour with bound C train the same machine as one sample with bound 3C.
        let base = [
            s([0.9, 0.2, 0.6], true),
            s([0.85, 0.3, 0.55], true),
            s([0.5, 0.45, 0.5], false),
            s([0.3, 0.5, 0.8], false),
        ];
        let mut copies = base.to_vec();
        copies.push(base[2]);
        copies.push(base[2]);
        let mut weighted = base.to_vec();
        weighted[2].c *= 3.0;
        let opts = SolverOptions {
            eps: 1e-9,
            ..SolverOptions::default()
        };
        let (a, b) = (solve(&copies, &opts), solve(&weighted, &opts));
        for x in [[0.7, 0.35, 0.55], [0.6, 0.4, 0.6], [0.95, 0.1, 0.7]] {
            let (fa, fb) = (
                decision(&copies, &a, opts.gamma, x),
                decision(&weighted, &b, opts.gamma, x),
            );
            assert!((fa - fb).abs() < 1e-6, "{fa} vs {fb}");
        }
    }
}
