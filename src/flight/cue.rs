//! The formation's cue in the loop (`[cue]`): each frame, where the ball should be, for the
//! tracker to weigh its candidates by, for the record, and for the gimbal to turn to when the ball
//! has been lost too long.

use crate::config::cue::CueConfig;
use crate::config::Config;
use crate::geometry::cue::{self, CueFix, CueView};
use crate::geometry::{Intrinsics, Mounting};
use crate::tracking::{CueGate, TrackResult};
use gimbal::mavlink::target::TargetSample;

/// Where the target aircraft is, from a source other than the `[mavlink]` link (the world's truth
/// through a GPS's errors in the virtual flight). It gives what the link gives: the target
/// relative to this vehicle, which the cue takes as it takes the link's.
pub trait CueFeed: Send {
    /// The newest relative position heard by `now_us` on the run's clock (its `t_us` the time it
    /// is for, on that clock), with the observer's attitude then when the feed knows it.
    fn latest(&mut self, now_us: u64) -> Option<(TargetSample, Option<[f64; 3]>)>;
}

/// The cue's settings and what it needs of the frames before.
pub struct Cueing {
    cfg: CueConfig,
    mounting: Mounting,
    ball_diameter_m: Option<f64>,
    /// The attitude the link placed the last frame at (the cue of the next one uses it: the frame's
    /// own is known only after its tracking).
    rpy_deg: Option<[f64; 3]>,
    /// The target's own position, when something other than the link sends it.
    feed: Option<Box<dyn CueFeed>>,
    /// The target's newest position heard (on the `[mavlink]` link, or from the feed).
    heard: Option<TargetSample>,
}

/// The cue of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameCue {
    /// Where the ball is, relative to the observer.
    pub fix: CueFix,
    /// Where the camera should see it; `None` when behind it.
    pub view: Option<CueView>,
    /// The attitude it was placed with (level and north without a link).
    pub rpy_deg: [f64; 3],
}

impl Cueing {
    /// From `run`'s configuration; does nothing unless `[cue]` is enabled.
    pub fn new(cfg: &Config) -> Self {
        Cueing {
            cfg: cfg.cue.clone(),
            mounting: cfg.mounting.clone(),
            ball_diameter_m: cfg.ball.map(|b| b.diameter_m),
            rpy_deg: None,
            feed: None,
            heard: None,
        }
    }

    /// Takes the target's position from `feed`; the formation's geometry stands in while its
    /// fixes are stale.
    pub fn set_feed(&mut self, feed: Box<dyn CueFeed>) {
        self.feed = Some(feed);
    }

    /// What the link said with the frame just recorded, for the next frame's cue: the attitude,
    /// and the target's newest position relative to this vehicle.
    pub fn saw_link(&mut self, rpy_deg: Option<[f64; 3]>, target: Option<TargetSample>) {
        if rpy_deg.is_some() {
            self.rpy_deg = rpy_deg;
        }
        if target.is_some() {
            self.heard = target;
        }
    }

    /// The ball where the link's newest target position, carried to `now_us` by its velocity, and
    /// `[cue] ball_offset_m` put it.
    fn heard_fix(&self, now_us: u64) -> Option<CueFix> {
        let s = self.heard?;
        let at = s.at(now_us);
        Some(CueFix {
            rel_ned_m: std::array::from_fn(|i| at[i] + self.cfg.ball_offset_m[i]),
            sigma_m: std::f64::consts::SQRT_2 * self.cfg.gps_sigma_m,
            age_ms: now_us.saturating_sub(s.t_us) / 1000,
            source: cue::CueSource::Mavlink,
        })
    }

    /// The cue for a frame taken at `now_us` (run's clock) with the gimbal at `angles` through lens
    /// `intr`: the feed's fix while fresh, else the formation's; `None` when the cue is off or
    /// neither has a fresh one.
    pub fn frame(
        &mut self,
        now_us: u64,
        angles: (f64, f64),
        intr: &Intrinsics,
    ) -> Option<FrameCue> {
        if !self.cfg.enabled {
            return None;
        }
        if let Some((sample, rpy)) = self.feed.as_mut().and_then(|f| f.latest(now_us)) {
            self.saw_link(rpy, Some(sample));
        }
        let max_age = self.cfg.max_age_ms;
        let fed = self.heard_fix(now_us).filter(|fix| fix.age_ms <= max_age);
        let rpy = self.rpy_deg.unwrap_or([0.0; 3]);
        let formation = || self.cfg.formation.map(|f| f.formation().fix(rpy[2]));
        let fix = fed.or_else(formation)?;
        let pose = self.cfg.pose_sigma();
        let view = cue::view(
            &fix,
            rpy,
            angles,
            &self.mounting,
            intr,
            self.ball_diameter_m,
            pose,
        );
        Some(FrameCue {
            fix,
            view,
            rpy_deg: rpy,
        })
    }

