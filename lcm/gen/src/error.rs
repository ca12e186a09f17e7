//! Errors: [`SchemaError`] for anything wrong in a schema, [`Error`] for the file-level helper.

use std::path::PathBuf;

use crate::ir::Loc;

/// A problem in a schema, displayed as `file:line:col: message` like a compiler diagnostic.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{col}: {message}")]
pub struct SchemaError {
    /// The schema file, as the caller named it.
    pub file: String,
    /// 1-based line.
    pub line: u32,
    /// 1-based column, in characters.
    pub col: u32,
    /// What is wrong, without the location.
    pub message: String,
}

impl SchemaError {
    /// An error at `loc` in `file`.
    pub fn new(file: &str, loc: Loc, message: impl Into<String>) -> Self {
        Self {
            file: file.to_owned(),
            line: loc.line,
            col: loc.col,
            message: message.into(),
        }
    }
}

/// Why a file-level helper ([`crate::compile`], [`crate::load`], [`crate::schemas_below`])
/// failed; hsc-tools' schema registry fails the same two ways.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading a schema or writing the generated file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder being read, or the file being written.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A schema is wrong (syntax, types, references).
    #[error(transparent)]
    Schema(#[from] SchemaError),
}
