//! hsc-intent scripts: `hsc_tools::intent::script::parse` of arbitrary text (scripts and
//! scenario files both), CSV tables resolved against the shipped examples directory.
//! Property: never panics; errors are messages.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let base = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tools/examples/intents"
    ));
    let _ = hsc_tools::intent::script::parse(text, "fuzz.toml", "fuzz", base);
});
