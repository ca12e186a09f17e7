//! UDPM interop with the official liblcm (through its Python bindings), in the private network
//! namespace: our publisher → official subscriber and official publisher → our subscriber, for
//! short messages, the short/fragmented boundary and fragmented messages up to 1 MiB; our
//! Java-style framing read by liblcm; typed messages from liblcm; and the 63-byte channel-name
//! limit.

use crate::support::{self, ChildGuard, PEER_TIMEOUT, hex, unhex};
use hsc_tests::payload::{first_mismatch, pattern};
use hsc_tests::tagged_json::to_tagged;
use hsc_tests::values::ValueGen;
use hsc_tests::{demo, plain_t};
use lcm::Message;
use lcm::wire::FrameOptions;
use lcm::{Lcm, SubscribeOptions};
use serde_json::Value;
use std::time::{Duration, Instant};

/// liblcm sends a message as one datagram iff `channel + 1 + payload <= 65499` (spec 1.2), so
/// with a 2-byte channel 65496 is the largest short payload.
const SIZES: [usize; 9] = [
    0,
    1,
    200,
    65_496,
    65_497,
    100_000,
    300_000,
    700_001,
    1 << 20,
];

fn open(url: &str) -> Lcm {
    Lcm::new(url).unwrap_or_else(|e| panic!("Lcm::new({url}): {e}"))
}

/// The official subscriber: liblcm with a receive buffer large enough for a 1 MiB burst.
fn python_subscriber(url: &str, channel: &str) -> ChildGuard {
    let mut cmd = support::python_command("udpm_peer.py");
    cmd.arg("sub")
        .arg(format!("{url}&recv_buf_size=4194304"))
        .arg(channel)
        .arg("120");
    let mut peer = ChildGuard::spawn("udpm_peer.py sub", cmd);
    peer.expect_line("READY", PEER_TIMEOUT);
    peer
}

/// Waits for the official subscriber to print the expected message, resending on silence.
/// `earlier` lists the (size, salt) already confirmed, whose late retries are skipped.
fn python_expects(
    peer: &mut ChildGuard,
    channel: &str,
    (size, salt): (usize, u8),
    earlier: &mut Vec<(usize, u8)>,
    mut send: impl FnMut(),
) {
    for _ in 0..5 {
        send();
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(line) = peer.try_line(left) else {
                break;
            };
            let v: Value = serde_json::from_str(&line)
                .unwrap_or_else(|e| panic!("bad line from udpm_peer.py ({e}): {line:.200}"));
            let ch = v["channel"].as_str().unwrap_or_default();
            let data = unhex(v["data"].as_str().unwrap_or_default());
            if ch == channel && first_mismatch(&data, size, salt).is_none() {
                earlier.push((size, salt));
                return;
            }
            let late_copy = earlier
                .iter()
                .any(|&(n, s)| first_mismatch(&data, n, s).is_none());
            assert!(
                late_copy,
                "official subscriber got {} bytes on {ch:?} that differ from the {size} sent \
                 (first difference at {:?})",
                data.len(),
                first_mismatch(&data, size, salt)
            );
        }
    }
    panic!("the official subscriber never got the {size}-byte message on {channel:?}");
}

#[test]
fn our_publisher_to_official_subscriber() {
    let (_, url) = support::netns_url();
    let ours = open(&url);
    let mut peer = python_subscriber(&url, "RS");
    let mut earlier = Vec::new();
    for (i, &size) in SIZES.iter().enumerate() {
        let salt = i as u8;
        let payload = pattern(size, salt);
        python_expects(&mut peer, "RS", (size, salt), &mut earlier, || {
            ours.publish("RS", &payload)
                .unwrap_or_else(|e| panic!("publish {size}: {e}"));
        });
    }
}

#[test]
fn our_java_framing_to_official_subscriber() {
    // lcm.jar frames with 64000-byte fragments; liblcm must reassemble ours the same way.
    let (_, url) = support::netns_url();
    let ours = open(&url);
    let mut peer = python_subscriber(&url, "RJ");
    let mut earlier = Vec::new();
    for (i, &size) in [63_997usize, 64_000, 100_000, 300_000].iter().enumerate() {
        let salt = 40 + i as u8;
        let payload = pattern(size, salt);
        python_expects(&mut peer, "RJ", (size, salt), &mut earlier, || {
            ours.publish_with("RJ", &payload, FrameOptions::java())
                .unwrap_or_else(|e| panic!("publish_with java {size}: {e}"));
        });
    }
}

