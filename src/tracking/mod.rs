//! Frame-to-frame tracking: ACQUIRE (whole frame, coarse), TRACK (a window around the predicted
//! position, subsampled to the ball's size), LOST (a widening window), and the lag-free filter.

pub mod ball;
mod scaled;

use crate::geometry::cue::CueView;
use crate::geometry::Intrinsics;
use crate::vision::detect::{Circle, Detector, Probe, Search, Stage};
use crate::vision::filter::{BallFilter, BallState, FilterConfig};
use crate::vision::image::{Image, Rect};
use crate::vision::white::Correction;
use serde::{Deserialize, Serialize};

/// What the tracker was doing on a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackState {
    /// Searching the whole frame.
    Acquire,
    /// Searching a window around the prediction.
    Track,
    /// The ball was missed recently: searching a wider window around the prediction.
    Lost,
}

impl TrackState {
    /// The lower-case name used in CSV and JSON.
    pub fn name(self) -> &'static str {
        match self {
            TrackState::Acquire => "acquire",
            TrackState::Track => "track",
            TrackState::Lost => "lost",
        }
    }
}

/// Tracker settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// The smoother.
    pub filter: FilterConfig,
    /// Frames in LOST (each with a wider window) before falling back to ACQUIRE.
    pub lost_frames: u32,
    /// The TRACK window reaches this many frames of the current speed beyond the prediction.
    pub speed_margin_frames: f32,
    /// For this many frame periods after the ball was last seen in a track (reported in two
    /// frames of three or more), ACQUIRE reports only a candidate of half to twice its radius: the
    /// range to the other drone does not halve or double in two seconds, so a smaller or larger
    /// pink thing met then (an ear beside a face, a jacket) is not it. Time, not frames processed:
    /// a dropped frame counts. A one-frame report sets no size. 0: any size at once.
    pub size_memory_frames: u32,
    /// The camera's frame period, µs: with timestamped frames ([`Tracker::process_at`]) the filter
    /// advances by the time that really passed in these units, so a dropped frame does not skew
    /// the velocity.
    pub frame_period_us: f64,
    /// The ball's known size and range band: only the radii it can have are searched (set from the
    /// config's `[ball]` or `--ball-diameter`, not from `[tracker]`).
    #[serde(skip)]
    pub ball: Option<ball::BallSize>,
    /// The camera's focal length in pixels at the frames' width, for `ball` (default: the C920's,
    /// 1528 px at 1920 wide, scaled to the frame).
    #[serde(skip)]
    pub focal_px: Option<f64>,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            filter: FilterConfig::default(),
            lost_frames: 2,
            speed_margin_frames: 2.0,
            size_memory_frames: 60,
            frame_period_us: 33_333.0,
            ball: None,
            focal_px: None,
        }
    }
}

/// The result for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackResult {
    /// The state the frame was processed in.
    pub state: TrackState,
    /// The detection in this frame, unfiltered.
    pub raw: Option<Circle>,
    /// The filtered estimate for this frame (present when `raw` is).
    pub filtered: Option<BallState>,
    /// The region that was searched.
    pub searched: Rect,
    /// The light correction the frame was classified with ([`crate::vision::white`]).
    pub correction: Correction,
    /// The verifier's `p_ball` of the most likely candidate searched, reported or not.
    pub p_ball: Option<f32>,
    /// That candidate (for scoring the verifier's decisions against truth).
    pub best: Option<Circle>,
    /// Whether its radius agrees with the fresh laser distance given by [`Tracker::observe_range`]
    /// (when the ball's size is known); a disagreement halves its `p_ball`.
    pub range_consistent: Option<bool>,
}

/// A candidate below the single-frame operating point, kept to be confirmed by the next frames.
#[derive(Debug, Clone, Copy)]
struct Pending {
    circle: Circle,
    /// Frames ago, counted when the next frame is processed.
    age: u32,
}

/// What the search of one frame found: the state it was searched in, the most likely candidate,
/// what is reported, and whether the candidate agreed with the laser.
struct Sight {
    state: TrackState,
    found: Option<Circle>,
    raw: Option<Circle>,
    range_consistent: Option<bool>,
}

