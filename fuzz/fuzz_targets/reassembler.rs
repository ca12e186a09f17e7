//! The fragment reassembler fed a sequence of datagrams from several senders with advancing
//! time, through both receive paths (`push`, and the zero-copy `landing` + `commit_landed`).
//!
//! Input: a small budget, up to 8 genuine messages (each with its own (source, seqno) key,
//! framed with `lcm::wire::frame` into small fragments), and a list of operations: send one
//! genuine fragment (any order, repeats allowed), send raw bytes or a corrupted copy of a
//! genuine fragment from a *noise* source, or let time pass.
//!
//! Properties:
//! - never panics; `bytes_buffered <= max_total_bytes` and `partials <= max_partials` always;
//! - a message completed for a genuine source is exactly that source's message (channel,
//!   payload, seqno), and every one of its fragments was pushed since it last completed;
//! - once everything has expired, no budget is left accounted (no leak in the bookkeeping).
#![no_main]

use std::collections::HashMap;
use std::mem::MaybeUninit;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::time::{Duration, Instant};

use arbitrary::Arbitrary;
use lcm::reassembly::{Outcome, Reassembler, ReassemblerConfig};
use lcm::wire::{FrameOptions, frame, parse_fragment_header};
use libfuzzer_sys::fuzz_target;

#[derive(Debug, Arbitrary)]
struct Msg {
    source: u8,
    channel: u8,
    len: u16,
    fill: u8,
    fragment_payload: u8,
}

#[derive(Debug, Arbitrary)]
enum Path {
    Push,
    Landing,
    /// `landing` answered, but the receive failed: nothing committed, then a plain push.
    LandingAbandoned,
}

#[derive(Debug, Arbitrary)]
enum Op {
    Genuine {
        msg: u8,
        frag: u16,
        path: Path,
        dt_ms: u8,
    },
    Noise {
        source: u8,
        bytes: Vec<u8>,
        dt_ms: u8,
    },
    Corrupt {
        msg: u8,
        frag: u16,
        source: u8,
        at: u16,
        xor: u8,
    },
    Wait {
        ms: u16,
    },
}

#[derive(Debug, Arbitrary)]
struct Input {
    max_total_kib: u8,
    max_partials: u8,
    max_age_ms: u16,
    seqno_base: u32,
    msgs: Vec<Msg>,
    ops: Vec<Op>,
}

const CHANNELS: [&str; 4] = [
    "HSC_WHEEL_STATE",
    "",
    "A",
    "a_very_long_channel_name_of_sixty_three_bytes_xxxxxxxxxxxxxxxxx",
];

fn genuine_source(i: u8) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::new(10, 0, 0, i % 3), 7667))
}

fn noise_source(i: u8) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::new(10, 0, 1, i % 3), 7667))
}

struct Sent {
    source: SocketAddr,
    seqno: u32,
    channel: &'static str,
    payload: Vec<u8>,
    datagrams: Vec<Vec<u8>>,
    /// Fragments pushed since the last completion.
    pushed: Vec<bool>,
}

fn check_stats(r: &Reassembler) {
    let s = r.stats();
    let c = r.config();
    assert!(s.bytes_buffered <= c.max_total_bytes, "over budget: {s:?}");
    assert!(s.partials <= c.max_partials, "too many partials: {s:?}");
}

