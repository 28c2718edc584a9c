//! The MAVLink 1 and 2 frame decoder on arbitrary bytes, fed in arbitrary chunks: never panics,
//! accounts for every byte, decodes no more frames than the bytes could hold, and decodes the same
//! frames however the stream is cut.
#![no_main]
use gimbal::mavlink::frame::FrameDecoder;
use libfuzzer_sys::fuzz_target;

/// The shortest frame: MAVLink 1 with an empty payload (header, CRC).
const MIN_FRAME: usize = 8;

fuzz_target!(|data: &[u8]| {
    let (cuts, bytes) = data.split_at(data.len().min(4));
    let (mut chunked, mut out) = (FrameDecoder::new(), Vec::new());
    let mut rest = bytes;
    for &c in cuts.iter().cycle().take(256) {
        if rest.is_empty() {
            break;
        }
        let n = (c as usize % 23 + 1).min(rest.len());
        chunked.feed(&rest[..n], &mut out);
        rest = &rest[n..];
    }
    chunked.feed(rest, &mut out);
    let s = chunked.stats();
    assert_eq!(s.bytes, bytes.len() as u64);
    assert!(out.len() * MIN_FRAME <= bytes.len(), "{} frames from {} bytes", out.len(), bytes.len());
    assert_eq!(s.frames, out.len() as u64);
    assert_eq!(s.frames_v1 + s.frames_v2, s.frames);
    assert!(s.garbage_bytes <= s.bytes);
    assert!(out.iter().all(|r| r.version == 1 || r.version == 2));
    let (mut whole, mut once) = (FrameDecoder::new(), Vec::new());
    whole.feed(bytes, &mut once);
    assert_eq!(once, out, "the same frames however the bytes were cut");
});
