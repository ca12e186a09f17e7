//! `hscd.toml`: `Config::from_toml_str` of arbitrary text. Properties: never panics; a config
//! that validates has a finite, positive torque limit and yields safety limits, a controller
//! config and loop parameters without panicking.
#![no_main]

use hsc_daemon::config::Config;
use hsc_daemon::runtime::params::{LoopParams, controller_config};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Config::from_toml_str(text, "fuzz.toml") {
        Ok(cfg) => {
            let l = hsc_daemon::runtime::safety_limits(&cfg);
            assert!(
                l.torque_max_nm.is_finite() && l.torque_max_nm > 0.0,
                "torque_max {}",
                l.torque_max_nm
            );
            let _ = controller_config(&cfg);
            let p = LoopParams::from_config(&cfg, None);
            assert!(
                p.period_s().is_finite() && p.period_s() > 0.0,
                "period {}",
                p.period_s()
            );
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
});
