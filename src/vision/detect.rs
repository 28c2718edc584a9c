//! One frame, one ball: classify, close+open, blur, Hough, verify, refine at full resolution.

use super::blur::{blur_bits_into, Spans};
pub use super::circle::{Circle, Scored, Search};
pub use super::classifier::Classifier;
pub use super::classify::{classify_above_into, classify_into};
use super::hough::{
    edge_purity, edges_into, fit_circle_with, peaks_into, vote_into, CircleFit, Edge, HoughScratch,
    Peak,
};
use super::image::{Image, Rect};
use super::lut::{ColourSpace, ColourTable, SCORE_SCALE};
use super::morphology::{bit_close_open, BitPlane, BitScratch};
use super::plane::Plane;
pub use super::refine::{refine_radial, Refined};
use super::verifier::{Evidence, Features, RegionColour, Verifier};
use super::white::{self, Correction, Corrections};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

pub mod bands;
mod scaled;
pub mod seed;
pub use scaled::{FullRes, RegionDecodeError};

/// The stages of one detection pass, reported to a [`Probe`] as they start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// Colour lookup of the working pixels.
    Classify,
    /// Close then open.
    Morphology,
    /// Gaussian blur.
    Blur,
    /// Edges, votes, peaks, radius fits and the inside/outside checks.
    Hough,
    /// The full-resolution radial refinement of the best candidates.
    Refine,
    /// The tracker's filter update (reported by the tracker, not the detector).
    Filter,
    /// Full-resolution decoding of the regions a search on a reduced-scale frame asks for
    /// ([`Detector::candidates_scaled_into`]).
    Decode,
}

impl Stage {
    /// The lower-case name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Classify => "classify",
            Stage::Morphology => "morphology",
            Stage::Blur => "blur",
            Stage::Hough => "hough",
            Stage::Refine => "refine",
            Stage::Filter => "filter",
            Stage::Decode => "regions",
        }
    }
}

/// Told when each stage of a pass starts and when the pass ends; lets a benchmark time the stages
/// without the vision code ever reading a clock.
pub trait Probe {
    /// A stage starts.
    fn stage(&mut self, stage: Stage);
    /// The current stage ends.
    fn end(&mut self);
}

/// A probe that records nothing.
pub struct NoProbe;
impl Probe for NoProbe {
    fn stage(&mut self, _: Stage) {}
    fn end(&mut self) {}
}

/// Detector settings. Every length is in pixels of the full frame unless its name says otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// Closing kernel side at a frame width of `kernel_ref_width` (the 2015 default, 21).
    pub close_px: f32,
    /// Opening kernel side at a frame width of `kernel_ref_width` (the 2015 default, 11).
    pub open_px: f32,
    /// The frame width the kernel sizes are given for; they scale with the working resolution.
    pub kernel_ref_width: f32,
    /// Smallest ball radius searched for, full-frame pixels. Radii below `2 x
    /// acquire_min_radius_work` are searched in a pass at full resolution (as far as
    /// `acquire_max_width` allows): [`DEFAULT_MIN_RADIUS_PX`].
    pub min_radius_px: f32,
    /// Largest ball radius searched for, as a fraction of the frame's shorter side.
    pub max_radius_frac: f32,
    /// A whole-frame search subsamples so the working image is at most this wide (1920: a 1080p
    /// frame's finest pass may be at full resolution, when `min_radius_px` asks for it).
    pub acquire_max_width: usize,
    /// ... but never so coarsely that `min_radius_px` falls below this many working pixels.
    pub acquire_min_radius_work: f32,
    /// TRACK subsamples so the ball has about this radius in working pixels (8-16 in practice).
    pub track_radius_work: f32,
    /// Centre candidates examined per TRACK pass.
    pub track_candidates: usize,
    /// Minimum Sobel magnitude (|gx|+|gy|) of an edge on the blurred 0..255 mask.
    pub edge_min_mag: i16,
    /// Centre candidates examined per pass.
    pub max_candidates: usize,
    /// Best-ranked candidates refined at full resolution (radial boundary fit) and checked.
    pub max_refine: usize,
    /// Minimum fraction of the circle's 24 sectors with supporting edges.
    pub min_coverage: f32,
    /// Minimum fraction of ball-coloured pixels inside 0.7 r.
    pub min_fill: f32,
    /// Maximum fraction of ball-coloured pixels in the ring between 1.3 r and 1.8 r.
    pub max_ring: f32,
    /// Minimum mean SVM decision value inside 0.7 r ("pink enough").
    pub min_pinkness: f32,
    /// The SVM decision value at which the confidence's pinkness factor `p / (p + full_pinkness)` is one half.
    pub full_pinkness: f32,
    /// Minimum overall confidence (0..1) to report a ball.
    pub min_confidence: f32,
    /// Pixels the confirming model scores at or below this are left out of the mask the circles are
    /// found in: -1 by default, its background margin, where its background support vectors (skin,
    /// clothing, sky) lie. A ball held in a hand or before a face then stands out of the mask on its own
    /// instead of as a bump on a skin-coloured blob; colours it is less sure of stay to the first model.
    pub mask_confirm_below: f32,
    /// Corrects the colour tables for the light: each whole-frame search first reads the frame's
    /// white patch ([`white::white_patch`]) and classifies with the tables of the nearest correction
    /// ([`Correction::for_patch`]: a warm cast beyond [`white::DEAD_ZONE`] taken out, a white patch
    /// darker than [`white::WHITE_LUMA`] brightened; cool casts are left alone); a window that
    /// follows the ball keeps the correction of the last whole-frame search.
    pub light_correction: bool,
    /// ACQUIRE's budget per frame, millions of Cortex-A8 instructions, estimated from the working
    /// pixels ([`bands::search_cost_mi`]) and, for MJPEG decoded at a DCT scale, from the rows
    /// decoded ([`bands::scaled_frame_cost_mi`]) and the candidates' full-resolution regions
    /// ([`bands::regions_cost_mi`]). A whole-frame search that costs more is made in bands of rows
    /// over consecutive frames ([`Detector::acquire_sweep_into`], [`Detector::acquire_band_into`]),
    /// and a frame decodes the regions of its best candidates only as far as the budget goes (the
    /// best one always); 0 (the default) searches the whole frame every frame and checks every
    /// candidate. A board's frame period is its own setting: the BeagleBone's is in its
    /// configuration file, `[detector]`.
    pub acquire_budget_mi: f32,
    /// A whole-frame search's full-resolution pass (radii under `2 x acquire_min_radius_work`)
    /// runs only around the pixels its own mask, sampled at half resolution, finds ball-coloured
    /// ([`seed`]); false runs it over every pixel.
    pub seed_fine_pass: bool,
}

/// The default smallest radius searched, in every build: a ball seen from altitude (3.5-5 px of
/// radius) is found only by the whole-frame search's pass at full resolution, which is seeded
/// ([`DetectorConfig::seed_fine_pass`]) so that it costs a fraction of a frame on the Cortex-A8.
pub const DEFAULT_MIN_RADIUS_PX: f32 = FINE_MIN_RADIUS_PX;

