//! Integration, end-to-end and official-LCM conformance tests.
//!
//! The tests themselves live in one integration binary, `tests/it/main.rs` (modules `support`,
//! `fingerprints`, `codec_vs_python`, `udpm_interop`, `java_fragments`, `logs`, `adversarial`,
//! `bench_c_peer`). This library holds what they share:
//! - [`payload`]: the deterministic payload pattern the peers in `peers/` compute too.
//! - [`tagged_json`]: serde → JSON with floats as exact bit tags, the format of the codec peer.

pub mod payload;
pub mod tagged_json;
