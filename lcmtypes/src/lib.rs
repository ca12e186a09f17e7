//! The hsc-rig LCM message types, generated at build time from `lcmtypes/hsc/*.lcm` by
//! `lcm-gen` (see `build.rs`).
//!
//! Module map:
//! - [`hsc`]: one struct per schema (`hsc::wheel_state_t`, `hsc::status_t`, ...), named and
//!   laid out exactly as the schema spells them; consts are associated consts
//!   (`hsc::event_t::KIND_FAULT`). Every type implements [`Message`] with its official
//!   fingerprint, so `T::decode(bytes)` / `value.encode()` interoperate with official LCM.
//!
//! The generated source is `$OUT_DIR/lcmtypes.rs`; `cargo run -p lcm-gen -- --rust -
//! lcmtypes/hsc/*.lcm` prints the same text for reading.

pub use lcm::Message;

include!(concat!(env!("OUT_DIR"), "/lcmtypes.rs"));
