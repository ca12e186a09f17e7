//! Shared pieces of the transport tests: the network-namespace guard, handle
//! pairs, a test message type, and the behaviour suite that udpm and memq must both pass.
#![allow(clippy::unwrap_used)] // test support: a failed unwrap is a failed test

use std::time::{Duration, Instant};

use lcm::{
    DecodeError, EncodeError, Lcm, Message, Overflow, PublishError, Reader, ReceivedMessage,
    SubscribeOptions, Subscription, Writer,
};

pub const WAIT: Duration = Duration::from_secs(5);

/// Multicast tests may only run in a private network namespace (scripts/test sets HSC_NETNS=1
/// after `unshare -n`). Never skip silently, never touch the host network.
pub fn require_netns() {
    if std::env::var("HSC_NETNS").as_deref() != Ok("1") {
        panic!(
            "this test opens UDP multicast sockets and must run in a private network namespace \
             with HSC_NETNS=1. Run `scripts/test`, or:\n  HSC_NETNS=1 unshare -n bash -c 'ip link \
             set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && \
             cargo test -p lcm --offline'"
        );
    }
}

/// A udpm URL on `port`, always ttl=0. Each test uses its own port (tests run in parallel).
pub fn udpm_url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

/// Publisher and subscriber handles for one test: two udpm handles on `port`, or two members of
/// a memq bus named after the test.
pub fn pair(kind: Kind, id: u16) -> (Lcm, Lcm) {
    let url = match kind {
        Kind::Udpm => {
            require_netns();
            udpm_url(id)
        }
        Kind::Memq => format!("memq://test-{id}"),
    };
    (Lcm::new(&url).unwrap(), Lcm::new(&url).unwrap())
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Udpm,
    Memq,
}

/// `bytes[i] = i * 31 mod 251`: a pattern with no period that divides a fragment size.
pub fn pattern_bytes(len: usize) -> Vec<u8> {
    (0..len).map(|i| (i * 31 % 251) as u8).collect()
}

pub fn recv(sub: &Subscription) -> ReceivedMessage {
    sub.recv_timeout(WAIT)
        .expect("handle closed")
        .expect("no message within 5 s")
}

/// Waits until the subscriber handle has received `n` complete messages (queues may be full).
pub fn wait_received(lcm: &Lcm, n: u64) {
    let t0 = Instant::now();
    while lcm.stats().received < n {
        assert!(t0.elapsed() < WAIT, "only {:?} after 5 s", lcm.stats());
        std::thread::sleep(Duration::from_millis(2));
    }
}

pub fn wall_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_micros() as i64
}

/// A tiny message type: `int32 x; string label;` with a made-up fingerprint.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub x: i32,
    pub label: String,
}

impl Message for Point {
    const TYPE_NAME: &'static str = "test.point";
    const FINGERPRINT: u64 = 0x0123_4567_89ab_cdef;
    const MIN_BODY_SIZE: usize = 4 + 5;
    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.put_i32(self.x);
        w.put_string(&self.label)
    }
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            x: r.get_i32()?,
            label: r.get_string()?,
        })
    }
    fn body_len(&self) -> usize {
        4 + Writer::string_len(&self.label)
    }
}

// ---- the behaviour suite: every function here runs against udpm and memq ----

pub fn small_message(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe("SMALL", SubscribeOptions::default()).unwrap();
    a.publish("SMALL", b"hello").unwrap();
    a.publish("SMALL", b"").unwrap();
    let m = recv(&sub);
    assert_eq!(m.channel, "SMALL");
    assert_eq!(m.data, b"hello");
    assert_eq!(m.seqno, 0);
    assert_eq!(m.source.is_some(), kind == Kind::Udpm);
    let empty = recv(&sub);
    assert_eq!(empty.data, b"");
    assert_eq!(empty.seqno, 1);
}

pub fn fragmented_messages(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe("BIG", SubscribeOptions::unlimited()).unwrap();
    let sizes = [65_497, 65_498, 100_000, 300_000, 1 << 20];
    for &n in &sizes {
        a.publish("BIG", &pattern_bytes(n)).unwrap();
    }
    for (i, &n) in sizes.iter().enumerate() {
        let m = recv(&sub);
        assert_eq!(m.data.len(), n);
        assert!(m.data == pattern_bytes(n), "payload of {n} bytes corrupted");
        assert_eq!(m.seqno, i as u32);
    }
}

