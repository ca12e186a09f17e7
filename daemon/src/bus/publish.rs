//! The publisher: drains the loop's output queues, turns each record into its `hsc` message
//! and publishes it; writes the replay journal; drops controllers the loop retired. Runs on an
//! OS thread of its own ("hscd-pub"), not on the tokio runtime: the input tasks decoding a
//! flood there cannot starve it, and it sleeps in µs rather than tokio's ms timer.
//! Runs until the loop has stopped and every queue is empty (the flush on shutdown).
//!
//! On the real-time clock it wakes on the loop's own tick grid ([`Pacer`]): `PACE_OFFSET`
//! after each tick's deadline, when the tick's records are normally queued, drains, and
//! sleeps to the next tick; if it found nothing (the tick was late) it looks again up to
//! `PACE_RETRIES` times, `IDLE_POLL` apart. About one wake-up per tick instead of one per
//! 200 µs. Under the manual clock (no wall-clock grid; the loop may wait on us) it polls
//! every `IDLE_POLL`.
//!
//! Sequence numbers are the loop's (`EventRecord::seq`, `StatusRecord::seq`): what the loop
//! dropped on a full queue is a gap on the bus, and counted in status_t.*_dropped.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use crate::runtime::clock::{Clock, MonotonicClock};

use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, wheel_state_t};
use lcm::Lcm;

use super::codes::{condition_code, solver_code, state_code};
use super::{AUTHORITY, EVENT, STATUS, WHEEL_STATE};
use crate::runtime::io::{
    AppliedRecord, AuthorityRecord, ChannelCounters, EventRecord, Shared, StatusRecord, WheelRecord,
};

/// Static facts published in every status.
#[derive(Debug, Clone)]
pub struct PublisherInfo {
    /// Wall-clock µs at loop time 0.
    pub epoch_utime: i64,
    pub driver: &'static str,
    pub version: String,
    pub config_hash: String,
    /// The hardware bridge's statistics (status_t.link_*); None on the simulated set.
    pub link: Option<hsc_drivers::hardware::LinkStatsHandle>,
}

/// What the publisher counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublishCounts {
    pub wheel: u64,
    pub authority: u64,
    pub events: u64,
    pub status: u64,
    pub errors: u64,
}

/// How long the publisher sleeps when every queue was empty. Short against the 1 ms tick (an
/// output waits at most about this long, plus the timer slack); the cost is the wake-ups
/// (≈ 3 k/s at 1 kHz, see daemon/README.md, "Threads").
pub const IDLE_POLL: Duration = Duration::from_micros(200);

/// How long after a tick's deadline the paced publisher wakes: the loop's usual wake-up
/// lateness and tick work fit in it (lateness p50 30–70 µs plain, < 1 µs spinning, work a few
/// µs), and the publisher's own wake-up latency comes on top.
pub const PACE_OFFSET: Duration = Duration::from_micros(100);

/// Looks after a paced wake-up that found nothing, `IDLE_POLL` apart, before sleeping to the
/// next tick (a tick later than that is published with the next one).
pub const PACE_RETRIES: u32 = 2;

/// The loop's tick grid, for the publisher's wake-ups (real-time clock only).
#[derive(Debug, Clone)]
pub struct Pacer {
    /// The loop's clock (same epoch, never spinning).
    pub clock: MonotonicClock,
    pub period_ns: u64,
}

impl Pacer {
    fn sleep_to_next_tick(&mut self) {
        let now = self.clock.now_ns();
        let wake = next_wake_ns(now, self.period_ns, PACE_OFFSET.as_nanos() as u64);
        self.clock.sleep_until_ns(wake);
    }
}

/// What the publisher does after a drain pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// The pass published something: drain again at once (a pass is bounded per queue).
    Drain,
    /// Nothing yet: look again after `IDLE_POLL`.
    Poll,
    /// Sleep to `PACE_OFFSET` after the next tick's deadline.
    NextTick,
}

/// The paced publisher's decision after each drain pass, from what it found since its last
/// tick-aligned wake-up (pure, so the policy is tested without threads or clocks).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Pace {
    found: bool,
    misses: u32,
}

