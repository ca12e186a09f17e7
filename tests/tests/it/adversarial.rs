//! Hostile datagrams: sent over real UDP (raw socket, multicast TTL 0, inside the namespace) to
//! our subscriber, and pushed straight into the pure reassembler. Nothing may panic, every bad
//! datagram must be counted, the reassembler must stay within its memory bounds, nothing
//! corrupt may be delivered, and a valid message sent afterwards must still arrive intact.

use crate::support::{self, GROUP};
use hsc_tests::payload::{first_mismatch, pattern};
use lcm::reassembly::{Outcome, Reassembler, ReassemblerConfig};
use lcm::{Lcm, SubscribeOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

const LC02: u32 = 0x4C43_3032;
const LC03: u32 = 0x4C43_3033;

fn lc02(seqno: u32, channel: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut d = Vec::new();
    d.extend_from_slice(&LC02.to_be_bytes());
    d.extend_from_slice(&seqno.to_be_bytes());
    d.extend_from_slice(channel);
    d.push(0);
    d.extend_from_slice(payload);
    d
}

/// An LC03 datagram; for fragment 0 `data` must start with `channel\0` (as on the wire).
fn lc03(seqno: u32, msg_size: u32, offset: u32, no: u16, n: u16, data: &[u8]) -> Vec<u8> {
    let mut d = Vec::new();
    d.extend_from_slice(&LC03.to_be_bytes());
    d.extend_from_slice(&seqno.to_be_bytes());
    d.extend_from_slice(&msg_size.to_be_bytes());
    d.extend_from_slice(&offset.to_be_bytes());
    d.extend_from_slice(&no.to_be_bytes());
    d.extend_from_slice(&n.to_be_bytes());
    d.extend_from_slice(data);
    d
}

fn with_channel(channel: &str, payload: &[u8]) -> Vec<u8> {
    let mut d = channel.as_bytes().to_vec();
    d.push(0);
    d.extend_from_slice(payload);
    d
}

/// Datagrams that are invalid on their own (each must raise `Stats::malformed` by one).
fn malformed_datagrams(rng: &mut ChaCha8Rng) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    // Random bytes of every length class, never starting with a valid magic.
    for _ in 0..500 {
        let n = match rng.random_range(0..4) {
            0 => rng.random_range(0..8),
            1 => rng.random_range(8..64),
            2 => rng.random_range(64..2000),
            _ => rng.random_range(2000..65_000),
        };
        let mut d: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        if d.len() >= 4 && d[..3] == *b"LC0" {
            d[0] = b'X';
        }
        out.push(d);
    }
    // Wrong magics and truncated headers.
    for magic in [0u32, 0x4C43_3031, 0x4C43_3034, 0x3230_434C, u32::MAX] {
        let mut d = lc02(1, b"ADV", b"x");
        d[..4].copy_from_slice(&magic.to_be_bytes());
        out.push(d);
    }
    out.push(LC02.to_be_bytes().to_vec());
    out.push(lc03(1, 10, 0, 0, 1, b"")[..19].to_vec());
    // Short messages: no NUL, 64-byte channel, non-UTF-8 channel.
    out.push([&LC02.to_be_bytes()[..], &[0, 0, 0, 1], b"ADV_NO_NUL"].concat());
    out.push(lc02(2, "L".repeat(64).as_bytes(), b"too long"));
    out.push(lc02(3, &[0xff, 0xfe, b'A'], b"bad utf8"));
    // Fragments whose header lies.
    let f0 = with_channel("ADV_FRAG", &[7; 100]);
    out.push(lc03(10, 1000, 0, 0, 0, &f0)); // zero fragments
    out.push(lc03(11, 1000, 0, 2, 2, &[7; 100])); // fragment_no >= n_fragments
    out.push(lc03(12, (1 << 28) + 1, 0, 0, 2, &f0)); // msg_size over 2^28
    out.push(lc03(13, u32::MAX, 0, 0, 2, &f0)); // msg_size absurd
    out.push(lc03(14, 50, 0, 0, 2, &f0)); // data longer than msg_size
    out.push(lc03(15, 1000, 950, 1, 2, &[7; 100])); // offset + len past the end
    out.push(lc03(16, 1000, u32::MAX - 10, 1, 2, &[7; 100])); // offset overflow
    out.push(lc03(17, 1000, 5000, 1, 2, &[7; 1])); // offset past the end
    out.push(lc03(18, 1000, 100, 1, 2, &[])); // empty non-first fragment
    out.push(lc03(19, 1000, 0, 0, 2, &[b'A'; 100])); // fragment 0 without NUL
    out
}

/// Sends datagrams to the group, paced so the kernel never has to drop any: after each batch
/// it waits until our receiver has consumed everything sent so far.
struct Sender<'a> {
    socket: UdpSocket,
    to: SocketAddr,
    lcm: &'a Lcm,
    base_datagrams: u64,
    sent: u64,
}

