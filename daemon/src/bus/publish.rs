//! The publisher: drains the loop's output queues, turns each record into its `hsc` message
//! and publishes it; writes the replay journal; drops controllers the loop retired. Runs on an
//! OS thread of its own ("hscd-pub"), not on the tokio runtime: the input tasks decoding a
//! flood there cannot starve it, and its idle wait is ~200 µs rather than tokio's ms timer.
//! Runs until the loop has stopped and every queue is empty (the flush on shutdown).
//!
//! The idle wait: on the real-time clock a plain sleep of [`IDLE_POLL`]. On the manual clock a
//! park of at most as long, which the loop ends early (`Outputs::wake_publisher`) when it starts
//! to wait for the bus under lockstep: the wheel state a lockstep world needs to compute its
//! next block then goes out at once instead of after up to one idle wait — that wait was half
//! the round trip of a lockstep driving trial (daemon/README.md, "Threads").
//!
//! Sequence numbers are the loop's (`EventRecord::seq`, `StatusRecord::seq`): what the loop
//! dropped on a full queue is a gap on the bus, and counted in status_t.*_dropped.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, wheel_state_t};
use lcm::Lcm;

use super::codes::{condition_code, solver_code, state_code};
use crate::runtime::io::{
    AppliedRecord, AuthorityRecord, ChannelCounters, EventRecord, Shared, StatusRecord, WheelRecord,
};
use hsc_lcmtypes::channels::names::{AUTHORITY, EVENT, STATUS, WHEEL_STATE};

/// Static facts published in every status.
#[derive(Debug, Clone)]
pub struct PublisherInfo {
    /// Wall-clock µs at loop time 0.
    pub epoch_utime: i64,
    /// Device set the daemon drives (`"sim"` or the hardware driver's name), status_t.driver.
    pub driver: &'static str,
    /// The daemon's build version, status_t.version.
    pub version: String,
    /// Hash of the validated config, 16 hex digits (status_t.config_hash): tells two runs'
    /// configs apart in a recording.
    pub config_hash: String,
    /// The hardware bridge's statistics (status_t.link_*); None on the simulated set.
    pub link: Option<hsc_drivers::hardware::LinkStatsHandle>,
    /// The loop runs on the manual clock: idle waits are parks the loop may end early.
    pub manual_clock: bool,
}

/// What the publisher counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublishCounts {
    /// HSC_WHEEL_STATE messages handed to the bus.
    pub wheel: u64,
    /// HSC_AUTHORITY messages handed to the bus.
    pub authority: u64,
    /// HSC_EVENT messages handed to the bus.
    pub events: u64,
    /// HSC_STATUS messages handed to the bus.
    pub status: u64,
    /// Failed encodes or publishes, and failed journal writes; the message or line is lost.
    pub errors: u64,
}

/// How long the publisher sleeps when every queue was empty. Short against the 1 ms tick (an
/// output waits at most about this long, plus the timer slack); the cost is the wake-ups
/// (≈ 3 k/s at 1 kHz, see daemon/README.md, "Threads").
pub const IDLE_POLL: Duration = Duration::from_micros(200);

