//! Scenario files: `hsc_control::Scenario::from_toml_str` of arbitrary text. Property: never
//! panics (errors carry a location).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match hsc_control::Scenario::from_toml_str(text, "fuzz.toml") {
        Ok(sc) => {
            let _ = format!("{sc:?}");
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
});
