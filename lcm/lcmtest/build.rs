//! Generates the Rust types of the official LCM test schemas (`types/**/*.lcm`, copied from
//! lcm-proj/lcm `test/types/`) into `$OUT_DIR/lcmtest_types.rs` with our `lcm-gen`, the way
//! `lcmtypes/build.rs` does for the `hsc` schemas.

use std::path::{Path, PathBuf};

fn main() {
    if let Err(e) = run() {
        // Cargo shows build-script stderr; a schema error reads `file:line:col: message`.
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), lcm_gen::Error> {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    println!("cargo:rerun-if-changed=build.rs");
    let mut schemas = Vec::new();
    collect(&manifest.join("types"), &mut schemas)?;
    schemas.sort();
    // Relative paths keep machine paths out of the generated doc comments and error messages
    // (build scripts run in the package directory).
    let schemas: Vec<PathBuf> = schemas
        .into_iter()
        .map(|p| {
            p.strip_prefix(&manifest)
                .map(Path::to_path_buf)
                .unwrap_or(p)
        })
        .collect();
    lcm_gen::compile(&schemas, &out_dir.join("lcmtest_types.rs"))
}

/// Every `*.lcm` below `dir` (one folder per package, as in the official tree). Each folder is
/// watched too, so an added or removed schema reruns the build script.
fn collect(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), lcm_gen::Error> {
    println!("cargo:rerun-if-changed={}", dir.display());
    let io = |source| lcm_gen::Error::Io {
        path: dir.to_owned(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_dir() {
            collect(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "lcm") {
            out.push(path);
        }
    }
    Ok(())
}