/// Drains and publishes until `shared.loop_done` and all queues are empty (blocking; it never
/// blocks the loop, whose pushes never wait for this thread: `runtime/spsc.rs`).
pub fn run(
    lcm: Lcm,
    shared: Arc<Shared>,
    info: PublisherInfo,
    mut journal: Option<Box<dyn Write + Send>>,
) -> PublishCounts {
    // Registered only on the manual clock: on the real-time one nothing ever wakes this thread
    // and its idle wait stays the plain sleep it always was.
    let wakeable = info.manual_clock;
    if wakeable {
        shared.outputs.wake_publisher.register_current();
    }
    let mut p = Publisher {
        lcm,
        info,
        counts: PublishCounts::default(),
        buf: Vec::with_capacity(1024),
    };
    loop {
        // Read the flag before draining: whatever the loop pushed before setting it is drained.
        let done = shared.loop_done.load(Ordering::Acquire);
        let n = p.drain(&shared, &mut journal);
        if done && n == 0 {
            break;
        }
        if n == 0 {
            if wakeable {
                std::thread::park_timeout(IDLE_POLL);
            } else {
                std::thread::sleep(IDLE_POLL);
            }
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
        let msg = wheel_message(w, self.info.epoch_utime);
        self.send(WHEEL_STATE, &msg);
        self.counts.wheel += 1;
    }

    fn authority(&mut self, a: &AuthorityRecord) {
        let msg = authority_message(a, self.info.epoch_utime);
        self.send(AUTHORITY, &msg);
        self.counts.authority += 1;
    }

    fn event(&mut self, e: &EventRecord) {
        let msg = event_message(e, self.info.epoch_utime);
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
        let msg = status_message(st, s, &self.info);
        self.send(STATUS, &msg);
        self.counts.status += 1;
    }
}

// --- Records → messages (pure; also `crate::replay`'s conversion) ----------------------------

/// Wall-clock µs of loop time `loop_ns` on a loop whose time 0 is `epoch_utime`.
fn utime_at(epoch_utime: i64, loop_ns: u64) -> i64 {
    epoch_utime + (loop_ns / 1000) as i64
}

/// The HSC_WHEEL_STATE of one wheel record.
pub fn wheel_message(w: &WheelRecord, epoch_utime: i64) -> wheel_state_t {
    wheel_state_t {
        utime: utime_at(epoch_utime, w.actual_ns),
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
    }
}

/// The HSC_AUTHORITY of one controller step.
pub fn authority_message(a: &AuthorityRecord, epoch_utime: i64) -> authority_t {
    let (k_h, k_a) = (a.z_h.k_nm_per_rad, a.z_a_next.k_nm_per_rad);
    let share = if k_h + k_a > 0.0 {
        k_a / (k_h + k_a)
    } else {
        0.5
    };
    authority_t {
        utime: utime_at(epoch_utime, a.loop_ns),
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
    }
}

/// The HSC_EVENT of one event record.
pub fn event_message(e: &EventRecord, epoch_utime: i64) -> event_t {
    let text = if e.detail.is_empty() {
        e.subject.to_owned()
    } else {
        format!("{}: {}", e.subject, e.detail)
    };
    event_t {
        utime: utime_at(epoch_utime, e.loop_ns),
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
    }
}

/// The HSC_STATUS of one status record: the loop's half from `st`, the bus counters from `s`,
/// the static facts from `info`.
pub fn status_message(st: &StatusRecord, s: &Shared, info: &PublisherInfo) -> status_t {
    let utime = utime_at(info.epoch_utime, st.actual_ns);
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
        driver: info.driver.to_owned(),
        version: info.version.clone(),
        config_hash: info.config_hash.clone(),
        road_torque_nm: st.road_torque_nm,
        road_torque_age_ms: st.road_age_s.map_or(-1.0, |a| a * 1000.0),
        road_torque_stale: st.road_stale,
        road_torque_received: ld(&c.road_torque.received),
        road_torque_rejected: ld(&c.road_torque.rejected),
        road_torque_clipped: ld(&c.road_torque_clipped),
        road_torque_dropped: ld(&c.road_torque.dropped),
        road_torque_ignored: ld(&c.road_torque_ignored),
        sim_human_active: st.sim_human_active,
        sim_human_stale: st.sim_human_stale,
        sim_human_age_ms: st.sim_human_age_s.map_or(-1.0, |a| a * 1000.0),
        sim_human_received: ld(&c.sim_human.received),
        sim_human_rejected: ld(&c.sim_human.rejected),
        sim_human_dropped: ld(&c.sim_human.dropped),
        sim_human_ignored: ld(&c.sim_human_ignored),
        ..Default::default()
    };
    if let Some(link) = &info.link {
        super::link::fill_link_fields(&mut msg, &link.snapshot(), link.condition().is_none());
    }
    msg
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
