use super::*;
use crate::wire::{FRAGMENT_MAGIC, FrameOptions, frame};
use proptest::prelude::*;
use std::net::{Ipv4Addr, SocketAddrV4};

fn src(port: u16) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, port))
}

/// Deterministic xorshift64* so big random inputs stay cheap under proptest.
struct Rng(u64);
impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed | 1)
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn bytes(&mut self, len: usize) -> Vec<u8> {
        (0..len).map(|_| self.next() as u8).collect()
    }
    fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}

fn fragments(channel: &str, payload: &[u8], seqno: u32, fragment_payload: usize) -> Vec<Vec<u8>> {
    let opts = FrameOptions {
        short_max: 0,
        fragment_payload,
        count_nul: true,
    };
    datagrams_with(channel, payload, seqno, opts)
}

fn datagrams_with(channel: &str, payload: &[u8], seqno: u32, opts: FrameOptions) -> Vec<Vec<u8>> {
    let mut f = frame(channel, payload, seqno, opts).expect("frame");
    let mut out = Vec::new();
    let mut buf = Vec::new();
    while f.next_into(&mut buf) {
        out.push(buf.clone());
    }
    out
}

/// A message as delivered, owned.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Msg {
    channel: String,
    payload: Vec<u8>,
    seqno: u32,
}

/// Pushes one datagram, checks the bookkeeping invariants, returns the message if one completed.
fn push(r: &mut Reassembler, d: &[u8], from: SocketAddr, now: Instant) -> Option<Msg> {
    let out = match r.push(d, from, now) {
        Outcome::Complete {
            channel,
            payload,
            seqno,
        } => Some(Msg {
            channel: channel.to_owned(),
            payload: payload.to_vec(),
            seqno,
        }),
        Outcome::Pending | Outcome::Dropped(_) => None,
    };
    check_invariants(r);
    out
}

fn check_invariants(r: &Reassembler) {
    let s = r.stats();
    assert!(s.bytes_buffered <= r.cfg.max_total_bytes, "{s:?}");
    assert!(s.partials <= r.cfg.max_partials, "{s:?}");
    assert_eq!(s.partials, r.partials.len());
    assert_eq!(r.lru.len(), r.partials.len());
    let charged: usize = r
        .partials
        .values()
        .map(|p| Partial::cost(p.msg_size, p.n_fragments))
        .sum();
    assert_eq!(s.bytes_buffered, charged);
    for p in r.partials.values() {
        // Recycled buffers never hide more than the charge again from the budget.
        assert!(p.buf.len() <= p.msg_size as usize);
        assert!(
            p.buf.capacity() <= 2 * p.msg_size as usize,
            "{}",
            p.buf.capacity()
        );
    }
    for (&(t, tick), k) in &r.lru {
        let p = &r.partials[k];
        assert_eq!((p.last_update, p.tick), (t, tick));
    }
}

fn new() -> Reassembler {
    Reassembler::new(ReassemblerConfig::default())
}

#[test]
fn short_message_borrows_the_datagram() {
    let mut r = new();
    let d = b"LC02\0\0\0\x07POINT\0abc";
    let out = r.push(d, src(1), Instant::now());
    assert_eq!(
        out,
        Outcome::Complete {
            channel: "POINT",
            payload: b"abc",
            seqno: 7
        }
    );
    assert_eq!(r.stats().short, 1);
}

#[test]
fn liblcm_300k_in_order_and_reversed() {
    let mut rng = Rng::new(3);
    let payload = rng.bytes(300_000);
    let ds = datagrams_with("X", &payload, 42, FrameOptions::liblcm());
    assert_eq!(ds.len(), 5);
    let now = Instant::now();
    for order in [false, true] {
        let mut r = new();
        let mut ds = ds.clone();
        if order {
            ds.reverse();
        }
        let got: Vec<Msg> = ds
            .iter()
            .filter_map(|d| push(&mut r, d, src(1), now))
            .collect();
        let want = Msg {
            channel: "X".into(),
            payload: payload.clone(),
            seqno: 42,
        };
        assert_eq!(got, vec![want]);
        assert_eq!(r.stats().completed, 1);
        assert_eq!(r.stats().partials, 0);
        assert_eq!(r.stats().bytes_buffered, 0);
    }
}

