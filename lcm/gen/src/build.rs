//! The file-level helper for build scripts, in the style of `prost-build`.

use std::path::{Path, PathBuf};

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

/// Where a crate's schemas are, relative to its package directory (see
/// [`generate_into_out_dir`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchemaDir<'a> {
    /// Every `*.lcm` below the folder, one folder per package as in the official tree; the
    /// folder must exist.
    Tree(&'a str),
    /// The `*.lcm` files directly in the folder; a missing folder means no schemas.
    Flat(&'a str),
}

/// For a build script: [`compile`]s the crate's schemas into `$OUT_DIR/<out_name>`. The schema
/// paths are given relative to the package directory (build scripts run there), which keeps
/// machine paths out of the generated doc comments and the error messages; they are sorted, so
/// the generated text does not depend on directory order. Besides each schema, the script
/// itself and every folder searched are watched, so an added or removed schema reruns it.
pub fn generate_into_out_dir(dir: SchemaDir<'_>, out_name: &str) -> Result<(), Error> {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    println!("cargo:rerun-if-changed=build.rs");
    let mut schemas = Vec::new();
    match dir {
        SchemaDir::Tree(rel) => collect_tree(&manifest.join(rel), true, &mut schemas)?,
        SchemaDir::Flat(rel) => collect_flat(&manifest.join(rel), &mut schemas)?,
    }
    schemas.sort();
    let schemas: Vec<PathBuf> = schemas
        .into_iter()
        .map(|p| {
            p.strip_prefix(&manifest)
                .map(Path::to_path_buf)
                .unwrap_or(p)
        })
        .collect();
    compile(&schemas, &out_dir.join(out_name))
}

/// A build script's whole `main`: [`generate_into_out_dir`], and on error the message on
/// stderr (Cargo shows it; a schema error reads `file:line:col: message`) and exit status 1.
pub fn build_script_main(dir: SchemaDir<'_>, out_name: &str) {
    if let Err(e) = generate_into_out_dir(dir, out_name) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn dir_error(dir: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: dir.to_owned(),
        source,
    }
}

/// Every `*.lcm` below `dir` (recursively, one folder per package as in the official tree),
/// sorted; `dir` must exist. For tools reading user schemas as well as build scripts.
pub fn schemas_below(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut out = Vec::new();
    collect_tree(dir, false, &mut out)?;
    out.sort();
    Ok(out)
}

/// Every `*.lcm` below `dir`; with `watch`, each folder gets a `cargo:rerun-if-changed` line.
fn collect_tree(dir: &Path, watch: bool, out: &mut Vec<PathBuf>) -> Result<(), Error> {
    if watch {
        println!("cargo:rerun-if-changed={}", dir.display());
    }
    for entry in std::fs::read_dir(dir).map_err(dir_error(dir))? {
        let path = entry.map_err(dir_error(dir))?.path();
        if path.is_dir() {
            collect_tree(&path, watch, out)?;
        } else if path.extension().is_some_and(|e| e == "lcm") {
            out.push(path);
        }
    }
    Ok(())
}

/// `dir/*.lcm` (files only), the folder watched; nothing when it does not exist.
fn collect_flat(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), Error> {
    println!("cargo:rerun-if-changed={}", dir.display());
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => return Err(dir_error(dir)(source)),
    };
    for entry in entries {
        let path = entry.map_err(dir_error(dir))?.path();
        if path.extension().is_some_and(|e| e == "lcm") && path.is_file() {
            out.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_below_finds_every_schema_in_subfolders_sorted() {
        let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
        let found = schemas_below(&fixtures).map_err(|e| e.to_string());
        let names: Vec<String> = found
            .iter()
            .flatten()
            .filter_map(|p| p.strip_prefix(&fixtures).ok())
            .map(|p| p.display().to_string())
            .collect();
        assert_eq!(
            names,
            [
                "edge/big_t.lcm",
                "edge/combos_t.lcm",
                "edge/deep_leaf_t.lcm",
                "edge/empty_t.lcm",
                "edge/weird_names.lcm"
            ]
        );
    }

    #[test]
    fn schemas_below_a_missing_folder_is_an_io_error_naming_it() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/no-such-folder");
        match schemas_below(&dir) {
            Err(Error::Io { path, .. }) => assert_eq!(path, dir),
            other => panic!("expected an I/O error, got {other:?}"),
        }
    }
}
