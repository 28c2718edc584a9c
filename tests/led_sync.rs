//! The Pixhawk LED sync on synthetic start-up recordings: real backgrounds, the LED at known
//! sub-frame times, varied frame rates and exposures, sensor noise, people walking through.

mod common;

use balltrack::sync::startup::{Startup, StartupRng};
use balltrack::sync::{LedOutcome, LedSync, LedWatcher};
use balltrack::vision::image::{Image, Rect};
use common::led::*;

const DELAY_US: f64 = 343_670.0;
const FRAMES: usize = 40;

/// The LED's region as a user would give it: a 16 px square around it.
fn roi_of(s: &Startup) -> Rect {
    Rect {
        x: (s.led.centre_px[0] as usize).saturating_sub(8),
        y: (s.led.centre_px[1] as usize).saturating_sub(8),
        w: 16,
        h: 16,
    }
}

/// The sync in a known region, as `run` does it (exposure and period as `run` knows them).
fn sync_in_roi(fr: &[(i64, Image)], roi: Rect, s: &Startup) -> Option<LedSync> {
    let mut w = LedWatcher::new(
        Some(roi),
        16,
        fr.len(),
        33_333.0,
        Some(s.exposure_us),
        DELAY_US,
    );
    match fr.iter().find_map(|(t, img)| w.push(*t, img)) {
        Some(LedOutcome::Found { sync, .. }) => Some(sync),
        _ => None,
    }
}

/// The automatic search, as `run` and `sync` do it.
fn auto(fr: &[(i64, Image)], s: &Startup) -> LedOutcome {
    let mut w = LedWatcher::new(None, 16, fr.len(), 33_333.0, Some(s.exposure_us), DELAY_US);
    let mut out = None;
    for (t, img) in fr {
        if let Some(o) = w.push(*t, img) {
            out = Some(o);
        }
    }
    out.expect("decided")
}

/// The sync's errors over start-ups over `backgrounds`: (error µs, sigma µs) per start-up.
fn errors(backgrounds: &[Image], runs: u64, seed: u64) -> Vec<(Startup, f64, f64)> {
    let mut rng = StartupRng::new(seed, 0);
    (0..runs)
        .map(|i| {
            let bg = &backgrounds[(i as usize) % backgrounds.len()];
            let s = random_startup(&mut rng, bg, seed * 1000 + i);
            let fr = startup_frames(&s, std::slice::from_ref(bg), FRAMES);
            let r = sync_in_roi(&fr, roi_of(&s), &s).expect("the LED is found in its region");
            (s.clone(), r.led_on_us - s.led.on_us, r.sigma_us)
        })
        .collect()
}

fn check_calibrated(e: &[(Startup, f64, f64)]) {
    let within = e
        .iter()
        .filter(|(_, err, sd)| err.abs() <= 3.0 * sd)
        .count();
    let z_rms =
        (e.iter().map(|(_, err, sd)| (err / sd).powi(2)).sum::<f64>() / e.len() as f64).sqrt();
    for (s, err, sd) in e {
        eprintln!(
            "period {:6.0} exposure {:6.0} on {:8.0}: error {:8.0} us, sigma {:6.0} us",
            s.period_us, s.exposure_us, s.led.on_us, err, sd
        );
    }
    eprintln!(
        "{within} of {} within 3 sigma; rms error/sigma {z_rms:.2}",
        e.len()
    );
    assert!(
        within * 100 >= e.len() * 95,
        "{within} of {} within 3 sigma",
        e.len()
    );
    assert!((0.3..=1.5).contains(&z_rms), "rms error/sigma {z_rms:.2}");
}

/// A statistical sweep (40 synthetic start-ups on the bundled sample): `scripts/slow-tests.sh` runs
/// it; the bundled sample's walker test below keeps the sync's check in the suite.
#[ignore = "statistical sweep over 40 start-ups: scripts/slow-tests.sh"]
#[test]
fn the_on_time_lies_within_three_sigma_over_varied_rates_and_exposures() {
    let bg = sample_backgrounds(1);
    check_calibrated(&errors(&bg, 40, 1));
}