#[test]
fn official_publisher_to_our_subscriber() {
    let (_, url) = support::netns_url();
    let ours = open(&url);
    let sub = ours
        .subscribe("PY", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let mut cmd = support::python_command("udpm_peer.py");
    cmd.arg("pub").arg(&url);
    let mut peer = ChildGuard::spawn("udpm_peer.py pub", cmd);
    let mut earlier = Vec::new();
    let mut seqnos = Vec::new();
    for (i, &size) in SIZES.iter().enumerate() {
        let salt = 80 + i as u8;
        let msg = support::expect_pattern_message(&sub, "PY", size, salt, &earlier, || {
            peer.send_line(&format!("PY {salt} {size}"));
            assert_eq!(peer.line(PEER_TIMEOUT), "SENT");
        });
        assert!(msg.source.is_some(), "no sender address on a udpm message");
        let age_us = support::wall_utime() - msg.recv_utime;
        assert!(
            (0..10_000_000).contains(&age_us),
            "recv_utime {} is not a recent wall-clock time (age {age_us} us)",
            msg.recv_utime
        );
        seqnos.push(msg.seqno);
        earlier.push(("PY".to_owned(), size, salt));
    }
    // liblcm numbers every message it sends, so ours must report increasing seqnos.
    assert!(
        seqnos.windows(2).all(|w| w[1] > w[0]),
        "seqnos not increasing: {seqnos:?}"
    );
    peer.wait_success(PEER_TIMEOUT);
}

#[test]
fn channel_of_63_bytes_reaches_official_subscriber_and_64_is_refused() {
    let (_, url) = support::netns_url();
    let ours = open(&url);
    let name63 = "C".repeat(63);
    let name64 = "C".repeat(64);
    let mut peer = python_subscriber(&url, &name63);
    let payload = pattern(10, 9);
    python_expects(&mut peer, &name63, (10, 9), &mut Vec::new(), || {
        ours.publish(&name63, &payload)
            .unwrap_or_else(|e| panic!("63-byte channel refused: {e}"));
    });
    assert!(
        ours.publish(&name64, &payload).is_err(),
        "a 64-byte channel name must be refused by our publisher (LCM_MAX_CHANNEL_NAME_LENGTH)"
    );
}

#[test]
fn official_publisher_to_our_typed_subscriber() {
    // Typed messages framed and sent by liblcm decode through `subscribe_typed`; a message of
    // another type on the same channel is counted as a fingerprint mismatch, not delivered.
    let (_, url) = support::netns_url();
    let ours = open(&url);
    let sub = ours
        .subscribe_typed::<demo::sample_t>("TYPED", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe_typed: {e}"));
    let mut cmd = support::python_command("udpm_peer.py");
    cmd.arg("pub").arg(&url);
    let mut peer = ChildGuard::spawn("udpm_peer.py pub", cmd);
    let mut g = ValueGen::new(0x7e57, 4);
    let wrong = plain_t::default().encode().unwrap_or_default();
    peer.send_line(&format!("hex TYPED {}", hex(&wrong)));
    assert_eq!(peer.line(PEER_TIMEOUT), "SENT");
    for i in 0..20 {
        let v = g.sample();
        let bytes = v.encode().unwrap_or_else(|e| panic!("encode: {e}"));
        peer.send_line(&format!("hex TYPED {}", hex(&bytes)));
        assert_eq!(peer.line(PEER_TIMEOUT), "SENT");
        let (meta, got) = sub
            .recv_timeout(Duration::from_secs(5))
            .unwrap_or_else(|e| panic!("recv: {e}"))
            .unwrap_or_else(|| panic!("typed message {i} never arrived"));
        assert_eq!(meta.channel, "TYPED");
        assert_eq!(meta.data_len, bytes.len());
        // Compared as tagged JSON: NaN fields make `PartialEq` useless here.
        assert_eq!(
            to_tagged(&got).ok(),
            to_tagged(&v).ok(),
            "typed message {i} decoded to a different value"
        );
    }
    assert_eq!(
        sub.fingerprint_mismatches(),
        1,
        "the plain_t message on TYPED"
    );
    peer.wait_success(PEER_TIMEOUT);
}