/// The largest `min_radius_px` taken: no frame a camera of ours gives holds a ball of more (a 4K
/// frame's largest searched radius is 713 px), so a larger floor can only be a mistake.
pub const MAX_MIN_RADIUS_PX: f32 = 1000.0;

/// The smallest radius of the default whole-frame search (and of the candidates the verifier is
/// trained on).
pub const FINE_MIN_RADIUS_PX: f32 = 3.5;

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            close_px: 21.0,
            open_px: 11.0,
            kernel_ref_width: 1920.0,
            min_radius_px: DEFAULT_MIN_RADIUS_PX,
            max_radius_frac: 0.33,
            acquire_max_width: 1920,
            acquire_min_radius_work: 2.5,
            track_radius_work: 7.0,
            track_candidates: 2,
            edge_min_mag: 96,
            max_candidates: 10,
            max_refine: 4,
            min_coverage: 0.5,
            min_fill: 0.6,
            max_ring: 0.8,
            min_pinkness: 0.2,
            full_pinkness: 1.0,
            min_confidence: 0.12,
            mask_confirm_below: -1.0,
            light_correction: true,
            acquire_budget_mi: 0.0,
            seed_fine_pass: true,
        }
    }
}

impl DetectorConfig {
    /// Checks that every field is in a usable range; names the first that is not.
    ///
    /// # Errors
    /// [`DetectorConfigError`], naming the field and the allowed range.
    pub fn validate(&self) -> Result<(), DetectorConfigError> {
        let check = |field, rule, ok: fn(f32) -> bool, got: f32| {
            if ok(got) {
                Ok(())
            } else {
                Err(DetectorConfigError::Range { field, rule, got })
            }
        };
        let pos = |field, v| check(field, "> 0", |v| v.is_finite() && v > 0.0, v);
        let unit = |field, v| check(field, "in 0..1", |v| (0.0..=1.0).contains(&v), v);
        pos("close_px", self.close_px)?;
        pos("open_px", self.open_px)?;
        pos("kernel_ref_width", self.kernel_ref_width)?;
        let floor = |v: f32| v.is_finite() && v > 0.0 && v <= MAX_MIN_RADIUS_PX;
        check(
            "min_radius_px",
            "> 0 and at most 1000",
            floor,
            self.min_radius_px,
        )?;
        pos("track_radius_work", self.track_radius_work)?;
        pos("acquire_min_radius_work", self.acquire_min_radius_work)?;
        unit("max_radius_frac", self.max_radius_frac)?;
        unit("min_coverage", self.min_coverage)?;
        unit("min_fill", self.min_fill)?;
        unit("max_ring", self.max_ring)?;
        unit("min_confidence", self.min_confidence)?;
        pos("full_pinkness", self.full_pinkness)?;
        let budget = |v: f32| v.is_finite() && v >= 0.0;
        check("acquire_budget_mi", ">= 0", budget, self.acquire_budget_mi)?;
        let number = |v: f32| v.is_finite();
        let veto = self.mask_confirm_below;
        check("mask_confirm_below", "a number", number, veto)?;
        if self.acquire_max_width < 16 {
            return Err(DetectorConfigError::AcquireWidth(self.acquire_max_width));
        }
        if self.max_candidates == 0 || self.max_refine == 0 || self.track_candidates == 0 {
            return Err(DetectorConfigError::NoCandidates);
        }
        Ok(())
    }
}

/// A `[detector]` setting that cannot be used; the message starts with its key.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DetectorConfigError {
    /// A number outside its range.
    #[error("detector.{field} must be {rule}, got {got}")]
    Range {
        /// The field (`close_px`).
        field: &'static str,
        /// What it must be (`> 0`, `in 0..1`).
        rule: &'static str,
        /// Its value.
        got: f32,
    },
    /// An acquisition width too small to find a ball in.
    #[error("detector.acquire_max_width must be >= 16, got {0}")]
    AcquireWidth(usize),
    /// A candidate count of zero.
    #[error("detector.max_candidates, max_refine and track_candidates must be >= 1")]
    NoCandidates,
}

/// The detector: owns its working buffers, so nothing is allocated per frame once they have grown.
pub struct Detector {
    cfg: DetectorConfig,
    classifier: Classifier,
    raw: BitPlane,
    packed: BitPlane,
    spans: Spans,
    blurred: Plane<u8>,
    tmp16: Plane<u16>,
    acc: Plane<u16>,
    edges: Vec<Edge>,
    morph: BitScratch,
    /// Per colour space, the mask table: the classifier's classes without what its confirming model
    /// calls background ([`DetectorConfig::mask_confirm_below`]); built once the confirming table is.
    /// One set per light correction, by [`Correction::index`].
    mask_tables: [[Option<Arc<ColourTable>>; 3]; Correction::COUNT],
    /// The light correction in use ([`DetectorConfig::light_correction`]).
    correction: Correction,
    /// Light corrections a frame needed whose tables were not compiled yet (deferred classifiers
    /// only), since the last [`Detector::take_wanted_corrections`].
    wanted: Corrections,
    /// Judges every refined candidate.
    verifier: Arc<Verifier>,
    /// The radii the ball can have (full-frame pixels), when its size and range are known.
    radius_band: Option<(f32, f32)>,
    /// Per-frame lists, kept so that nothing is allocated per frame once they have grown.
    scratch: Scratch,
    /// The seeded fine pass's buffers ([`seed`]).
    seed: seed::SeedScratch,
}

/// The detector's per-frame lists.
#[derive(Default)]
struct Scratch {
    /// The candidates of a frame's passes.
    coarse: Vec<Candidate>,
    /// The candidates of a local re-search ([`Detector::verify`]).
    local: Vec<Candidate>,
    /// The verified candidates of [`Detector::detect_in`].
    scored: Vec<Scored>,
    /// The whole-frame searches of [`Detector::detect`].
    searches: Vec<Search>,
    /// Accumulator peaks of a pass.
    peaks: Vec<Peak>,
    /// The peak search's and the circle fit's buffers.
    hough: HoughScratch,
    /// The blur's horizontal spans.
    hspans: Spans,
    /// The circles fitted in a pass, before their checks.
    fits: Vec<CircleFit>,
    /// The votes of the peak each of `fits` was fitted at.
    fit_votes: Vec<u32>,
    /// What a search on a reduced-scale frame keeps of each pass ([`scaled`]).
    kept: Vec<scaled::KeptPass>,
    /// The regions it decodes at full resolution (merged).
    regions: Vec<Rect>,
    /// The regions of the fits chosen for the full-resolution checks, before merging.
    chosen_regions: Vec<Rect>,
    /// Its fits ranked on the reduced-scale copy.
    picks: Vec<scaled::Pick>,
}

