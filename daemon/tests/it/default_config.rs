//! The shipped default file, read from disk as an operator would.

use hsc_daemon::config::{Config, DEFAULT_CONFIG_TOML};

fn shipped_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/hscd.default.toml")
}

#[test]
fn shipped_file_loads_and_equals_the_builtin_default() {
    let loaded = Config::load(shipped_path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded, Config::default());
    assert_eq!(loaded.hash(), Config::default().hash());
    let text = std::fs::read_to_string(shipped_path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(text, DEFAULT_CONFIG_TOML, "the embedded copy is the file");
}

#[test]
fn printed_config_is_complete_and_round_trips() {
    let printed = Config::default().to_toml_string();
    for section in [
        "[loop]",
        "[controller]",
        "[limits]",
        "[watchdog]",
        "[human]",
        "[road]",
        "[sim_human]",
        "[drivers]",
        "[drivers.sim]",
        "[drivers.hardware]",
        "[publish]",
        "[lcm]",
    ] {
        assert!(printed.contains(section), "{section} missing in\n{printed}");
    }
    assert_eq!(
        Config::from_toml_str(&printed, "printed").ok(),
        Some(Config::default())
    );
}

#[test]
fn every_key_of_the_printed_config_is_in_the_shipped_file() {
    // The shipped file documents every key; only lcm.url (absent = LCM_DEFAULT_URL) is commented.
    let shipped: toml::Table =
        toml::from_str(DEFAULT_CONFIG_TOML).unwrap_or_else(|e| panic!("{e}"));
    let printed: toml::Table =
        toml::from_str(&Config::default().to_toml_string()).unwrap_or_else(|e| panic!("{e}"));
    fn keys(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(inner) => keys(&key, inner, out),
                _ => out.push(key),
            }
        }
    }
    let (mut a, mut b) = (Vec::new(), Vec::new());
    keys("", &shipped, &mut a);
    keys("", &printed, &mut b);
    a.sort();
    b.sort();
    assert_eq!(a, b);
}
