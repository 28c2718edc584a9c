//! The LED without a given region: of a grid of blocks, the one with a small, steady, saturating step
//! (dark and steady, then bright and steady, its brightest pixel near saturation, nothing changing
//! around it). A person walking in, a cloud, the ball: large or moving, so none of them qualifies;
//! when nothing qualifies, or two LED-like steps come at different times, the answer is "not found".

use super::{find_step, median, relative, LedSample, Step};

/// Without a region the LED is searched for in blocks of this many pixels.
pub const LED_SEARCH_BLOCK_PX: usize = 16;
/// A power LED filmed at a daylight exposure saturates the camera: once on, the brightest pixel of its
/// block reaches at least this luma ...
const LED_PEAK_MIN_LUMA: f64 = 200.0;
/// ... and rises by at least this much when it comes on.
const LED_PEAK_RISE_MIN: f64 = 60.0;
/// ... or, when a bright background held bright pixels already, clip.
const LED_CLIPPED_LUMA: f64 = 250.0;
/// A power LED is steady: at most this fraction of the frames (the two at the step aside) stray more
/// than a quarter step from their level.
const MAX_UNSTEADY: f64 = 0.05;
/// The LED is small and little moves around it: of the 24 blocks within two of its block, at most
/// this many change at other times.
const MAX_NEIGHBOUR_CHANGES: usize = 2;
/// Around the LED's step nothing else moves: over this many frames either side of it ...
const STEP_WINDOW: usize = 4;
/// ... by more than this fraction of the LED's step ...
const NEIGHBOUR_STEP_FRACTION: f64 = 0.15;
/// ... or this many times its noise, whichever is more.
const NEIGHBOUR_NOISES: f64 = 6.0;
/// A block changes when its brightness (against the frame's) spreads over more than this fraction
/// of its level ...
const CHANGE_FRACTION: f64 = 0.10;
/// ... plus this many relative units (100 = the frame's mean brightness).
const CHANGE_FLOOR: f64 = 1.0;

/// The block holding the LED, or why none is taken.
pub(crate) fn search(series: &[Vec<LedSample>], grid_w: usize) -> Result<usize, &'static str> {
    let steps: Vec<(usize, Step)> = series
        .iter()
        .enumerate()
        .filter_map(|(k, s)| find_step(s).map(|st| (k, st)))
        .collect();
    if steps.is_empty() {
        return Err("no region brightens and stays bright");
    }
    let leds: Vec<(usize, Step)> = steps
        .into_iter()
        .filter(|(k, st)| led_like(st) && isolated(series, grid_w, *k, st))
        .collect();
    let Some(&(best, best_step)) = leds
        .iter()
        .max_by(|a, b| a.1.contrast.total_cmp(&b.1.contrast))
    else {
        return Err("no small, steady, near-saturated step: what brightened is large, moving, or dim (give the LED's region)");
    };
    let apart = |a: usize, b: usize| {
        let (ax, ay, bx, by) = (a % grid_w, a / grid_w, b % grid_w, b / grid_w);
        ax.abs_diff(bx).max(ay.abs_diff(by)) > 1
    };
    if leds
        .iter()
        .any(|(k, st)| apart(*k, best) && st.first.abs_diff(best_step.first) > 1)
    {
        return Err("LED-like steps in two places at different times (give the LED's region)");
    }
    Ok(best)
}

/// Steady on both sides, and its brightest pixel near saturation once on: risen to it, or clipped
/// (a bright background may already hold bright pixels).
fn led_like(st: &Step) -> bool {
    st.unsteady <= MAX_UNSTEADY
        && st.peak_on >= LED_PEAK_MIN_LUMA
        && (st.peak_on - st.peak_off >= LED_PEAK_RISE_MIN || st.peak_on >= LED_CLIPPED_LUMA)
}

/// Nothing else changes when block `k` steps, and little changes around it at all. Of the 24
/// blocks within two of it, none of the outer ring moves around the step by more than a fraction of
/// the step, and none next door moves then other than by stepping with it (the LED's glow, or the
/// LED straddling two blocks); at most [`MAX_NEIGHBOUR_CHANGES`] change at other times. Something
/// large (a person walking in) moves the blocks beside and beyond its edge when it steps.
fn isolated(series: &[Vec<LedSample>], grid_w: usize, k: usize, st: &Step) -> bool {
    let grid_h = series.len() / grid_w.max(1);
    let (cx, cy) = ((k % grid_w) as i64, (k / grid_w) as i64);
    let mut changed = 0;
    for (dx, dy) in (-2i64..=2).flat_map(|dy| (-2i64..=2).map(move |dx| (dx, dy))) {
        let (x, y) = (cx + dx, cy + dy);
        let inside = x >= 0 && y >= 0 && (x as usize) < grid_w && (y as usize) < grid_h;
        if (dx, dy) == (0, 0) || !inside {
            continue;
        }
        let rel = relative(&series[y as usize * grid_w + x as usize]);
        let next_door = dx.abs().max(dy.abs()) == 1;
        if moves_at(&rel, st, next_door) {
            return false;
        }
        changed += usize::from(changes(&rel, st.split));
    }
    changed <= MAX_NEIGHBOUR_CHANGES
}

/// Whether a neighbour's brightness `rel` moves, within [`STEP_WINDOW`] frames of `st`'s split, by
/// more than [`NEIGHBOUR_STEP_FRACTION`] of its step (or, for a faint step, a few times its noise).
/// A block next door may step with it: then only its moves before and after the step count.
fn moves_at(rel: &[f64], st: &Step, next_door: bool) -> bool {
    let limit = (NEIGHBOUR_STEP_FRACTION * st.step).max(NEIGHBOUR_NOISES * st.noise);
    let from = st.split.saturating_sub(STEP_WINDOW).min(rel.len());
    let to = (st.split + STEP_WINDOW).min(rel.len());
    let range = |r: &[f64]| {
        let lo = r.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (hi - lo).max(0.0)
    };
    if next_door {
        let before = &rel[from..st.split.saturating_sub(1).clamp(from, to)];
        let after = &rel[(st.split + 1).clamp(from, to)..to];
        range(before).max(range(after)) > limit
    } else {
        range(&rel[from..to]) > limit
    }
}

/// Whether a block's brightness (against the frame's) moves materially before or after `split`
/// (a step there, the LED's glow, aside): the spread between the 5th and 95th percentiles of each
/// side.
fn changes(rel: &[f64], split: usize) -> bool {
    let spread = |side: &[f64]| {
        let mut v = side.to_vec();
        if v.len() < 2 {
            return false;
        }
        let level = median(&mut v);
        let (lo, hi) = (v[v.len() / 20], v[v.len() - 1 - v.len() / 20]);
        hi - lo > CHANGE_FRACTION * level + CHANGE_FLOOR
    };
    let split = split.min(rel.len());
    spread(&rel[..split.saturating_sub(1)]) || spread(&rel[(split + 1).min(rel.len())..])
}
