//! Errors: [`SchemaError`] for anything wrong in a schema, [`Error`] for the file-level helper.

use std::path::PathBuf;

use crate::ir::Loc;

/// A problem in a schema, displayed as `file:line:col: message` like a compiler diagnostic.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{col}: {message}")]
pub struct SchemaError {
    pub file: String,
    pub line: u32,
    pub col: u32,
    pub message: String,
}

impl SchemaError {
    pub fn new(file: &str, loc: Loc, message: impl Into<String>) -> Self {
        Self {
            file: file.to_owned(),
            line: loc.line,
            col: loc.col,
            message: message.into(),
        }
    }
}

/// Why [`crate::compile`] failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Schema(#[from] SchemaError),
}