/// Buffers are recycled from message to message; a recycled buffer's old bytes must never show
/// through, whatever order the next message's fragments come in.
#[test]
fn recycled_buffers_never_leak_old_bytes() {
    let mut r = new();
    let mut rng = Rng::new(7);
    let now = Instant::now();
    for seqno in 0..12u32 {
        let payload = rng.bytes(40_000);
        let mut d = fragments("REUSE", &payload, seqno, 3_000);
        match seqno % 3 {
            0 => {}
            1 => d.reverse(),
            _ => rng.shuffle(&mut d),
        }
        let got: Vec<Msg> = d
            .iter()
            .filter_map(|x| push(&mut r, x, src(1), now))
            .collect();
        assert_eq!(got.len(), 1, "seqno {seqno}");
        assert_eq!(got[0].payload, payload, "seqno {seqno}");
    }
    // A big completed buffer is not parked under a small partial.
    for seqno in 100..103u32 {
        let d = fragments("BIG", &vec![1u8; 1_000_000], seqno, 60_000);
        assert!(
            d.iter()
                .filter_map(|x| push(&mut r, x, src(1), now))
                .count()
                == 1
        );
    }
    let small = fragments("SMALL", &[2u8; 5_000], 200, 1_000);
    assert_eq!(push(&mut r, &small[0], src(1), now), None);
    check_invariants(&r);
    assert!(r.partials.values().all(|p| p.buf.capacity() <= 10_000));
}

#[test]
fn java_framed_message_reassembles() {
    let payload = Rng::new(9).bytes(100_000);
    let ds = datagrams_with("JAVA", &payload, 1, FrameOptions::java());
    let mut r = new();
    let now = Instant::now();
    let got: Vec<Msg> = ds
        .iter()
        .rev()
        .filter_map(|d| push(&mut r, d, src(1), now))
        .collect();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].payload, payload);
}

#[test]
fn duplicate_fragment_never_fills_a_hole() {
    // liblcm's quirk: fragment 0 twice and fragment 1 never "completes" a 2000-byte message.
    let payload = vec![0xAB; 2000];
    let ds = fragments("Q", &payload, 0, 1002);
    assert_eq!(ds.len(), 2);
    let mut r = new();
    let now = Instant::now();
    assert_eq!(push(&mut r, &ds[0], src(1), now), None);
    assert_eq!(
        r.push(&ds[0], src(1), now),
        Outcome::Dropped(DropReason::DuplicateFragment)
    );
    assert_eq!(r.stats().duplicate_fragments, 1);
    assert_eq!(r.stats().completed, 0);
    assert_eq!(r.stats().partials, 1);
    // The real fragment 1 still completes it.
    let got = push(&mut r, &ds[1], src(1), now).expect("complete");
    assert_eq!(got.payload, payload);
}

fn frag(seqno: u32, msg_size: u32, offset: u32, no: u16, n: u16, data: &[u8]) -> Vec<u8> {
    let mut d = FRAGMENT_MAGIC.to_be_bytes().to_vec();
    d.extend_from_slice(&seqno.to_be_bytes());
    d.extend_from_slice(&msg_size.to_be_bytes());
    d.extend_from_slice(&offset.to_be_bytes());
    d.extend_from_slice(&no.to_be_bytes());
    d.extend_from_slice(&n.to_be_bytes());
    d.extend_from_slice(data);
    d
}

#[test]
fn late_duplicate_after_completion_is_not_a_new_message() {
    let t0 = Instant::now();
    let ds = fragments("D", &[5; 300], 8, 100);
    let mut r = new();
    let got: Vec<Msg> = ds
        .iter()
        .filter_map(|d| push(&mut r, d, src(1), t0))
        .collect();
    assert_eq!(got.len(), 1);
    assert_eq!(
        r.push(&ds[1], src(1), t0),
        Outcome::Dropped(DropReason::DuplicateFragment)
    );
    assert_eq!(
        r.stats().partials,
        0,
        "no partial opened for a late duplicate"
    );
    // A one-fragment message duplicated is delivered once.
    let one = frag(9, 2, 0, 0, 1, b"O\0hi");
    assert!(push(&mut r, &one, src(1), t0).is_some());
    assert!(push(&mut r, &one, src(1), t0).is_none());
    // Once the memory expires, the same key is a new message again.
    let later = t0 + Duration::from_secs(3);
    assert!(push(&mut r, &one, src(1), later).is_some());
    // Same key with another shape is a new message even while remembered.
    let other = frag(9, 3, 0, 0, 1, b"O\0hey");
    assert_eq!(
        push(&mut r, &other, src(1), later).map(|m| m.payload),
        Some(b"hey".to_vec())
    );
}