/// Frames a weak candidate waits for a consistent one (2 of 3 frames).
const CONFIRM_WITHIN: u32 = 2;
/// The smoothing of a track's running `p_ball` (a miss counts as 0).
const TRACK_P_ALPHA: f32 = 0.4;
/// With a fresh cue in ACQUIRE, one frame in this many goes on with the whole-frame sweep; the
/// others search about the cue.
const CUE_TURNS_PER_SWEEP_FRAME: u32 = 3;
/// How far about the cue's centre those frames search, standard deviations: the likeliest part of
/// the gate's ellipse (the ball lies within 2 of them 86 % of the time); the sweep frames cover
/// the rest.
const CUE_SEARCH_SIGMAS: f64 = 2.0;

/// A fresh formation cue as the tracker weighs it: a candidate more than `sigmas` standard
/// deviations from the cue's centre needs `outside_p_ball` to be reported. The cue weighs, it does
/// not blind: a candidate the verifier is that sure of is the ball wherever the cue says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueGate {
    /// The cue in this frame.
    pub view: CueView,
    /// The ellipse's size, standard deviations.
    pub sigmas: f64,
    /// The `p_ball` a candidate outside it needs.
    pub outside_p_ball: f64,
}

impl CueGate {
    /// Whether `(x, y)` lies inside the cue's ellipse.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        self.view.sigmas_off(x as f64, y as f64) <= self.sigmas
    }

    /// Whether `c` may be reported under this cue.
    pub fn admits(&self, c: &Circle) -> bool {
        self.contains(c.x, c.y) || c.p_ball as f64 >= self.outside_p_ball
    }
}

/// The tracker: a detector, a filter and the state machine.
pub struct Tracker {
    det: Detector,
    cfg: TrackerConfig,
    filter: BallFilter,
    state: TrackState,
    misses: u32,
    /// Weak candidates of the last frames in ACQUIRE, newest last.
    pending: Vec<Pending>,
    /// The running `p_ball` of the current track.
    track_p: f32,
    /// A fresh laser distance to the ball, metres, for the next frame.
    range_m: Option<f64>,
    /// A fresh formation cue for the next frame.
    cue: Option<CueGate>,
    /// The window about the cue the next ACQUIRE frame searches instead of its part of the sweep
    /// ([`Tracker::plan_cue_search`]); planned after a frame, so the decode asked before the next
    /// one and its search agree.
    cue_search: Option<Search>,
    /// ACQUIRE frames planned while a cue was fresh, for sharing them with the sweep.
    cue_turns: u32,
    /// The searches of a frame (kept, so nothing is allocated per frame).
    searches: Vec<Search>,
    /// The last timestamped frame's time, µs.
    last_t_us: Option<i64>,
    /// The band the next banded ACQUIRE frame searches ([`Detector::acquire_band_into`]).
    band: usize,
    /// Whether the last frame searched its band again, to confirm a weak candidate it had seen.
    band_held: bool,
    /// The radius the ball was last reported at in a track and the frame periods since
    /// ([`TrackerConfig::size_memory_frames`]).
    last_seen: Option<(f32, f32)>,
    /// The full size of the last frame stepped, px (`None` before the first): what the next
    /// frame's [`Tracker::request`] is planned for. A new sequence keeps it.
    frame_size: Option<(usize, usize)>,
}

impl Tracker {
    /// A tracker starting in ACQUIRE.
    pub fn new(det: Detector, cfg: TrackerConfig) -> Self {
        let filter = BallFilter::new(cfg.filter.clone());
        Tracker {
            det,
            cfg,
            filter,
            state: TrackState::Acquire,
            misses: 0,
            pending: Vec::new(),
            track_p: 0.0,
            range_m: None,
            cue: None,
            cue_search: None,
            cue_turns: 0,
            searches: Vec::new(),
            last_t_us: None,
            band: 0,
            band_held: false,
            last_seen: None,
            frame_size: None,
        }
    }

    /// The detector.
    pub fn detector(&mut self) -> &mut Detector {
        &mut self.det
    }

    /// The state the next frame will be processed in.
    pub fn state(&self) -> TrackState {
        self.state
    }

    /// Forgets the ball (for a new, unrelated sequence).
    pub fn reset(&mut self) {
        self.filter.reset();
        self.state = TrackState::Acquire;
        self.misses = 0;
        self.pending.clear();
        self.track_p = 0.0;
        self.last_t_us = None;
        self.band = 0;
        self.band_held = false;
        self.last_seen = None;
        self.cue_search = None;
        self.cue_turns = 0;
    }

