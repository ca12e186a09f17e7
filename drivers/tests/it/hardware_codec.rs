//! The bridge protocol codec: every message round-trips through packet and frame, the layout
//! matches PROTOCOL.md byte for byte, damaged frames are refused with the right reason, and no
//! byte sequence whatsoever panics the deframer.

use hsc_drivers::hardware::cobs;
use hsc_drivers::hardware::crc::crc16_ccitt_false;
use hsc_drivers::hardware::frame::{self, Deframer, FrameError, MAX_BLOCK};
use hsc_drivers::hardware::message::{DecodeError, MAX_PACKET, payload_len};
use hsc_drivers::hardware::{DeviceMsg, HostMsg, Sample};
use proptest::prelude::*;

fn host_msgs() -> Vec<HostMsg> {
    vec![
        HostMsg::Hello {
            version: 1,
            nonce: 0xDEAD_BEEF,
        },
        HostMsg::Config {
            seq: 1,
            current_limit_ma: 20_000,
            watchdog_ms: 20,
            sample_period_us: 1000,
        },
        HostMsg::Enable { seq: 2 },
        HostMsg::Disable { seq: u32::MAX },
        HostMsg::MotorCurrent {
            seq: 3,
            current_ma: -12_345,
        },
        HostMsg::MotorCurrent {
            seq: 0,
            current_ma: 0,
        },
        HostMsg::Heartbeat { seq: 4 },
    ]
}

fn device_msgs() -> Vec<DeviceMsg> {
    vec![
        DeviceMsg::HelloReply {
            version: 1,
            nonce: 7,
            firmware: 0x0102_0304,
            sample_period_us: 1000,
            max_current_ma: 20_000,
        },
        DeviceMsg::Sample(Sample {
            sample_seq: 9,
            device_time_us: 123_456,
            encoder_count: -5000,
            grip_adc: 0xFFFE,
            current_ma: 1500,
            fault_bits: 0x0021,
            flags: 3,
            last_seq: 42,
        }),
        DeviceMsg::Sample(Sample::default()),
        DeviceMsg::Fault {
            device_time_us: 1,
            fault_bits: 1,
            last_seq: 2,
        },
        DeviceMsg::Reject { seq: 5, reason: 1 },
    ]
}

#[test]
fn every_message_round_trips_through_packet_and_frame() {
    for m in host_msgs() {
        let mut p = Vec::new();
        m.encode_into(&mut p);
        assert_eq!(p.len(), 1 + payload_len(p[0]).unwrap_or(0) + 2, "{m:?}");
        assert!(p.len() <= MAX_PACKET);
        assert_eq!(HostMsg::decode(&p), Ok(m));
        let mut f = Vec::new();
        frame::encode_host(&m, &mut f);
        assert_eq!(f.last(), Some(&0));
        assert!(!f[..f.len() - 1].contains(&0));
        let mut got = Vec::new();
        Deframer::new().push_host(&f, |r| got.push(r));
        assert_eq!(got, vec![Ok(m)]);
    }
    for m in device_msgs() {
        let mut p = Vec::new();
        m.encode_into(&mut p);
        assert_eq!(p.len(), 1 + payload_len(p[0]).unwrap_or(0) + 2, "{m:?}");
        assert_eq!(DeviceMsg::decode(&p), Ok(m));
        let mut f = Vec::new();
        frame::encode_device(&m, &mut f);
        let mut got = Vec::new();
        Deframer::new().push_device(&f, |r| got.push(r));
        assert_eq!(got, vec![Ok(m)]);
    }
}

#[test]
fn layout_matches_the_protocol_document() {
    // PROTOCOL.md §4 example: MOTOR_CURRENT seq 1, -1000 mA.
    let mut p = Vec::new();
    HostMsg::MotorCurrent {
        seq: 1,
        current_ma: -1000,
    }
    .encode_into(&mut p);
    let crc = crc16_ccitt_false(&p[..9]);
    let mut want = vec![0x05, 0x01, 0x00, 0x00, 0x00, 0x18, 0xFC, 0xFF, 0xFF];
    want.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(p, want);
    // The CRC of that example as printed in the document.
    assert_eq!(
        crc, 0x3D35,
        "update PROTOCOL.md §4 if this changes: {crc:#06x}"
    );
    let mut f = Vec::new();
    frame::encode_host(
        &HostMsg::MotorCurrent {
            seq: 1,
            current_ma: -1000,
        },
        &mut f,
    );
    let mut stuffed = Vec::new();
    cobs::encode_into(&want, &mut stuffed);
    stuffed.push(0);
    assert_eq!(f, stuffed);
    // The frame as printed in PROTOCOL.md §4 (cross-checked with Python's binascii.crc_hqx).
    assert_eq!(
        f,
        [
            0x03, 0x05, 0x01, 0x01, 0x01, 0x07, 0x18, 0xFC, 0xFF, 0xFF, 0x35, 0x3D, 0x00
        ]
    );
    // Sample: little endian throughout, reserved bytes zero.
    let mut s = Vec::new();
    DeviceMsg::Sample(Sample {
        sample_seq: 0x0403_0201,
        encoder_count: -2,
        ..Sample::default()
    })
    .encode_into(&mut s);
    assert_eq!(&s[..5], &[0x82, 0x01, 0x02, 0x03, 0x04]);
    assert_eq!(&s[9..13], &(-2i32).to_le_bytes());
    assert_eq!(&s[26..28], &[0, 0]);
}

