//! The configuration loader on arbitrary text: a parse error or a config whose problems can be listed;
//! never a panic.
#![no_main]
use balltrack::config::Config;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = toml::from_str::<Config>(text) {
        let _ = c.problems();
        let _ = toml::to_string(&c);
    }
});
