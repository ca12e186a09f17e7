//! HSC_STATUS from a real-time hscd on the default config: its rate and what the simulated set
//! reports in the link fields.

mod common;

use std::time::{Duration, Instant};

use common::{Bus, Daemon, require_netns, url};

/// The default `publish.status_hz` is 10: over 2 s of a real-time run the daemon publishes
/// about 20 statuses, spaced about 100 ms apart on its own timeline.
#[test]
fn status_is_published_at_about_10_hz_by_default() {
    require_netns();
    let u = url(17741);
    let mut bus = Bus::new(&u);
    let d = Daemon::start(&u, &["--duration", "30"]);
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
    d.signal(libc::SIGTERM);
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
}
