//! The `.lcm` schema front end: `lcm_gen::parse` of arbitrary text, then `resolve` and the
//! Rust emitter on whatever parses. Property: errors, never panics or hangs; a resolved set
//! always emits or refuses with an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // Two files from one input (split at the first form feed), to reach cross-file resolution.
    let mut schemas = Vec::new();
    for (i, part) in text.splitn(2, '\u{c}').enumerate() {
        match lcm_gen::parse(if i == 0 { "a.lcm" } else { "b.lcm" }, part) {
            Ok(s) => schemas.push(s),
            Err(e) => {
                let _ = e.to_string();
                return;
            }
        }
    }
    if let Ok(set) = lcm_gen::resolve(&schemas) {
        let _ = lcm_gen::generate_rust(&set);
    }
});
