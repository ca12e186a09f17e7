//! Files → validated values. Every error is an [`InvalidInput`] (exit code 3) naming the file,
//! the line and column where known, and the key.

use std::path::Path;

use anyhow::Context;
use hsc_cli::InvalidInput;
use hsc_drive::participant::ParticipantParams;
use hsc_drive::{LoadError, Scenario};

/// Reads and validates a scenario; track files it names are read beside it.
pub fn scenario(path: &Path) -> anyhow::Result<Scenario> {
    Scenario::from_path(path).map_err(|e| match e {
        LoadError::Invalid(e) => InvalidInput(e.to_string()).into(),
        read => anyhow::Error::new(read),
    })
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ParticipantFile {
    participant: ParticipantParams,
}

/// A `[participant]` table from a file of its own.
pub fn participant(path: &Path) -> anyhow::Result<ParticipantParams> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading participant {}", path.display()))?;
    let name = path.display().to_string();
    let file: ParticipantFile = toml::from_str(&text).map_err(|e| {
        InvalidInput(hsc_drive::track::build::toml_error(&name, &text, &e).to_string())
    })?;
    file.participant
        .validate()
        .map_err(|e| InvalidInput(format!("{name}: {e}")))?;
    Ok(file.participant)
}
