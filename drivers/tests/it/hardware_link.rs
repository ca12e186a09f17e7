//! The host's link state machine, with time passed in: handshake (nonce, version), sample
//! timeout, sequence gaps, the CRC threshold over a sliding window, device fault bits, and the
//! fault-event counter that readers poll.

use hsc_drivers::ErrorKind;
use hsc_drivers::hardware::frame::FrameError;
use hsc_drivers::hardware::link::Received;
use hsc_drivers::hardware::message::{DecodeError, fault_bits};
use hsc_drivers::hardware::{
    DeviceMsg, HostMsg, Link, LinkConfig, LinkFault, PROTOCOL_VERSION, Sample,
};

const CRC: FrameError = FrameError::Decode(DecodeError::Crc {
    got: 0,
    computed: 1,
});

fn reply(nonce: u32, version: u16) -> DeviceMsg {
    DeviceMsg::HelloReply {
        version,
        nonce,
        firmware: 1,
        sample_period_us: 1000,
        max_current_ma: 20_000,
    }
}

fn sample(seq: u32, bits: u16) -> DeviceMsg {
    DeviceMsg::Sample(Sample {
        sample_seq: seq,
        fault_bits: bits,
        ..Sample::default()
    })
}

/// A link that completed its handshake at t = 0.
fn up(cfg: LinkConfig) -> Link {
    let mut l = Link::new(cfg);
    l.connected();
    let Some(HostMsg::Hello { nonce, version }) = l.poll(0) else {
        panic!("no hello")
    };
    assert_eq!(version, PROTOCOL_VERSION);
    assert!(matches!(
        l.received(&reply(nonce, PROTOCOL_VERSION), 0),
        Received::HandshakeDone { .. }
    ));
    assert!(l.condition().is_none());
    l
}

#[test]
fn handshake_repeats_hello_and_checks_nonce_and_version() {
    let cfg = LinkConfig::default();
    let mut l = Link::new(cfg);
    assert_eq!(l.condition(), Some(LinkFault::NotConnected));
    assert_eq!(l.poll(0), None, "no hello while the port is closed");
    l.connected();
    let Some(HostMsg::Hello { nonce, .. }) = l.poll(10) else {
        panic!("no hello")
    };
    assert_eq!(l.poll(10 + cfg.hello_interval_us - 1), None);
    assert!(matches!(
        l.poll(10 + cfg.hello_interval_us),
        Some(HostMsg::Hello { .. })
    ));
    // Samples and replies with another nonce before the handshake are not trusted.
    assert_eq!(l.received(&sample(1, 0), 20), Received::Nothing);
    assert_eq!(
        l.received(&reply(nonce.wrapping_add(1), PROTOCOL_VERSION), 20),
        Received::Nothing
    );
    assert_eq!(l.condition(), Some(LinkFault::NotConnected));
    assert!(matches!(
        l.received(&reply(nonce, PROTOCOL_VERSION), 30),
        Received::HandshakeDone { .. }
    ));
    assert!(l.is_up());
    // A reconnect uses a fresh nonce: a late reply to the old HELLO is ignored.
    l.disconnected();
    l.connected();
    let Some(HostMsg::Hello { nonce: n2, .. }) = l.poll(40) else {
        panic!("no hello")
    };
    assert_ne!(n2, nonce);
    assert_eq!(
        l.received(&reply(nonce, PROTOCOL_VERSION), 41),
        Received::Nothing
    );
}

#[test]
fn another_protocol_version_is_refused_for_good() {
    let mut l = Link::new(LinkConfig::default());
    l.connected();
    let Some(HostMsg::Hello { nonce, .. }) = l.poll(0) else {
        panic!("no hello")
    };
    assert_eq!(
        l.received(&reply(nonce, PROTOCOL_VERSION + 1), 5),
        Received::Nothing
    );
    let want = LinkFault::VersionMismatch {
        device: PROTOCOL_VERSION + 1,
    };
    assert_eq!(l.condition(), Some(want));
    assert_eq!(l.last_event(), Some(want));
    assert_eq!(
        l.poll(1_000_000),
        None,
        "no further hellos to an incompatible device"
    );
    assert_eq!(l.received(&sample(1, 0), 6), Received::Nothing);
}