    /// Forgets the ball as a loss does, back to ACQUIRE, but keeps how far the sweep of the frame
    /// has gone and the weak candidates waiting for confirmation (for measuring ACQUIRE frames).
    pub fn restart_acquire(&mut self) {
        let was = self.state;
        self.filter.reset();
        self.state = TrackState::Acquire;
        self.misses = 0;
        self.track_p = 0.0;
        // A frame that ended in ACQUIRE planned its successor already.
        if let Some((width, height)) = self.frame_size.filter(|_| was != TrackState::Acquire) {
            self.plan_cue_search(width, height);
        }
    }

    /// Frames ACQUIRE takes to sweep a `width` x `height` frame (1: searched whole every frame),
    /// decoded at a DCT scale ([`Detector::acquire_sweep_into`]) or not
    /// ([`Detector::acquire_band_into`]).
    pub fn acquire_sweep_len(&mut self, width: usize, height: usize, scaled: bool) -> usize {
        let mut searches = std::mem::take(&mut self.searches);
        let n = if scaled {
            self.det.acquire_sweep_into(width, height, 0, &mut searches)
        } else {
            self.det.acquire_band_into(width, height, 0, &mut searches)
        };
        self.searches = searches;
        n
    }

    /// Whether the most likely candidate of a search, found in `state`, is reported as the ball.
    /// One frame alone reports it when its `p_ball` reaches the verifier's operating point at its
    /// size ([`Verifier::bar`]). Below that, down to its weak threshold, it is reported when it
    /// continues the track (TRACK, or LOST at the track's size) or, in ACQUIRE, when a candidate of
    /// a consistent position and size was seen in one of the two frames before (2 of 3 frames); a
    /// tiny one outside a track is not confirmed so.
    ///
    /// [`Verifier::bar`]: crate::vision::verifier::Verifier::bar
    fn judge(&mut self, state: TrackState, found: Option<Circle>) -> Option<Circle> {
        let v = self.det.verifier();
        let (bar, weak) = (v.bar(), v.weak_threshold as f32);
        self.pending.iter_mut().for_each(|p| p.age += 1);
        self.pending.retain(|p| p.age <= CONFIRM_WITHIN);
        let c = found.filter(|c| c.p_ball >= weak)?;
        if self.cue.is_some_and(|g| !g.admits(&c)) {
            return None;
        }
        if state == TrackState::Acquire && !self.of_remembered_size(&c) {
            return None;
        }
        if c.p_ball as f64 >= bar.for_radius(c.r) {
            return Some(c);
        }
        let track = self.filter.state().map(|s| s.predicted());
        let same_size = |r: f32, c: &Circle| c.r >= 0.7 * r && c.r <= 1.4 * r;
        let continues = match (state, track) {
            (TrackState::Track, Some(_)) => true,
            (TrackState::Lost, Some(t)) => same_size(t.r, &c),
            _ => false,
        };
        let confirmed = self.pending.iter().any(|p| {
            let reach = 2.0 * p.circle.r.max(c.r) + 4.0;
            same_size(p.circle.r, &c) && (p.circle.x - c.x).hypot(p.circle.y - c.y) <= reach
        });
        // Below the whole-frame search's floor a track goes on only on evidence strong enough to
        // report it alone (above): a magenta band that shrinks as it turns away would otherwise be
        // followed down to a pixel, while a far ball that scores high is kept.
        if c.r < self.det.config().min_radius_px {
            return None;
        }
        // A tiny candidate is never confirmed over time, nor does it confirm another: it is not
        // kept (and so the sweep does not hold its band a frame for it).
        if bar.is_tiny(c.r) {
            return continues.then_some(c);
        }
        if continues || confirmed {
            return Some(c);
        }
        self.pending.push(Pending { circle: c, age: 0 });
        None
    }

    /// Whether `c` is of half to twice the radius the ball was last seen at in a track, when that
    /// was at most [`TrackerConfig::size_memory_frames`] frame periods ago (any size otherwise).
    fn of_remembered_size(&self, c: &Circle) -> bool {
        match self.last_seen {
            Some((r, n)) if n <= self.cfg.size_memory_frames as f32 => {
                c.r >= 0.5 * r && c.r <= 2.0 * r
            }
            _ => true,
        }
    }

    /// The size memory a frame `dt` frame periods after the last starts with.
    fn age_size_memory(&mut self, dt: f32) {
        if let Some((_, n)) = self.last_seen.as_mut() {
            *n += dt;
        }
    }