#[test]
fn inconsistent_fragments_drop_the_partial() {
    let now = Instant::now();
    let f0 = frag(1, 6, 0, 0, 3, b"C\0ab");

    // Same fragment number, other offset.
    let mut r = new();
    push(&mut r, &f0, src(1), now);
    assert_eq!(
        r.push(&frag(1, 6, 1, 0, 3, b"C\0ab"), src(1), now),
        Outcome::Dropped(DropReason::Inconsistent(Inconsistency::FragmentChanged {
            fragment_no: 0
        }))
    );
    assert_eq!(r.stats().partials, 0);

    // Same fragment number and place, other bytes.
    let mut r = new();
    push(&mut r, &f0, src(1), now);
    assert!(matches!(
        r.push(&frag(1, 6, 0, 0, 3, b"C\0aX"), src(1), now),
        Outcome::Dropped(DropReason::Inconsistent(_))
    ));

    // Overlapping ranges.
    let mut r = new();
    push(&mut r, &f0, src(1), now);
    assert_eq!(
        r.push(&frag(1, 6, 1, 1, 3, b"bc"), src(1), now),
        Outcome::Dropped(DropReason::Inconsistent(Inconsistency::Overlap {
            fragment_no: 1
        }))
    );

    // Every fragment number seen but bytes 4..6 never written.
    let mut r = new();
    push(&mut r, &f0, src(1), now);
    push(&mut r, &frag(1, 6, 2, 1, 3, b"c"), src(1), now);
    assert_eq!(
        r.push(&frag(1, 6, 3, 2, 3, b"d"), src(1), now),
        Outcome::Dropped(DropReason::Inconsistent(Inconsistency::Hole))
    );
    assert_eq!(r.stats().partials, 0);
    assert_eq!(r.stats().inconsistent, 1);

    // Data past msg_size is malformed and drops the partial like liblcm.
    let mut r = new();
    push(&mut r, &f0, src(1), now);
    assert!(matches!(
        r.push(&frag(1, 6, 5, 1, 3, b"xyz"), src(1), now),
        Outcome::Dropped(DropReason::Malformed(Malformed::FragmentOutOfBounds { .. }))
    ));
    assert_eq!(r.stats().partials, 0);
    assert_eq!(r.stats().discarded_partials, 1);
}

#[test]
fn changed_msg_size_restarts_the_partial() {
    let now = Instant::now();
    let mut r = new();
    // A stale fragment of an old 10-byte message with the same seqno.
    push(&mut r, &frag(5, 10, 4, 1, 2, b"zzzzzz"), src(1), now);
    let ds = fragments("NEW", b"hello world", 5, 10);
    let got: Vec<Msg> = ds
        .iter()
        .filter_map(|d| push(&mut r, d, src(1), now))
        .collect();
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].payload, b"hello world");
    assert_eq!(r.stats().inconsistent, 1);
    assert_eq!(r.stats().partials, 0);
}

#[test]
fn fragment_zero_may_carry_only_the_channel() {
    let now = Instant::now();
    let mut r = new();
    assert_eq!(
        push(&mut r, &frag(3, 4, 0, 1, 2, b"abcd"), src(1), now),
        None
    );
    let got = push(&mut r, &frag(3, 4, 0, 0, 2, b"CH\0"), src(1), now).expect("complete");
    assert_eq!(got.channel, "CH");
    assert_eq!(got.payload, b"abcd");
    // Zero-length message: a single fragment with the channel only.
    let got = push(&mut r, &frag(4, 0, 0, 0, 1, b"E\0"), src(1), now).expect("complete");
    assert_eq!((got.channel.as_str(), got.payload.len()), ("E", 0));
}