impl Pace {
    /// `published`: records the pass just published.
    pub fn after_drain(&mut self, published: usize) -> Next {
        if published > 0 {
            self.found = true;
            return Next::Drain;
        }
        if self.found || self.misses >= PACE_RETRIES {
            *self = Pace::default();
            Next::NextTick
        } else {
            self.misses += 1;
            Next::Poll
        }
    }
}

/// The first time after `now_ns` that lies `offset_ns` after a tick deadline (`k·period_ns`).
pub fn next_wake_ns(now_ns: u64, period_ns: u64, offset_ns: u64) -> u64 {
    let period = period_ns.max(1);
    let offset = offset_ns % period;
    let base = now_ns / period * period + offset;
    if base > now_ns { base } else { base + period }
}

/// Drains and publishes until `shared.loop_done` and all queues are empty (blocking; it never
/// blocks the loop, whose pushes never wait for this thread: `runtime/spsc.rs`). `pacer`: wake
/// on the loop's tick grid (real-time clock); None: poll every `IDLE_POLL` (manual clock).
pub fn run(
    lcm: Lcm,
    shared: Arc<Shared>,
    info: PublisherInfo,
    mut journal: Option<Box<dyn Write + Send>>,
    mut pacer: Option<Pacer>,
) -> PublishCounts {
    let mut p = Publisher {
        lcm,
        info,
        counts: PublishCounts::default(),
        buf: Vec::with_capacity(1024),
    };
    let mut pace = Pace::default();
    loop {
        // Read the flag before draining: whatever the loop pushed before setting it is drained.
        let done = shared.loop_done.load(Ordering::Acquire);
        let n = p.drain(&shared, &mut journal);
        if done && n == 0 {
            break;
        }
        let Some(pc) = pacer.as_mut() else {
            if n == 0 {
                std::thread::sleep(IDLE_POLL);
            }
            continue;
        };
        match pace.after_drain(n) {
            Next::Drain => {}
            Next::Poll => std::thread::sleep(IDLE_POLL),
            Next::NextTick => pc.sleep_to_next_tick(),
        }
    }
    if let Some(j) = journal.as_mut()
        && let Err(e) = j.flush()
    {
        tracing::error!("input journal: {e}");
    }
    p.counts
}

struct Publisher {
    lcm: Lcm,
    info: PublisherInfo,
    counts: PublishCounts,
    buf: Vec<u8>,
}

impl Publisher {
    fn utime(&self, loop_ns: u64) -> i64 {
        self.info.epoch_utime + (loop_ns / 1000) as i64
    }

    fn send<M: lcm::Message>(&mut self, channel: &str, msg: &M) {
        self.buf.clear();
        let ok =
            msg.encode_into(&mut self.buf).is_ok() && self.lcm.publish(channel, &self.buf).is_ok();
        if !ok {
            self.counts.errors += 1;
        }
    }

    /// One pass over every queue (bounded per pass so a flood on one cannot starve the rest).
    fn drain(&mut self, s: &Shared, journal: &mut Option<Box<dyn Write + Send>>) -> usize {
        let mut n = 0;
        let o = &s.outputs;
        for _ in 0..256 {
            let Some(ev) = o.events.pop() else { break };
            self.event(&ev);
            n += 1;
        }
        for _ in 0..64 {
            let Some(a) = o.authority.pop() else { break };
            self.authority(&a);
            n += 1;
        }
        for _ in 0..1024 {
            let Some(w) = o.wheel.pop() else { break };
            self.wheel(&w);
            n += 1;
        }
        for _ in 0..16 {
            let Some(st) = o.status.pop() else { break };
            self.status(&st, s);
            n += 1;
        }
        for _ in 0..256 {
            let Some(a) = o.applied.pop() else { break };
            if let Some(j) = journal.as_mut() {
                let line = journal_line(&a);
                if writeln!(j, "{line}").is_err() {
                    self.counts.errors += 1;
                }
            }
            n += 1;
        }
        while let Some(old) = s.inputs.retired.pop() {
            drop(old);
        }
        n
    }