    /// Remembers the radius of a ball reported while a track was already held (TRACK or LOST
    /// before this frame): one report alone, an ear taken once, sets no size.
    fn remember_size(&mut self, reported: Option<&Circle>) {
        if let Some(c) = reported.filter(|_| self.state != TrackState::Acquire) {
            self.last_seen = Some((c.r, 0.0));
        }
    }

    /// The window the next frame searches: around the prediction in TRACK and LOST, around the
    /// cue in an ACQUIRE frame planned so; `None` when it searches the whole frame (or its part of
    /// the sweep).
    fn window(&self, width: usize, height: usize) -> Option<Search> {
        if self.state == TrackState::Acquire {
            let fits = |s: &Search| s.rect.x + s.rect.w <= width && s.rect.y + s.rect.h <= height;
            return self.cue_search.filter(fits);
        }
        let s = self
            .filter
            .state()
            .filter(|_| self.state != TrackState::Acquire)?;
        let p = s.predicted();
        let widen = match self.state {
            TrackState::Lost => (1 << self.misses.min(4)) as f32,
            _ => 1.0,
        };
        let margin = (self.cfg.speed_margin_frames * s.speed() + 0.5 * p.r) * widen;
        self.det.track_search(width, height, p.x, p.y, p.r, margin)
    }

    /// The searches of the next frame in the current state, into `out`.
    fn search_into(&self, width: usize, height: usize, out: &mut Vec<Search>) {
        out.clear();
        match self.window(width, height) {
            Some(w) => out.push(w),
            None => {
                self.det.acquire_band_into(width, height, self.band, out);
            }
        }
    }

    /// The region of a `width` x `height` frame the next frame will search, when it is not the whole
    /// frame (for sources that can decode part of a frame).
    pub fn next_region(&self, width: usize, height: usize) -> Option<Rect> {
        if width == 0 || height == 0 {
            return None;
        }
        self.window(width, height)
            .map(|s| s.rect)
            .filter(|r| *r != Rect::full(width, height))
    }

    /// [`Tracker::step`] for a bare, wholly decoded image one frame period after the last: the
    /// tests' shortcut (they have pixels and no source), not in the product, whose one entry point
    /// is [`Tracker::step`].
    #[cfg(any(test, feature = "testing"))]
    pub fn process(&mut self, img: &Image, probe: &mut dyn Probe) -> TrackResult {
        self.frame_size = Some((img.width, img.height));
        let res = self.process_after(img, None, 1.0, probe);
        self.plan_cue_search(img.width, img.height);
        res
    }

    /// A fresh, on-target laser distance (metres) for the next frame, or `None`: with the ball's size
    /// known, a candidate whose radius disagrees with it is half as likely to be the ball.
    pub fn observe_range(&mut self, range_m: Option<f64>) {
        self.range_m = range_m.filter(|d| d.is_finite() && *d > 0.0);
    }

    /// A fresh formation cue for the next frame, or `None` (none, or stale): a candidate well
    /// outside it is reported only when the verifier is very sure of it ([`CueGate`]).
    pub fn observe_cue(&mut self, cue: Option<CueGate>) {
        self.cue = cue.filter(|g| {
            let v = &g.view;
            [v.x, v.y, v.sigma_px, g.sigmas]
                .iter()
                .all(|x| x.is_finite())
                && v.sigma_px > 0.0
                && g.sigmas > 0.0
        });
    }

    /// Plans the next frame's search about a fresh cue: while in ACQUIRE, two frames in three search
    /// a window reaching [`CUE_SEARCH_SIGMAS`] standard deviations from the cue's centre for radii
    /// about the cue's, the third goes on with the whole-frame sweep, so a ball the cue is wrong
    /// about is found too. Not when the cue gives no radius, or when its window would be half the frame or
    /// more (the sweep then costs little more and misses nothing).
    fn plan_cue_search(&mut self, width: usize, height: usize) {
        self.cue_search = None;
        let Some(g) = self.cue else {
            self.cue_turns = 0;
            return;
        };
        let Some(r) = g.view.r.filter(|_| self.state == TrackState::Acquire) else {
            return;
        };
        self.cue_turns = self.cue_turns.wrapping_add(1);
        if self.cue_turns.is_multiple_of(CUE_TURNS_PER_SWEEP_FRAME) || !(r.is_finite() && r > 0.0) {
            return;
        }
        let margin = (CUE_SEARCH_SIGMAS.min(g.sigmas) * g.view.sigma_px) as f32;
        let (x, y) = (g.view.x as f32, g.view.y as f32);
        let small = |s: &Search| 2 * s.rect.w * s.rect.h < width * height;
        self.cue_search = self
            .det
            .track_search(width, height, x, y, r as f32, margin)
            .filter(small);
    }

