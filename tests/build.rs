//! Generates Rust for every schema the conformance suite covers (the fixtures and
//! `lcmtypes/hsc/*.lcm`) with our `lcm-gen`, plus a registry of every generated type: its
//! `FINGERPRINT` const (compared with the official lcm-gen) and a decoder by LCM type name (fed
//! the official Python's random encodings of every type).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn collect_lcm(dir: &Path, out: &mut Vec<PathBuf>) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect_lcm(&path, out);
        } else if path.extension().is_some_and(|e| e == "lcm") {
            out.push(path);
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let out_dir = PathBuf::from(std::env::var("OUT_DIR")?);
    let mut schemas = Vec::new();
    collect_lcm(&manifest.join("fixtures/lcm"), &mut schemas);
    collect_lcm(&manifest.join("../lcmtypes/hsc"), &mut schemas);
    schemas.sort();

    lcm_gen::compile(&schemas, &out_dir.join("lcmtypes.rs"))?;

    // The registry names each type by its Rust path (`demo::point_t`, `plain_t`).
    let set = lcm_gen::load(&schemas)?;
    let mut registry = String::from(
        "/// Every generated type: LCM name and our generated `FINGERPRINT`.\n\
         pub const GENERATED_FINGERPRINTS: &[(&str, u64)] = &[\n",
    );
    for s in set.structs() {
        let full = s.full_name();
        let rust_path = full.replace('.', "::");
        writeln!(
            registry,
            "    ({full:?}, <crate::{rust_path} as lcm::Message>::FINGERPRINT),"
        )?;
    }
    registry.push_str("];\n\n");
    registry.push_str(
        "/// Decodes `bytes` as the generated type named `type_name` (LCM name) into tagged JSON and\n\
         /// its re-encoding; `None` for a name no schema declares.\n\
         pub fn decode_tagged(type_name: &str, bytes: &[u8]) \
         -> Option<Result<(serde_json::Value, Vec<u8>), String>> {\n    Some(match type_name {\n",
    );
    for s in set.structs() {
        let full = s.full_name();
        let rust_path = full.replace('.', "::");
        writeln!(
            registry,
            "        {full:?} => crate::tagged_json::decode_as::<crate::{rust_path}>(bytes),"
        )?;
    }
    registry.push_str("        _ => return None,\n    })\n}\n");
    std::fs::write(out_dir.join("registry.rs"), registry)?;
    Ok(())
}
