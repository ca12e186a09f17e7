//! The file-level helper for build scripts, in the style of `prost-build`.

use std::path::Path;

use crate::error::Error;
use crate::ir::Schema;
use crate::resolve::{TypeSet, resolve};

/// Reads and parses each schema on its own (a `package` never leaks into the next file) and
/// resolves them together.
pub fn load(schemas: &[impl AsRef<Path>]) -> Result<TypeSet, Error> {
    let mut parsed: Vec<Schema> = Vec::with_capacity(schemas.len());
    for path in schemas {
        let path = path.as_ref();
        let src = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        parsed.push(crate::parse(&path.display().to_string(), &src)?);
    }
    Ok(resolve(&parsed)?)
}

/// Generates Rust for `schemas` into `out_file`, rewriting it only when the content changed
/// (so dependents are not rebuilt needlessly), and prints `cargo:rerun-if-changed` for every
/// schema. Meant for `build.rs`; errors display as `file:line:col: message`.
pub fn compile(schemas: &[impl AsRef<Path>], out_file: &Path) -> Result<(), Error> {
    for path in schemas {
        println!("cargo:rerun-if-changed={}", path.as_ref().display());
    }
    let set = load(schemas)?;
    let code = crate::generate_rust(&set)?;
    let unchanged = std::fs::read(out_file).is_ok_and(|old| old == code.as_bytes());
    if !unchanged {
        if let Some(dir) = out_file.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                path: dir.to_owned(),
                source,
            })?;
        }
        std::fs::write(out_file, code).map_err(|source| Error::Io {
            path: out_file.to_owned(),
            source,
        })?;
    }
    Ok(())
}