    /// Whether `c` agrees with the laser distance, and `c` with its `p_ball` lowered if not.
    fn check_range(&self, c: Option<Circle>, img: &Image) -> (Option<Circle>, Option<bool>) {
        let (width, height) = (img.width, img.height);
        let (Some(mut c), Some(ball), Some(d)) = (c, self.cfg.ball, self.range_m) else {
            return (c, None);
        };
        let ok = ball.range_consistent(c.r as f64, d, self.focal_px(width, height));
        if !ok {
            c.p_ball *= 0.5;
        }
        (Some(c), Some(ok))
    }

    /// The focal length in pixels for `width` x `height` frames ([`TrackerConfig::focal_px`], else
    /// the C920's, [`Intrinsics::c920`]).
    pub fn focal_px(&self, width: usize, height: usize) -> f64 {
        self.cfg
            .focal_px
            .unwrap_or_else(|| Intrinsics::c920(width, height).fx)
    }

    /// A frame of which only `valid` was decoded (`None`: all of it), taken at `t_us` (µs, the
    /// frames' clock): the filter advances by the frame periods since the last frame
    /// ([`TrackerConfig::frame_period_us`]), one when the time does not move forward.
    fn process_at(
        &mut self,
        img: &Image,
        valid: Option<Rect>,
        t_us: i64,
        probe: &mut dyn Probe,
    ) -> TrackResult {
        let dt = self.advance_clock(t_us);
        self.process_after(img, valid, dt, probe)
    }

    /// The frame periods since the last frame, for a frame taken at `t_us` (one when the time does
    /// not move forward); the frame becomes the last.
    fn advance_clock(&mut self, t_us: i64) -> f32 {
        let period = self.cfg.frame_period_us.max(1.0);
        let dt = self
            .last_t_us
            .map(|t0| (t_us - t0) as f64 / period)
            .filter(|d| d.is_finite() && *d > 0.0)
            .unwrap_or(1.0);
        self.last_t_us = Some(t_us);
        dt.min(f32::MAX as f64) as f32
    }

    /// Searches only the radii the ball can have in a `width` x `height` frame, when its size is known.
    fn set_band(&mut self, width: usize, height: usize) {
        if let Some(b) = self.cfg.ball {
            let band = b.radius_band(self.focal_px(width, height));
            self.det.set_radius_band(Some(band));
        }
    }

    /// [`Tracker::process_at`] for a frame `dt` frame periods after the last.
    fn process_after(
        &mut self,
        img: &Image,
        valid: Option<Rect>,
        dt: f32,
        probe: &mut dyn Probe,
    ) -> TrackResult {
        self.age_size_memory(dt);
        self.set_band(img.width, img.height);
        let mut searches = std::mem::take(&mut self.searches);
        let sweeping = self.state == TrackState::Acquire && self.cue_search.is_none();
        match valid.filter(|_| sweeping) {
            Some(v) => {
                let rows = (v.y, v.y + v.h);
                self.sweep_rows_into(img.width, img.height, rows, &mut searches)
            }
            None => self.search_into(img.width, img.height, &mut searches),
        }
        if sweeping {
            self.band = self.band.wrapping_add(1);
        }
        let full = Rect::full(img.width, img.height);
        let searched = searches.first().map_or(full, |s| s.rect);
        // A search outside the decoded part would read stale pixels: search the whole frame next time.
        let inside = |r: &Rect, v: &Rect| {
            r.x >= v.x && r.y >= v.y && r.x + r.w <= v.x + v.w && r.y + r.h <= v.y + v.h
        };
        let stale = valid.filter(|v| !searches.iter().all(|s| inside(&s.rect, v)));
        let sight = match stale {
            None => Some(self.find(img, valid.is_none(), &mut searches, probe)),
            Some(_) => None,
        };
        self.searches = searches;
        let Some(sight) = sight else {
            let state = self.state;
            self.state = TrackState::Acquire;
            self.filter.miss_after(dt);
            return TrackResult {
                state,
                raw: None,
                filtered: None,
                searched: stale.unwrap_or(full),
                correction: self.det.correction(),
                p_ball: None,
                best: None,
                range_consistent: None,
            };
        };
        probe.stage(Stage::Filter);
        let filtered = self.update(sight.state, sight.raw, dt);
        probe.end();
        TrackResult {
            state: sight.state,
            raw: sight.raw,
            filtered,
            searched,
            correction: self.det.correction(),
            p_ball: sight.found.map(|c| c.p_ball),
            best: sight.found,
            range_consistent: sight.range_consistent,
        }
    }

