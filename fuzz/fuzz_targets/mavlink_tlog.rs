//! A `.tlog` of arbitrary bytes: never panics, accounts for every record it takes, and never reads
//! more messages than the bytes could hold records.
#![no_main]
use gimbal::mavlink::tlog::tlog_from_bytes;
use libfuzzer_sys::fuzz_target;

/// The shortest record: the receive time, then a MAVLink 1 frame with an empty payload.
const MIN_RECORD: usize = 8 + 8;

fuzz_target!(|data: &[u8]| {
    let log = tlog_from_bytes(data);
    assert!(log.messages.len() * MIN_RECORD <= data.len());
    assert!(log.skipped_bytes + log.frames.bytes <= data.len() as u64);
    assert_eq!(log.frames.frames, log.messages.len() as u64);
});
