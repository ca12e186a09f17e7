//! Generates the Rust types for every `hsc/*.lcm` schema into `$OUT_DIR/lcmtypes.rs`.

use std::path::{Path, PathBuf};

fn main() {
    if let Err(e) = run() {
        // Cargo shows build-script stderr; the schema error reads `file:line:col: message`.
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), lcm_gen::Error> {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    let dir = manifest.join("hsc");
    // Watching the folder (not only each file) picks up schemas that are added or removed.
    println!("cargo:rerun-if-changed={}", dir.display());
    println!("cargo:rerun-if-changed=build.rs");
    // Build scripts run in the package directory, so relative paths work and keep machine
    // paths out of the generated header and the error messages.
    let schemas: Vec<PathBuf> = schemas_in(&dir)?
        .into_iter()
        .map(|p| {
            p.strip_prefix(&manifest)
                .map(Path::to_path_buf)
                .unwrap_or(p)
        })
        .collect();
    lcm_gen::compile(&schemas, &out_dir.join("lcmtypes.rs"))
}

/// `dir/*.lcm`, sorted so the generated text does not depend on directory order. A missing
/// folder means no schemas.
fn schemas_in(dir: &Path) -> Result<Vec<PathBuf>, lcm_gen::Error> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(lcm_gen::Error::Io {
                path: dir.to_owned(),
                source,
            });
        }
    };
    let mut out = Vec::new();
    for entry in entries {
        let path = entry
            .map_err(|source| lcm_gen::Error::Io {
                path: dir.to_owned(),
                source,
            })?
            .path();
        if path.extension().is_some_and(|e| e == "lcm") && path.is_file() {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}
