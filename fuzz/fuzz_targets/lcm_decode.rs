//! Every generated decoder (the hsc bus types as `hsc_lcmtypes` builds them, and the fixture
//! types of `hsc_tests`): the first input byte picks the type, the rest is the message.
//! Property: decoding never panics or over-allocates, and whatever decodes re-encodes to bytes
//! that decode to the same value and re-encode identically (encode ∘ decode is a projection).
#![no_main]

use hsc_lcmtypes::hsc;
use lcm::Message;
use libfuzzer_sys::fuzz_target;

/// Decode as `M` through `hsc_lcmtypes` and check the round trip.
fn bus_type<M: Message + PartialEq + std::fmt::Debug>(bytes: &[u8]) {
    let Ok(first) = M::decode(bytes) else { return };
    let again = match first.encode() {
        Ok(b) => b,
        Err(e) => panic!("decoded value does not re-encode: {e}"),
    };
    assert_eq!(
        again.len(),
        first.encoded_len(),
        "encoded_len disagrees with encode"
    );
    let second = match M::decode(&again) {
        Ok(v) => v,
        Err(e) => panic!("re-encoding does not decode: {e}"),
    };
    let third = second.encode().unwrap_or_default();
    assert_eq!(again, third, "encode(decode(encode(x))) != encode(x)");
}

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    let names = hsc_tests::GENERATED_FINGERPRINTS;
    let (name, _) = names[usize::from(pick) % names.len()];
    // Every type through the tagged-JSON registry (value compared with float bits exact).
    if let Some(Ok((json, again))) = hsc_tests::decode_tagged(name, bytes) {
        match hsc_tests::decode_tagged(name, &again) {
            Some(Ok((json2, again2))) => {
                assert_eq!(json, json2, "{name}: value changed through encode/decode");
                assert_eq!(again, again2, "{name}: re-encoding not stable");
            }
            other => panic!("{name}: re-encoding does not decode: {other:?}"),
        }
    }
    // The bus types as the daemon links them.
    match name {
        "hsc.authority_t" => bus_type::<hsc::authority_t>(bytes),
        "hsc.automation_intent_t" => bus_type::<hsc::automation_intent_t>(bytes),
        "hsc.estop_t" => bus_type::<hsc::estop_t>(bytes),
        "hsc.event_t" => bus_type::<hsc::event_t>(bytes),
        "hsc.human_intent_t" => bus_type::<hsc::human_intent_t>(bytes),
        "hsc.status_t" => bus_type::<hsc::status_t>(bytes),
        "hsc.trial_cmd_t" => bus_type::<hsc::trial_cmd_t>(bytes),
        "hsc.wheel_state_t" => bus_type::<hsc::wheel_state_t>(bytes),
        _ => {}
    }
});