    /// Searches the frame in the current state; in TRACK a miss in the window searches the whole
    /// frame at once when all of it was decoded (`whole_decoded`). `searches` is the current
    /// state's, and is reused for that whole-frame search.
    fn find(
        &mut self,
        img: &Image,
        whole_decoded: bool,
        searches: &mut Vec<Search>,
        probe: &mut dyn Probe,
    ) -> Sight {
        let mut state = self.state;
        let found = self.det.detect_in(img, searches, probe);
        let (mut found, mut range_consistent) = self.check_range(found, img);
        let mut raw = self.judge(state, found);
        if raw.is_none() && state == TrackState::Track && whole_decoded {
            // The ball left the window (a sudden turn, a fast throw): look at the whole frame now
            // rather than a frame later.
            state = TrackState::Acquire;
            self.det
                .acquire_searches_into(img.width, img.height, searches);
            let again = self.det.detect_in(img, searches, probe);
            (found, range_consistent) = self.check_range(again, img);
            raw = self.judge(state, found);
        }
        Sight {
            state,
            found,
            raw,
            range_consistent,
        }
    }

    /// The filter and the state machine after a frame searched in `state` that reported `raw`.
    fn update(&mut self, state: TrackState, raw: Option<Circle>, dt: f32) -> Option<BallState> {
        let p_now = raw.map_or(0.0, |c| c.p_ball);
        self.track_p = if state == TrackState::Acquire && raw.is_some() {
            p_now
        } else {
            self.track_p + TRACK_P_ALPHA * (p_now - self.track_p)
        };
        self.remember_size(raw.as_ref());
        if let Some(c) = raw {
            self.misses = 0;
            self.state = TrackState::Track;
            self.pending.clear();
            return Some(self.filter.update_after(c.x, c.y, c.r, dt));
        }
        self.filter.miss_after(dt);
        self.misses += 1;
        // A track whose p_ball has stayed low is dropped, whatever its misses.
        let weak = self.det.verifier().weak_threshold as f32;
        self.state = if self.filter.state().is_none()
            || self.misses > self.cfg.lost_frames
            || self.track_p < weak
        {
            TrackState::Acquire
        } else {
            TrackState::Lost
        };
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::detect::{Classifier, DetectorConfig};

    fn tracker(memory: u32) -> Tracker {
        let det = Detector::new(DetectorConfig::default(), Classifier::bundled());
        let cfg = TrackerConfig {
            size_memory_frames: memory,
            ..TrackerConfig::default()
        };
        Tracker::new(det, cfg)
    }

    fn of_radius(r: f32) -> Circle {
        Circle {
            x: 100.0,
            y: 100.0,
            r,
            score: 0.9,
            support: 0.9,
            coverage: 0.9,
            fill: 0.9,
            ring: 0.0,
            pinkness: 2.0,
            purity: 0.9,
            roundness: 0.9,
            p_ball: 0.9,
        }
    }

    /// A ball reported in a track (the frame before held it) sets the size; `size_memory_frames`
    /// frame periods later a candidate of a quarter of it is refused, one period more it is not.
    #[test]
    fn the_size_is_remembered_for_so_many_frame_periods_and_no_longer() {
        let (ball, small) = (of_radius(12.0), of_radius(3.0));
        let mut t = tracker(3);
        t.state = TrackState::Track;
        t.remember_size(Some(&ball));
        for n in 1..=3 {
            t.age_size_memory(1.0);
            assert!(!t.of_remembered_size(&small), "{n} periods after");
            assert!(t.of_remembered_size(&of_radius(6.0)) && t.of_remembered_size(&ball));
        }
        t.age_size_memory(1.0);
        assert!(t.of_remembered_size(&small), "4 periods after");
        // A dropped frame counts: two frames 2 periods apart reach past 3.
        t.remember_size(Some(&ball));
        t.age_size_memory(2.0);
        assert!(!t.of_remembered_size(&small));
        t.age_size_memory(2.0);
        assert!(t.of_remembered_size(&small));
        // 0: any size the very next frame.
        let mut t = tracker(0);
        t.state = TrackState::Track;
        t.remember_size(Some(&ball));
        t.age_size_memory(1.0);
        assert!(t.of_remembered_size(&small));
    }

    /// A fresh cue: a candidate inside its ellipse is judged as without it; one far outside it (a
    /// cue 30 degrees off, say) is reported only when the verifier is very sure of it; a cue that
    /// is not a number is no cue.
    #[test]
    fn a_cue_weighs_a_candidate_far_from_it_but_does_not_hide_a_sure_one() {
        let mut t = tracker(0);
        let bar = t.det.verifier().bar().for_radius(12.0) as f32;
        let p = (bar + 0.05).min(0.85);
        assert!(
            p >= bar && p < 0.9,
            "a candidate reported alone without a cue"
        );
        let at = |x: f32, p_ball: f32| Circle {
            x,
            p_ball,
            ..of_radius(12.0)
        };
        let gate = |x: f64| CueGate {
            view: CueView {
                x,
                y: 100.0,
                r: Some(12.0),
                sigma_px: 10.0,
                range_m: 15.0,
            },
            sigmas: 4.0,
            outside_p_ball: 0.9,
        };
        t.observe_cue(Some(gate(130.0)));
        assert_eq!(
            t.judge(TrackState::Acquire, Some(at(100.0, p))),
            Some(at(100.0, p))
        );
        // 30 degrees off at 509 px of focal length: some 290 px.
        t.observe_cue(Some(gate(390.0)));
        assert_eq!(t.judge(TrackState::Acquire, Some(at(100.0, p))), None);
        assert_eq!(t.judge(TrackState::Track, Some(at(100.0, p))), None);
        assert_eq!(
            t.judge(TrackState::Acquire, Some(at(100.0, 0.95))),
            Some(at(100.0, 0.95)),
            "a sure candidate is the ball wherever the cue says"
        );
        t.observe_cue(Some(gate(f64::NAN)));
        assert_eq!(
            t.judge(TrackState::Acquire, Some(at(100.0, p))),
            Some(at(100.0, p))
        );
        t.observe_cue(None);
        assert_eq!(
            t.judge(TrackState::Acquire, Some(at(100.0, p))),
            Some(at(100.0, p))
        );
    }

    /// In ACQUIRE a weak candidate waits to be confirmed by the next frame's; a weak tiny one is
    /// not kept (it could never be confirmed outside a track, and would hold the sweep's band).
    #[test]
    fn a_weak_candidate_waits_for_confirmation_and_a_weak_tiny_one_does_not() {
        let mut t = tracker(0);
        let bar = t.det.verifier().bar();
        let weak = t.det.verifier().weak_threshold as f32;
        let p = 0.5 * (weak + bar.for_radius(12.0) as f32);
        assert!(p >= weak && (p as f64) < bar.for_radius(12.0) && bar.is_tiny(4.0));
        let at = |r: f32| Circle {
            p_ball: p,
            ..of_radius(r)
        };
        assert_eq!(t.judge(TrackState::Acquire, Some(at(12.0))), None);
        assert_eq!(t.pending.len(), 1, "the weak one waits");
        assert_eq!(t.judge(TrackState::Acquire, Some(at(12.5))), Some(at(12.5)));
        let mut t = tracker(0);
        assert_eq!(t.judge(TrackState::Acquire, Some(at(4.0))), None);
        assert!(t.pending.is_empty(), "a tiny one is not kept");
        assert_eq!(t.judge(TrackState::Acquire, Some(at(4.2))), None);
        assert_eq!(
            t.judge(TrackState::Acquire, Some(at(5.6))),
            None,
            "nor confirms another"
        );
    }

    /// A track goes on below the whole-frame search's radius floor only on a candidate strong
    /// enough to be reported alone: a magenta band that shrinks as it turns away ends its track,
    /// a far ball that scores high is kept; above the floor a weak candidate continues it.
    #[test]
    fn below_the_radius_floor_a_track_goes_on_only_on_strong_evidence() {
        let mut t = tracker(0);
        let floor = t.det.config().min_radius_px;
        let (bar, weak) = (
            t.det.verifier().bar(),
            t.det.verifier().weak_threshold as f32,
        );
        t.update(TrackState::Acquire, Some(of_radius(8.0)), 1.0);
        assert_eq!(t.state, TrackState::Track);
        let at = |r: f32, p: f32| Circle {
            p_ball: p,
            ..of_radius(r)
        };
        let small = 0.8 * floor;
        let p_weak = 0.5 * (weak + bar.for_radius(small) as f32);
        assert!(p_weak >= weak && (p_weak as f64) < bar.for_radius(small));
        assert_eq!(t.judge(TrackState::Track, Some(at(small, p_weak))), None);
        let strong = bar.for_radius(small) as f32;
        let kept = t.judge(TrackState::Track, Some(at(small, strong)));
        assert_eq!(kept, Some(at(small, strong)), "a far ball that scores high");
        let p_weak = 0.5 * (weak + bar.for_radius(8.0) as f32);
        let kept = t.judge(TrackState::Track, Some(at(8.0, p_weak)));
        assert_eq!(kept, Some(at(8.0, p_weak)), "above the floor");
    }

    /// One report out of ACQUIRE (an ear taken once) sets no size; a NaN radius is never of the
    /// remembered size.
    #[test]
    fn a_report_that_starts_a_track_sets_no_size() {
        let mut t = tracker(60);
        t.remember_size(Some(&of_radius(4.0)));
        t.age_size_memory(1.0);
        assert_eq!(t.last_seen, None);
        assert!(t.of_remembered_size(&of_radius(20.0)));
        t.state = TrackState::Lost;
        t.remember_size(Some(&of_radius(20.0)));
        t.age_size_memory(1.0);
        assert!(!t.of_remembered_size(&of_radius(4.0)));
        assert!(!t.of_remembered_size(&of_radius(f32::NAN)));
        t.reset();
        assert!(t.of_remembered_size(&of_radius(4.0)));
    }
}

#[cfg(test)]
mod cue_search_tests {
    use super::*;
    use crate::vision::detect::{Classifier, DetectorConfig, NoProbe};

