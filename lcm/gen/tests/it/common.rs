//! Fixture lists shared by the integration tests, and their proptest persistence.

use std::path::{Path, PathBuf};

use proptest::test_runner::{Config as ProptestConfig, FileFailurePersistence};

/// The workspace root (two levels above this crate).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The six official fixtures of spec 4.3, workspace-relative, in a fixed order.
pub const SPEC_FIXTURES: &[&str] = &[
    "tests/fixtures/lcm/demo/matrix_t.lcm",
    "tests/fixtures/lcm/demo/point_t.lcm",
    "tests/fixtures/lcm/demo/sample_t.lcm",
    "tests/fixtures/lcm/extra/plain_t.lcm",
    "tests/fixtures/lcm/extra/tree_t.lcm",
    "tests/fixtures/lcm/extra/wrap_t.lcm",
];

/// This crate's own edge-case schemas.
pub const EDGE_FIXTURES: &[&str] = &[
    "lcm/gen/tests/fixtures/edge/big_t.lcm",
    "lcm/gen/tests/fixtures/edge/combos_t.lcm",
    "lcm/gen/tests/fixtures/edge/deep_leaf_t.lcm",
    "lcm/gen/tests/fixtures/edge/empty_t.lcm",
    "lcm/gen/tests/fixtures/edge/weird_names.lcm",
];

pub fn read(rel: &str) -> String {
    std::fs::read_to_string(workspace().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// Parses each file under its workspace-relative name and resolves them together.
pub fn load(rels: &[&str]) -> lcm_gen::TypeSet {
    let schemas: Vec<_> = rels
        .iter()
        .map(|rel| lcm_gen::parse(rel, &read(rel)).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    lcm_gen::resolve(&schemas).unwrap_or_else(|e| panic!("{e}"))
}

/// `config` with its failing cases saved beside the module, as `tests/it/MODULE.proptest-regressions`.
/// proptest's default (`SourceParallel`) walks up from the module file to the first directory
/// holding a `main.rs`, which is now `tests/it/`, and would use `tests/proptest-regressions/MODULE.txt`;
/// with `tests/X.rs` there was no `main.rs` above, and the default fell back to the file beside
/// the source, where the rest of the workspace keeps them.
pub fn persist_beside_module(config: ProptestConfig) -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..config
    }
}
