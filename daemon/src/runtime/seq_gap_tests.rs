//! An event or status the loop drops on a full output queue is a seq gap on the bus, and the
//! gap is what status_t.event_dropped / status_dropped count: the loop numbers the records,
//! the publisher only copies the numbers.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use hsc_drivers::SimRig;
use hsc_lcmtypes::hsc::{event_t, status_t};
use lcm::{Lcm, Message, SubscribeOptions, Subscription};

use super::core::LoopCore;
use super::io::Shared;
use crate::bus::publish::{self, PublisherInfo};

fn core() -> (LoopCore<SimRig>, Arc<Shared>) {
    super::test_core::sim_core(16)
}

fn info() -> PublisherInfo {
    PublisherInfo {
        epoch_utime: 0,
        driver: "sim",
        version: "test".into(),
        config_hash: "0".into(),
        link: None,
        manual_clock: false,
    }
}

/// Publishes everything queued (the publisher returns once the queues are empty, since the
/// loop is marked done).
fn publish_all(lcm: &Lcm, shared: &Arc<Shared>) {
    shared.loop_done.store(true, Ordering::Release);
    let counts = publish::run(lcm.clone(), shared.clone(), info(), None);
    assert_eq!(counts.errors, 0);
}

fn received(sub: &Subscription) -> (Vec<event_t>, Vec<status_t>) {
    let (mut events, mut statuses) = (vec![], vec![]);
    while let Ok(Some(m)) = sub.recv_timeout(Duration::from_millis(50)) {
        match m.channel.as_str() {
            "HSC_EVENT" => events.extend(event_t::decode(&m.data).ok()),
            "HSC_STATUS" => statuses.extend(status_t::decode(&m.data).ok()),
            _ => {}
        }
    }
    (events, statuses)
}

fn gaps(seqs: &[i64]) -> Vec<(i64, i64)> {
    seqs.windows(2)
        .filter(|w| w[1] != w[0] + 1)
        .map(|w| (w[0], w[1]))
        .collect()
}

fn warning(core: &mut LoopCore<SimRig>) {
    core.emit(crate::runtime::events::LoopEvent::SolverFailed);
}

#[test]
fn an_event_dropped_on_a_full_queue_is_a_seq_gap_counted_in_event_dropped() {
    let lcm = Lcm::new("memq://").unwrap_or_else(|e| panic!("lcm: {e}"));
    let sub = lcm
        .subscribe("HSC_EVENT|HSC_STATUS", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let (mut core, shared) = core();
    let cap = shared.outputs.events.capacity() as i64;
    // Fill the queue (seqs 0..cap-1), then one more: dropped, but it took seq `cap`.
    for _ in 0..=cap {
        warning(&mut core);
    }
    assert_eq!(shared.outputs.drops.snapshot().events, 1);
    publish_all(&lcm, &shared);
    // Room again: the next event is seq cap+1, and a status reports the drop.
    warning(&mut core);
    core.push_status(0);
    publish_all(&lcm, &shared);

    let (events, statuses) = received(&sub);
    let seqs: Vec<i64> = events.iter().map(|e| e.seq).collect();
    assert_eq!(seqs.len() as i64, cap + 1);
    assert_eq!(seqs.first(), Some(&0));
    assert_eq!(gaps(&seqs), vec![(cap - 1, cap + 1)]);
    let st = statuses.last().unwrap_or_else(|| panic!("no status"));
    assert_eq!((st.event_dropped, st.telemetry_dropped), (1, 1));
    assert_eq!((st.status_dropped, st.wheel_state_dropped), (0, 0));
    assert_eq!((st.authority_dropped, st.journal_dropped), (0, 0));
    // The exit summary counts the same per output.
    let summary = core.shutdown();
    assert_eq!((summary.dropped.events, summary.dropped.total()), (1, 1));
    assert_eq!(summary.telemetry_dropped, 1);
}

#[test]
fn a_status_dropped_on_a_full_queue_is_a_seq_gap_counted_in_status_dropped() {
    let lcm = Lcm::new("memq://").unwrap_or_else(|e| panic!("lcm: {e}"));
    let sub = lcm
        .subscribe("HSC_STATUS", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let (mut core, shared) = core();
    let cap = shared.outputs.status.capacity() as i64;
    for _ in 0..cap + 2 {
        core.push_status(0);
    }
    publish_all(&lcm, &shared);
    core.push_status(0);
    publish_all(&lcm, &shared);

    let (_, statuses) = received(&sub);
    let seqs: Vec<i64> = statuses.iter().map(|s| s.seq).collect();
    assert_eq!(seqs.len() as i64, cap + 1);
    assert_eq!(gaps(&seqs), vec![(cap - 1, cap + 2)]);
    // The gap (two statuses) is what the counter says, in every status published after it.
    assert!(statuses.iter().all(|s| s.status_dropped == 2));
    assert!(statuses.iter().all(|s| s.telemetry_dropped == 2));
}

#[test]
fn without_drops_the_seqs_have_no_gap() {
    let lcm = Lcm::new("memq://").unwrap_or_else(|e| panic!("lcm: {e}"));
    let sub = lcm
        .subscribe("HSC_EVENT|HSC_STATUS", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let (mut core, shared) = core();
    for round in 0..3 {
        for _ in 0..10 {
            warning(&mut core);
        }
        core.push_status(round);
        publish_all(&lcm, &shared);
    }
    let (events, statuses) = received(&sub);
    let e: Vec<i64> = events.iter().map(|e| e.seq).collect();
    let s: Vec<i64> = statuses.iter().map(|s| s.seq).collect();
    assert_eq!(e, (0..30).collect::<Vec<_>>());
    assert_eq!(s, vec![0, 1, 2]);
    assert!(statuses.iter().all(|s| s.telemetry_dropped == 0));
}