pub fn regex_subscriptions(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let exact = b.subscribe("POSE", SubscribeOptions::default()).unwrap();
    let prefix = b.subscribe("POSE.*", SubscribeOptions::default()).unwrap();
    let alt = b.subscribe("A|B", SubscribeOptions::default()).unwrap();
    for ch in ["POSE", "POSE2", "XPOSE", "AB", "B", "END"] {
        a.publish(ch, ch.as_bytes()).unwrap();
    }
    wait_received(&b, 6);
    let drain = |s: &Subscription| {
        std::iter::from_fn(|| s.try_recv().unwrap())
            .map(|m| m.channel)
            .collect::<Vec<_>>()
    };
    assert_eq!(drain(&exact), ["POSE"]);
    assert_eq!(drain(&prefix), ["POSE", "POSE2"]);
    assert_eq!(drain(&alt), ["B"]);
}

pub fn seqno_counts_every_message(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe(".*", SubscribeOptions::unlimited()).unwrap();
    a.publish("S", b"0").unwrap();
    a.publish("F", &pattern_bytes(200_000)).unwrap();
    a.publish("S", b"2").unwrap();
    // A refused publish uses up no number.
    assert!(a.publish(&"X".repeat(64), b"").is_err());
    a.publish_with("F", &pattern_bytes(70_000), lcm::wire::FrameOptions::java())
        .unwrap();
    a.publish("S", b"4").unwrap();
    let seqnos: Vec<u32> = (0..5).map(|_| recv(&sub).seqno).collect();
    assert_eq!(seqnos, [0, 1, 2, 3, 4]);
}

pub fn java_framing(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe("JAVA", SubscribeOptions::unlimited()).unwrap();
    let java = lcm::wire::FrameOptions::java();
    for n in [63_995, 63_996, 64_000, 100_000, 250_000] {
        a.publish_with("JAVA", &pattern_bytes(n), java).unwrap();
        let m = recv(&sub);
        assert!(
            m.data == pattern_bytes(n),
            "java-framed {n} bytes corrupted"
        );
    }
}

fn numbered(sub: &Subscription) -> Vec<u32> {
    std::iter::from_fn(|| sub.try_recv().unwrap())
        .map(|m| u32::from_be_bytes(m.data[..4].try_into().unwrap()))
        .collect()
}

pub fn overflow_policies(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let newest = b
        .subscribe(
            "Q",
            SubscribeOptions {
                queue_capacity: 5,
                overflow: Overflow::DropNewest,
            },
        )
        .unwrap();
    let oldest = b.subscribe("Q", SubscribeOptions::latest(5)).unwrap();
    let unlimited = b.subscribe("Q", SubscribeOptions::unlimited()).unwrap();
    for i in 0u32..20 {
        a.publish("Q", &i.to_be_bytes()).unwrap();
    }
    wait_received(&b, 20);
    assert_eq!(newest.dropped(), 15);
    assert_eq!(oldest.dropped(), 15);
    assert_eq!(unlimited.dropped(), 0);
    assert_eq!(numbered(&newest), [0, 1, 2, 3, 4]);
    assert_eq!(numbered(&oldest), [15, 16, 17, 18, 19]);
    assert_eq!(numbered(&unlimited), (0..20).collect::<Vec<_>>());
    let s = b.stats();
    assert_eq!(s.received, 20);
    assert_eq!(s.dropped, 30);
    assert_eq!(s.delivered, 5 + 20 + 20);
}

pub fn typed_subscription(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b
        .subscribe_typed::<Point>("PT", SubscribeOptions::default())
        .unwrap();
    let good = Point {
        x: -7,
        label: "ok".into(),
    };
    let mut wrong_fp = good.encode().unwrap();
    wrong_fp[0] ^= 0xff;
    let mut truncated = good.encode().unwrap();
    truncated.truncate(10);
    a.publish("PT", &wrong_fp).unwrap();
    a.publish("PT", &truncated).unwrap();
    a.publish_message("PT", &good).unwrap();
    let (meta, got) = sub.recv_timeout(WAIT).unwrap().expect("typed message");
    assert_eq!(got, good);
    assert_eq!(meta.channel, "PT");
    assert_eq!(meta.seqno, 2);
    assert_eq!(meta.data_len, good.encoded_len());
    assert_eq!(sub.undecodable(), 2);
    assert_eq!(sub.fingerprint_mismatches(), 1);
    assert_eq!(b.stats().undecodable, 2);
    assert!(sub.try_recv().unwrap().is_none());
}