    fn wheel(&mut self, w: &WheelRecord) {
        let msg = wheel_state_t {
            utime: self.utime(w.actual_ns),
            tick: w.tick as i64,
            scheduled_ns: w.scheduled_ns as i64,
            actual_ns: w.actual_ns as i64,
            angle_rad: w.angle_rad,
            rate_rad_s: w.rate_rad_s,
            encoder_counts: w.encoder_counts,
            theta_h_rad: w.theta_h_rad,
            theta_a_rad: w.theta_a_rad,
            torque_requested_nm: w.torque_requested_nm,
            torque_applied_nm: w.torque_applied_nm,
            grip_force_n: w.grip_force_n,
            state: state_code(w.state),
            fault_flags: w.fault_bits,
            limiter_flags: w.limiter_bits,
        };
        self.send(WHEEL_STATE, &msg);
        self.counts.wheel += 1;
    }

    fn authority(&mut self, a: &AuthorityRecord) {
        let (k_h, k_a) = (a.z_h.k_nm_per_rad, a.z_a_next.k_nm_per_rad);
        let share = if k_h + k_a > 0.0 {
            k_a / (k_h + k_a)
        } else {
            0.5
        };
        let msg = authority_t {
            utime: self.utime(a.loop_ns),
            tick: a.tick as i64,
            step: a.step as i64,
            k_h_nm_per_rad: k_h,
            b_h_nms_per_rad: a.z_h.b_nms_per_rad,
            k_a_nm_per_rad: k_a,
            b_a_nms_per_rad: a.z_a_next.b_nms_per_rad,
            gamma_b_nms_per_rad: a.gamma.b_nms_per_rad,
            gamma_k_nm_per_rad: a.gamma.k_nm_per_rad,
            authority_share: share,
            tau_h_nm: a.tau_h_nm,
            tau_a_nm: a.tau_a_nm,
            conflict_nm: (a.tau_h_nm - a.tau_a_nm).abs(),
            total_nm: a.tau_h_nm + a.tau_a_nm,
            epsilon_nm: a.eps_nm,
            cost_total: a.cost.total,
            cost_disagreement: a.cost.disagreement,
            cost_safety: a.cost.safety_floor,
            cost_smoothing: a.cost.tie_break,
            active_set_size: a.active_set_size as i32,
            solver_iterations: a.iterations as i32,
            solver_time_us: a.solver_time_ns as f64 / 1000.0,
            preview_held: a.preview_held,
            condition: condition_code(a.condition),
            solver: solver_code(a.solver),
            trial_id: a.trial_id,
        };
        self.send(AUTHORITY, &msg);
        self.counts.authority += 1;
    }

    fn event(&mut self, e: &EventRecord) {
        let text = if e.detail.is_empty() {
            e.subject.to_owned()
        } else {
            format!("{}: {}", e.subject, e.detail)
        };
        let msg = event_t {
            utime: self.utime(e.loop_ns),
            seq: e.seq,
            tick: e.tick as i64,
            kind: e.kind,
            from_state: state_code(e.from),
            to_state: state_code(e.to),
            fault_flags: e.fault_bits,
            cmd_seq: e.cmd_seq,
            command: e.command,
            reason: e.reason,
            text,
            trial_id: e.trial_id,
            condition: condition_code(e.condition),
        };
        tracing::info!(
            seq = e.seq,
            tick = e.tick,
            kind = e.kind,
            from = %e.from,
            to = %e.to,
            cmd_seq = e.cmd_seq,
            "{}",
            msg.text
        );
        self.send(EVENT, &msg);
        self.counts.events += 1;
    }