fuzz_target!(|input: Input| {
    let cfg = ReassemblerConfig {
        max_total_bytes: (usize::from(input.max_total_kib) + 1) * 256,
        max_partials: usize::from(input.max_partials % 8),
        max_age: Duration::from_millis(u64::from(input.max_age_ms % 3000) + 1),
    };
    let mut r = Reassembler::new(cfg.clone());
    let mut sent: Vec<Sent> = Vec::new();
    for (i, m) in input.msgs.iter().take(8).enumerate() {
        let channel = CHANNELS[usize::from(m.channel) % CHANNELS.len()];
        let len = usize::from(m.len % 2048);
        let payload: Vec<u8> = (0..len)
            .map(|j| (j as u8).wrapping_mul(31) ^ m.fill)
            .collect();
        let opts = FrameOptions {
            short_max: usize::from(m.fragment_payload),
            fragment_payload: channel.len() + 2 + usize::from(m.fragment_payload),
            count_nul: m.fill & 1 == 0,
        };
        let seqno = input.seqno_base.wrapping_add(i as u32);
        let Ok(mut frames) = frame(channel, &payload, seqno, opts) else {
            return;
        };
        let mut datagrams = Vec::new();
        let mut out = Vec::new();
        while frames.next_into(&mut out) {
            datagrams.push(std::mem::take(&mut out));
        }
        let n = datagrams.len();
        sent.push(Sent {
            source: genuine_source(m.source),
            seqno,
            channel,
            payload,
            datagrams,
            pushed: vec![false; n],
        });
    }
    // Keys must be unique, or two messages would legitimately mix.
    let mut keys = HashMap::new();
    sent.retain(|s| keys.insert((s.source, s.seqno), ()).is_none());

    let t0 = Instant::now();
    let mut now = t0;
    for op in input.ops.iter().take(512) {
        match op {
            Op::Genuine {
                msg,
                frag,
                path,
                dt_ms,
            } => {
                if sent.is_empty() {
                    continue;
                }
                now += Duration::from_millis(u64::from(*dt_ms));
                let mi = usize::from(*msg) % sent.len();
                let fi = usize::from(*frag) % sent[mi].datagrams.len();
                sent[mi].pushed[fi] = true;
                let d = sent[mi].datagrams[fi].clone();
                let src = sent[mi].source;
                let outcome = deliver(&mut r, &d, src, now, path);
                if let Some((channel, payload, seqno)) = outcome {
                    let s = sent
                        .iter_mut()
                        .find(|s| s.source == src && s.seqno == seqno)
                        .unwrap_or_else(|| panic!("completed an unknown message {seqno}"));
                    assert_eq!(channel, s.channel, "wrong channel");
                    assert!(payload == s.payload, "wrong payload for seqno {seqno}");
                    assert!(
                        s.pushed.iter().all(|&p| p),
                        "completed before every fragment arrived"
                    );
                    s.pushed.iter_mut().for_each(|p| *p = false);
                }
            }
            Op::Noise {
                source,
                bytes,
                dt_ms,
            } => {
                now += Duration::from_millis(u64::from(*dt_ms));
                let _ = r.push(bytes, noise_source(*source), now);
            }
            Op::Corrupt {
                msg,
                frag,
                source,
                at,
                xor,
            } => {
                if sent.is_empty() {
                    continue;
                }
                let s = &sent[usize::from(*msg) % sent.len()];
                let mut d = s.datagrams[usize::from(*frag) % s.datagrams.len()].clone();
                let i = usize::from(*at) % d.len();
                d[i] ^= *xor;
                let _ = r.push(&d, noise_source(*source), now);
            }
            Op::Wait { ms } => {
                now += Duration::from_millis(u64::from(*ms));
                r.expire(now);
            }
        }
        check_stats(&r);
    }
    r.expire(now + cfg.max_age + Duration::from_secs(1));
    let s = r.stats();
    assert_eq!(
        (s.partials, s.bytes_buffered),
        (0, 0),
        "budget leaked after expiry: {s:?}"
    );
});

/// Feeds one genuine datagram the way the udpm receiver does; returns a completed message.
fn deliver(
    r: &mut Reassembler,
    d: &[u8],
    src: SocketAddr,
    now: Instant,
    path: &Path,
) -> Option<(String, Vec<u8>, u32)> {
    let complete = |o: Outcome<'_>| match o {
        Outcome::Complete {
            channel,
            payload,
            seqno,
        } => Some((channel.to_owned(), payload.to_vec(), seqno)),
        _ => None,
    };
    if !matches!(path, Path::Push)
        && let Ok(h) = parse_fragment_header(d, d.len())
        && let Some(slot) = r.landing(&h, src, now)
    {
        assert_eq!(
            slot.len(),
            h.payload_len,
            "landing slice has the wrong length"
        );
        if matches!(path, Path::Landing) {
            for (dst, &b) in slot.iter_mut().zip(&d[h.header_len..]) {
                *dst = MaybeUninit::new(b);
            }
            // SAFETY: every byte of the landing slice was written just above.
            return unsafe { r.commit_landed(&h, src, now) }.and_then(complete);
        }
    }
    complete(r.push(d, src, now))
}