pub fn recv_utime_is_wall_clock(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe("T", SubscribeOptions::default()).unwrap();
    for size in [10, 200_000] {
        let before = wall_utime();
        a.publish("T", &pattern_bytes(size)).unwrap();
        let m = recv(&sub);
        let after = wall_utime();
        // 1 ms of slack for clock granularity between the kernel stamp and our reading.
        assert!(
            m.recv_utime >= before - 1_000 && m.recv_utime <= after + 1_000,
            "recv_utime {} outside [{before}, {after}] for {size} bytes",
            m.recv_utime
        );
    }
}

pub fn long_channel_rejected(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe(".*", SubscribeOptions::default()).unwrap();
    let err = a.publish(&"C".repeat(64), b"x").unwrap_err();
    assert!(
        matches!(
            err,
            PublishError::Frame(lcm::wire::FrameError::ChannelTooLong { len: 64 })
        ),
        "{err:?}"
    );
    let c63 = "C".repeat(63);
    a.publish(&c63, b"x").unwrap();
    assert_eq!(recv(&sub).channel, c63);
}

pub fn close_wakes_receivers(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe("CL", SubscribeOptions::default()).unwrap();
    a.publish("CL", b"last").unwrap();
    wait_received(&b, 1);
    let waiter = std::thread::spawn(move || {
        let first = sub.recv_blocking();
        let second = sub.recv_blocking();
        (first, second)
    });
    std::thread::sleep(Duration::from_millis(50));
    drop(b);
    let (first, second) = waiter.join().unwrap();
    assert_eq!(first.unwrap().data, b"last");
    assert_eq!(second, Err(lcm::RecvError::Closed));
}

pub fn unsubscribe_on_drop(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let keep = b.subscribe("U", SubscribeOptions::default()).unwrap();
    let gone = b.subscribe("U", SubscribeOptions::default()).unwrap();
    drop(gone);
    a.publish("U", b"1").unwrap();
    recv(&keep);
    wait_received(&b, 1); // counted once dispatch to every subscription is over
    let s = b.stats();
    assert_eq!(s.received, 1);
    assert_eq!(s.delivered, 1, "a dropped subscription still got a copy");
}

pub async fn async_recv(kind: Kind, id: u16) {
    let (a, b) = pair(kind, id);
    let sub = b.subscribe("ASYNC", SubscribeOptions::default()).unwrap();
    let typed = b
        .subscribe_typed::<Point>("ASYNC", SubscribeOptions::default())
        .unwrap();
    let publisher = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(50));
        a.publish_message(
            "ASYNC",
            &Point {
                x: 1,
                label: "a".into(),
            },
        )
        .unwrap();
        a
    });
    let m = tokio::time::timeout(WAIT, sub.recv())
        .await
        .expect("async recv timed out")
        .unwrap();
    assert_eq!(m.channel, "ASYNC");
    let (_, p) = tokio::time::timeout(WAIT, typed.next())
        .await
        .expect("async typed recv timed out")
        .unwrap();
    assert_eq!(p.x, 1);
    drop(publisher.join().unwrap());
    drop(b);
    assert!(
        sub.next().await.is_none(),
        "closed handle must end the stream"
    );
}

pub fn handler_subscriptions(kind: Kind, id: u16) {
    use std::sync::{Arc, Mutex};
    let (a, b) = pair(kind, id);
    let echoes = a.subscribe("PONG", SubscribeOptions::unlimited()).unwrap();
    // An echo server on b's receive thread, publishing through a clone of b.
    let b2 = b.clone();
    let echo = b
        .subscribe_fn("PING", move |m| {
            assert_eq!(m.channel, "PING");
            if m.data == b"boom" {
                panic!("handler panic (expected by the test)");
            }
            b2.publish("PONG", m.data).unwrap();
        })
        .unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s2 = Arc::clone(&seen);
    let all = b
        .subscribe_fn("PIN.*", move |m| s2.lock().unwrap().push(m.seqno))
        .unwrap();
    a.publish("PING", b"one").unwrap();
    a.publish("PING", b"boom").unwrap();
    a.publish("PING", &pattern_bytes(150_000)).unwrap();
    assert_eq!(recv(&echoes).data, b"one");
    assert!(recv(&echoes).data == pattern_bytes(150_000));
    assert_eq!(b.stats().handler_panics, 1);
    assert_eq!(*seen.lock().unwrap(), [0, 1, 2]);
    drop(echo);
    drop(all);
    a.publish("PING", b"after").unwrap();
    a.publish("PONG", b"marker").unwrap();
    assert_eq!(recv(&echoes).data, b"marker", "a dropped handler still ran");
    assert_eq!(seen.lock().unwrap().len(), 3);
}