/// How many other candidates of the frame's passes are of about the size of candidate `k` (within
/// a factor 1.5), apart from it (not the same blob seen by another pass) and within twelve of its
/// radii: the ball is one object, and a pattern of candies, dots or fabric has many such.
fn alike_nearby(all: &[Candidate], k: usize) -> usize {
    let c = all[k].circle;
    all.iter()
        .enumerate()
        .filter(|&(j, o)| {
            let (o, d) = (o.circle, (o.circle.x - c.x).hypot(o.circle.y - c.y));
            j != k && o.r <= 1.5 * c.r && c.r <= 1.5 * o.r && d >= c.r + o.r && d <= 12.0 * c.r
        })
        .count()
}

/// A verified candidate of one pass, in full-frame pixels.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    circle: Circle,
    /// The search that found it.
    search: Search,
    /// Its accumulator peak's votes.
    votes: u32,
}

/// The frame's answer among its verified candidates: the one with the highest `p_ball`, except that
/// a candidate whose refinement failed (roundness 0: its centre and radius are a coarse pass's
/// Hough circle) gives way to the most likely refined candidate on the same ball that the verifier
/// `accepted` on its own, whose size was measured at full resolution. A coarse pass overestimates a
/// ball that touches something (the hand that holds it), and its refinement is refused as too far
/// from that radius; a refined circle the verifier doubts (a tiny ball refined smaller still) does
/// not replace it.
pub(crate) fn most_likely(
    circles: impl Iterator<Item = Circle> + Clone,
    accepted: impl Fn(&Circle) -> bool,
) -> Option<Circle> {
    let by_p = |a: &Circle, b: &Circle| a.p_ball.total_cmp(&b.p_ball);
    let best = circles.clone().max_by(by_p)?;
    if best.roundness > 0.0 {
        return Some(best);
    }
    let same_ball = circles
        .filter(|c| c.roundness > 0.0 && (c.x - best.x).hypot(c.y - best.y) <= 0.5 * best.r)
        .filter(|c| accepted(c))
        .max_by(by_p);
    Some(same_ball.unwrap_or(best))
}

fn odd_at_most(v: f32, max: f32) -> usize {
    let k = v.min(max).max(1.0).floor() as usize;
    if k.is_multiple_of(2) {
        k - 1
    } else {
        k
    }
}

impl Detector {
    /// A detector with these settings and this classifier.
    pub fn new(cfg: DetectorConfig, classifier: Classifier) -> Self {
        Detector {
            cfg,
            classifier,
            raw: BitPlane::default(),
            packed: BitPlane::default(),
            spans: Vec::new(),
            blurred: Plane::default(),
            tmp16: Plane::default(),
            acc: Plane::default(),
            edges: Vec::new(),
            morph: BitScratch::default(),
            mask_tables: Default::default(),
            correction: Correction::NONE,
            wanted: Corrections::EMPTY,
            verifier: Arc::new(Verifier::bundled()),
            radius_band: None,
            scratch: Scratch::default(),
            seed: seed::SeedScratch::default(),
        }
    }

