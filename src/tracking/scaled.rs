//! ACQUIRE on a frame decoded at a reduced scale ([`Detector::detect_in_scaled`]): the tracker's
//! side of it.

use super::{TrackResult, TrackState, Tracker};
use crate::frames::{DecodeRequest, Frame, Scaled};
use crate::vision::detect::{Detector, FullRes, Probe, Stage};
use crate::vision::image::{Image, Rect};

impl Tracker {
    /// The scale ACQUIRE can decode a `width` x `height` frame at: the largest of 1, 2, 4 and 8
    /// that divides every step of its whole-frame search.
    pub fn acquire_scale(&self, width: usize, height: usize) -> usize {
        let mut searches = Vec::new();
        self.det
            .acquire_searches_into(width.max(1), height.max(1), &mut searches);
        crate::vision::detect::Detector::scale_for(&searches)
    }

    /// The size the frames will have, px (a camera's mode), so that the first frame's
    /// [`Tracker::request`] is planned for it as the later ones are; each stepped frame's own size
    /// replaces it.
    pub fn expect_frame_size(&mut self, width: usize, height: usize) {
        self.frame_size = (width > 0 && height > 0).then_some((width, height));
    }

    /// What the tracker wants decoded of the next frame, planned from its state and the size of
    /// the last frame it stepped: its window in TRACK and LOST; in ACQUIRE with `scale_ok`, the
    /// scale and the rows its search can be decoded at ([`Tracker::acquire_decode`]). Before the
    /// first frame nothing is known of the frame, its size included: the whole of it. Reuses the
    /// tracker's search buffer: nothing is allocated once it has grown.
    pub fn request(&mut self, scale_ok: bool) -> DecodeRequest {
        let Some((width, height)) = self.frame_size else {
            return DecodeRequest::WHOLE;
        };
        let region = self.next_region(width, height);
        let (mut scale, mut rows) = (1, None);
        if scale_ok && region.is_none() && self.state() == TrackState::Acquire {
            (scale, rows) = self.acquire_decode(width, height);
        }
        DecodeRequest {
            region,
            scale,
            rows,
        }
    }

    /// How the next ACQUIRE frame of `w` x `h` can be decoded when its search runs on a DCT-scaled
    /// copy: the scale, and the rows its search reads (`None`: all of them), from the sweep's
    /// frame it will search ([`Detector::acquire_sweep_into`]). Allocates nothing once the search
    /// buffer has grown.
    fn acquire_decode(&mut self, w: usize, h: usize) -> (usize, Option<(usize, usize)>) {
        let mut searches = std::mem::take(&mut self.searches);
        self.det.acquire_sweep_into(w, h, self.band, &mut searches);
        let scale = Detector::scale_for(&searches);
        let mut rows = rows_searched(&searches, Rect::full(w, h));
        if scale == 1 {
            rows = widened_by_reach(rows, &searches, h);
        }
        self.searches = searches;
        let all = rows.y == 0 && rows.h == h;
        (scale, (!all).then_some((rows.y, rows.y + rows.h)))
    }

    /// The searches of the sweep's current frame ([`Detector::acquire_sweep_into`]) of a frame
    /// decoded only in the rows `y0..y1` (at a reduced scale, or at full resolution in the rows
    /// [`Tracker::acquire_decode`] asked for), kept to those rows; a search with none there is
    /// dropped.
    pub(super) fn sweep_rows_into(
        &self,
        width: usize,
        height: usize,
        rows: (usize, usize),
        out: &mut Vec<crate::vision::detect::Search>,
    ) {
        self.det.acquire_sweep_into(width, height, self.band, out);
        out.iter_mut().for_each(|s| clip_rows(&mut s.rect, rows));
        out.retain(|s| s.rect.h > 0);
    }

    /// The one per-frame step: tracks `frame`, decoded as the last [`Tracker::request`] asked
    /// where its source could. `full` is the source's [`crate::frames::FrameSource::full_res`]: a frame decoded at
    /// a reduced scale is searched on that copy, with its full resolution decoded where the
    /// candidates need it; any other frame is searched as it is.
    pub fn step(
        &mut self,
        frame: &Frame,
        full: Option<&mut dyn FullRes>,
        probe: &mut dyn Probe,
    ) -> TrackResult {
        let res = match (frame.scaled, full) {
            (Some(s), Some(full)) => {
                self.frame_size = Some((s.width, s.height));
                self.process_scaled_at(&frame.image, s, full, frame.t_us, probe)
            }
            _ => {
                self.frame_size = Some((frame.image.width, frame.image.height));
                self.process_at(&frame.image, frame.valid, frame.t_us, probe)
            }
        };
        if let Some((width, height)) = self.frame_size {
            self.plan_cue_search(width, height);
        }
        res
    }

