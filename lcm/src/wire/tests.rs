use super::*;
use proptest::prelude::*;

/// All datagrams of one message.
fn datagrams(channel: &str, payload: &[u8], seqno: u32, opts: FrameOptions) -> Vec<Vec<u8>> {
    let mut frames = frame(channel, payload, seqno, opts).expect("frame");
    let mut out = Vec::new();
    let mut buf = Vec::new();
    while frames.next_into(&mut buf) {
        out.push(buf.clone());
    }
    assert!(buf.is_empty(), "a finished Frames leaves the buffer empty");
    assert_eq!(out.len(), frames.len());
    out
}

/// (datagram length, fragment offset) of each fragment.
fn layout(ds: &[Vec<u8>]) -> Vec<(usize, u32)> {
    ds.iter()
        .map(|d| match parse_datagram(d).expect("parse") {
            Datagram::Fragment { offset, .. } => (d.len(), offset),
            Datagram::Short { .. } => (d.len(), 0),
        })
        .collect()
}

#[test]
fn liblcm_short_limit_is_65507_byte_datagram() {
    let ds = datagrams("X", &vec![7; 65_497], 0, FrameOptions::liblcm());
    assert_eq!(ds.len(), 1);
    assert_eq!(ds[0].len(), 65_507);
    assert_eq!(&ds[0][..4], b"LC02");

    let ds = datagrams("X", &vec![7; 65_498], 0, FrameOptions::liblcm());
    assert_eq!(ds.len(), 2);
    assert_eq!(&ds[0][..4], b"LC03");
}

#[test]
fn liblcm_fragment_sizes_and_offsets() {
    let ds = datagrams("X", &vec![1; 100_000], 0, FrameOptions::liblcm());
    assert_eq!(layout(&ds), vec![(65_507, 0), (34_535, 65_485)]);

    let ds = datagrams("X", &vec![1; 300_000], 0, FrameOptions::liblcm());
    let offsets: Vec<u32> = layout(&ds).iter().map(|&(_, o)| o).collect();
    assert_eq!(offsets, vec![0, 65_485, 130_972, 196_459, 261_946]);
    assert!(layout(&ds)[..4].iter().all(|&(len, _)| len == 65_507));
}

#[test]
fn java_framing() {
    let ds = datagrams("X", &vec![1; 63_999], 0, FrameOptions::java());
    assert_eq!(ds.len(), 1);
    assert_eq!(ds[0].len(), 64_009);

    let ds = datagrams("X", &vec![1; 64_000], 0, FrameOptions::java());
    assert_eq!(layout(&ds), vec![(64_020, 0), (22, 63_998)]);

    let ds = datagrams("X", &vec![1; 100_000], 0, FrameOptions::java());
    assert_eq!(layout(&ds), vec![(64_020, 0), (36_022, 63_998)]);
}

#[test]
fn fragment_header_fields() {
    let payload: Vec<u8> = (0..100_000u32).map(|i| i as u8).collect();
    let ds = datagrams("X", &payload, 0xDEAD_BEEF, FrameOptions::liblcm());
    let d1 = &ds[1];
    assert_eq!(
        &d1[..20],
        &[
            0x4C, 0x43, 0x30, 0x33, // LC03
            0xDE, 0xAD, 0xBE, 0xEF, // seqno
            0x00, 0x01, 0x86, 0xA0, // msg_size 100000
            0x00, 0x00, 0xFF, 0xCD, // offset 65485
            0x00, 0x01, // fragment_no
            0x00, 0x02, // n_fragments
        ]
    );
    assert_eq!(&ds[0][20..22], b"X\0");
    assert_eq!(&ds[0][22..], &payload[..65_485]);
    assert_eq!(&d1[20..], &payload[65_485..]);
}