    /// Searches only radii in `lo..=hi` full-frame pixels (the ball's known size over its range
    /// band), or every radius the settings allow (`None`).
    pub fn set_radius_band(&mut self, band: Option<(f32, f32)>) {
        self.radius_band = band.filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi);
    }

    /// The radius band searched ([`Detector::set_radius_band`]).
    pub fn radius_band(&self) -> Option<(f32, f32)> {
        self.radius_band
    }

    /// The same detector judging its candidates with this verifier instead of the bundled one.
    pub fn with_verifier(mut self, verifier: Verifier) -> Self {
        self.verifier = Arc::new(verifier);
        self
    }

    /// The verifier.
    pub fn verifier(&self) -> &Verifier {
        &self.verifier
    }

    /// Compiles now every table a frame of this colour space will need (the classifier's, its
    /// confirming classifier's and the mask's), so that none is compiled while a frame is timed.
    pub fn prepare(&mut self, space: ColourSpace) {
        self.classifier.prepare(space);
        self.mask_table(space);
    }

    /// The table the mask of a level-0 pass is classified with, when it is not the classifier's own:
    /// its own vetoed by its confirming table, once that is ready.
    fn mask_table(&mut self, space: ColourSpace) -> Option<Arc<ColourTable>> {
        let slot = Classifier::slot(space);
        if let Some(t) = &self.mask_tables[self.correction.index()][slot] {
            return Some(t.clone());
        }
        let classifier = self.active();
        let confirm = classifier.confirm_table(space)?;
        let below = (self.cfg.mask_confirm_below * SCORE_SCALE as f32)
            .round()
            .clamp(-128.0, 127.0) as i8;
        let t = Arc::new(classifier.table(space).without(confirm, below));
        self.mask_tables[self.correction.index()][slot] = Some(t.clone());
        Some(t)
    }

    /// The classifier the frames are classified with now: for the light correction in use.
    fn active(&self) -> Classifier {
        self.classifier.corrected(self.correction).clone()
    }

    /// The light correction in use ([`DetectorConfig::light_correction`]).
    pub fn correction(&self) -> Correction {
        self.correction
    }

    /// Chooses the light correction for this frame from its white patch. When the variants' tables
    /// are compiled elsewhere ([`Classifier::defer_corrections`], on the board), a correction is used
    /// only once its tables are ready, and wanted until then ([`Detector::take_wanted_corrections`]).
    fn correct_light(&mut self, img: &Image) {
        let c = Correction::for_patch(white::white_patch(img));
        let space = img.format.colour_space();
        let ready = c == Correction::NONE
            || self.classifier.corrections_wait
            || self.classifier.corrected(c).is_ready(space);
        if !ready {
            self.wanted.insert(c);
        }
        self.correction = if ready { c } else { Correction::NONE };
    }

    /// The light corrections frames needed since the last call whose tables are not compiled yet
    /// (with a classifier after [`Classifier::defer_corrections`]), for the caller to have them
    /// compiled elsewhere; until then those frames are classified uncorrected.
    pub fn take_wanted_corrections(&mut self) -> Corrections {
        std::mem::take(&mut self.wanted)
    }

    /// The settings.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// The classifier.
    pub fn classifier(&self) -> &Classifier {
        &self.classifier
    }

    /// The whole-frame search for a frame of this size: one pass per octave of radius, each subsampled
    /// so its radii span about `acquire_min_radius_work` to 4x that in working pixels.
    pub fn acquire_searches(&self, width: usize, height: usize) -> Vec<Search> {
        let mut out = Vec::new();
        self.acquire_searches_into(width, height, &mut out);
        out
    }

    /// [`Detector::acquire_searches`] into `out` (cleared first).
    pub fn acquire_searches_into(&self, width: usize, height: usize, out: &mut Vec<Search>) {
        out.clear();
        let (band_lo, band_hi) = self.radius_band.unwrap_or((0.0, f32::INFINITY));
        let r_min = self.cfg.min_radius_px.max(band_lo);
        let r_max = (width.min(height) as f32 * self.cfg.max_radius_frac)
            .min(band_hi)
            .max(r_min + 1.0);
        let rw = self.cfg.acquire_min_radius_work;
        let by_width = width.div_ceil(self.cfg.acquire_max_width).max(1);
        let mut step = by_width.max((r_min / rw).floor().max(1.0) as usize);
        loop {
            let lo = r_min.max(rw * step as f32);
            let hi = r_max.min(4.0 * rw * step as f32 + step as f32);
            if lo < hi {
                out.push(Search {
                    rect: Rect::full(width, height),
                    step,
                    r_min: lo,
                    r_max: hi,
                    max_candidates: self.cfg.max_candidates,
                    seeded: step == 1 && self.cfg.seed_fine_pass,
                });
            }
            if hi >= r_max || width / step < 16 || height / step < 16 {
                break;
            }
            step *= 2;
        }
    }

    /// The search that follows a ball predicted at `(x, y)` with radius `r`: a window reaching `margin`
    /// beyond the ball, subsampled so the ball has about `track_radius_work` working pixels of radius.
    pub fn track_search(
        &self,
        width: usize,
        height: usize,
        x: f32,
        y: f32,
        r: f32,
        margin: f32,
    ) -> Option<Search> {
        let step = (r / self.cfg.track_radius_work).round().max(1.0) as usize;
        let rect = Rect::around(x, y, 1.9 * r + margin + 2.0 * step as f32, width, height)?;
        let (lo, hi) = self.radius_band.unwrap_or((0.0, f32::INFINITY));
        let r_min = (0.6 * r).max(self.cfg.min_radius_px * 0.75).max(lo);
        Some(Search {
            rect,
            step,
            r_min,
            r_max: (1.5 * r + 2.0).min(hi).max(r_min + 1.0),
            max_candidates: self.cfg.track_candidates,
            seeded: false,
        })
    }

    /// The ball in the frame, or `None`: the most likely candidate of a whole-frame search when its
    /// `p_ball` reaches the verifier's operating point at its size ([`Verifier::bar`]).
    pub fn detect(&mut self, img: &Image, probe: &mut dyn Probe) -> Option<Circle> {
        let mut searches = std::mem::take(&mut self.scratch.searches);
        self.acquire_searches_into(img.width, img.height, &mut searches);
        let bar = self.verifier.bar();
        let found = self.detect_in(img, &searches, probe);
        self.scratch.searches = searches;
        found.filter(|c| c.p_ball as f64 >= bar.for_radius(c.r))
    }

    /// The most likely candidate found by these searches, refined and verified, whatever its
    /// `p_ball` (the caller sets the bar: see [`crate::tracking`]), or `None` when there is none.
    pub fn detect_in(
        &mut self,
        img: &Image,
        searches: &[Search],
        probe: &mut dyn Probe,
    ) -> Option<Circle> {
        let mut scored = std::mem::take(&mut self.scratch.scored);
        self.candidates_into(img, searches, probe, &mut scored);
        let bar = self.verifier.bar();
        let accepted = |c: &Circle| c.p_ball as f64 >= bar.for_radius(c.r);
        let best = most_likely(scored.iter().map(|s| s.circle), accepted);
        self.scratch.scored = scored;
        best
    }

    /// Every candidate these searches find, refined at full resolution and verified: the
    /// `max_refine` best-ranked circles of the passes, each with its features and `p_ball`.
    pub fn candidates(
        &mut self,
        img: &Image,
        searches: &[Search],
        probe: &mut dyn Probe,
    ) -> Vec<Scored> {
        let mut out = Vec::new();
        self.candidates_into(img, searches, probe, &mut out);
        out
    }

    /// [`Detector::candidates`] into `out` (cleared first).
    pub fn candidates_into(
        &mut self,
        img: &Image,
        searches: &[Search],
        probe: &mut dyn Probe,
        out: &mut Vec<Scored>,
    ) {
        out.clear();
        let whole = Rect::full(img.width, img.height);
        if self.cfg.light_correction && searches.iter().any(|s| s.rect == whole) {
            probe.stage(Stage::Classify);
            self.correct_light(img);
        }
        let mut coarse = std::mem::take(&mut self.scratch.coarse);
        coarse.clear();
        // A seeded pass runs last, on the half-resolution mask of the pass that has it (the
        // step-2 pass over the same rectangle), its candidates put back where its pass stands.
        let seeded = searches.iter().position(|s| s.seeded);
        let lender = seeded.and_then(|k| seed::mask_lender(searches, &searches[k]));
        let mut at = 0;
        self.seed.forget_mask();
        for (i, s) in searches.iter().enumerate() {
            if Some(i) == seeded {
                at = coarse.len();
                continue;
            }
            self.pass_into(img, s, 0, probe, &mut coarse);
            if Some(i) == lender {
                self.seed.borrow_mask(&self.raw, s);
            }
        }
        if let Some(k) = seeded {
            let before = coarse.len();
            self.seeded_pass_into(img, &searches[k], probe, &mut coarse);
            let added = coarse.len() - before;
            coarse[at..].rotate_right(added);
        }
        self.score_into(img, &mut coarse, probe, out);
        self.scratch.coarse = coarse;
        probe.end();
    }

    /// The `max_refine` best-ranked of the passes' candidates `coarse`, refined at full resolution
    /// and verified, into `out`.
    fn score_into(
        &mut self,
        img: &Image,
        coarse: &mut Vec<Candidate>,
        probe: &mut dyn Probe,
        out: &mut Vec<Scored>,
    ) {
        let keep = self.rank_best_first(coarse);
        let classifier = self.active();
        let space = img.format.colour_space();
        let table = classifier.table(space);
        let confirm = classifier.confirm_table(space);
        probe.stage(Stage::Refine);
        for (k, c) in coarse[..keep].iter().enumerate() {
            let Some(v) = self.verify(img, table, c.circle, &c.search, probe) else {
                continue;
            };
            let alike = alike_nearby(coarse, k);
            let features = self.features(img, table, confirm, &v, c.search.step, alike);
            let circle = Circle {
                p_ball: self.verifier.p_ball(&features),
                ..v
            };
            out.push(Scored { circle, features });
        }
        coarse.truncate(keep);
    }

    /// Moves the `max_refine` best-ranked candidates to the front, best first, in the order they
    /// were found where ranks tie (a stable selection, allocating nothing); returns how many.
    fn rank_best_first(&self, coarse: &mut [Candidate]) -> usize {
        let keep = self.cfg.max_refine.min(coarse.len());
        for k in 0..keep {
            let mut best = k;
            for i in k + 1..coarse.len() {
                if self.rank(&coarse[i].circle) > self.rank(&coarse[best].circle) {
                    best = i;
                }
            }
            coarse[k..=best].rotate_right(1);
        }
        keep
    }

    /// The verifier's features of a refined candidate.
    fn features(
        &self,
        img: &Image,
        table: &ColourTable,
        confirm: Option<&ColourTable>,
        c: &Circle,
        step: usize,
        alike: usize,
    ) -> Features {
        let at = (c.x, c.y);
        let inside = RegionColour::of(img, table, confirm, at, 0.0, 0.7 * c.r);
        let ring = RegionColour::of(img, table, confirm, at, 1.3 * c.r, 1.8 * c.r);
        let e = Evidence {
            x: c.x,
            y: c.y,
            r: c.r,
            step,
            fill: c.fill,
            ring: c.ring,
            coverage: c.coverage,
            support: c.support,
            purity: c.purity,
            roundness: c.roundness,
            score: c.score,
            warm: self.correction.warm,
            gain: self.correction.gain,
            alike,
        };
        Features::of(&e, &inside, &ring, img.width, img.height)
    }

    /// Refines a candidate at full resolution. When it fails the checks and its boundary lies where
    /// the colour falls to half its inside value rather than at the model's zero, the ball may touch
    /// a less pink neighbour that the mask merged with it (a hand, a face), and the coarse evidence was
    /// measured on that merged blob: the neighbourhood is searched again on a mask cut at that level,
    /// and the candidate is judged on what that search finds there. `None` when the re-search finds
    /// no circle at the spot.
    fn verify(
        &mut self,
        img: &Image,
        table: &ColourTable,
        c: Circle,
        search: &Search,
        probe: &mut dyn Probe,
    ) -> Option<Circle> {
        let Some(rf) = refine_radial(img, table, &c) else {
            return Some(Circle {
                roundness: 0.0,
                ..c
            });
        };
        let refined = |evidence: Circle| Circle {
            x: rf.x,
            y: rf.y,
            r: rf.r,
            roundness: rf.roundness,
            ..evidence
        };
        let first = refined(c);
        // Worth a second search only when the rays found a round edge at that level.
        let Some(level) = rf
            .level
            .filter(|_| rf.roundness >= self.cfg.min_coverage && !self.accept(&first))
        else {
            return Some(first);
        };
        let step = search.step;
        let local = Search {
            rect: Rect::around(
                rf.x,
                rf.y,
                2.0 * rf.r + 3.0 * step as f32,
                img.width,
                img.height,
            )?,
            step,
            r_min: (0.7 * rf.r).max(step as f32),
            r_max: 1.3 * rf.r + step as f32,
            max_candidates: 2,
            seeded: false,
        };
        let level = (level * SCORE_SCALE as f32).clamp(0.0, 126.0) as i8;
        let mut found = std::mem::take(&mut self.scratch.local);
        found.clear();
        self.pass_into(img, &local, level, probe, &mut found);
        probe.stage(Stage::Refine);
        let k = found
            .iter()
            .map(|k| k.circle)
            .filter(|k| (k.x - rf.x).hypot(k.y - rf.y) <= 0.3 * rf.r)
            .max_by(|a, b| self.rank(a).total_cmp(&self.rank(b)));
        self.scratch.local = found;
        let k = k?;
        // The working-resolution edges still see the neighbour where it is nearly as pink as the
        // half level; the full-resolution rays, which found the edge against it, count as well.
        let coverage = k.coverage.max(rf.roundness);
        let purity = k.purity.max(rf.agreement);
        Some(refined(Circle {
            coverage,
            purity,
            score: self.confidence(k.support, coverage, k.fill, k.pinkness, purity),
            ..k
        }))
    }

    /// The overall confidence of a circle: the product of its supporting-edge density (capped at
    /// one), angular coverage, fill, edge purity and the pinkness factor `p / (p + full_pinkness)`.
    fn confidence(
        &self,
        support: f32,
        coverage: f32,
        fill: f32,
        pinkness: f32,
        purity: f32,
    ) -> f32 {
        let pink = pinkness / (pinkness + self.cfg.full_pinkness);
        support.min(1.0) * coverage * fill * pink * purity
    }

    /// The order in which candidates are preferred: confidence, with a mild prior for larger balls
    /// (more pixels of evidence), `r / (r + 4 px)`.
    fn rank(&self, c: &Circle) -> f32 {
        c.score * c.r / (c.r + 4.0)
    }

    fn accept(&self, c: &Circle) -> bool {
        c.coverage >= self.cfg.min_coverage
            && c.fill >= self.cfg.min_fill
            && c.ring <= self.cfg.max_ring
            && c.pinkness >= self.cfg.min_pinkness
            && c.score >= self.cfg.min_confidence
    }

    /// One pass of the pipeline over `search`: every candidate circle with its checks, loosely filtered.
    /// The mask is the model's classes at `level` 0, else the pixels whose decision value (in
    /// [`SCORE_SCALE`] units) exceeds `level`.
    /// The candidates are added to `out`.
    fn pass_into(
        &mut self,
        img: &Image,
        search: &Search,
        level: i8,
        probe: &mut dyn Probe,
        out: &mut Vec<Candidate>,
    ) {
        if !self.fits_of(img, search, level, probe) {
            return;
        }
        let classifier = self.active();
        let table = classifier.table(img.format.colour_space());
        for i in 0..self.scratch.fits.len() {
            let fit = self.scratch.fits[i];
            if let Some(circle) = self.check_fit(img, table, search, &fit) {
                out.push(Candidate {
                    circle,
                    search: *search,
                    votes: self.scratch.fit_votes[i],
                });
            }
        }
        probe.end();
    }

    /// The first part of a pass: the mask, its edges and the circles fitted to them
    /// (`scratch.fits`, working pixels of `search`). False, with nothing done, when the search's
    /// working image is too small.
    fn fits_of(&mut self, img: &Image, search: &Search, level: i8, probe: &mut dyn Probe) -> bool {
        self.scratch.fits.clear();
        self.scratch.fit_votes.clear();
        let step = search.step.max(1);
        let rect = search.rect;
        let (ww, wh) = (rect.w.div_ceil(step), rect.h.div_ceil(step));
        if ww < 3 || wh < 3 {
            return false;
        }
        probe.stage(Stage::Classify);
        let classifier = self.active();
        let space = img.format.colour_space();
        let table = classifier.table(space);
        if level == 0 {
            let mask = self.mask_table(space);
            classify_into(
                img,
                rect,
                step,
                mask.as_deref().unwrap_or(table),
                &mut self.raw,
            );
        } else {
            classify_above_into(img, rect, step, table, level, &mut self.raw);
        }
        probe.stage(Stage::Morphology);
        let r_min_w = search.r_min / step as f32;
        let r_max_w = search.r_max / step as f32;
        let scale = img.width as f32 / self.cfg.kernel_ref_width / step as f32;
        let k_close = odd_at_most(self.cfg.close_px * scale, 2.0 * r_min_w + 1.0);
        let k_open = odd_at_most(self.cfg.open_px * scale, 1.2 * r_min_w);
        self.packed.clone_from(&self.raw);
        bit_close_open(&mut self.packed, k_close, k_open, &mut self.morph);
        probe.stage(Stage::Blur);
        blur_bits_into(
            &self.packed,
            &mut self.blurred,
            &mut self.tmp16,
            &mut self.spans,
            &mut self.scratch.hspans,
        );
        probe.stage(Stage::Hough);
        edges_into(
            &self.blurred,
            &self.spans,
            &mut self.edges,
            self.cfg.edge_min_mag,
        );
        let (rlo, rhi) = (
            r_min_w.max(1.0).floor() as usize,
            r_max_w.ceil().max(2.0) as usize,
        );
        vote_into(&self.edges, ww, wh, rlo, rhi, &mut self.acc);
        let min_votes = (std::f32::consts::TAU * r_min_w.max(1.0) * 0.3) as u32;
        peaks_into(
            &self.acc,
            search.max_candidates,
            min_votes,
            r_min_w.max(1.5),
            &mut self.scratch.hough,
            &mut self.scratch.peaks,
        );
        for i in 0..self.scratch.peaks.len() {
            let p = self.scratch.peaks[i];
            let (r_lo, hough) = (r_min_w.max(1.0), &mut self.scratch.hough);
            if let Some(fit) = fit_circle_with(&self.edges, (p.x, p.y), r_lo, r_max_w, hough) {
                self.scratch.fits.push(fit);
                self.scratch.fit_votes.push(p.votes);
            }
        }
        true
    }

    /// The loose checks of a circle fitted in a pass (working pixels), cheapest first; the circle in
    /// full-frame pixels with its evidence, or `None` when it clearly fails one.
    fn check_fit(
        &self,
        img: &Image,
        table: &ColourTable,
        search: &Search,
        fit: &CircleFit,
    ) -> Option<Circle> {
        let (step, rect) = (search.step.max(1), search.rect);
        let space = img.format.colour_space();
        if fit.coverage < self.cfg.min_coverage * 0.8 {
            return None;
        }
        let (fill, ring) = fill_and_ring(&self.raw, fit.x, fit.y, fit.r);
        if ring > self.cfg.max_ring {
            return None;
        }
        let x = rect.x as f32 + fit.x * step as f32;
        let y = rect.y as f32 + fit.y * step as f32;
        let r = fit.r * step as f32;
        let inside = inside_colour(img, table, x, y, 0.7 * r);
        // Glare or overexposure inside the ball is not ball-coloured, but it is the ball.
        let fill = (fill + inside.highlight).min(1.0);
        let pinkness = inside.mean;
        if fill < 0.8 * self.cfg.min_fill || pinkness < self.cfg.min_pinkness {
            return None;
        }
        // The edges of glare inside the ball are the ball's too: those within 0.8 r whose outer
        // side (against their gradient, which points into the mask) is a highlight.
        let glare = |e: &Edge| {
            let (ex, ey) = (e.x as f32 - fit.x, e.y as f32 - fit.y);
            if inside.highlight == 0.0 || ex * ex + ey * ey > 0.64 * fit.r * fit.r {
                return false;
            }
            let g = (e.gx as f32).hypot(e.gy as f32).max(1.0);
            let (hx, hy) = (
                rect.x as f32 + (e.x as f32 - 1.5 * e.gx as f32 / g) * step as f32,
                rect.y as f32 + (e.y as f32 - 1.5 * e.gy as f32 / g) * step as f32,
            );
            hx >= 0.0 && hy >= 0.0 && space.is_highlight(img.channels(hx as usize, hy as usize))
        };
        let purity = edge_purity(&self.edges, fit.x, fit.y, fit.r, glare);
        Some(Circle {
            x,
            y,
            r,
            score: self.confidence(fit.support, fit.coverage, fill, pinkness, purity),
            support: fit.support,
            coverage: fit.coverage,
            fill,
            ring,
            pinkness,
            purity,
            roundness: 1.0,
            p_ball: 0.0,
        })
    }
}

