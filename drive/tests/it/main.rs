//! Integration tests of hsc-drive: one binary, a module per area.

mod build_csv;
mod build_errors;
mod build_joan;
mod build_segments;
mod track_seam;

use hsc_drive::track::build::{self, BuiltTrack, TomlSource};

/// Builds a standalone `[track]` document that names no file.
pub fn build_toml(text: &str) -> Result<BuiltTrack, build::BuildError> {
    build::load(text, "test.toml", |name| {
        Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("no file {name} in this test"),
        ))
    })
}

/// Builds a document whose `file` is served from `files`.
pub fn build_toml_with(
    text: &str,
    files: &[(&str, String)],
) -> Result<BuiltTrack, build::BuildError> {
    let spec = build::TrackSpec::from_toml(text, "test.toml")?;
    spec.build(
        TomlSource {
            file: "test.toml",
            text,
        },
        |name| {
            files
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, t)| t.clone())
                .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::NotFound, "not found"))
        },
    )
}

/// The last centreline point of an open track.
pub fn last(b: &BuiltTrack) -> hsc_drive::CentrePoint {
    *b.track.points().last().expect("points")
}