    /// `process_at` for a frame decoded at a reduced scale (`copy`, holding the rows
    /// `scaled` says), whose full resolution `frame` decodes where asked. In ACQUIRE the sweep's
    /// next frame of the whole-frame search ([`Detector::acquire_sweep_into`]) runs on the copy and
    /// decodes only its candidates' regions; a frame that saw a weak candidate searches the same
    /// band once more, to confirm it. In any other state the window needs the frame itself, which
    /// is then decoded whole and processed as usual.
    fn process_scaled_at(
        &mut self,
        copy: &Image,
        scaled: Scaled,
        frame: &mut dyn FullRes,
        t_us: i64,
        probe: &mut dyn Probe,
    ) -> TrackResult {
        let (width, height) = (frame.full().width, frame.full().height);
        let whole = Rect::full(width, height);
        if self.window(width, height).is_some() {
            let decoded = frame.decode_regions(&[whole]);
            let valid = decoded.is_err().then_some(Rect::full(0, 0));
            return self.process_at(frame.full(), valid, t_us, probe);
        }
        let dt = self.advance_clock(t_us);
        self.age_size_memory(dt);
        self.set_band(width, height);
        let mut searches = std::mem::take(&mut self.searches);
        // The copy holds only its decoded rows: a search is kept to them.
        self.sweep_rows_into(width, height, scaled.rows, &mut searches);
        // A frame whose regions cannot be decoded is a frame without a ball.
        let found = self
            .det
            .detect_in_scaled(copy, scaled.scale, frame, &searches, probe)
            .unwrap_or(None);
        self.searches = searches;
        let (found, range_consistent) = self.check_range(found, frame.full());
        let raw = self.judge(TrackState::Acquire, found);
        let weak_seen = self.pending.iter().any(|p| p.age == 0);
        self.band_held = weak_seen && !self.band_held;
        if !self.band_held {
            self.band = self.band.wrapping_add(1);
        }
        probe.stage(Stage::Filter);
        let filtered = self.update(TrackState::Acquire, raw, dt);
        probe.end();
        TrackResult {
            state: TrackState::Acquire,
            raw,
            filtered,
            searched: rows_searched(&self.searches, whole),
            correction: self.det.correction(),
            p_ball: found.map(|c| c.p_ball),
            best: found,
            range_consistent,
        }
    }
}

/// `rows` widened, within the frame's `height`, by the farthest a candidate found in `searches` is
/// read beyond its centre at full resolution: refined (rays, and a local search of 2 r + 3 steps
/// about it), measured (the ring to 1.8 r), its radius grown by a third at most. A full-resolution
/// band frame is decoded only in these rows, and what they leave out would be stale pixels.
fn widened_by_reach(rows: Rect, searches: &[crate::vision::detect::Search], height: usize) -> Rect {
    let reach = searches
        .iter()
        .map(|s| (3.0 * s.r_max + 4.0 * s.step as f32).ceil() as usize)
        .max()
        .unwrap_or(0);
    let y0 = rows.y.saturating_sub(reach);
    let y1 = (rows.y + rows.h + reach).min(height);
    Rect {
        y: y0,
        h: y1.max(y0) - y0,
        ..rows
    }
}

/// `rect` kept to the rows `y0..y1` (empty when it has none there).
fn clip_rows(rect: &mut Rect, (y0, y1): (usize, usize)) {
    let top = rect.y.max(y0);
    let bottom = (rect.y + rect.h).min(y1).max(top);
    rect.y = top;
    rect.h = bottom - top;
}

/// The rows a frame's searches covered: the whole frame, or a band of it.
fn rows_searched(searches: &[crate::vision::detect::Search], whole: Rect) -> Rect {
    let y0 = searches.iter().map(|s| s.rect.y).min().unwrap_or(0);
    let y1 = searches
        .iter()
        .map(|s| s.rect.y + s.rect.h)
        .max()
        .unwrap_or(whole.h);
    Rect {
        y: y0,
        h: y1 - y0,
        ..whole
    }
}
