//! The UT390B stream parser on arbitrary bytes, fed in arbitrary chunks: never panics, and every
//! event it reports is one the protocol can carry.
#![no_main]
use gimbal::rangefinder::protocol::Parser;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (cuts, bytes) = data.split_at(data.len().min(4));
    let mut p = Parser::new();
    let mut out = Vec::new();
    let mut rest = bytes;
    for &c in cuts.iter().cycle().take(64) {
        if rest.is_empty() {
            break;
        }
        let n = (c as usize % 17 + 1).min(rest.len());
        p.feed(&rest[..n], &mut out);
        rest = &rest[n..];
    }
    p.feed(rest, &mut out);
    assert!(out.len() <= bytes.len(), "at most one event per byte");
});
