//! hsc-trial protocol files: `hsc_tools::trial::protocol::parse` of arbitrary text, scenario
//! paths resolved against the shipped examples. Property: never panics; a protocol that
//! parses also schedules (counterbalancing) without panicking.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let base = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tools/examples/protocols"
    ));
    if let Ok(p) = hsc_tools::trial::protocol::parse(text, "fuzz.toml", base) {
        let _ = hsc_tools::trial::order::schedule(&p);
    }
});