/// Ball-coloured fraction of the working mask inside 0.7 r, and in the ring 1.3 r .. 1.8 r
/// (pixels outside the mask count as background).
fn fill_and_ring(mask: &BitPlane, cx: f32, cy: f32, r: f32) -> (f32, f32) {
    let (mut fin, mut nin, mut fout, mut nout) = (0u32, 0u32, 0u32, 0u32);
    let (ri, ro0, ro1) = (0.7 * r, 1.3 * r, 1.8 * r);
    let x0 = (cx - ro1).floor() as isize;
    let x1 = (cx + ro1).ceil() as isize;
    let y0 = (cy - ro1).floor() as isize;
    let y1 = (cy + ro1).ceil() as isize;
    let (ri2, ro02, ro12) = (ri * ri, ro0 * ro0, ro1 * ro1);
    // At most about 40 x 40 samples, whatever the radius.
    let stride = ((x1 - x0) as usize / 24).max(1);
    for y in (y0..=y1).step_by(stride) {
        let dy = y as f32 - cy;
        for x in (x0..=x1).step_by(stride) {
            let dx = x as f32 - cx;
            let d2 = dx * dx + dy * dy;
            let inside = x >= 0 && y >= 0 && (x as usize) < mask.w && (y as usize) < mask.h;
            let v = if inside {
                mask.get(x as usize, y as usize) as u32
            } else {
                0
            };
            if d2 <= ri2 {
                fin += v;
                nin += 1;
            } else if d2 >= ro02 && d2 <= ro12 {
                fout += v;
                nout += 1;
            }
        }
    }
    let f = |a: u32, n: u32| if n == 0 { 0.0 } else { a as f32 / n as f32 };
    (f(fin, nin), f(fout, nout))
}