#[test]
fn one_fragment_message_borrows_the_datagram_and_evicts_nothing() {
    let cost = Partial::cost(1000, 2);
    let mut r = Reassembler::new(ReassemblerConfig {
        max_total_bytes: cost,
        ..ReassemblerConfig::default()
    });
    let now = Instant::now();
    let waiting = fragments("W", &[1; 1000], 1, 600);
    push(&mut r, &waiting[0], src(1), now);
    let single = frag(2, 3, 0, 0, 1, b"ONE\0abc");
    match r.push(&single, src(1), now) {
        Outcome::Complete { payload, .. } => {
            assert!(std::ptr::eq(
                payload.as_ptr(),
                single[single.len() - 3..].as_ptr()
            ));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(r.stats().evicted, 0);
    assert!(push(&mut r, &waiting[1], src(1), now).is_some());
    // One fragment that does not cover its message can never complete.
    assert_eq!(
        r.push(&frag(3, 5, 0, 0, 1, b"ONE\0abc"), src(1), now),
        Outcome::Dropped(DropReason::Inconsistent(Inconsistency::Hole))
    );
}

#[test]
fn lru_eviction_respects_budget_and_recency() {
    let cost = Partial::cost(1000, 2);
    let cfg = ReassemblerConfig {
        max_total_bytes: 2 * cost,
        ..ReassemblerConfig::default()
    };
    let mut r = Reassembler::new(cfg);
    let t0 = Instant::now();
    let ms = |n| t0 + Duration::from_millis(n);
    let msgs: Vec<Vec<Vec<u8>>> = (0..3u32)
        .map(|s| fragments("L", &[s as u8; 1000], s, 600))
        .collect();
    push(&mut r, &msgs[0][0], src(1), ms(0));
    push(&mut r, &msgs[1][0], src(1), ms(1));
    // Touch message 0 with a duplicate? No: duplicates do not refresh. Store nothing new for 0,
    // so message 0 is the least recently updated and goes first.
    push(&mut r, &msgs[2][0], src(1), ms(2));
    assert_eq!(r.stats().evicted, 1);
    assert_eq!(
        push(&mut r, &msgs[0][1], src(1), ms(3)),
        None,
        "0 was evicted"
    );
    // That started a new partial for 0 and evicted 1 (now the stalest).
    assert_eq!(r.stats().evicted, 2);
    let got = push(&mut r, &msgs[2][1], src(1), ms(4)).expect("2 survives");
    assert_eq!(got.seqno, 2);

    // A message that could never fit is refused without evicting anyone.
    let before = r.stats().partials;
    let big = frag(9, 1 << 20, 0, 0, 20, b"B\0x");
    assert_eq!(
        r.push(&big, src(1), ms(5)),
        Outcome::Dropped(DropReason::Oversized)
    );
    assert_eq!(r.stats().partials, before);
    assert_eq!(r.stats().oversized, 1);
}

#[test]
fn max_partials_is_enforced() {
    let cfg = ReassemblerConfig {
        max_partials: 3,
        ..ReassemblerConfig::default()
    };
    let mut r = Reassembler::new(cfg);
    let now = Instant::now();
    for s in 0..10u32 {
        push(&mut r, &frag(s, 10, 0, 0, 2, b"P\0abc"), src(1), now);
    }
    assert_eq!(r.stats().partials, 3);
    assert_eq!(r.stats().evicted, 7);
    // The three newest survive.
    let got = push(&mut r, &frag(9, 10, 3, 1, 2, b"defghij"), src(1), now).expect("9 kept");
    assert_eq!(got.payload, b"abcdefghij");
}

#[test]
fn stale_partials_expire_by_injected_time() {
    let mut r = new(); // max_age 2 s
    let t0 = Instant::now();
    let a = fragments("A", &[1; 100], 1, 60);
    let b = fragments("B", &[2; 100], 2, 60);
    push(&mut r, &a[0], src(1), t0);
    push(&mut r, &b[0], src(1), t0 + Duration::from_secs(1));
    r.expire(t0 + Duration::from_secs(2));
    assert_eq!(r.stats().expired, 0, "exactly max_age is not stale yet");
    r.expire(t0 + Duration::from_millis(2500));
    assert_eq!(r.stats().expired, 1);
    assert_eq!(r.stats().partials, 1);
    // A's late fragment starts a new partial rather than completing; B still completes.
    let late = t0 + Duration::from_millis(2600);
    assert_eq!(push(&mut r, &a[1], src(1), late), None);
    assert!(push(&mut r, &b[1], src(1), late).is_some());
    // Expiry also happens lazily inside push.
    push(&mut r, b"junk", src(1), late + Duration::from_secs(3));
    assert_eq!(r.stats().expired, 2);
    assert_eq!(r.stats().partials, 0);
}

#[test]
fn interleaved_sources_and_seqnos() {
    let mut rng = Rng::new(77);
    let now = Instant::now();
    let mut all = Vec::new();
    let mut want = Vec::new();
    for port in 1..=3u16 {
        for seqno in [0u32, 1, u32::MAX] {
            let len = 500 + rng.below(3000);
            let payload = rng.bytes(len);
            let channel = format!("CH{port}");
            for d in fragments(&channel, &payload, seqno, 97 + rng.below(400)) {
                all.push((src(port), d));
            }
            want.push((
                port,
                Msg {
                    channel,
                    payload,
                    seqno,
                },
            ));
        }
    }
    rng.shuffle(&mut all);
    let mut r = new();
    let mut got = Vec::new();
    for (from, d) in &all {
        if let Some(m) = push(&mut r, d, *from, now) {
            got.push((from.port(), m));
        }
    }
    got.sort_by_key(|(p, m)| (*p, m.seqno));
    want.sort_by_key(|(p, m)| (*p, m.seqno));
    assert_eq!(got, want);
    assert_eq!(r.stats().partials, 0);
}

#[test]
fn ten_thousand_partials_stay_in_budget() {
    let mut r = new();
    let t0 = Instant::now();
    for s in 0..10_000u32 {
        // Each claims 100 KiB in 50 fragments and sends one: ~160 fit in 16 MiB.
        let d = frag(
            s,
            100 << 10,
            (s % 50) * 1000,
            (s % 50) as u16,
            50,
            b"0123456789",
        );
        let from = src((s % 7) as u16);
        let d = if s % 50 == 0 {
            frag(s, 100 << 10, 0, 0, 50, b"CH\0x")
        } else {
            d
        };
        assert_eq!(push(&mut r, &d, from, t0), None);
    }
    let s = r.stats();
    assert!(s.bytes_buffered <= 16 << 20);
    assert!(s.partials <= 1000);
    assert_eq!(s.evicted as usize + s.partials, 10_000);
    // Now a lying 2^28-byte message and a 16 MiB one: both refused or evicting, never overspent.
    push(&mut r, &frag(1, 1 << 28, 0, 0, 2, b"X\0a"), src(9), t0);
    push(&mut r, &frag(2, 16 << 20, 0, 0, 2, b"X\0a"), src(9), t0);
    assert!(r.stats().oversized >= 1);
}

/// Header mutations an attacker (or a buggy sender) could make to real fragments.
fn mutate(d: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut m = d.to_vec();
    match rng.below(8) {
        0 => m[rng.below(4)] ^= 1 << rng.below(8),      // magic
        1 => m[8 + rng.below(4)] ^= 1 << rng.below(8),  // msg_size
        2 => m[12 + rng.below(4)] ^= 1 << rng.below(8), // offset
        3 => m[16 + rng.below(2)] ^= 1 << rng.below(8), // fragment_no
        4 => m[18 + rng.below(2)] ^= 1 << rng.below(8), // n_fragments
        5 => m.truncate(rng.below(m.len())),            // truncated
        6 => m[18..20].copy_from_slice(&0u16.to_be_bytes()), // n_fragments 0
        _ => m[12..16].copy_from_slice(&u32::MAX.to_be_bytes()), // offset past the end
    }
    m
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Any payload up to 1 MiB, any fragment size, any order, any duplicates: exactly the
    /// original message, exactly once.
    #[test]
    fn any_order_any_size_with_duplicates(
        len in 0usize..=(1 << 20),
        frag_pick in any::<u32>(),
        seed in any::<u64>(),
        dups in 0usize..20,
    ) {
        let mut rng = Rng::new(seed);
        let payload = rng.bytes(len);
        let channel = "RANDOM_CHANNEL";
        // Fragment sizes from the smallest that stays under 65535 fragments up to Java's 64000.
        let lo = (channel.len() + 2).max((channel.len() + 1 + len).div_ceil(65_000));
        let size = if frag_pick % 4 == 0 {
            lo + (frag_pick as usize / 4) % 200 // tiny fragments: thousands of them
        } else {
            lo + (frag_pick as usize) % (64_000 - lo)
        };
        let mut ds = fragments(channel, &payload, 7, size);
        for _ in 0..dups {
            let i = rng.below(ds.len());
            ds.push(ds[i].clone());
        }
        rng.shuffle(&mut ds);
        let mut r = new();
        let now = Instant::now();
        let got: Vec<Msg> = ds.iter().filter_map(|d| push(&mut r, d, src(5), now)).collect();
        prop_assert_eq!(got.len(), 1);
        prop_assert_eq!(&got[0].channel, channel);
        prop_assert_eq!(got[0].seqno, 7);
        prop_assert!(got[0].payload == payload);
    }

    /// A missing fragment is never papered over by duplicates.
    #[test]
    fn missing_fragment_never_completes(
        len in 2usize..200_000,
        seed in any::<u64>(),
        dups in 1usize..30,
    ) {
        let mut rng = Rng::new(seed);
        let payload = rng.bytes(len);
        let size = len.div_ceil(65_000) + 3 + rng.below(70_000);
        let mut ds = fragments("M", &payload, 1, size);
        prop_assume!(ds.len() >= 2);
        ds.remove(rng.below(ds.len()));
        for _ in 0..dups {
            let i = rng.below(ds.len());
            ds.push(ds[i].clone());
        }
        rng.shuffle(&mut ds);
        let mut r = new();
        let now = Instant::now();
        for d in &ds {
            prop_assert_eq!(push(&mut r, d, src(5), now), None);
        }
        prop_assert_eq!(r.stats().completed, 0);
    }

    /// Garbage, header mutations and lies interleaved with a real message never panic, never
    /// overspend, and never deliver anything but the real message.
    #[test]
    fn adversarial_input_never_corrupts(seed in any::<u64>(), n_junk in 0usize..200) {
        let mut rng = Rng::new(seed);
        let len = rng.below(300_000);
        let payload = rng.bytes(len);
        let real = fragments("REAL", &payload, 11, 100 + rng.below(65_000));
        let mut all: Vec<Vec<u8>> = real.clone();
        for _ in 0..n_junk {
            let junk = match rng.below(4) {
                0 => {
                    let n = rng.below(100);
                    rng.bytes(n)
                }
                1 => {
                    let mut d = FRAGMENT_MAGIC.to_be_bytes().to_vec();
                    let n = 16 + rng.below(40);
                    d.extend_from_slice(&rng.bytes(n));
                    d
                }
                _ => mutate(&real[rng.below(real.len())], &mut rng),
            };
            all.push(junk);
        }
        rng.shuffle(&mut all);
        let cfg = ReassemblerConfig { max_total_bytes: 4 << 20, max_partials: 50, ..ReassemblerConfig::default() };
        let mut r = Reassembler::new(cfg);
        let now = Instant::now();
        for d in &all {
            if let Some(m) = push(&mut r, d, src(5), now) {
                // Random bytes could spell a valid LC02 datagram; anything fragmented that
                // completes on the real seqno must be the real message.
                if m.seqno == 11 && m.channel == "REAL" {
                    prop_assert!(m.payload == payload, "corrupt delivery");
                }
            }
        }
    }
}

/// What the udpm receive loop does with a datagram whose header it peeked: receive the payload
/// straight into the slice `landing` offers (here: copy it, as the kernel would), then
/// `commit_landed`; or the ordinary `push` when there is no landing.
fn push_zero_copy(r: &mut Reassembler, d: &[u8], from: SocketAddr, now: Instant) -> Option<Msg> {
    let prefix = &d[..d.len().min(crate::wire::MAX_HEADER_PART_LEN)];
    let Ok(h) = crate::wire::parse_fragment_header(prefix, d.len()) else {
        return push(r, d, from, now);
    };
    let Some(landing) = r.landing(&h, from, now) else {
        return push(r, d, from, now);
    };
    assert_eq!(landing.len(), h.payload_len);
    for (slot, &b) in landing.iter_mut().zip(&d[h.header_len..]) {
        slot.write(b);
    }
    // SAFETY: every byte of the landing slice was written just above.
    let out = match unsafe { r.commit_landed(&h, from, now) }.expect("booked") {
        Outcome::Complete {
            channel,
            payload,
            seqno,
        } => Some(Msg {
            channel: channel.to_owned(),
            payload: payload.to_vec(),
            seqno,
        }),
        Outcome::Pending | Outcome::Dropped(_) => None,
    };
    check_invariants(r);
    out
}

#[test]
fn zero_copy_landing_only_for_new_in_order_fragments() {
    let mut r = new();
    let now = Instant::now();
    let payload: Vec<u8> = (0..10_000u32).map(|i| (i * 7 % 251) as u8).collect();
    let d = fragments("ZC", &payload, 3, 4_000);
    assert_eq!(d.len(), 3);
    let hdr = |x: &[u8]| {
        crate::wire::parse_fragment_header(x, x.len())
            .map(|h| (h.fragment_no, h.offset, h.payload_len))
            .expect("header")
    };
    assert_eq!(push_zero_copy(&mut r, &d[0], src(1), now), None);
    // A duplicate of fragment 0 gets no landing (it must be compared, not overwritten).
    let h0 = crate::wire::parse_fragment_header(&d[0], d[0].len()).expect("header");
    assert!(r.landing(&h0, src(1), now).is_none());
    assert_eq!(push_zero_copy(&mut r, &d[0], src(1), now), None);
    assert_eq!(r.stats().duplicate_fragments, 1);
    // Fragment 2 before 1: it lands past a zero-filled gap; 1 then fills the gap by copy.
    let h2 = crate::wire::parse_fragment_header(&d[2], d[2].len()).expect("header");
    assert_eq!(hdr(&d[2]).0, 2);
    assert!(r.landing(&h2, src(1), now).is_some());
    assert_eq!(push_zero_copy(&mut r, &d[2], src(1), now), None);
    let h1 = crate::wire::parse_fragment_header(&d[1], d[1].len()).expect("header");
    assert!(
        r.landing(&h1, src(1), now).is_none(),
        "gap fills are copied"
    );
    let got = push_zero_copy(&mut r, &d[1], src(1), now).expect("complete");
    assert_eq!(got.payload, payload);
    assert_eq!(r.stats().completed, 1);
    // Fragments 0 and 2 landed; the duplicate and the gap fill were pushed.
    assert_eq!((r.stats().landed, r.stats().fragments), (2, 4));
    // A late duplicate of the completed message gets no landing either.
    assert!(r.landing(&h1, src(1), now).is_none());
    // A one-fragment message is delivered from the datagram, never landed.
    let one = fragments("ONE", &[1, 2, 3], 9, 100);
    let h = crate::wire::parse_fragment_header(&one[0], one[0].len()).expect("header");
    assert!(r.landing(&h, src(1), now).is_none());
}

proptest! {
    /// The zero-copy receive (peeked header, landing, commit) is indistinguishable from `push`:
    /// same outcome for every datagram, same counters, for any order, duplicates, interleaved
    /// messages and corrupted fragments.
    #[test]
    fn zero_copy_path_matches_push(seed in any::<u64>(), n_junk in 0usize..40) {
        let mut rng = Rng::new(seed);
        let mut ds: Vec<(Vec<u8>, u16)> = Vec::new();
        for seqno in 0..4u32 {
            let len = rng.below(150_000);
            let size = 100 + rng.below(64_000);
            let payload = rng.bytes(len);
            let port = 1 + rng.below(2) as u16;
            for d in fragments("MIX", &payload, seqno, size) {
                ds.push((d, port));
            }
        }
        // Junk is made from the real fragments only: `mutate` edits header fields, and a
        // datagram it already truncated has none to edit (a test-side index panic, seen once).
        let real = ds.len();
        for _ in 0..n_junk {
            let i = rng.below(real);
            let m = if rng.below(2) == 0 { ds[i].0.clone() } else { mutate(&ds[i].0, &mut rng) };
            ds.push((m, ds[i].1));
        }
        // Mostly in order (the common case the landing serves), sometimes shuffled.
        if rng.below(3) == 0 {
            rng.shuffle(&mut ds);
        } else {
            for _ in 0..rng.below(4) {
                let (i, j) = (rng.below(ds.len()), rng.below(ds.len()));
                ds.swap(i, j);
            }
        }
        let (mut a, mut b) = (new(), new());
        let now = Instant::now();
        for (d, port) in &ds {
            let x = push(&mut a, d, src(*port), now);
            let y = push_zero_copy(&mut b, d, src(*port), now);
            prop_assert_eq!(x, y);
            let landed = ReassemblyStats { landed: 0, ..b.stats().clone() };
            prop_assert_eq!(a.stats(), &landed);
        }
    }
}
