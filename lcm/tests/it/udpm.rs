//! The udpm transport between two handles in one process (each with its own sockets, as two
//! processes would have). Must run in a private network namespace: see
//! [`crate::common::require_netns`]. Every test has its own port because tests run in parallel.

use crate::common::Kind::Udpm;
use lcm::{Lcm, SubscribeOptions};

#[test]
fn small_message() {
    crate::common::small_message(Udpm, 17_601);
}

#[test]
fn fragmented_up_to_1_mib() {
    crate::common::fragmented_messages(Udpm, 17_602);
}

#[test]
fn regex_subscriptions_are_anchored() {
    crate::common::regex_subscriptions(Udpm, 17_603);
}

#[test]
fn seqno_counts_every_message_including_fragmented() {
    crate::common::seqno_counts_every_message(Udpm, 17_604);
}

#[test]
fn java_style_fragments_reassemble() {
    crate::common::java_framing(Udpm, 17_605);
}

#[test]
fn queue_overflow_drop_newest_and_drop_oldest() {
    crate::common::overflow_policies(Udpm, 17_606);
}

#[test]
fn typed_subscription_counts_undecodable() {
    crate::common::typed_subscription(Udpm, 17_607);
}

#[test]
fn recv_utime_is_kernel_wall_clock() {
    crate::common::recv_utime_is_wall_clock(Udpm, 17_608);
}

#[test]
fn channel_of_64_bytes_rejected_63_delivered() {
    crate::common::long_channel_rejected(Udpm, 17_609);
}

#[test]
fn dropping_the_handle_closes_subscriptions() {
    crate::common::close_wakes_receivers(Udpm, 17_610);
}

#[test]
fn unsubscribe_on_drop() {
    crate::common::unsubscribe_on_drop(Udpm, 17_611);
}

// The runtimes are built by hand rather than by `#[tokio::test]` so the bus guard is taken
// outside the future (a std lock held across `.await` is what clippy rightly refuses).
#[test]
fn async_recv_current_thread_runtime() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(crate::common::async_recv(Udpm, 17_612));
}

#[test]
fn async_recv_multi_thread_runtime() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(crate::common::async_recv(Udpm, 17_613));
}

#[test]
fn one_handle_hears_itself_and_reports_source_and_socket_buffer() {
    crate::common::require_netns();
    let lcm = Lcm::new(&crate::common::udpm_url(17_614)).unwrap();
    assert_eq!(lcm.recv_buffer_bytes(), None, "receive socket must be lazy");
    let sub = lcm.subscribe("SELF", SubscribeOptions::default()).unwrap();
    assert!(lcm.recv_buffer_bytes().is_some_and(|b| b > 0));
    lcm.publish("SELF", b"loop").unwrap();
    let m = crate::common::recv(&sub);
    assert_eq!(m.data, b"loop");
    let src = m.source.expect("udpm gives the sender address");
    assert!(src.ip().is_loopback() || src.is_ipv4(), "{src}");
    let r = lcm.stats().reassembly.expect("udpm has reassembly stats");
    assert!(r.datagrams >= 1);
}