/// The colour inside a circle, from up to about 150 full-resolution pixels.
struct Inside {
    /// The mean SVM decision value of the pixels that are not highlights (0 when all are).
    mean: f32,
    /// The fraction of the pixels that are highlights ([`ColourSpace::is_highlight`]).
    highlight: f32,
}

/// The colour inside radius `ri` of a centre ([`Inside`]).
fn inside_colour(img: &Image, table: &ColourTable, cx: f32, cy: f32, ri: f32) -> Inside {
    let space = img.format.colour_space();
    let stride = ((2.0 * ri) / 12.0).floor().max(1.0);
    let (mut sum, mut n, mut lit) = (0i32, 0i32, 0i32);
    let mut y = cy - ri;
    while y <= cy + ri {
        let mut x = cx - ri;
        while x <= cx + ri {
            let d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
            if d2 <= ri * ri
                && x >= 0.0
                && y >= 0.0
                && (x as usize) < img.width
                && (y as usize) < img.height
            {
                let c = img.channels((x + 0.5) as usize, (y + 0.5) as usize);
                if space.is_highlight(c) {
                    lit += 1;
                } else {
                    sum += table.score(c[0], c[1], c[2]) as i32;
                    n += 1;
                }
            }
            x += stride;
        }
        y += stride;
    }
    Inside {
        mean: match n {
            0 => 0.0,
            _ => (sum as f64 / n as f64 / SCORE_SCALE) as f32,
        },
        highlight: match n + lit {
            0 => 0.0,
            _ => lit as f32 / (n + lit) as f32,
        },
    }
}

#[cfg(test)]
mod detect_tests {
    use super::*;
    use crate::vision::image::PixelFormat;
    use crate::vision::svm::default_model;

