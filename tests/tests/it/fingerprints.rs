//! Fingerprints: ours against the official lcm-gen for every schema in the repository.
//!
//! Oracles, both official: `lcm-gen -d FILE` (the base hash of each struct, plus its members,
//! one file per call because the `package` directive leaks across files in one call) and the
//! official generated Python's `_get_packed_fingerprint()` (the full recursive fingerprint).

use crate::support::{self, PEER_TIMEOUT, run_to_completion};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every `.lcm` schema the project owns: `lcmtypes/hsc/*.lcm` and `tests/fixtures/lcm/**`.
pub fn all_schemas() -> Vec<PathBuf> {
    let mut out = Vec::new();
    collect_lcm(&support::workspace_root().join("lcmtypes/hsc"), &mut out);
    collect_lcm(&support::fixture("lcm"), &mut out);
    out.sort();
    assert!(
        out.len() >= 6,
        "expected at least the six fixture schemas, found {out:?}"
    );
    out
}

fn collect_lcm(dir: &Path, out: &mut Vec<PathBuf>) {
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

/// One struct as `lcm-gen -d` prints it.
#[derive(Debug, Clone)]
pub struct OfficialStruct {
    pub name: String,
    pub base_hash: u64,
    /// Member type names in declaration order (primitives included).
    pub member_types: Vec<String>,
}

/// Parses `lcm-gen -d` output. Its hash is printed with `%16` hex, so a leading zero shows as a
/// space; spaces inside the brackets are removed before parsing.
pub fn parse_lcmgen_dump(text: &str) -> Vec<OfficialStruct> {
    let mut out: Vec<OfficialStruct> = Vec::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("struct ") {
            let (name, hash) = rest
                .split_once(" [hash=0x")
                .unwrap_or_else(|| panic!("unexpected lcm-gen -d line: {line}"));
            let hex: String = hash.trim_end_matches(']').split_whitespace().collect();
            let base_hash = u64::from_str_radix(&hex, 16)
                .unwrap_or_else(|e| panic!("bad hash in lcm-gen -d line {line}: {e}"));
            out.push(OfficialStruct {
                name: name.trim().to_owned(),
                base_hash,
                member_types: Vec::new(),
            });
        } else if line.starts_with('\t') && !line.trim().is_empty() {
            let ty = line
                .split_whitespace()
                .next()
                .unwrap_or_default()
                .to_owned();
            if let Some(last) = out.last_mut() {
                last.member_types.push(ty);
            }
        }
    }
    out
}

/// Official base hashes and members, one lcm-gen call per file.
pub fn official_structs(schemas: &[PathBuf]) -> BTreeMap<String, OfficialStruct> {
    let lcmgen = support::lcm_tool("lcm-gen");
    let mut out = BTreeMap::new();
    for file in schemas {
        let mut cmd = Command::new(&lcmgen);
        cmd.arg("-d").arg(file);
        support::peer_env(&mut cmd);
        let text = run_to_completion("lcm-gen -d", cmd, PEER_TIMEOUT);
        let structs = parse_lcmgen_dump(&text);
        assert!(
            !structs.is_empty(),
            "lcm-gen -d {} printed no struct:\n{text}",
            file.display()
        );
        for s in structs {
            out.insert(s.name.clone(), s);
        }
    }
    out
}

/// Official full fingerprints from the generated Python of every schema (one lcm-gen call per
/// file, all into one directory), read back by `peers/fingerprint_peer.py`.
pub fn official_full_fingerprints(schemas: &[PathBuf], names: &[String]) -> BTreeMap<String, u64> {
    let dir = support::official_python_types(schemas);
    let mut cmd = support::python_command("fingerprint_peer.py");
    cmd.arg(dir.path()).args(names);
    let text = run_to_completion("fingerprint_peer.py", cmd, PEER_TIMEOUT);
    parse_fingerprint_lines(&text)
}

/// Parses `name 0x<hex>` lines (the format of `lcm-gen --fingerprints` and the peer).
pub fn parse_fingerprint_lines(text: &str) -> BTreeMap<String, u64> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (name, hex) = l
                .trim()
                .split_once(' ')
                .unwrap_or_else(|| panic!("bad fingerprint line: {l}"));
            let hex = hex.trim().trim_start_matches("0x");
            let fp = u64::from_str_radix(hex, 16)
                .unwrap_or_else(|e| panic!("bad fingerprint line {l}: {e}"));
            (name.to_owned(), fp)
        })
        .collect()
}

/// The recursive fingerprint of spec section 4.2 computed from the official `-d` dump: a third
/// implementation that checks the two official oracles against each other.
fn fp_from_dump(name: &str, all: &BTreeMap<String, OfficialStruct>, parents: &[String]) -> u64 {
    if parents.iter().any(|p| p == name) {
        return 0;
    }
    let s = all
        .get(name)
        .unwrap_or_else(|| panic!("lcm-gen -d never printed struct {name}"));
    let mut path = parents.to_vec();
    path.push(name.to_owned());
    let mut h = s.base_hash;
    for ty in &s.member_types {
        if ty.contains('.') || all.contains_key(ty) {
            h = h.wrapping_add(fp_from_dump(ty, all, &path));
        }
    }
    h.rotate_left(1)
}