    /// The bundled sample's first frame (720x480, the ball at 330.6, 128.8, radius 21.2).
    fn sample() -> Image {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/sunny_sample/frame_0000.jpg"
        );
        let bytes = std::fs::read(p).unwrap();
        crate::frames::jpeg::decode(&bytes, crate::vision::image::PixelFormat::Rgb24).unwrap()
    }

    fn gate(x: f64, y: f64) -> CueGate {
        CueGate {
            view: CueView {
                x,
                y,
                r: Some(20.0),
                sigma_px: 25.0,
                range_m: 15.0,
            },
            sigmas: 4.0,
            outside_p_ball: 0.9,
        }
    }

    /// Frames in ACQUIRE (the tracker loses the ball after each) under the cue `g`: what each
    /// searched, and whether it reported the ball at its place.
    fn acquire_frames(g: CueGate, n: usize) -> Vec<(Rect, bool)> {
        let img = sample();
        let det = Detector::new(DetectorConfig::default(), Classifier::bundled());
        let mut t = Tracker::new(det, TrackerConfig::default());
        (0..n)
            .map(|_| {
                t.observe_cue(Some(g));
                let res = t.process(&img, &mut NoProbe);
                t.restart_acquire();
                let on_ball = res
                    .raw
                    .is_some_and(|c| (c.x - 330.6).hypot(c.y - 128.8) < 3.0);
                (res.searched, on_ball)
            })
            .collect()
    }