    fn status(&mut self, st: &StatusRecord, s: &Shared) {
        let utime = self.utime(st.actual_ns);
        let age = |c: &ChannelCounters| {
            let last = c.last_accepted_utime.load(Ordering::Relaxed);
            if last < 0 {
                -1.0
            } else {
                ((utime - last) as f64 / 1000.0).max(0.0)
            }
        };
        let ld = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed) as i64;
        let c = &s.counters;
        let d = s.outputs.drops.snapshot();
        let n = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        let mut msg = status_t {
            utime,
            seq: st.seq,
            tick: st.tick as i64,
            state: state_code(st.state),
            fault_flags: st.fault_bits,
            condition: condition_code(st.condition),
            trial_id: st.trial_id,
            period_us: st.period_us,
            window_ticks: st.window.count as i64,
            lateness_p50_us: st.window.p50_us,
            lateness_p99_us: st.window.p99_us,
            lateness_max_us: st.window.max_us,
            overruns: st.overruns as i64,
            late_ticks: st.late_ticks as i64,
            human_intent_age_ms: age(&c.human_intent),
            automation_intent_age_ms: age(&c.automation_intent),
            trial_cmd_age_ms: age(&c.trial_cmd),
            human_intent_received: ld(&c.human_intent.received),
            automation_intent_received: ld(&c.automation_intent.received),
            trial_cmd_received: ld(&c.trial_cmd.received),
            estop_received: ld(&c.estop.received),
            human_intent_rejected: ld(&c.human_intent.rejected),
            automation_intent_rejected: ld(&c.automation_intent.rejected),
            trial_cmd_rejected: ld(&c.trial_cmd.rejected),
            estop_rejected: ld(&c.estop.rejected),
            human_intent_dropped: ld(&c.human_intent.dropped),
            automation_intent_dropped: ld(&c.automation_intent.dropped),
            trial_cmd_dropped: ld(&c.trial_cmd.dropped),
            telemetry_dropped: n(d.total()),
            wheel_state_dropped: n(d.wheel),
            authority_dropped: n(d.authority),
            event_dropped: n(d.events),
            status_dropped: n(d.status),
            journal_dropped: n(d.applied),
            clip_count: st.clip_count as i64,
            clip_peak_nm: st.clip_peak_nm,
            human_preview_held: st.human_preview_held,
            automation_preview_held: st.automation_preview_held,
            realtime_flags: st.realtime_flags,
            driver: self.info.driver.to_owned(),
            version: self.info.version.clone(),
            config_hash: self.info.config_hash.clone(),
            ..Default::default()
        };
        if let Some(link) = &self.info.link {
            super::link::fill_link_fields(&mut msg, &link.snapshot(), link.condition().is_none());
        }
        self.send(STATUS, &msg);
        self.counts.status += 1;
    }
}

/// One JSON line of the replay journal.
pub fn journal_line(a: &AppliedRecord) -> String {
    serde_json::json!({
        "tick": a.tick,
        "channel": a.channel.channel(),
        "seq": a.seq,
        "recv_utime": a.recv_utime,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pace_sleeps_to_the_next_tick_once_a_tick_was_published_or_retries_ran_out() {
        let mut p = Pace::default();
        // A tick's records: drain to empty, then sleep to the next tick.
        assert_eq!(p.after_drain(3), Next::Drain);
        assert_eq!(p.after_drain(1), Next::Drain);
        assert_eq!(p.after_drain(0), Next::NextTick);
        // A late tick: nothing at the paced wake-up, so look again, PACE_RETRIES times...
        for _ in 0..PACE_RETRIES {
            assert_eq!(p.after_drain(0), Next::Poll);
        }
        // ... then give up until the next tick.
        assert_eq!(p.after_drain(0), Next::NextTick);
        // Found on a retry: published, then the next tick (the retry count starts over).
        assert_eq!(p.after_drain(0), Next::Poll);
        assert_eq!(p.after_drain(2), Next::Drain);
        assert_eq!(p.after_drain(0), Next::NextTick);
        assert_eq!(p, Pace::default());
    }

    #[test]
    fn wakes_offset_after_the_next_tick_deadline() {
        const P: u64 = 1_000_000;
        const O: u64 = 100_000;
        // Just after a tick's deadline, before its offset: that same tick's offset.
        assert_eq!(next_wake_ns(5 * P + 10, P, O), 5 * P + O);
        // At or after the offset: the next tick's.
        assert_eq!(next_wake_ns(5 * P + O, P, O), 6 * P + O);
        assert_eq!(next_wake_ns(5 * P + 900_000, P, O), 6 * P + O);
        // Always strictly in the future, and on the grid.
        for now in (0..3 * P).step_by(37_321) {
            let w = next_wake_ns(now, P, O);
            assert!(w > now && w - now <= P && w % P == O, "{now} -> {w}");
        }
        // An offset longer than the period wraps; a zero period does not divide by zero.
        assert_eq!(next_wake_ns(10, P, P + O), O);
        assert_eq!(next_wake_ns(10, 0, 0), 11);
    }
}