/// Spec section 4.3: the values the fixture package must produce.
const SPEC_TABLE: [(&str, u64, u64); 6] = [
    ("demo.point_t", 0x7482c61a611425a9, 0xe9058c34c2284b52),
    ("demo.sample_t", 0x293b5806a01ce62d, 0x2481c876c48a62fe),
    ("demo.matrix_t", 0x8b00824490673934, 0x310fade02e33cf09),
    ("other.tree_t", 0xa3ac16a34f09d0d9, 0x47582d469e13a1b3),
    ("other.wrap_t", 0xf3c3f888dfbf386c, 0x02969a68cce3cd78),
    ("plain_t", 0x38a47be30f995087, 0x7148f7c61f32a10e),
];

/// Both official oracles, for every schema; checked against each other and the spec table so a
/// broken oracle cannot make the comparison with ours vacuous.
pub fn official_fingerprints() -> BTreeMap<String, (u64, u64)> {
    let schemas = all_schemas();
    let structs = official_structs(&schemas);
    let names: Vec<String> = structs.keys().cloned().collect();
    let full = official_full_fingerprints(&schemas, &names);
    let mut out = BTreeMap::new();
    for (name, s) in &structs {
        let py = *full
            .get(name)
            .unwrap_or_else(|| panic!("official Python has no fingerprint for {name}"));
        assert_eq!(
            fp_from_dump(name, &structs, &[]),
            py,
            "{name}: lcm-gen -d base hashes and generated Python disagree"
        );
        out.insert(name.clone(), (s.base_hash, py));
    }
    out
}

#[test]
fn official_oracles_agree_with_each_other_and_the_spec_table() {
    let official = official_fingerprints();
    for (name, base, full) in SPEC_TABLE {
        let got = official
            .get(name)
            .unwrap_or_else(|| panic!("fixture type {name} missing from lcm-gen output"));
        assert_eq!(*got, (base, full), "{name}: official lcm-gen vs spec 4.3");
    }
    let hsc = official.keys().filter(|n| n.starts_with("hsc.")).count();
    let on_disk = all_schemas()
        .iter()
        .filter(|p| p.parent().is_some_and(|d| d.ends_with("lcmtypes/hsc")))
        .count();
    assert!(
        hsc >= on_disk,
        "{on_disk} hsc schemas on disk but only {hsc} hsc.* types from lcm-gen"
    );
}

#[test]
fn lcmgen_dump_parser_handles_a_space_padded_hash() {
    let dump = "struct other.wrap_t [hash=0x 2969a68cce3cd78]\n\tint64_t   t\n\tdemo.point_t   pts [ (const) 2 ]\n";
    let s = parse_lcmgen_dump(dump);
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].base_hash, 0x02969a68cce3cd78);
    assert_eq!(s[0].member_types, ["int64_t", "demo.point_t"]);
}

#[test]
fn ours_match_official_for_every_schema() {
    let official = official_fingerprints();
    let schemas = all_schemas();

    // 1. The FINGERPRINT consts our generator emitted (tests/build.rs), one per type.
    let generated: BTreeMap<String, u64> = hsc_tests::GENERATED_FINGERPRINTS
        .iter()
        .map(|(n, fp)| ((*n).to_owned(), *fp))
        .collect();
    assert_eq!(
        generated.keys().collect::<Vec<_>>(),
        official.keys().collect::<Vec<_>>(),
        "our generated types and the official lcm-gen's differ"
    );
    for (name, (_, full)) in &official {
        assert_eq!(
            generated[name], *full,
            "{name}: generated FINGERPRINT {:#018x}, official {full:#018x}",
            generated[name]
        );
    }

    // 2. The library API: base hash (what `lcm-gen -d` prints) and full fingerprint.
    let set = lcm_gen::load(&schemas).unwrap_or_else(|e| panic!("lcm_gen::load: {e}"));
    for (name, (base, full)) in &official {
        assert_eq!(set.base_hash(name), Some(*base), "{name}: base hash");
        assert_eq!(set.fingerprint(name), Some(*full), "{name}: fingerprint");
    }

    // 3. Our binary, `lcm-gen --fingerprints FILE...` (all files in one call: ours must not
    //    leak a package across files, unlike lcm-gen 1.5.3).
    let mut cmd = Command::new(support::workspace_binary("lcm-gen", "lcm-gen"));
    cmd.arg("--fingerprints").args(&schemas);
    let printed = parse_fingerprint_lines(&run_to_completion(
        "lcm-gen --fingerprints",
        cmd,
        PEER_TIMEOUT,
    ));
    let want: BTreeMap<String, u64> = official.iter().map(|(n, (_, f))| (n.clone(), *f)).collect();
    assert_eq!(printed, want, "lcm-gen --fingerprints vs official");
}
