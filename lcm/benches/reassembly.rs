//! User-space cost of reassembling one 100 kB message (liblcm framing: two fragments), without
//! the kernel: the ordinary `push` path (datagram already in a buffer, payload copied into
//! place) and the zero-copy `landing`/`commit_landed` path the udpm receiver uses (payload
//! "received" into the landing slice; the copy stands in for the kernel's). The difference
//! between the two is the user-space copy the peek saves; what remains is bookkeeping.
//!
//! `cargo bench -p lcm --bench reassembly`

use std::hint::black_box;
use std::net::SocketAddr;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use lcm::reassembly::{Outcome, Reassembler, ReassemblerConfig};
use lcm::wire::{self, FrameOptions, MAX_HEADER_PART_LEN};

fn datagrams(seqno: u32, payload: &[u8]) -> Vec<Vec<u8>> {
    let mut f = wire::frame("PING", payload, seqno, FrameOptions::liblcm()).expect("frame");
    let mut out = Vec::new();
    let mut buf = Vec::new();
    while f.next_into(&mut buf) {
        out.push(buf.clone());
    }
    out
}

fn bench(c: &mut Criterion) {
    let payload = vec![7u8; 100_000];
    let src: SocketAddr = ([127, 0, 0, 1], 40_000).into();
    // One set of datagrams per seqno parity is enough: seqnos only need to differ from the
    // previous message's, and rewriting bytes 4..8 keeps the rest identical.
    let template = datagrams(0, &payload);
    let now = Instant::now();

    // The floor under both: copying the payload once (what the kernel's copy costs the landing
    // path), into a buffer that alternates like the reassembler's recycled ones.
    c.bench_function("memcpy_100kB", |b| {
        let mut bufs = [vec![0u8; payload.len()], vec![0u8; payload.len()]];
        let mut i = 0;
        b.iter(|| {
            i ^= 1;
            bufs[i].copy_from_slice(black_box(&payload));
            black_box(bufs[i][i])
        });
    });

    c.bench_function("reassemble_100kB_push", |b| {
        let mut r = Reassembler::new(ReassemblerConfig::default());
        let mut ds = template.clone();
        let mut seqno = 0u32;
        b.iter(|| {
            seqno = seqno.wrapping_add(1);
            let mut done = 0;
            for d in &mut ds {
                d[4..8].copy_from_slice(&seqno.to_be_bytes());
                if let Outcome::Complete { payload, .. } = r.push(d, src, now) {
                    done += payload.len();
                }
            }
            black_box(done)
        });
    });

    c.bench_function("reassemble_100kB_landing", |b| {
        let mut r = Reassembler::new(ReassemblerConfig::default());
        let mut ds = template.clone();
        let mut seqno = 0u32;
        b.iter(|| {
            seqno = seqno.wrapping_add(1);
            let mut done = 0;
            for d in &mut ds {
                d[4..8].copy_from_slice(&seqno.to_be_bytes());
                let prefix = &d[..MAX_HEADER_PART_LEN];
                let h = wire::parse_fragment_header(prefix, d.len()).expect("header");
                let landing = r.landing(&h, src, now).expect("landing");
                let body = &d[h.header_len..];
                assert_eq!(landing.len(), body.len());
                // SAFETY: both regions are `body.len()` bytes and distinct (ours vs the
                // reassembler's buffer); this memcpy stands in for the kernel's.
                unsafe {
                    std::ptr::copy_nonoverlapping(
                        body.as_ptr(),
                        landing.as_mut_ptr().cast::<u8>(),
                        body.len(),
                    )
                };
                // SAFETY: every byte of the landing slice was written just above.
                if let Some(Outcome::Complete { payload, .. }) =
                    unsafe { r.commit_landed(&h, src, now) }
                {
                    done += payload.len();
                }
            }
            black_box(done)
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
