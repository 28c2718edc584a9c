//! ACQUIRE on DCT-scaled MJPEG frames (board build): the whole-frame search on the 1/2-scale copy,
//! with only its candidates' regions decoded at full resolution, finds the same ball, with the same
//! p_ball, as the search of the whole decode.
#![cfg(feature = "turbojpeg")]

mod common;

use balltrack::frames::{DecodeOptions, DecodeRequest, FrameSource, MjpegFile};
use balltrack::tracking::{Tracker, TrackerConfig};
use balltrack::vision::detect::{Classifier, Detector, DetectorConfig, NoProbe};

/// The bundled sample's JPEG files, concatenated as an MJPEG stream.
fn stream() -> Vec<u8> {
    common::jpg_files(&common::sample())
        .iter()
        .flat_map(|p| std::fs::read(p).unwrap())
        .collect()
}

fn tracker() -> Tracker {
    let det = Detector::new(common::board_detector(), Classifier::bundled());
    Tracker::new(det, TrackerConfig::default())
}

#[test]
fn the_scaled_search_finds_the_ball_the_whole_decode_finds() {
    let mut scaled = MjpegFile::from_bytes(stream(), DecodeOptions::default());
    let mut whole = MjpegFile::from_bytes(stream(), DecodeOptions::default());
    let (mut a, mut b) = (tracker(), tracker());
    let (mut compared, mut close) = (0, 0);
    for k in 0.. {
        let half = DecodeRequest {
            scale: 2,
            ..DecodeRequest::WHOLE
        };
        let (Some(fa), Some(fb)) = (
            scaled.next_frame(&half),
            whole.next_frame(&DecodeRequest::WHOLE),
        ) else {
            break;
        };
        let (fa, fb) = (fa.unwrap(), fb.unwrap());
        let s = fa
            .scaled
            .expect("a hinted MJPEG frame decodes at a reduced scale");
        assert_eq!((s.scale, s.width, s.height), (2, 720, 480));
        assert_eq!((fa.image.width, fa.image.height), (360, 240));
        assert!(fb.scaled.is_none() && fb.valid.is_none());
        a.reset();
        b.reset();
        let full = scaled.full_res().expect("its full resolution on request");
        let ra = a.step(&fa, Some(full), &mut NoProbe);
        let rb = b.step(&fb, None, &mut NoProbe);
        let (Some(ca), Some(cb)) = (ra.best, rb.best) else {
            assert_eq!(ra.best.is_some(), rb.best.is_some(), "frame {k}");
            continue;
        };
        // The same ball (as `eval` scores a find), judged alike.
        let d = (ca.x - cb.x).hypot(ca.y - cb.y);
        assert!(d <= (cb.r / 2.0).max(3.0), "frame {k}: {ca:?} vs {cb:?}");
        assert!(
            (ca.p_ball - cb.p_ball).abs() <= 0.05,
            "frame {k}: p_ball {} vs {}",
            ca.p_ball,
            cb.p_ball
        );
        assert_eq!(ra.raw.is_some(), rb.raw.is_some(), "frame {k}");
        close += (d <= 1.0 && (ca.r - cb.r).abs() <= 1.0) as usize;
        compared += 1;
        scaled.recycle(fa.image);
        whole.recycle(fb.image);
    }
    assert!(compared >= 38, "only {compared} frames with a ball in both");
    eprintln!("{close} of {compared} within 1 px of the whole decode's circle");
    // 35 of 41 when written: in the others another pass's circle on the same ball wins.
    assert!(
        close * 5 >= compared * 4,
        "only {close} of {compared} within 1 px"
    );
}

/// ACQUIRE in bands (a budget the 720x480 sample's whole-frame search and decode exceed): each
/// frame decodes only its band's rows at the scale, and with every frame searched in ACQUIRE (the
/// tracker forgets the ball after each frame, its sweep goes on) the ball is reported in every
/// sweep, never more than a sweep and a frame apart, where the whole search finds it.
#[test]
fn a_banded_sweep_finds_the_ball_the_whole_search_finds_within_a_sweep() {
    // A 5 px floor: every frame of this sweep is then decoded at a scale (the full-resolution
    // band frames of the 3.5 px floor have their own test below).
    let cfg = DetectorConfig {
        acquire_budget_mi: 12.0,
        min_radius_px: 5.0,
        ..DetectorConfig::default()
    };
    let mut a = Tracker::new(
        Detector::new(cfg, Classifier::bundled()),
        TrackerConfig::default(),
    );
    let sweep = a.acquire_sweep_len(720, 480, true);
    a.expect_frame_size(720, 480);
    assert!(sweep >= 3, "the budget makes a sweep of {sweep} frames");
    let mut src = MjpegFile::from_bytes(stream(), DecodeOptions::default());
    let mut whole = MjpegFile::from_bytes(stream(), DecodeOptions::default());
    let mut b = tracker();
    let (mut banded, mut found_in_band, mut last_find, mut worst_gap) = (0, 0, None, 0);
    for k in 0usize.. {
        let req = a.request(true);
        let (Some(fa), Some(fb)) = (
            src.next_frame(&req),
            whole.next_frame(&DecodeRequest::WHOLE),
        ) else {
            break;
        };
        let (fa, fb) = (fa.unwrap(), fb.unwrap());
        let s = fa.scaled.expect("an ACQUIRE frame decodes at a scale");
        let in_band = s.rows != (0, 480);
        banded += in_band as usize;
        let ra = a.step(&fa, src.full_res(), &mut NoProbe);
        a.restart_acquire();
        let Some(ca) = ra.raw else { continue };
        b.reset();
        let cb = b
            .step(&fb, None, &mut NoProbe)
            .best
            .expect("the whole search finds a ball there too");
        let d = (ca.x - cb.x).hypot(ca.y - cb.y);
        assert!(d <= (cb.r / 2.0).max(3.0), "frame {k}: {ca:?} vs {cb:?}");
        found_in_band += in_band as usize;
        worst_gap = worst_gap.max(k - last_find.map_or(0, |l: usize| l + 1));
        last_find = Some(k);
    }
    eprintln!("{sweep}-frame sweep: {banded} band frames, the ball reported in {found_in_band} of them, at most {worst_gap} frames without it");
    assert!(banded >= 20, "only {banded} frames were decoded in a band");
    assert!(
        found_in_band > 0,
        "the ball was found only in whole-width coarse frames"
    );
    assert!(worst_gap <= sweep, "{worst_gap} frames without the ball");
}

