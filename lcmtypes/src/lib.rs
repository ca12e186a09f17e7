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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_types_round_trip() {
        let stop = hsc::estop_t {
            utime: 1_700_000_000_000_000,
            seq: 3,
            source: "footswitch".into(),
            reason: "participant let go".into(),
        };
        let bytes = stop.encode().unwrap();
        assert_eq!(bytes.len(), stop.encoded_len());
        assert_eq!(bytes[..8], hsc::estop_t::FINGERPRINT.to_be_bytes());
        assert_eq!(hsc::estop_t::decode(&bytes).unwrap(), stop);
        assert_eq!(<hsc::estop_t as Message>::TYPE_NAME, "hsc.estop_t");
    }
}