#[test]
fn damaged_packets_are_refused_with_the_reason() {
    let mut p = Vec::new();
    HostMsg::Enable { seq: 1 }.encode_into(&mut p);
    for i in 0..p.len() {
        for bit in 0..8 {
            let mut q = p.clone();
            q[i] ^= 1 << bit;
            // CRC-16 detects every single-bit error.
            assert!(
                matches!(HostMsg::decode(&q), Err(DecodeError::Crc { .. })),
                "byte {i} bit {bit}"
            );
        }
    }
    assert_eq!(
        HostMsg::decode(&[0x03, 0x00]),
        Err(DecodeError::TooShort(2))
    );
    let with_crc = |body: &[u8]| {
        let mut v = body.to_vec();
        v.extend_from_slice(&crc16_ccitt_false(body).to_le_bytes());
        v
    };
    assert_eq!(
        HostMsg::decode(&with_crc(&[0x7F, 1])),
        Err(DecodeError::UnknownType(0x7F))
    );
    assert_eq!(
        HostMsg::decode(&with_crc(&[0x03, 1, 2])),
        Err(DecodeError::Length {
            ty: 0x03,
            want: 4,
            got: 2
        })
    );
    // A device message is not a host message, and the other way round.
    assert_eq!(
        HostMsg::decode(&with_crc(&[0x84, 0, 0, 0, 0, 0])),
        Err(DecodeError::UnknownType(0x84))
    );
    assert_eq!(
        DeviceMsg::decode(&with_crc(&[0x03, 0, 0, 0, 0])),
        Err(DecodeError::UnknownType(0x03))
    );
}

#[test]
fn deframer_resynchronises_after_garbage_and_overlong_frames() {
    let mut stream = vec![0x55, 0x13, 0x00]; // a garbage frame
    stream.extend(std::iter::repeat_n(0x11, MAX_BLOCK + 10)); // an overlong one
    stream.push(0);
    stream.push(0); // an empty frame: ignored
    let m = HostMsg::Heartbeat { seq: 77 };
    frame::encode_host(&m, &mut stream);
    for chunk in [1usize, 2, 7, 1000] {
        let mut d = Deframer::new();
        let mut got = Vec::new();
        for c in stream.chunks(chunk) {
            d.push_host(c, |r| got.push(r));
        }
        assert_eq!(got.len(), 3, "chunk {chunk}: {got:?}");
        assert!(got[0].is_err());
        assert_eq!(got[1], Err(FrameError::Overlong));
        assert_eq!(got[2], Ok(m));
    }
}

#[test]
fn crc_errors_are_told_apart_from_framing_errors() {
    let mut f = Vec::new();
    frame::encode_device(&DeviceMsg::Reject { seq: 1, reason: 2 }, &mut f);
    let n = f.len();
    f[n - 2] ^= 0x40;
    let mut got = Vec::new();
    Deframer::new().push_device(&f, |r| got.push(r));
    assert!(got[0].as_ref().err().is_some_and(FrameError::is_crc));
    let mut got = Vec::new();
    Deframer::new().push_device(&[0x09, 1, 2, 0], |r| got.push(r));
    assert!(got[0].as_ref().err().is_some_and(|e| !e.is_crc()));
}

proptest! {
    #![proptest_config(crate::common::persist_beside_module(ProptestConfig::with_cases(2000)))]

    #[test]
    fn random_bytes_never_panic_the_deframer(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut d = Deframer::new();
        let mut n = 0;
        d.push_device(&bytes, |_| n += 1);
        d.push_host(&bytes, |_| n += 1);
        // At most one result per delimiter, plus one per overlong run.
        let zeros = bytes.iter().filter(|&&b| b == 0).count();
        prop_assert!(n <= 2 * (zeros + bytes.len() / MAX_BLOCK + 1));
    }

    #[test]
    fn random_packets_decode_or_refuse_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
        let _ = HostMsg::decode(&bytes);
        let _ = DeviceMsg::decode(&bytes);
        let mut out = Vec::new();
        let _ = cobs::decode_into(&bytes, &mut out, MAX_PACKET);
    }

    #[test]
    fn a_frame_survives_any_garbage_before_it(
        garbage in proptest::collection::vec(any::<u8>(), 0..200),
        seq in any::<u32>(),
        current_ma in any::<i32>(),
    ) {
        let m = HostMsg::MotorCurrent { seq, current_ma };
        let mut stream = garbage;
        stream.push(0);
        frame::encode_host(&m, &mut stream);
        let mut got = Vec::new();
        Deframer::new().push_host(&stream, |r| got.push(r));
        prop_assert_eq!(got.last(), Some(&Ok(m)));
    }

    #[test]
    fn samples_round_trip(s in (any::<u32>(), any::<u32>(), any::<i32>(), any::<u16>(), any::<i32>(), any::<u16>(), any::<u8>(), any::<u32>())) {
        let s = Sample { sample_seq: s.0, device_time_us: s.1, encoder_count: s.2, grip_adc: s.3, current_ma: s.4, fault_bits: s.5, flags: s.6, last_seq: s.7 };
        let mut f = Vec::new();
        frame::encode_device(&DeviceMsg::Sample(s), &mut f);
        let mut got = Vec::new();
        Deframer::new().push_device(&f, |r| got.push(r));
        prop_assert_eq!(got, vec![Ok(DeviceMsg::Sample(s))]);
    }
}