    /// With a fresh cue on the ball, two ACQUIRE frames in three search only a window about it
    /// and report the ball; the third sweeps the frame. A cue 30 degrees off (some 290 px) does not
    /// hide a ball the verifier is sure of: its windows miss it, the sweep frames find it.
    #[test]
    fn acquire_searches_about_a_fresh_cue_and_a_wrong_one_does_not_hide_the_ball() {
        let whole = Rect::full(720, 480);
        let frames = acquire_frames(gate(340.0, 120.0), 7);
        // The first frame had no plan yet: the sweep (the whole frame at this size).
        let windows: Vec<bool> = frames.iter().map(|(r, _)| *r != whole).collect();
        assert_eq!(
            windows,
            [false, true, true, false, true, true, false],
            "{frames:?}"
        );
        assert!(frames.iter().all(|(_, on)| *on), "{frames:?}");
        for (r, _) in frames.iter().filter(|(r, _)| *r != whole) {
            assert!(2 * r.w * r.h < whole.w * whole.h, "{r:?}");
        }
        let wrong = acquire_frames(gate(630.0, 120.0), 7);
        let found: Vec<bool> = wrong.iter().map(|(_, on)| *on).collect();
        assert_eq!(
            found,
            [true, false, false, true, false, false, true],
            "{wrong:?}"
        );
    }
}