#[test]
fn sample_timeout_is_a_condition_that_clears_and_counts_once() {
    let cfg = LinkConfig::default();
    let mut l = up(cfg);
    assert!(matches!(
        l.received(&sample(1, 0), 1000),
        Received::Sample { missing: 0, .. }
    ));
    l.poll(1000 + cfg.sample_timeout_us);
    assert!(l.condition().is_none(), "exactly the timeout is still fine");
    l.poll(1001 + cfg.sample_timeout_us);
    assert_eq!(l.condition(), Some(LinkFault::SampleTimeout));
    assert_eq!(LinkFault::SampleTimeout.kind(), ErrorKind::Timeout);
    let ev = l.fault_events();
    assert_eq!(ev, 1);
    l.poll(10 * cfg.sample_timeout_us);
    assert_eq!(l.fault_events(), ev, "one event per onset");
    l.received(&sample(2, 0), 10 * cfg.sample_timeout_us);
    assert!(l.condition().is_none());
}

#[test]
fn sequence_gaps_beyond_the_limit_are_events() {
    let cfg = LinkConfig {
        max_sample_gap: 2,
        ..LinkConfig::default()
    };
    let mut l = up(cfg);
    l.received(&sample(10, 0), 1);
    assert!(matches!(
        l.received(&sample(13, 0), 2),
        Received::Sample { missing: 2, .. }
    ));
    assert_eq!(l.fault_events(), 0, "2 missing is tolerated");
    assert!(matches!(
        l.received(&sample(17, 0), 3),
        Received::Sample { missing: 3, .. }
    ));
    assert_eq!(l.last_event(), Some(LinkFault::SequenceGap { missing: 3 }));
    assert_eq!(l.fault_events(), 1);
    assert!(
        l.condition().is_none(),
        "a gap is an event, not a condition"
    );
    // Wrap-around is not a gap; a repeated or older sample is.
    l.received(&sample(u32::MAX, 0), 4);
    assert_eq!(l.fault_events(), 2);
    l.received(&sample(0, 0), 5);
    assert_eq!(l.fault_events(), 2);
    l.received(&sample(0, 0), 6);
    assert_eq!(l.fault_events(), 3);
}

#[test]
fn crc_threshold_counts_a_sliding_window() {
    let cfg = LinkConfig {
        crc_window_us: 1000,
        crc_max_in_window: 3,
        ..LinkConfig::default()
    };
    let mut l = up(cfg);
    for t in [0, 100, 200] {
        l.frame_error(&CRC, t);
    }
    assert!(
        l.condition().is_none(),
        "3 in the window is the limit, not over it"
    );
    // Spread out: never more than 3 within 1 ms.
    for t in [1300, 2600, 3900, 5200] {
        l.frame_error(&CRC, t);
        assert!(l.condition().is_none());
    }
    for t in [6000, 6001, 6002, 6003] {
        l.frame_error(&CRC, t);
    }
    assert_eq!(l.condition(), Some(LinkFault::CrcErrors));
    assert_eq!(l.fault_events(), 1);
    l.received(&sample(1, 0), 6500);
    assert_eq!(
        l.condition(),
        Some(LinkFault::CrcErrors),
        "still within the window"
    );
    l.poll(7100);
    assert!(l.condition().is_none(), "the burst left the window");
}

#[test]
fn device_fault_bits_raise_one_event_per_new_latching_bit() {
    let mut l = up(LinkConfig::default());
    l.received(&sample(1, fault_bits::RX_CRC), 1);
    assert_eq!(l.fault_events(), 0, "RX_CRC is informational");
    l.received(&sample(2, fault_bits::WATCHDOG), 2);
    assert_eq!(
        l.last_event(),
        Some(LinkFault::Device {
            bits: fault_bits::WATCHDOG
        })
    );
    assert_eq!(LinkFault::Device { bits: 1 }.kind(), ErrorKind::Fault);
    l.received(&sample(3, fault_bits::WATCHDOG), 3);
    l.received(
        &DeviceMsg::Fault {
            device_time_us: 0,
            fault_bits: fault_bits::WATCHDOG,
            last_seq: 0,
        },
        3,
    );
    assert_eq!(l.fault_events(), 1);
    assert_eq!(l.device_bits(), fault_bits::WATCHDOG);
    l.received(&sample(4, 0), 4);
    assert_eq!(l.device_bits(), 0);
    l.received(&DeviceMsg::Reject { seq: 9, reason: 2 }, 5);
    assert_eq!(l.last_event(), Some(LinkFault::Rejected { reason: 2 }));
}

#[test]
fn disconnect_is_an_event_and_a_condition() {
    let mut l = up(LinkConfig::default());
    l.disconnected();
    assert_eq!(l.last_event(), Some(LinkFault::Disconnected));
    assert_eq!(l.condition(), Some(LinkFault::NotConnected));
    assert_eq!(LinkFault::NotConnected.kind(), ErrorKind::Disconnected);
    l.disconnected();
    assert_eq!(l.fault_events(), 1, "closing a closed port is not news");
}
