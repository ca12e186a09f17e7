//! HSC_STATUS from a real-time hscd on the default config: its rate, and the link fields the
//! simulated set leaves at zero (the hardware set's are tested in tools/tests/it/bridge_emu.rs).

use std::time::{Duration, Instant};

use crate::common::{Bus, InProcess, memq};

/// The default `publish.status_hz` is 10: a real-time run publishes a status every 100 ms of
/// its loop's schedule (ticks × period), numbered without gaps. Counted on the daemon's own
/// timeline, not per second of wall clock: a loaded machine runs the loop's ticks late, which
/// moves their wall times, not which ticks publish. The wall clock only bounds the wait.
#[test]
fn status_is_published_at_about_10_hz_by_default() {
    let _bus = crate::common::bus_shared();
    let u = memq(&format!("e2e-status-{}", 17741));
    let mut bus = Bus::new(&u);
    let d = InProcess::start(&u, &["--duration", "60"]);
    bus.wait_ready();
    let first_seq = bus.seen.status.len();
    let t0 = Instant::now();
    let got = bus.pump_until(Duration::from_secs(40), |s| {
        s.status.len() >= first_seq + 20
    });
    let window = &bus.seen.status[first_seq..];
    assert!(
        got,
        "{} statuses in {:.1} s (want 20)",
        window.len(),
        t0.elapsed().as_secs_f64()
    );
    let (a, b) = (&window[0], &window[window.len() - 1]);
    let sched_s = (b.tick - a.tick) as f64 * a.period_us * 1e-6;
    let own_hz = (b.seq - a.seq) as f64 / sched_s;
    assert!(
        // A tick the loop skips (an overrun on a stalled machine) can skip a status, never
        // add one.
        (8.0..=10.0 + 1e-6).contains(&own_hz),
        "seq {}..{} over ticks {}..{} of {} µs = {own_hz:.2} Hz",
        a.seq,
        b.seq,
        a.tick,
        b.tick,
        a.period_us
    );
    assert!(window.windows(2).all(|w| w[1].seq == w[0].seq + 1));
    // The simulated set has no serial link: every link_* field stays at zero / false.
    assert!(window.iter().all(|s| s.driver == "sim"
        && !s.link_connected
        && s.link_rtt_samples == 0
        && s.link_rtt_mean_us == 0.0
        && s.link_rtt_max_us == 0.0
        && s.link_frames_rx == 0
        && s.link_crc_errors == 0
        && s.link_frame_errors == 0
        && s.link_fault_events == 0));
    d.stop(); // as SIGTERM does
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
}
