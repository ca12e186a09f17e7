//! The hsc-rig LCM message types, generated at build time from `lcmtypes/hsc/*.lcm` by
//! `lcm-gen` (see `build.rs`).
//!
//! Module map:
//! - [`hsc`]: one struct per schema (`hsc::wheel_state_t`, `hsc::status_t`, ...), named and
//!   laid out exactly as the schema spells them; consts are associated consts
//!   (`hsc::event_t::KIND_FAULT`). Every type implements [`Message`] with its official
//!   fingerprint, so `T::decode(bytes)` / `value.encode()` interoperate with official LCM.
//! - [`channels`]: every channel name, typed by the message it carries.
//!
//! The generated source is `$OUT_DIR/lcmtypes.rs`; `cargo run -p lcm-gen -- --rust -
//! lcmtypes/hsc/*.lcm` prints the same text for reading.

#![warn(missing_docs)]

pub use lcm::Message;

pub mod channels;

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

    /// The driving world's three schemas: every field survives a round trip.
    #[test]
    fn driving_world_types_round_trip() {
        let v = hsc::vehicle_state_t {
            utime: 5,
            seq: 6,
            wheel_tick: 7,
            x_m: 1.5,
            heading_rad: -0.25,
            lane: -1,
            obstacle_clearance_m: 1e9,
            flags: hsc::vehicle_state_t::COLLISION | hsc::vehicle_state_t::OFF_ROAD,
            trial_id: 3,
            source: "hsc-drive".into(),
            ..Default::default()
        };
        let back = hsc::vehicle_state_t::decode(&v.encode().unwrap()).unwrap();
        assert_eq!(back, v);
        assert_eq!(back.flags, 5);
        let r = hsc::road_torque_t {
            utime: 1,
            seq: 2,
            tick: -1,
            valid_ticks: 10,
            wheel_tick: 99,
            trial_id: -1,
            torque_nm: -0.75,
            source: "sim".into(),
        };
        assert_eq!(hsc::road_torque_t::decode(&r.encode().unwrap()).unwrap(), r);
        let h = hsc::sim_human_t {
            utime: 1,
            seq: 2,
            tick: 100,
            valid_ticks: 10,
            wheel_tick: 99,
            trial_id: 4,
            target_angle_rad: 0.2,
            target_rate_rad_s: -0.1,
            k_h_nm_per_rad: 1.0,
            b_h_nms_per_rad: 0.01,
            source: "P03".into(),
        };
        assert_eq!(hsc::sim_human_t::decode(&h.encode().unwrap()).unwrap(), h);
        // Three distinct types on the wire.
        let fps = [
            hsc::vehicle_state_t::FINGERPRINT,
            hsc::road_torque_t::FINGERPRINT,
            hsc::sim_human_t::FINGERPRINT,
        ];
        assert!(fps[0] != fps[1] && fps[1] != fps[2] && fps[0] != fps[2]);
    }
}