/// A far ball of 4 px (the sample's own ball shrunk and pasted low in the frame, the real one
/// painted out), at the 3.5 px floor: the sweep's full-resolution band frames decode only their
/// rows (no ACQUIRE frame is decoded whole), they search the band the sweep planned, and that is
/// where the ball is reported.
#[test]
fn full_resolution_band_frames_decode_their_rows_and_find_a_far_ball() {
    use balltrack::frames::jpeg;
    use balltrack::training::variants::{paint_out, paste_ball};
    use balltrack::vision::detect::FINE_MIN_RADIUS_PX;
    let first = std::fs::read(common::sample().join("frame_0000.jpg")).unwrap();
    let img = jpeg::decode(&first, balltrack::vision::image::PixelFormat::Rgb24).unwrap();
    // The board's own settings (its ACQUIRE budget), with the fine floor.
    let cfg = DetectorConfig {
        min_radius_px: FINE_MIN_RADIUS_PX,
        ..common::board_detector()
    };
    let mut det = Detector::new(cfg.clone(), Classifier::bundled());
    let b = det
        .detect(&img, &mut NoProbe)
        .expect("the sample's ball is found");
    let mut far = paint_out(&img, b.x, b.y, 1.5 * b.r + 3.0);
    let at = (560.0, 400.0);
    let r = paste_ball(&mut far, &img, (b.x, b.y, b.r), 4.0 / b.r, at);
    let mut frame = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut frame, 95),
        &far.data,
        far.width as u32,
        far.height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let mut a = Tracker::new(
        Detector::new(cfg, Classifier::bundled()),
        TrackerConfig::default(),
    );
    let sweep = a.acquire_sweep_len(720, 480, true);
    a.expect_frame_size(720, 480);
    let mut src = MjpegFile::from_bytes(frame.repeat(2 * sweep), DecodeOptions::default());
    let (mut in_rows, mut found_in_rows) = (0, 0);
    loop {
        let req = a.request(true);
        let Some(f) = src.next_frame(&req) else { break };
        let f = f.unwrap();
        let full_res_rows = f.scaled.is_none() && f.valid.is_some();
        assert!(
            f.scaled.is_some() || full_res_rows,
            "an ACQUIRE frame was decoded whole"
        );
        in_rows += full_res_rows as usize;
        let res = a.step(&f, src.full_res(), &mut NoProbe);
        a.restart_acquire();
        if let Some(c) = res.raw {
            assert!((c.x - at.0).hypot(c.y - at.1) <= r.max(3.0), "{c:?}");
            found_in_rows += full_res_rows as usize;
        }
    }
    eprintln!("{sweep}-frame sweep: {in_rows} frames decoded at full resolution in rows, the far ball reported in {found_in_rows}");
    assert!(in_rows > 0, "no band frame at full resolution");
    assert!(found_in_rows > 0, "the far ball was not reported");
}

/// `convert --restart-rows 1` (a camera stream with restart markers): every frame has a DRI
/// segment, and the recording tracks as well as without.
#[test]
fn a_converted_mjpeg_recording_with_restart_markers_has_them_and_tracks() {
    let (_dir, rec, v) = common::convert_and_eval("mjpeg", &["--restart-rows", "1"]);
    assert_eq!(v["detection_rate"], 1.0, "{v}");
    assert!(v["err_p90"].as_f64().unwrap() <= 4.0, "{v}");
    let frames = std::fs::read(rec.join("frames.bin")).unwrap();
    let count = |m: [u8; 2]| frames.windows(2).filter(|w| *w == m).count();
    assert!(count([0xFF, 0xD8]) > 10, "frames");
    assert_eq!(
        count([0xFF, 0xDD]),
        count([0xFF, 0xD8]),
        "a DRI segment per frame"
    );
}
