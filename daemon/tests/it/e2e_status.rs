//! HSC_STATUS from a real-time hscd on the default config: its rate, and the link fields the
//! simulated set leaves at zero (the hardware set's are tested in tools/tests/it/bridge_emu.rs).

use std::time::{Duration, Instant};

use crate::common::{Bus, InProcess, memq};

/// The default `publish.status_hz` is 10: over 2 s of a real-time run the daemon publishes
/// about 20 statuses, spaced about 100 ms apart on its own timeline.
#[test]
fn status_is_published_at_about_10_hz_by_default() {
    let _bus = crate::common::bus_shared();
    let u = memq(&format!("e2e-status-{}", 17741));
    let mut bus = Bus::new(&u);
    let d = InProcess::start(&u, &["--duration", "30"]);
    bus.wait_ready();
    let first_seq = bus.seen.status.len();
    let t0 = Instant::now();
    bus.pump_until(Duration::from_secs(2), |_| false);
    let wall_s = t0.elapsed().as_secs_f64();
    let window = &bus.seen.status[first_seq..];
    let wall_hz = window.len() as f64 / wall_s;
    assert!(
        (7.0..=12.0).contains(&wall_hz),
        "{} statuses in {wall_s:.2} s = {wall_hz:.1} Hz (want about 10)",
        window.len()
    );
    // The daemon's own clock agrees: seq increments per utime span.
    let (a, b) = (&window[0], &window[window.len() - 1]);
    let span_s = (b.utime - a.utime) as f64 * 1e-6;
    let own_hz = (b.seq - a.seq) as f64 / span_s;
    assert!(
        (7.0..=12.0).contains(&own_hz),
        "seq {}..{} over {span_s:.2} s = {own_hz:.1} Hz",
        a.seq,
        b.seq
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