    /// The 2015 model's decision values for these colours: ball 3.2, skin 0.8, shirt -1.8.
    const BALL: [u8; 3] = [176, 105, 140];
    const SKIN: [u8; 3] = [118, 96, 108];
    const SHIRT: [u8; 3] = [66, 74, 100];

    /// A ball held up to a face: a disc with a block of skin (hands) over its lower part reaching
    /// well beyond it, and a skin block (a face) touching it from above.
    pub(super) fn held_ball(cx: f32, cy: f32, r: f32) -> Image {
        let (w, h) = (240, 200);
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 - cx, y as f32 - cy);
                let face = (-0.5 * r..1.1 * r).contains(&dx) && (-3.0 * r..-0.75 * r).contains(&dy);
                let hands = face || (dy > 0.7 * r && dx.abs() < 2.2 * r);
                let c = if hands {
                    SKIN
                } else if dx * dx + dy * dy <= r * r {
                    BALL
                } else {
                    SHIRT
                };
                rgb.extend_from_slice(&c);
            }
        }
        Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap()
    }

    /// A ball before a wall of grey steps under light that scales red, green and blue by `light`.
    fn lit_ball(light: [f32; 3]) -> Image {
        let (w, h, r) = (200, 150, 18.0);
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let v = 50.0 + 170.0 * ((x / 20) as f32 / 9.0);
                let (dx, dy) = (x as f32 - 120.0, y as f32 - 70.0);
                let c = match dx * dx + dy * dy <= r * r {
                    true => [200.0, 80.0, 130.0],
                    false => [v, v, v],
                };
                rgb.extend((0..3).map(|k| (c[k] * light[k]).round().min(255.0) as u8));
            }
        }
        Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap()
    }

    #[test]
    fn a_ball_under_warm_light_is_found_only_with_light_correction() {
        let tungsten = [1.08, 0.95, 0.78];
        let with = DetectorConfig::default();
        assert!(with.light_correction, "light correction is on by default");
        let without = DetectorConfig {
            light_correction: false,
            ..with.clone()
        };
        let found = |cfg: &DetectorConfig, img: &Image| {
            let mut det = Detector::new(cfg.clone(), Classifier::bundled());
            let c = det.detect(img, &mut NoProbe);
            (
                c.filter(|c| (c.x - 120.0).hypot(c.y - 70.0) < 1.5),
                det.correction(),
            )
        };
        let daylight = lit_ball([1.0, 1.0, 1.0]);
        let warm = lit_ball(tungsten);
        assert_eq!(
            found(&with, &daylight).1,
            Correction::NONE,
            "daylight is left alone"
        );
        assert!(found(&with, &daylight).0.is_some(), "ball in daylight");
        assert!(found(&without, &daylight).0.is_some(), "ball in daylight");
        assert!(
            found(&without, &warm).0.is_none(),
            "the 2015 model must lose this ball under warm light, or the test tests nothing"
        );
        let (ball, c) = found(&with, &warm);
        assert!(c.warm >= 2, "cast ln(1.08 / 0.78) = 0.33 read as {c:?}");
        assert!(
            ball.is_some(),
            "ball under warm light with light correction"
        );
    }

    #[test]
    fn with_deferred_corrections_a_variant_is_asked_for_and_used_once_compiled() {
        let mut classifier = Classifier::bundled();
        let compiler = classifier.defer_corrections();
        let mut det = Detector::new(DetectorConfig::default(), classifier);
        let warm = lit_ball([1.08, 0.95, 0.78]);
        assert_eq!(det.detect(&warm, &mut NoProbe), None, "not yet corrected");
        assert_eq!(det.correction(), Correction::NONE);
        let asked: Vec<Correction> = det.take_wanted_corrections().into_iter().collect();
        assert_eq!(asked.len(), 1, "{asked:?}");
        assert!(asked[0].warm >= 2, "{asked:?}");
        assert!(
            det.take_wanted_corrections().is_empty(),
            "a wanted correction is taken once"
        );
        compiler
            .corrected(asked[0])
            .prepare(warm.format.colour_space());
        assert!(
            det.detect(&warm, &mut NoProbe).is_some(),
            "found once compiled"
        );
        assert_eq!(det.correction(), asked[0]);
    }

    #[test]
    fn a_ball_merged_with_less_pink_skin_is_found_at_its_own_edge() {
        let table = ColourTable::build(&default_model(), ColourSpace::Rgb);
        let img = held_ball(110.0, 80.0, 20.0);
        assert!(
            table.is_ball(SKIN[0], SKIN[1], SKIN[2]),
            "skin must fool the model here"
        );
        let mut det = Detector::new(DetectorConfig::default(), Classifier::new(default_model()));
        let c = det
            .detect(&img, &mut NoProbe)
            .expect("the held ball is found");
        assert!(
            (c.x - 110.0).abs() <= 1.5 && (c.y - 80.0).abs() <= 1.5,
            "{c:?}"
        );
        assert!((c.r - 20.0).abs() <= 2.0, "{c:?}");
    }

    #[test]
    fn a_veto_level_that_is_not_a_number_is_refused_by_name() {
        let cfg = DetectorConfig {
            mask_confirm_below: f32::NAN,
            ..DetectorConfig::default()
        };
        let e = cfg.validate().unwrap_err();
        let field = "mask_confirm_below";
        assert!(
            matches!(e, DetectorConfigError::Range { field: f, .. } if f == field),
            "{e}"
        );
        assert!(e.to_string().contains("detector.mask_confirm_below"), "{e}");
        assert_eq!(DetectorConfig::default().validate(), Ok(()));
    }

    #[test]
    fn a_radius_floor_beyond_any_frame_is_refused_by_name() {
        for (v, ok) in [
            (MAX_MIN_RADIUS_PX, true),
            (1000.5, false),
            (f32::INFINITY, false),
        ] {
            let cfg = DetectorConfig {
                min_radius_px: v,
                ..DetectorConfig::default()
            };
            match cfg.validate() {
                Ok(()) => assert!(ok, "{v} taken"),
                Err(e) => {
                    assert!(!ok, "{v}: {e}");
                    assert!(e.to_string().contains("detector.min_radius_px"), "{e}");
                }
            }
        }
    }

    #[test]
    fn an_overexposed_ball_with_glare_over_most_of_its_inside_is_found() {
        let (w, h, cx, cy, r) = (200usize, 160usize, 96.0f32, 84.0f32, 24.0f32);
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let d = (x as f32 - cx).hypot(y as f32 - cy);
                let c = match d {
                    d if d <= 0.65 * r => [250, 244, 250],
                    d if d <= r => BALL,
                    _ => SHIRT,
                };
                rgb.extend_from_slice(&c);
            }
        }
        let img = Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap();
        let mut det = Detector::new(DetectorConfig::default(), Classifier::bundled());
        let c = det.detect(&img, &mut NoProbe).expect("the ball with glare");
        assert!((c.x - cx).abs() <= 1.5 && (c.y - cy).abs() <= 1.5, "{c:?}");
        assert!((c.r - r).abs() <= 2.0, "{c:?}");
        // The same frame without the ball's colour around the glare: a white disc is no ball.
        let white: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                match (x - cx).hypot(y - cy) <= r {
                    true => [250, 244, 250],
                    false => SHIRT,
                }
            })
            .collect();
        let img = Image::from_raw(w, h, PixelFormat::Rgb24, white).unwrap();
        assert_eq!(det.detect(&img, &mut NoProbe), None);
    }

    #[test]
    fn a_ball_on_plain_background_is_refined_at_the_model_zero() {
        let table = ColourTable::build(&default_model(), ColourSpace::Rgb);
        // No hands: the skin block is moved out of the frame.
        let img = held_ball(110.0, 80.0, 20.0);
        let mut plain = img.clone();
        for y in 0..plain.height {
            for x in 0..plain.width {
                let (dx, dy) = (x as f32 - 110.0, y as f32 - 80.0);
                let c = if dx * dx + dy * dy <= 400.0 {
                    BALL
                } else {
                    SHIRT
                };
                let i = (y * plain.width + x) * 3;
                plain.data[i..i + 3].copy_from_slice(&c);
            }
        }
        let mut det = Detector::new(DetectorConfig::default(), Classifier::new(default_model()));
        let c = det.detect(&plain, &mut NoProbe).expect("found");
        let rf = refine_radial(&plain, &table, &c).expect("refined");
        assert_eq!(rf.level, None, "{rf:?}");
        assert!((rf.r - 20.0).abs() <= 1.0 && rf.roundness > 0.9, "{rf:?}");
    }
}