#[test]
fn malformed_datagrams_are_counted_not_delivered() {
    crate::common::require_netns();
    let url = crate::common::udpm_url(17_615);
    let lcm = Lcm::new(&url).unwrap();
    let sub = lcm.subscribe(".*", SubscribeOptions::default()).unwrap();
    // Raw datagrams from a plain socket: bad magic, too short, a 64-byte channel.
    let raw = std::net::UdpSocket::bind("0.0.0.0:0").unwrap();
    raw.set_multicast_ttl_v4(0).unwrap();
    let dest = "239.255.76.67:17615";
    raw.send_to(b"XXXXXXXXchan\0data", dest).unwrap();
    raw.send_to(b"LC0", dest).unwrap();
    let mut long = b"LC02\0\0\0\0".to_vec();
    long.extend_from_slice(&[b'C'; 64]);
    long.extend_from_slice(b"\0x");
    raw.send_to(&long, dest).unwrap();
    lcm.publish("OK", b"fine").unwrap();
    assert_eq!(crate::common::recv(&sub).channel, "OK");
    let t0 = std::time::Instant::now();
    while lcm.stats().malformed < 3 {
        assert!(t0.elapsed() < crate::common::WAIT, "{:?}", lcm.stats());
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    crate::common::wait_received(&lcm, 1);
    assert_eq!(lcm.stats().received, 1);
    assert!(sub.try_recv().unwrap().is_none());
}

#[test]
fn handler_subscriptions_run_on_the_receive_thread() {
    crate::common::handler_subscriptions(Udpm, 17_616);
}

#[test]
fn recv_buf_size_option_sets_so_rcvbuf() {
    crate::common::require_netns();
    let small = Lcm::new("udpm://239.255.76.67:17617?ttl=0&recv_buf_size=1048576").unwrap();
    let _s = small.subscribe("X", SubscribeOptions::default()).unwrap();
    let granted_small = small.recv_buffer_bytes().unwrap();
    let big = Lcm::new(&crate::common::udpm_url(17_617)).unwrap();
    let _b = big.subscribe("X", SubscribeOptions::default()).unwrap();
    let granted_big = big.recv_buffer_bytes().unwrap();
    // Linux reports twice the requested size; the 8 MiB default may be capped by rmem_max when
    // unprivileged, but it is never below what a 1 MiB request gets.
    assert!(granted_small >= 1 << 20, "{granted_small}");
    assert!(
        granted_big > granted_small,
        "{granted_big} vs {granted_small}"
    );
}

#[test]
fn unwanted_fragmented_messages_are_not_reassembled() {
    crate::common::require_netns();
    let (a, b) = crate::common::pair(Udpm, 17_618);
    let sub = b.subscribe("WANTED", SubscribeOptions::default()).unwrap();
    a.publish("OTHER", &crate::common::pattern_bytes(300_000))
        .unwrap(); // 5 fragments
    a.publish("OTHER", b"short").unwrap();
    a.publish("WANTED", &crate::common::pattern_bytes(300_000))
        .unwrap();
    let m = crate::common::recv(&sub);
    assert!(m.data == crate::common::pattern_bytes(300_000));
    crate::common::wait_received(&b, 2);
    let s = b.stats();
    assert_eq!(s.skipped_fragments, 5, "{s:?}");
    assert_eq!(
        s.received, 2,
        "the short OTHER and the WANTED message: {s:?}"
    );
    assert_eq!(s.reassembly.unwrap().completed, 1);
}

/// The receive thread peeks at headers while fragments flow and lands wanted payloads straight
/// in their reassembly buffers; short messages switch peeking off again. A mixed stream (wanted
/// and unwanted, fragmented and short, liblcm and Java framing, sizes around the fragment
/// boundaries) must arrive complete, exact and in order, with nothing counted as malformed.
#[test]
fn mixed_stream_through_the_zero_copy_receive_path() {
    crate::common::require_netns();
    let (a, b) = crate::common::pair(Udpm, 17_619);
    let sub = b
        .subscribe("WANTED", SubscribeOptions::unlimited())
        .unwrap();
    let sizes = [
        0, 10, 65_492, 65_493, 65_494, 65_487, 65_488, 130_969, 130_970, 200_000, 300_001,
    ];
    let mut expected = Vec::new();
    for (i, &len) in sizes.iter().enumerate() {
        let mut payload = crate::common::pattern_bytes(len);
        if let Some(first) = payload.first_mut() {
            *first = i as u8;
        }
        a.publish("OTHER", &crate::common::pattern_bytes(len + 1_000))
            .unwrap();
        if i % 3 == 0 {
            a.publish_with("WANTED", &payload, lcm::wire::FrameOptions::java())
                .unwrap();
        } else {
            a.publish("WANTED", &payload).unwrap();
        }
        expected.push(payload);
        if i % 2 == 0 {
            a.publish("OTHER", b"short").unwrap();
            a.publish("WANTED", b"short").unwrap();
            expected.push(b"short".to_vec());
        }
    }
    for (i, want) in expected.iter().enumerate() {
        let m = crate::common::recv(&sub);
        assert!(
            m.data == *want,
            "message {i}: {} bytes, want {}",
            m.data.len(),
            want.len()
        );
    }
    let s = b.stats();
    assert_eq!(s.malformed, 0, "{s:?}");
    let r = s.reassembly.clone().unwrap();
    assert_eq!(
        (r.inconsistent, r.duplicate_fragments, r.partials),
        (0, 0, 0),
        "{r:?}"
    );
    assert!(s.skipped_fragments > 0, "{s:?}");
    // Fragments after the first of a burst are received straight into place.
    assert!(r.landed >= 10, "{r:?}");
}