impl<'a> Sender<'a> {
    fn new(lcm: &'a Lcm, port: u16) -> Self {
        let socket = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0))
            .unwrap_or_else(|e| panic!("bind raw sender: {e}"));
        socket
            .set_multicast_ttl_v4(0)
            .unwrap_or_else(|e| panic!("IP_MULTICAST_TTL 0: {e}"));
        socket
            .set_multicast_loop_v4(true)
            .unwrap_or_else(|e| panic!("IP_MULTICAST_LOOP: {e}"));
        let group: Ipv4Addr = GROUP.parse().unwrap_or(Ipv4Addr::new(239, 255, 76, 67));
        let base_datagrams = consumed(lcm);
        Self {
            socket,
            to: SocketAddr::from((group, port)),
            lcm,
            base_datagrams,
            sent: 0,
        }
    }

    fn send_all(&mut self, datagrams: &[Vec<u8>]) {
        for chunk in datagrams.chunks(100) {
            for d in chunk {
                self.socket
                    .send_to(d, self.to)
                    .unwrap_or_else(|e| panic!("send {} bytes: {e}", d.len()));
                self.sent += 1;
            }
            self.settle();
        }
    }

    /// Waits until the receiver has consumed every datagram sent so far.
    fn settle(&self) {
        let deadline = Instant::now() + Duration::from_secs(10);
        while consumed(self.lcm) < self.base_datagrams + self.sent {
            assert!(
                Instant::now() < deadline,
                "receiver consumed {} of {} datagrams: {:?}",
                consumed(self.lcm) - self.base_datagrams,
                self.sent,
                self.lcm.stats()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Datagrams our receiver has handed to its reassembler (every one it read in full).
fn consumed(lcm: &Lcm) -> u64 {
    let s = lcm.stats();
    s.reassembly.as_ref().map_or(0, |r| r.datagrams)
}

#[test]
fn hostile_datagrams_are_counted_bounded_and_never_delivered() {
    let (port, url) = support::netns_url();
    let ours = Lcm::new(&url).unwrap_or_else(|e| panic!("Lcm::new: {e}"));
    let all = ours
        .subscribe(".*", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let mut rng = ChaCha8Rng::seed_from_u64(0xadd5);
    let mut sender = Sender::new(&ours, port);
    assert!(
        ours.stats().reassembly.is_some(),
        "a subscribed udpm handle must report reassembler stats"
    );

    // 1. Datagrams that are malformed on their own.
    let before = ours.stats();
    let bad = malformed_datagrams(&mut rng);
    sender.send_all(&bad);
    let after = ours.stats();
    assert_eq!(
        after.malformed - before.malformed,
        bad.len() as u64,
        "every malformed datagram must be counted once: {after:?}"
    );

    // 2. 10,000 partial messages that never complete, small (the count bound) and 1,000 large
    //    ones (the byte bound). Seqnos are distinct per sender, so each opens a new partial.
    let small: Vec<Vec<u8>> = (0..10_000u32)
        .map(|s| {
            lc03(
                100_000 + s,
                200,
                0,
                0,
                2,
                &with_channel("ADV_PART", &[1; 100]),
            )
        })
        .collect();
    sender.send_all(&small);
    let large: Vec<Vec<u8>> = (0..1_000u32)
        .map(|s| {
            lc03(
                200_000 + s,
                1 << 20,
                0,
                0,
                17,
                &with_channel("ADV_BIG", &[2; 60_000]),
            )
        })
        .collect();
    sender.send_all(&large);
    let r = ours.stats().reassembly.unwrap_or_default();
    let cfg = ReassemblerConfig::default();
    assert!(
        r.partials <= cfg.max_partials,
        "partials {} over {}",
        r.partials,
        cfg.max_partials
    );
    assert!(
        r.bytes_buffered <= cfg.max_total_bytes,
        "{} bytes buffered, bound {}",
        r.bytes_buffered,
        cfg.max_total_bytes
    );
    assert!(
        r.evicted > 0,
        "11,000 partials must have forced evictions: {r:?}"
    );

    // 3. A hole "completed" by a duplicate (liblcm would deliver stale bytes here) and a
    //    fragment that contradicts its partial's size.
    let f0 = with_channel("ADV_HOLE", &[3; 1000]);
    sender.send_all(&[
        lc03(300_001, 2000, 0, 0, 2, &f0),
        lc03(300_001, 2000, 0, 0, 2, &f0),
    ]);
    sender.send_all(&[
        lc03(300_002, 2000, 0, 0, 2, &f0),
        lc03(300_002, 3000, 1000, 1, 2, &[4; 1000]),
    ]);

    // 4. Valid messages afterwards: a raw short one, a raw fragmented one sent out of order,
    //    and a 200 kB one from our own publisher.
    let body = pattern(1500, 11);
    let frag0 = with_channel("ADV_OK_FRAG", &body[..700]);
    sender.send_all(&[
        lc02(400_000, b"ADV_OK", &pattern(100, 10)),
        lc03(400_001, 1500, 700, 1, 2, &body[700..]),
        lc03(400_001, 1500, 0, 0, 2, &frag0),
    ]);
    let big = pattern(200_000, 12);
    ours.publish("ADV_OK_BIG", &big)
        .unwrap_or_else(|e| panic!("publish: {e}"));

    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while got.len() < 3 && Instant::now() < deadline {
        if let Ok(Some(m)) = all.recv_timeout(Duration::from_millis(200)) {
            got.push(m);
        }
    }
    // Anything else still queued would be a delivery of junk.
    while let Ok(Some(m)) = all.recv_timeout(Duration::from_millis(300)) {
        got.push(m);
    }
    let summary: Vec<(String, usize)> = got
        .iter()
        .map(|m| (m.channel.clone(), m.data.len()))
        .collect();
    assert_eq!(
        summary,
        [
            ("ADV_OK".to_owned(), 100),
            ("ADV_OK_FRAG".to_owned(), 1500),
            ("ADV_OK_BIG".to_owned(), 200_000)
        ],
        "exactly the three valid messages must be delivered"
    );
    assert_eq!(first_mismatch(&got[0].data, 100, 10), None);
    assert_eq!(first_mismatch(&got[1].data, 1500, 11), None);
    assert_eq!(first_mismatch(&got[2].data, 200_000, 12), None);
}

fn src(port: u16) -> SocketAddr {
    SocketAddr::from((Ipv4Addr::LOCALHOST, port))
}

#[test]
fn reassembler_stays_within_its_bounds_under_10000_partials() {
    let cfg = ReassemblerConfig {
        max_total_bytes: 1 << 20,
        max_partials: 100,
        max_age: Duration::from_secs(1),
    };
    let mut r = Reassembler::new(cfg.clone());
    let t0 = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(0xb0b);
    for i in 0..10_000u32 {
        let size = rng.random_range(200..200_000u32);
        let d = lc03(i, size, 0, 0, 3, &with_channel("P", &[5; 100]));
        let out = r.push(&d, src(1000 + (i % 7) as u16), t0);
        assert!(
            !matches!(out, Outcome::Complete { .. }),
            "a 1-of-3 partial was delivered"
        );
        let s = r.stats();
        assert!(s.partials <= cfg.max_partials, "{s:?}");
        assert!(s.bytes_buffered <= cfg.max_total_bytes, "{s:?}");
    }
    assert!(r.stats().evicted > 0);
    // Everything left expires once max_age has passed.
    r.expire(t0 + Duration::from_secs(5));
    let s = r.stats();
    assert_eq!((s.partials, s.bytes_buffered), (0, 0), "{s:?}");
    assert!(s.expired > 0, "{s:?}");

    // And a valid message still reassembles afterwards.
    let body = pattern(3000, 1);
    let a = lc03(7, 3000, 0, 0, 2, &with_channel("OK", &body[..1000]));
    let b = lc03(7, 3000, 1000, 1, 2, &body[1000..]);
    let later = t0 + Duration::from_secs(6);
    assert!(matches!(r.push(&b, src(9), later), Outcome::Pending));
    match r.push(&a, src(9), later) {
        Outcome::Complete {
            channel,
            payload,
            seqno,
        } => {
            assert_eq!((channel, seqno), ("OK", 7));
            assert_eq!(payload, &body[..]);
        }
        other => panic!("valid message not reassembled: {other:?}"),
    }
}

#[test]
fn random_datagrams_never_panic_the_reassembler() {
    let mut r = Reassembler::new(ReassemblerConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(0xf022);
    let t0 = Instant::now();
    for i in 0..20_000u32 {
        // Mostly plausible headers with random fields, so the checks past the magic run too.
        let n = rng.random_range(0..300);
        let mut d: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        if d.len() >= 20 && rng.random_bool(0.8) {
            d[..4].copy_from_slice(&LC03.to_be_bytes());
            d[4..8].copy_from_slice(&(i % 50).to_be_bytes());
            d[8..12].copy_from_slice(&rng.random_range(0..400u32).to_be_bytes());
            d[16..18].copy_from_slice(&rng.random_range(0..4u16).to_be_bytes());
            d[18..20].copy_from_slice(&rng.random_range(0..4u16).to_be_bytes());
        } else if d.len() >= 8 && rng.random_bool(0.5) {
            d[..4].copy_from_slice(&LC02.to_be_bytes());
        }
        let now = t0 + Duration::from_millis(u64::from(i));
        if let Outcome::Complete { payload, .. } = r.push(&d, src(5), now) {
            assert!(payload.len() <= 400);
        }
    }
    assert!(r.stats().malformed > 0);
}
