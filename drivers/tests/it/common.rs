//! Shared by the modules: where proptest keeps the cases it saves.

use proptest::test_runner::{Config as ProptestConfig, FileFailurePersistence};

/// `config` with its failing cases saved and replayed beside the module, as
/// `tests/it/MODULE.proptest-regressions` (so `hardware_codec.proptest-regressions` keeps being
/// replayed). proptest's default (`SourceParallel`) walks up from the module file to the first
/// directory holding a `main.rs`, which is now `tests/it/`, and would read
/// `tests/proptest-regressions/MODULE.txt` instead; with `tests/X.rs` there was no `main.rs`
/// above, and the default fell back to the file beside the source.
pub fn persist_beside_module(config: ProptestConfig) -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..config
    }
}