/// A statistical sweep (40 start-ups on the shared stills): `scripts/slow-tests.sh` runs it.
#[ignore = "statistical sweep over the shared stills: scripts/slow-tests.sh"]
#[test]
fn the_on_time_lies_within_three_sigma_on_the_shared_stills() {
    let Some(shared) = common::shared_data() else {
        return;
    };
    check_calibrated(&errors(&shared_stills(&shared, 400), 40, 2));
}

/// Auto search with a person-like blob walking through: (found right, not found, wrong).
fn auto_with_walkers(
    backgrounds: &[Image],
    textures: &[Image],
    runs: u64,
    seed: u64,
) -> [usize; 3] {
    let mut rng = StartupRng::new(seed, 0);
    let mut tally = [0usize; 3];
    for i in 0..runs {
        let bg = &backgrounds[(i as usize) % backgrounds.len()];
        let mut s = random_startup(&mut rng, bg, seed * 1000 + i);
        let tex = textures[(i as usize) % textures.len()].clone();
        s.walker = Some(walker_for(&mut rng, &s, tex, bg.width, bg.height));
        let fr = startup_frames(&s, std::slice::from_ref(bg), FRAMES);
        let verdict = match auto(&fr, &s) {
            LedOutcome::Found { roi, sync } => {
                let (cx, cy) = (s.led.centre_px[0], s.led.centre_px[1]);
                let inside = cx + 4.0 >= roi.x as f64
                    && cx - 4.0 <= (roi.x + roi.w) as f64
                    && cy + 4.0 >= roi.y as f64
                    && cy - 4.0 <= (roi.y + roi.h) as f64;
                let err = sync.led_on_us - s.led.on_us;
                eprintln!(
                    "start-up {i}: LED at {:.0},{:.0} on {:.0} (exposure {:.0} of {:.0}); found {roi:?} frame {} contrast {:.0}, error {err:.0} us, sigma {:.0} us",
                    cx, cy, s.led.on_us, s.exposure_us, s.period_us, sync.frame, sync.contrast, sync.sigma_us
                );
                if inside && err.abs() <= 3.0 * sync.sigma_us.max(1_000.0) {
                    0
                } else {
                    2
                }
            }
            other => {
                eprintln!(
                    "start-up {i}: LED at {:.0},{:.0} on {:.0}: {other:?}",
                    s.led.centre_px[0], s.led.centre_px[1], s.led.on_us
                );
                1
            }
        };
        tally[verdict] += 1;
    }
    tally
}

/// A statistical sweep (24 start-ups with walkers on the shared stills): `scripts/slow-tests.sh`
/// runs it.
#[ignore = "statistical sweep over the shared stills: scripts/slow-tests.sh"]
#[test]
fn auto_search_with_people_walking_finds_the_led_or_says_not_found_never_wrong() {
    let Some(shared) = common::shared_data() else {
        return;
    };
    let stills = shared_stills(&shared, 640);
    let textures: Vec<Image> = stills.iter().rev().map(texture_from).collect();
    let [right, none, wrong] = auto_with_walkers(&stills, &textures, 24, 3);
    eprintln!("right {right}, not found {none}, wrong {wrong}");
    assert_eq!(wrong, 0, "right {right}, not found {none}, wrong {wrong}");
    assert!(right * 4 >= 24 * 3, "right {right}, not found {none}");
}

#[cfg_attr(
    target_arch = "arm",
    ignore = "renders dozens of synthetic start-ups: minutes under qemu-arm; the sync maths is the same natively"
)]
#[test]
fn auto_search_on_the_bundled_sample_with_a_walker_is_never_wrong() {
    let bgs = sample_backgrounds(FRAMES);
    let textures = vec![texture_from(&bgs[0])];
    let [right, none, wrong] = auto_with_walkers(&bgs[..1], &textures, 8, 4);
    eprintln!("right {right}, not found {none}, wrong {wrong}");
    assert_eq!(wrong, 0, "right {right}, not found {none}, wrong {wrong}");
    assert!(right >= 6, "right {right}, not found {none}");
}
