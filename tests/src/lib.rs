//! Integration, end-to-end and official-LCM conformance tests.
//!
//! The tests themselves live in one integration binary, `tests/it/main.rs` (modules `support`,
//! `fingerprints`, `codec_vs_python`, `udpm_interop`, `java_fragments`, `logs`, `adversarial`,
//! `bench_c_peer`). This library holds what they share:
//! - the Rust our `lcm-gen` generates (at build time) for the fixture schemas
//!   (`tests/fixtures/lcm`: [`demo`], [`other`], [`plain_t`]) and for `lcmtypes/hsc` ([`hsc`]),
//!   included at the crate root so generated cross-package paths resolve as they would in any
//!   crate, plus [`GENERATED_FINGERPRINTS`] (every generated type's `FINGERPRINT`) and
//!   [`decode_tagged`] (decode by LCM type name).
//! - [`values`]: seeded random values of every fixture type, biased towards edge cases.
//! - [`payload`]: the deterministic payload pattern the peers in `peers/` compute too.
//! - [`tagged_json`]: serde → JSON with floats as exact bit tags, the format of the codec peer.

#![warn(missing_docs)]

include!(concat!(env!("OUT_DIR"), "/lcmtypes.rs"));
include!(concat!(env!("OUT_DIR"), "/registry.rs"));

pub mod payload;
pub mod tagged_json;
pub mod values;
