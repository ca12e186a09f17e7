//! `memq://` passes the same behaviour suite as udpm (no sockets, no namespace needed).

use crate::common::Kind::Memq;
use lcm::{Lcm, SubscribeOptions};

#[test]
fn small_message() {
    crate::common::small_message(Memq, 1);
}

#[test]
fn fragmented_sizes_up_to_1_mib() {
    crate::common::fragmented_messages(Memq, 2);
}

#[test]
fn regex_subscriptions_are_anchored() {
    crate::common::regex_subscriptions(Memq, 3);
}

#[test]
fn seqno_counts_every_message() {
    crate::common::seqno_counts_every_message(Memq, 4);
}

#[test]
fn java_framing_options_accepted() {
    crate::common::java_framing(Memq, 5);
}

#[test]
fn queue_overflow_drop_newest_and_drop_oldest() {
    crate::common::overflow_policies(Memq, 6);
}

#[test]
fn typed_subscription_counts_undecodable() {
    crate::common::typed_subscription(Memq, 7);
}

#[test]
fn recv_utime_is_wall_clock() {
    crate::common::recv_utime_is_wall_clock(Memq, 8);
}

#[test]
fn channel_of_64_bytes_rejected_63_delivered() {
    crate::common::long_channel_rejected(Memq, 9);
}

#[test]
fn dropping_the_handle_closes_subscriptions() {
    crate::common::close_wakes_receivers(Memq, 10);
}

#[test]
fn unsubscribe_on_drop() {
    crate::common::unsubscribe_on_drop(Memq, 11);
}

#[tokio::test(flavor = "current_thread")]
async fn async_recv_current_thread_runtime() {
    crate::common::async_recv(Memq, 12).await;
}

#[test]
fn unnamed_memq_is_private_and_named_memq_is_shared() {
    let a = Lcm::new("memq://").unwrap();
    let b = Lcm::new("memq://").unwrap();
    let a_sub = a.subscribe("P", SubscribeOptions::default()).unwrap();
    let b_sub = b.subscribe("P", SubscribeOptions::default()).unwrap();
    a.publish("P", b"a").unwrap();
    assert_eq!(a_sub.try_recv().unwrap().unwrap().data, b"a");
    assert!(
        b_sub.try_recv().unwrap().is_none(),
        "memq:// leaked to another handle"
    );
    // A clone shares the bus (and the seqno counter).
    a.clone().publish("P", b"c").unwrap();
    let m = a_sub.try_recv().unwrap().unwrap();
    assert_eq!((m.data.as_slice(), m.seqno), (&b"c"[..], 1));

    let x = Lcm::new("memq://shared-bus").unwrap();
    let y = Lcm::new("memq://shared-bus").unwrap();
    let z = Lcm::new("memq://other-bus").unwrap();
    let y_sub = y.subscribe("P", SubscribeOptions::default()).unwrap();
    let z_sub = z.subscribe("P", SubscribeOptions::default()).unwrap();
    x.publish("P", b"x").unwrap();
    assert_eq!(y_sub.try_recv().unwrap().unwrap().data, b"x");
    assert!(z_sub.try_recv().unwrap().is_none());
}

#[test]
fn handler_subscriptions_run_synchronously() {
    crate::common::handler_subscriptions(Memq, 13);
}

#[test]
fn typed_receive_future_is_send_for_a_send_message() {
    fn assert_send<T: Send>(_: &T) {}
    let lcm = Lcm::new("memq://").unwrap();
    let typed = lcm
        .subscribe_typed::<crate::common::Point>("PT", SubscribeOptions::default())
        .unwrap();
    assert_send(&typed.recv());
    assert_send(&typed.next());
}
