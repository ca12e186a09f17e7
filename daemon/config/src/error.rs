//! Config errors. Positions and keys are found by the workspace's one span locator,
//! [`hsc_control::located::Locator`].

/// Why a config could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The path as given.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Not TOML, an unknown key, or a value of the wrong type.
    #[error("{}", .0)]
    Parse(FieldError),
    /// Well-formed, but one or more values are out of range or inconsistent (all are listed).
    #[error("{}", join_lines(.0))]
    Invalid(Vec<FieldError>),
}

impl ConfigError {
    /// Every individual problem (one for `Io` and `Parse`).
    pub fn field_errors(&self) -> Vec<&FieldError> {
        match self {
            ConfigError::Io { .. } => Vec::new(),
            ConfigError::Parse(e) => vec![e],
            ConfigError::Invalid(v) => v.iter().collect(),
        }
    }
}

/// One problem, tied to a key where one is known: the workspace's one located error
/// ([`hsc_control::located::Located`], which trial protocols use too).
pub use hsc_control::located::Located as FieldError;

fn join_lines(errors: &[FieldError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use hsc_control::located::Locator;

    // The daemon's config keys, both ways, through the shared locator.
    #[test]
    fn locator_finds_nested_keys_both_ways() {
        let t = "[loop]\nrate_hz = 5\n\n[drivers.sim]\nseed = 3\n";
        let l = Locator::new("hscd.toml", t);
        assert_eq!(l.position_of("loop.rate_hz"), Some((2, 11)));
        assert_eq!(l.position_of("drivers.sim.seed"), Some((5, 8)));
        assert_eq!(l.position_of("drivers.sim.nope"), None);
        let seed_at = t.find("seed").unwrap_or(0);
        assert_eq!(l.key_at(seed_at).as_deref(), Some("drivers.sim.seed"));
        let rate_at = t.find('5').unwrap_or(0);
        assert_eq!(l.key_at(rate_at).as_deref(), Some("loop.rate_hz"));
    }
}
