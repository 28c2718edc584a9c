//! The recording index reader on arbitrary text and data lengths: every entry it accepts lies inside
//! the data file, and it never panics.
#![no_main]
use balltrack::recording::parse_index;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 8 {
        return;
    }
    let len = u64::from_le_bytes(data[..8].try_into().unwrap()) % (1 << 40);
    let text = String::from_utf8_lossy(&data[8..]);
    let (entries, _bad) = parse_index(&text, len);
    for e in &entries {
        assert!(e.offset + e.length <= len, "{e:?} beyond {len}");
    }
});