#[cfg(test)]
mod confirm_tests {
    use super::detect_tests::held_ball;
    use super::*;
    use crate::vision::image::PixelFormat;
    use crate::vision::svm::default_model;

    fn disc(colour: [u8; 3]) -> Image {
        let (w, h) = (160, 120);
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 - 80.0, y as f32 - 60.0);
                let c = if dx * dx + dy * dy <= 400.0 {
                    colour
                } else {
                    [66, 74, 100]
                };
                rgb.extend_from_slice(&c);
            }
        }
        Image::from_raw(w, h, PixelFormat::Rgb24, rgb).unwrap()
    }

    #[test]
    fn the_mask_leaves_out_what_the_confirming_model_calls_background() {
        let img = held_ball(110.0, 80.0, 20.0);
        let search = Search {
            rect: Rect {
                x: 0,
                y: 0,
                w: img.width,
                h: img.height,
            },
            step: 1,
            r_min: 5.0,
            r_max: 60.0,
            max_candidates: 4,
            seeded: false,
        };
        let mask_at = |cfg: DetectorConfig, x: usize, y: usize| {
            let mut det = Detector::new(cfg, Classifier::bundled());
            det.pass_into(&img, &search, 0, &mut NoProbe, &mut Vec::new());
            det.raw.get(x, y)
        };
        let (ball, hand) = ((110, 80), (110, 110));
        let cfg = DetectorConfig::default();
        assert!(
            mask_at(cfg.clone(), ball.0, ball.1),
            "the ball is in the mask"
        );
        assert!(!mask_at(cfg, hand.0, hand.1), "the hand is not");
        let off = DetectorConfig {
            mask_confirm_below: -1000.0,
            ..DetectorConfig::default()
        };
        assert!(
            mask_at(off, hand.0, hand.1),
            "without the veto the 2015 model's hand is in it"
        );
    }

    #[test]
    fn the_confirming_model_refuses_a_round_patch_of_skin_and_keeps_the_ball() {
        let skin = disc([118, 96, 108]);
        let ball = disc([176, 105, 140]);
        // The mask's own veto off, so it is the check of the found circle that refuses the skin; and
        // no light correction: in this scene without white the skin is the brightest grey.
        let cfg = DetectorConfig {
            mask_confirm_below: -1000.0,
            light_correction: false,
            ..DetectorConfig::default()
        };
        // A verifier that takes every circle, so that what refuses the skin is the confirming model
        // and not the verifier's other evidence (which, trained on real clutter, refuses it too).
        let takes_all = Verifier {
            weights: vec![0.0; Verifier::bundled().weights.len()],
            bias: 20.0,
            ..Verifier::bundled()
        };
        let mut alone =
            Detector::new(cfg.clone(), Classifier::new(default_model())).with_verifier(takes_all);
        assert!(
            alone.detect(&skin, &mut NoProbe).is_some(),
            "the 2015 model alone takes the skin disc for a ball"
        );
        // The bundled verifier with the confirming model's evidence alone.
        let b = Verifier::bundled();
        let mut confirm_only = Verifier {
            weights: vec![0.0; b.weights.len()],
            ..b.clone()
        };
        let k = b.features.iter().position(|f| f == "confirm").unwrap();
        confirm_only.weights[k] = b.weights[k];
        let mut confirmed = Detector::new(cfg, Classifier::bundled()).with_verifier(confirm_only);
        assert_eq!(confirmed.detect(&skin, &mut NoProbe), None);
        let c = confirmed.detect(&ball, &mut NoProbe).expect("the ball");
        assert!(
            (c.x - 80.0).abs() < 1.0 && (c.y - 60.0).abs() < 1.0,
            "{c:?}"
        );
    }
}

#[cfg(test)]
mod answer_tests {
    use super::*;

    fn circle(x: f32, r: f32, roundness: f32, p_ball: f32) -> Circle {
        Circle {
            x,
            y: 100.0,
            r,
            score: 0.5,
            support: 1.0,
            coverage: 0.9,
            fill: 1.0,
            ring: 0.0,
            pinkness: 1.9,
            purity: 0.8,
            roundness,
            p_ball,
        }
    }

    #[test]
    fn an_unrefined_coarse_circle_gives_way_to_a_refined_one_on_the_same_ball() {
        // The bundled sample's frame 0: a coarse pass's 29.5 px circle whose refinement was refused,
        // a hair more likely than the refined 22 px circles of the finer passes.
        let coarse = circle(332.6, 29.5, 0.0, 0.9999);
        let fine = circle(330.5, 22.0, 0.79, 0.9997);
        let sure = |c: &Circle| c.p_ball >= 0.3;
        let got = most_likely([coarse, fine].into_iter(), sure).unwrap();
        assert_eq!(got.r, 22.0);
        // Elsewhere in the frame a refined circle is another ball: the coarse one stands.
        let far = circle(500.0, 22.0, 0.79, 0.9);
        assert_eq!(
            most_likely([coarse, far].into_iter(), sure).unwrap().r,
            29.5
        );
        // A refined circle the verifier would not report on its own does not replace it either.
        let doubted = circle(331.0, 4.1, 0.56, 0.2);
        assert_eq!(
            most_likely([coarse, doubted].into_iter(), sure).unwrap().r,
            29.5
        );
        assert_eq!(most_likely(std::iter::empty(), sure), None);
    }
}