    /// How the tracker weighs its candidates by the frame's cue.
    pub fn gate(&self, c: Option<&FrameCue>) -> Option<CueGate> {
        c.and_then(|c| c.view).map(|view| CueGate {
            view,
            sigmas: self.cfg.gate_sigmas,
            outside_p_ball: self.cfg.outside_p_ball,
        })
    }

    /// Whether the track `res` reports lies outside the frame's cue (`gate`): the laser is then not
    /// fired at it, whatever the verifier thinks of it.
    pub fn contradicts(&self, gate: Option<&CueGate>, res: &TrackResult) -> bool {
        gate.zip(res.filtered)
            .is_some_and(|(g, b)| !g.contains(b.x, b.y))
    }

    /// Where the gimbal should look when the ball has not been seen for `lost_s`: the cue's
    /// direction once that is longer than `[cue] slew_after_s`.
    pub fn aim(&self, c: Option<&FrameCue>, lost_s: f64) -> Option<(f64, f64)> {
        let c = c.filter(|_| lost_s > self.cfg.slew_after_s)?;
        cue::pointing(&c.fix, c.rpy_deg, &self.mounting)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::cue::FormationConfig;

    fn config(enabled: bool) -> Config {
        let mut cfg = Config::default();
        cfg.cue.enabled = enabled;
        cfg.cue.formation = Some(FormationConfig {
            bearing_deg: 20.0,
            elevation_deg: 0.0,
            range_m: 15.0,
            sigma_deg: 8.0,
        });
        cfg
    }

    #[test]
    fn off_is_no_cue_and_on_the_gimbal_turns_to_it_only_after_the_wait() {
        let intr = Intrinsics::c920(640, 480);
        assert_eq!(
            Cueing::new(&config(false)).frame(0, (0.0, 0.0), &intr),
            None
        );
        let mut c = Cueing::new(&config(true));
        let f = c.frame(0, (0.0, 0.0), &intr).unwrap();
        let v = f.view.unwrap();
        assert!(v.x > intr.cx, "20 degrees right is right of centre: {v:?}");
        assert!(c.gate(Some(&f)).is_some());
        assert_eq!(c.aim(Some(&f), 0.1), None, "not lost long enough");
        let (pan, tilt) = c.aim(Some(&f), 2.0).unwrap();
        assert!(
            (pan - 20.0).abs() < 1e-6 && tilt.abs() < 1e-6,
            "{pan} {tilt}"
        );
        assert_eq!(c.aim(None, 2.0), None);
    }

    /// A track the cue puts the ball far from is one the laser holds fire on; one inside its ellipse,
    /// or any track without a cue, is not.
    #[test]
    fn a_track_far_outside_the_cue_is_contradicted() {
        use crate::tracking::TrackState;
        use crate::vision::filter::BallState;
        use crate::vision::image::Rect;
        use crate::vision::white::Correction;
        let intr = Intrinsics::c920(640, 480);
        let mut c = Cueing::new(&config(true));
        let f = c.frame(0, (0.0, 0.0), &intr).unwrap();
        let gate = c.gate(Some(&f));
        let v = f.view.unwrap();
        let track = |x: f64| TrackResult {
            state: TrackState::Track,
            raw: None,
            filtered: Some(BallState {
                x: x as f32,
                y: v.y as f32,
                r: 5.0,
                vx: 0.0,
                vy: 0.0,
                vr: 0.0,
            }),
            searched: Rect::full(640, 480),
            correction: Correction { warm: 0, gain: 0 },
            p_ball: Some(0.95),
            best: None,
            range_consistent: None,
        };
        assert!(!c.contradicts(gate.as_ref(), &track(v.x + v.sigma_px)));
        assert!(c.contradicts(gate.as_ref(), &track(v.x - 5.0 * v.sigma_px)));
        assert!(!c.contradicts(None, &track(v.x - 5.0 * v.sigma_px)));
    }

    /// A feed that says the ball is straight ahead, its fix `age_ms` old.
    struct Ahead(u64);

    impl CueFeed for Ahead {
        fn latest(&mut self, now_us: u64) -> Option<(TargetSample, Option<[f64; 3]>)> {
            let sample = TargetSample {
                t_us: now_us.checked_sub(self.0 * 1000)?,
                rel_ned_m: [15.0, 0.0, 0.0],
                rel_vel_m_s: [0.0; 3],
            };
            Some((sample, None))
        }
    }

    #[test]
    fn a_fresh_fix_of_the_feed_is_the_cue_and_a_stale_one_is_not() {
        let intr = Intrinsics::c920(640, 480);
        let mut cfg = config(true);
        let mut fresh = Cueing::new(&cfg);
        fresh.set_feed(Box::new(Ahead(100)));
        let f = fresh.frame(10_000_000, (0.0, 0.0), &intr).unwrap();
        assert_eq!(f.fix.source, cue::CueSource::Mavlink);
        assert!((f.view.unwrap().x - intr.cx).abs() < 1e-6);
        // Stale: the formation's geometry stands in (20 degrees right), and without one, nothing.
        let mut stale = Cueing::new(&cfg);
        stale.set_feed(Box::new(Ahead(5000)));
        let f = stale.frame(10_000_000, (0.0, 0.0), &intr).unwrap();
        assert_eq!(f.fix.source, cue::CueSource::Formation);
        cfg.cue.formation = None;
        let mut stale = Cueing::new(&cfg);
        stale.set_feed(Box::new(Ahead(5000)));
        assert_eq!(stale.frame(10_000_000, (0.0, 0.0), &intr), None);
        assert_eq!(stale.gate(None), None);
    }

    /// The target's position heard on the link is the cue while fresh: carried by its velocity to
    /// the frame, the ball hung below it; once stale the formation's geometry stands in again.
    #[test]
    fn the_links_target_is_the_cue_while_fresh_carried_by_its_velocity() {
        let intr = Intrinsics::c920(640, 480);
        let mut cfg = config(true);
        cfg.cue.system_id = 2;
        cfg.cue.ball_offset_m = [0.0, 0.0, 3.0];
        let mut c = Cueing::new(&cfg);
        let f = c.frame(0, (0.0, 0.0), &intr).unwrap();
        assert_eq!(f.fix.source, cue::CueSource::Formation, "nothing heard yet");
        let heard = TargetSample {
            t_us: 1_000_000,
            rel_ned_m: [15.0, 0.0, -3.0],
            rel_vel_m_s: [0.0, 2.0, 0.0],
        };
        c.saw_link(None, Some(heard));
        c.saw_link(None, None);
        let f = c.frame(1_500_000, (0.0, 0.0), &intr).unwrap();
        assert_eq!((f.fix.source, f.fix.age_ms), (cue::CueSource::Mavlink, 500));
        let off: f64 = (0..3)
            .map(|i| (f.fix.rel_ned_m[i] - [15.0, 1.0, 0.0][i]).powi(2))
            .sum();
        assert!(off < 1e-12, "{:?}", f.fix);
        assert!((f.fix.sigma_m - 3.0 * 2f64.sqrt()).abs() < 1e-12);
        let v = f.view.unwrap();
        let right = intr.fx * (1.0f64 / 15.0);
        assert!(
            (v.x - intr.cx - right).abs() < 0.5 && (v.y - intr.cy).abs() < 0.5,
            "{v:?}"
        );
        let late = 1_000_000 + (cfg.cue.max_age_ms + 1) * 1000;
        let f = c.frame(late, (0.0, 0.0), &intr).unwrap();
        assert_eq!(
            f.fix.source,
            cue::CueSource::Formation,
            "stale: {:?}",
            f.fix
        );
    }

    #[test]
    fn the_heading_of_the_last_frame_turns_the_cue_with_the_observer() {
        let intr = Intrinsics::c920(640, 480);
        let mut c = Cueing::new(&config(true));
        c.saw_link(Some([0.0, 0.0, 90.0]), None);
        c.saw_link(None, None);
        let f = c.frame(0, (0.0, 0.0), &intr).unwrap();
        // Relative to the heading, so the same pixel; the fix itself turned to the east.
        assert!(f.fix.rel_ned_m[1] > 14.0, "{:?}", f.fix);
        let (pan, _) = c.aim(Some(&f), 2.0).unwrap();
        assert!((pan - 20.0).abs() < 1e-6, "{pan}");
    }
}
