//! The crate's one piece of I/O: a scenario read from its file, with the track files it names
//! read beside it. Both the drive tool and the view load scenarios this way, so the rule for
//! where track files are looked for lives here once.

use std::path::{Path, PathBuf};

use crate::scenario::{Scenario, ScenarioError};

/// A scenario file that could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The scenario file itself could not be read (a runtime problem, not bad input).
    #[error("reading scenario {}", path.display())]
    Read {
        /// The scenario file.
        path: PathBuf,
        /// Why reading failed.
        source: std::io::Error,
    },
    /// The file was read but is not a valid scenario (named by file, line, column and key),
    /// including a track file it names that cannot be read.
    #[error(transparent)]
    Invalid(#[from] ScenarioError),
}

impl Scenario {
    /// Reads and validates the scenario at `path`; track files it names are read from the
    /// scenario's folder.
    pub fn from_path(path: &Path) -> Result<Scenario, LoadError> {
        let text = std::fs::read_to_string(path).map_err(|source| LoadError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        // A bare file name has an empty parent: its tracks are in the working directory.
        let dir = path.parent().unwrap_or(Path::new("."));
        let name = path.display().to_string();
        Ok(Scenario::from_toml(&text, &name, |file| {
            std::fs::read_to_string(dir.join(file))
        })?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples/scenarios")
            .join(name)
    }

    #[test]
    fn from_path_reads_and_validates_a_scenario() {
        let scenario = Scenario::from_path(&example("curvy-coop.toml"));
        assert!(scenario.is_ok(), "{scenario:?}");
    }

    #[test]
    fn an_unreadable_file_is_a_read_error_naming_it() {
        let path = example("no-such-scenario.toml");
        match Scenario::from_path(&path) {
            Err(e @ LoadError::Read { .. }) => {
                assert_eq!(
                    e.to_string(),
                    format!("reading scenario {}", path.display())
                );
            }
            other => panic!("expected a read error, got {other:?}"),
        }
    }
}