#[test]
fn channel_length_limit() {
    let ok = "c".repeat(63);
    assert!(frame(&ok, b"x", 0, FrameOptions::liblcm()).is_ok());
    let long = "c".repeat(64);
    assert_eq!(
        frame(&long, b"x", 0, FrameOptions::liblcm()).err(),
        Some(FrameError::ChannelTooLong { len: 64 })
    );
    assert_eq!(
        frame("a\0b", b"x", 0, FrameOptions::liblcm()).err(),
        Some(FrameError::ChannelHasNul)
    );

    // Receiver side: a 63-byte name parses, a 64-byte one is dropped.
    let mut d = b"LC02\0\0\0\0".to_vec();
    d.extend_from_slice(ok.as_bytes());
    d.extend_from_slice(b"\0data");
    assert!(matches!(parse_datagram(&d), Ok(Datagram::Short { channel, .. }) if channel == ok));
    let mut d = b"LC02\0\0\0\0".to_vec();
    d.extend_from_slice(long.as_bytes());
    d.extend_from_slice(b"\0data");
    assert_eq!(
        parse_datagram(&d),
        Err(Malformed::ChannelTooLong { len: 64 })
    );
}

fn unhex(s: &str) -> Vec<u8> {
    let s: String = s.split_whitespace().collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

#[test]
fn point_datagram_layout_matches_spec() {
    // demo.point_t {x, y, label} from the spec's annotated example: 44 bytes.
    let point = unhex(
        "e9058c34c2284b52 c0cbe5a492492492 c0c9b00000000000
         00000010 6c6162656c233835352dc3bce282ac 00",
    );
    assert_eq!(point.len(), 44);
    let ds = datagrams("POINT", &point, 0, FrameOptions::liblcm());
    let mut expected = unhex("4c433032 00000000");
    expected.extend_from_slice(b"POINT\0");
    expected.extend_from_slice(&point);
    assert_eq!(ds, vec![expected]);
    assert_eq!(
        parse_datagram(&ds[0]),
        Ok(Datagram::Short {
            seqno: 0,
            channel: "POINT",
            payload: &point
        })
    );
}

#[test]
fn empty_payload_is_one_short_datagram() {
    let ds = datagrams("EMPTY", b"", 5, FrameOptions::liblcm());
    assert_eq!(ds, vec![b"LC02\0\0\0\x05EMPTY\0".to_vec()]);
}

#[test]
fn frame_rejects_what_cannot_be_sent() {
    let tiny = FrameOptions {
        short_max: 0,
        fragment_payload: 3,
        count_nul: true,
    };
    assert_eq!(
        frame("ABC", b"x", 0, tiny).err(),
        Some(FrameError::FragmentTooSmall {
            fragment_payload: 3,
            channel_len: 3
        })
    );
    let one_byte = FrameOptions {
        short_max: 0,
        fragment_payload: 1,
        count_nul: true,
    };
    let payload = vec![0; 70_000];
    assert_eq!(
        frame("", &payload, 0, one_byte).err(),
        Some(FrameError::TooManyFragments { count: 70_001 })
    );
    let huge = vec![0; MAX_MESSAGE_SIZE + 1];
    assert_eq!(
        frame("X", &huge, 0, FrameOptions::liblcm()).err(),
        Some(FrameError::MessageTooLarge {
            len: MAX_MESSAGE_SIZE + 1
        })
    );
}

#[test]
fn parse_rejections() {
    assert_eq!(parse_datagram(b"LC02"), Err(Malformed::TooShort { len: 4 }));
    assert_eq!(
        parse_datagram(b"LC04\0\0\0\0X\0"),
        Err(Malformed::BadMagic { magic: 0x4C43_3034 })
    );
    assert_eq!(parse_datagram(b"LC02\0\0\0\0XYZ"), Err(Malformed::NoNul));
    assert_eq!(
        parse_datagram(b"LC02\0\0\0\0\xff\0"),
        Err(Malformed::BadUtf8Channel)
    );
    assert_eq!(
        parse_datagram(b"LC03\0\0\0\0\0\0\0\x05"),
        Err(Malformed::TooShort { len: 12 })
    );

    let frag = |msg_size: u32, offset: u32, no: u16, n: u16, data: &[u8]| {
        let mut d = FRAGMENT_MAGIC.to_be_bytes().to_vec();
        d.extend_from_slice(&9u32.to_be_bytes());
        d.extend_from_slice(&msg_size.to_be_bytes());
        d.extend_from_slice(&offset.to_be_bytes());
        d.extend_from_slice(&no.to_be_bytes());
        d.extend_from_slice(&n.to_be_bytes());
        d.extend_from_slice(data);
        d
    };
    assert_eq!(
        parse_datagram(&frag(10, 0, 0, 0, b"X\0ab")),
        Err(Malformed::ZeroFragments)
    );
    assert_eq!(
        parse_datagram(&frag(10, 0, 2, 2, b"ab")),
        Err(Malformed::FragmentNoOutOfRange {
            fragment_no: 2,
            n_fragments: 2
        })
    );
    assert_eq!(
        parse_datagram(&frag((1 << 28) + 1, 0, 1, 2, b"ab")),
        Err(Malformed::MessageTooLarge {
            msg_size: (1 << 28) + 1
        })
    );
    assert_eq!(
        parse_datagram(&frag(10, 9, 1, 2, b"ab")),
        Err(Malformed::FragmentOutOfBounds {
            offset: 9,
            len: 2,
            msg_size: 10
        })
    );
    // Offsets near u32::MAX must not wrap around into the message.
    assert!(matches!(
        parse_datagram(&frag(10, u32::MAX, 1, 2, b"ab")),
        Err(Malformed::FragmentOutOfBounds { .. })
    ));
    // Fragment 0's channel does not count against msg_size.
    assert!(parse_datagram(&frag(2, 0, 0, 1, b"CHAN\0ab")).is_ok());
    assert_eq!(
        parse_datagram(&frag(10, 0, 0, 2, b"CHAN")),
        Err(Malformed::NoNul)
    );
    assert_eq!(
        parse_datagram(&frag(10, 2, 1, 2, b"")),
        Err(Malformed::EmptyFragment { fragment_no: 1 })
    );
    assert_eq!(fragment_seqno(&frag(10, 2, 1, 2, b"")), Some(9));
    assert_eq!(fragment_seqno(b"LC02\0\0\0\x09X\0"), None);
}

fn arb_opts() -> impl Strategy<Value = FrameOptions> {
    prop_oneof![
        Just(FrameOptions::liblcm()),
        Just(FrameOptions::java()),
        (0usize..200, 10usize..300, any::<bool>()).prop_map(
            |(short_max, fragment_payload, count_nul)| {
                FrameOptions {
                    short_max,
                    fragment_payload,
                    count_nul,
                }
            }
        ),
    ]
}

proptest! {
    /// Framing then parsing gives back the channel and every payload byte exactly once, with
    /// every datagram within the sender's size limits.
    #[test]
    fn frame_parse_roundtrip(
        channel in "[A-Za-z0-9_]{0,9}",
        payload in proptest::collection::vec(any::<u8>(), 0..200_000),
        seqno in any::<u32>(),
        opts in arb_opts(),
    ) {
        let ds = datagrams(&channel, &payload, seqno, opts);
        let short = channel.len() + usize::from(opts.count_nul) + payload.len() <= opts.short_max;
        if short {
            prop_assert_eq!(ds.len(), 1);
            prop_assert_eq!(
                parse_datagram(&ds[0]),
                Ok(Datagram::Short { seqno, channel: &channel, payload: &payload })
            );
        } else {
            let mut rebuilt = vec![None; payload.len()];
            for (i, d) in ds.iter().enumerate() {
                prop_assert!(d.len() <= FRAGMENT_HEADER_LEN + opts.fragment_payload);
                let Ok(Datagram::Fragment { seqno: s, msg_size, offset, fragment_no, n_fragments, data }) =
                    parse_datagram(d) else { panic!("not a valid fragment") };
                prop_assert_eq!(s, seqno);
                prop_assert_eq!(msg_size as usize, payload.len());
                prop_assert_eq!(fragment_no as usize, i);
                prop_assert_eq!(n_fragments as usize, ds.len());
                let bytes = if i == 0 {
                    let (c, rest) = split_channel(data).expect("channel");
                    prop_assert_eq!(c, channel.as_str());
                    rest
                } else {
                    data
                };
                for (k, &b) in bytes.iter().enumerate() {
                    let slot = &mut rebuilt[offset as usize + k];
                    prop_assert!(slot.is_none(), "byte written twice");
                    *slot = Some(b);
                }
            }
            let rebuilt: Option<Vec<u8>> = rebuilt.into_iter().collect();
            prop_assert_eq!(rebuilt, Some(payload));
        }
    }

    /// Arbitrary bytes never panic the parser.
    #[test]
    fn parse_never_panics(d in proptest::collection::vec(any::<u8>(), 0..100)) {
        let _ = parse_datagram(&d);
        let mut lc03 = FRAGMENT_MAGIC.to_be_bytes().to_vec();
        lc03.extend_from_slice(&d);
        let _ = parse_datagram(&lc03);
    }
}

#[test]
fn next_parts_is_next_into_without_the_copy() {
    for (channel, len) in [("A", 10), ("LONG_CHANNEL_NAME", 200_000), ("", 65_498)] {
        let payload: Vec<u8> = (0..len).map(|i| (i % 253) as u8).collect();
        let joined = datagrams(channel, &payload, 42, FrameOptions::liblcm());
        let mut f = frame(channel, &payload, 42, FrameOptions::liblcm()).expect("frame");
        let mut header = HeaderBuf::default();
        let mut parts = Vec::new();
        while let Some(body) = f.next_parts(&mut header) {
            assert!(header.as_slice().len() <= MAX_HEADER_PART_LEN);
            // The body is borrowed from the payload, not copied.
            let start = body.as_ptr() as usize - payload.as_ptr() as usize;
            assert!(body.is_empty() || start + body.len() <= payload.len());
            parts.push([header.as_slice(), body].concat());
        }
        assert_eq!(parts, joined);
    }
}

proptest! {
    /// A fragment header parsed from the first MAX_HEADER_PART_LEN bytes (what a receiver
    /// peeks) agrees with parsing the whole datagram: accepted exactly when the whole datagram
    /// is, with the same fields and the payload where `header_len` says.
    #[test]
    fn fragment_header_from_prefix_agrees_with_parse_datagram(
        channel in "[A-Za-z0-9_]{0,63}",
        len in 0usize..150_000,
        seqno in any::<u32>(),
        flip in proptest::option::of((0usize..100, 0u8..8)),
        cut in proptest::option::of(0usize..120),
    ) {
        let payload = vec![5u8; len];
        let opts = FrameOptions { short_max: 0, ..FrameOptions::liblcm() };
        for mut d in datagrams(&channel, &payload, seqno, opts) {
            if let Some((at, bit)) = flip && at < d.len() {
                d[at] ^= 1 << bit;
            }
            if let Some(c) = cut {
                d.truncate(c.min(d.len()));
            }
            let prefix = &d[..d.len().min(MAX_HEADER_PART_LEN)];
            let peeked = parse_fragment_header(prefix, d.len());
            match parse_datagram(&d) {
                Ok(Datagram::Fragment { seqno, msg_size, offset, fragment_no, n_fragments, data }) => {
                    let h = peeked.expect("the whole datagram parsed");
                    prop_assert_eq!(
                        (h.seqno, h.msg_size, h.offset, h.fragment_no, h.n_fragments),
                        (seqno, msg_size, offset, fragment_no, n_fragments)
                    );
                    let payload_bytes = if fragment_no == 0 {
                        let (c, rest) = split_channel(data).expect("channel");
                        prop_assert_eq!(h.channel, Some(c));
                        rest
                    } else {
                        prop_assert_eq!(h.channel, None);
                        data
                    };
                    prop_assert_eq!(&d[h.header_len..], payload_bytes);
                    prop_assert_eq!(h.payload_len, payload_bytes.len());
                }
                Ok(Datagram::Short { .. }) => prop_assert!(peeked.is_err()),
                // A bit flip can turn LC03 into LC02: refused as a fragment either way.
                Err(_) if d.get(..4) == Some(&SHORT_MAGIC.to_be_bytes()[..]) => {
                    prop_assert!(peeked.is_err());
                }
                Err(e) => {
                    let p = peeked.expect_err("the whole datagram was refused");
                    // Same reason, except the channel length a prefix cannot see in full.
                    if !matches!(e, Malformed::ChannelTooLong { .. }) {
                        prop_assert_eq!(p, e);
                    }
                }
            }
        }
    }
}
