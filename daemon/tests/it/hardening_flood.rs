//! Floods on every input channel of a running hscd (real-time clock, simulated set, a trial
//! running): valid, garbage, oversized (~1 MiB, fragmented) and wrong-fingerprint messages,
//! each phase sent as fast as one thread can, after an unloaded phase measured in the same run.
//!
//! Asserted (behaviour, never wall-clock latency — `scripts/flood-hscd` prints the p99
//! lateness unloaded vs flooded): hscd keeps running and exits cleanly; every invalid message
//! it received is counted as rejected in HSC_STATUS and none accepted, no valid one rejected,
//! no input E-stops it; HSC_WHEEL_STATE keeps ≥ 90 % of its unloaded rate per loop tick in
//! every phase; HSC_AUTHORITY arrives with no step gap; HSC_STATUS and HSC_EVENT (numbered by
//! the loop, so a record dropped on a full output queue is a gap) have no more seq gaps than
//! hscd counted in `status_dropped` / `event_dropped` — none when it counted none; every valid
//! command is answered or counted as dropped (full command queue); wheel states missing are
//! at most `wheel_state_dropped`, unanswered commands at most `event_dropped`, both together at
//! most `telemetry_dropped`, which is the sum of the per-output counters — nothing is lost
//! uncounted. The per-phase table (rates, status-window p99, drops, overruns) is printed;
//! RELIABILITY.md has the figures.
//!
//! `HSC_FLOOD_S` sets the seconds per phase (default 0.5), `HSC_FLOOD_MAX` the messages per
//! phase (default 10000; oversized ones are capped at 1/100 of it), `HSC_FLOOD_PLAIN=1` runs
//! hscd without `--realtime`, `HSC_FLOOD_RT_CPU=N` with `--rt-cpu N` (this test's threads off
//! CPU N), `HSC_FLOOD_SPIN_US=S` with `--rt-spin-us S`, and `HSC_FLOOD_INTERLEAVE=1` puts an
//! idle and a busy unloaded phase before every flood phase. The lateness lines (every tick,
//! per phase, against the unloaded phases) are [`crate::flood_timing`]'s; `scripts/flood-hscd`
//! sets all of these.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hsc_lcmtypes::hsc::{
    authority_t, automation_intent_t, event_t, human_intent_t, status_t, trial_cmd_t, wheel_state_t,
};
use lcm::{Lcm, Message, SubscribeOptions};

use crate::flood_timing as timing;

const PORT: u16 = 17792;
const HUMAN: &str = "HSC_HUMAN_INTENT";
const AUTOMATION: &str = "HSC_AUTOMATION_INTENT";
const CMD: &str = "HSC_TRIAL_CMD";
const ESTOP: &str = "HSC_ESTOP";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Valid,
    Garbage,
    Oversized,
    WrongFingerprint,
}

#[derive(Debug, Clone)]
enum Rec {
    /// A tick: its number, when it ran (`utime`, µs since the epoch) and its wake-up lateness.
    Wheel {
        tick: i64,
        utime: i64,
        late_ns: u64,
    },
    Authority {
        step: i64,
    },
    Status(Box<status_t>),
    Event(Box<event_t>),
}

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn human(seq: i64, n: usize) -> human_intent_t {
    human_intent_t {
        utime: seq,
        seq,
        preview_start_utime: 0,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: n as i32,
        preview_angle_rad: vec![0.0; n],
        k_h_nm_per_rad: 0.5,
        b_h_nms_per_rad: 0.05,
        source: "flood".into(),
    }
}

fn automation(seq: i64, n: usize) -> automation_intent_t {
    automation_intent_t {
        utime: seq,
        seq,
        preview_start_utime: 0,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: n as i32,
        preview_angle_rad: vec![0.0; n],
        source: "flood".into(),
    }
}

fn command(seq: i64) -> trial_cmd_t {
    // ARM during a running trial: valid, refused by the state machine (ALREADY_ARMED), answered.
    trial_cmd_t {
        utime: seq,
        seq,
        command: trial_cmd_t::CMD_ARM,
        condition: trial_cmd_t::CONDITION_ADAPTIVE,
        epsilon_nm: 0.1,
        solver: trial_cmd_t::SOLVER_CLAMP,
        fixed_b_a_nms_per_rad: 0.01,
        fixed_k_a_nm_per_rad: 1.0,
        participant_id: "P00".into(),
        session_id: "flood".into(),
        trial_id: 1,
        source: "flood".into(),
    }
}

fn encode<M: Message>(m: &M) -> Vec<u8> {
    m.encode().unwrap_or_else(|e| panic!("encode: {e}"))
}

/// A deterministic junk generator (xorshift): no fingerprint of ours can come out of it by
/// chance in a test's worth of messages (2^-64 per message).
struct Junk(u64);
impl Junk {
    fn bytes(&mut self, len: usize) -> Vec<u8> {
        (0..len)
            .map(|_| {
                self.0 ^= self.0 << 13;
                self.0 ^= self.0 >> 7;
                self.0 ^= self.0 << 17;
                self.0 as u8
            })
            .collect()
    }
}

/// The payload number `i` of a flood of `kind` on `channel`.
fn payload(kind: Kind, channel: &str, i: i64, junk: &mut Junk) -> Vec<u8> {
    const BIG: usize = 131_072; // doubles: 1 MiB of preview, far beyond the 1000-sample limit
    match (kind, channel) {
        (Kind::Valid, HUMAN) => encode(&human(i, 10)),
        (Kind::Valid, AUTOMATION) => encode(&automation(i, 10)),
        (Kind::Valid, CMD) => encode(&command(i)),
        (Kind::Valid, _) => unreachable!("any decodable E-stop stops the rig: not flooded"),
        (Kind::Garbage, _) => {
            let len = 1 + (i as usize * 7919) % 600;
            junk.bytes(len)
        }
        // Oversized and fragmented, but decodable: only validation stands in its way.
        (Kind::Oversized, HUMAN) => encode(&human(i, BIG)),
        (Kind::Oversized, AUTOMATION) => encode(&automation(i, BIG)),
        // No fingerprint of its type: an oversized E-stop must not be decodable.
        (Kind::Oversized, _) => junk.bytes(BIG * 8),
        // A well-formed message of another type: the fingerprint check must catch it.
        (Kind::WrongFingerprint, HUMAN) => encode(&automation(i, 10)),
        (Kind::WrongFingerprint, _) => encode(&human(i, 10)),
    }
}

struct Phase {
    name: String,
    start: Instant,
    end: Instant,
    /// The same bounds on the clock of `wheel_state_t.utime`.
    start_us: i64,
    end_us: i64,
    /// Steal time on the loop's CPU (all CPUs when not pinned) during the phase, ms.
    steal_ms: Option<f64>,
    /// Interrupts the loop's CPU took during the phase (pinned runs only).
    irqs: String,
    sent: u64,
    send_errors: u64,
}

impl Phase {
    /// No message sent (idle or busy).
    fn unloaded(&self) -> bool {
        self.name.starts_with("unloaded")
    }

    /// Unloaded, but the sender thread spinning: the machine as busy as under a flood, with
    /// nothing sent to hscd.
    fn busy(&self) -> bool {
        self.name.starts_with("unloaded, busy")
    }
}

/// Bounds of a phase being measured: both clocks and the steal counter at its start.
struct Open {
    start: Instant,
    start_us: i64,
    steal0: Option<f64>,
    irq0: Vec<(String, u64)>,
    cpu: Option<usize>,
}

impl Open {
    fn now(cpu: Option<usize>) -> Open {
        Open {
            start: Instant::now(),
            start_us: timing::unix_us(),
            steal0: timing::steal_ms(cpu),
            irq0: cpu.map(timing::interrupts).unwrap_or_default(),
            cpu,
        }
    }

    fn close(self, name: String, sent: u64, send_errors: u64) -> Phase {
        let steal1 = timing::steal_ms(self.cpu);
        let irq1 = self.cpu.map(timing::interrupts).unwrap_or_default();
        Phase {
            name,
            start: self.start,
            end: Instant::now(),
            start_us: self.start_us,
            end_us: timing::unix_us(),
            steal_ms: self.steal0.zip(steal1).map(|(a, b)| b - a),
            irqs: timing::interrupt_delta(&self.irq0, &irq1),
            sent,
            send_errors,
        }
    }
}

fn listener(
    url: String,
    stop: Arc<AtomicBool>,
    out: Arc<Mutex<Vec<(Instant, Rec)>>>,
    keep_off_cpu: Option<usize>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        // Before the bus handle exists: its receive thread inherits this affinity.
        if let Some(cpu) = keep_off_cpu {
            hsc_daemon::runtime::affinity::keep_off(cpu).unwrap_or_else(|e| panic!("{e}"));
        }
        // A large receive buffer so that our own side does not lose what hscd published while
        // the flood shares the socket's group and port.
        let lcm = Lcm::new(&format!("{url}&recv_buf_size=33554432"))
            .unwrap_or_else(|e| panic!("lcm: {e}"));
        let sub = lcm
            .subscribe(
                "HSC_WHEEL_STATE|HSC_AUTHORITY|HSC_STATUS|HSC_EVENT",
                SubscribeOptions::unlimited(),
            )
            .unwrap_or_else(|e| panic!("subscribe: {e}"));
        let mut local = Vec::with_capacity(200_000);
        while !stop.load(Ordering::Relaxed) {
            let Ok(Some(m)) = sub.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            let now = Instant::now();
            let rec = match m.channel.as_str() {
                "HSC_WHEEL_STATE" => wheel_state_t::decode(&m.data).ok().map(|w| Rec::Wheel {
                    tick: w.tick,
                    utime: w.utime,
                    late_ns: u64::try_from(w.actual_ns - w.scheduled_ns).unwrap_or(0),
                }),
                "HSC_AUTHORITY" => authority_t::decode(&m.data)
                    .ok()
                    .map(|a| Rec::Authority { step: a.step }),
                "HSC_STATUS" => status_t::decode(&m.data)
                    .ok()
                    .map(|s| Rec::Status(Box::new(s))),
                "HSC_EVENT" => event_t::decode(&m.data)
                    .ok()
                    .map(|e| Rec::Event(Box::new(e))),
                _ => None,
            };
            local.extend(rec.map(|r| (now, r)));
            if local.len() >= 1024 {
                out.lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .append(&mut local);
            }
        }
        out.lock()
            .unwrap_or_else(|p| p.into_inner())
            .append(&mut local);
    })
}

fn latest_status(recs: &Arc<Mutex<Vec<(Instant, Rec)>>>, after: Instant) -> Option<status_t> {
    let g = recs.lock().unwrap_or_else(|p| p.into_inner());
    g.iter().rev().find_map(|(t, r)| match r {
        Rec::Status(s) if *t > after => Some((**s).clone()),
        _ => None,
    })
}

fn wait_status(recs: &Arc<Mutex<Vec<(Instant, Rec)>>>, after: Instant) -> status_t {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(s) = latest_status(recs, after) {
            return s;
        }
        assert!(Instant::now() < deadline, "no HSC_STATUS within 10 s");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The first status after which hscd's received count on `channel` stopped growing (its
/// backlog is worked off), within 20 s.
fn wait_settled(recs: &Arc<Mutex<Vec<(Instant, Rec)>>>, channel: &str) -> status_t {
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut prev = wait_status(recs, Instant::now());
    loop {
        std::thread::sleep(Duration::from_millis(150));
        let next = wait_status(recs, Instant::now());
        if counters(&next, channel).0 == counters(&prev, channel).0 || Instant::now() > deadline {
            return next;
        }
        prev = next;
    }
}

/// (received, rejected, dropped) of one input channel.
fn counters(s: &status_t, channel: &str) -> (i64, i64, i64) {
    match channel {
        HUMAN => (
            s.human_intent_received,
            s.human_intent_rejected,
            s.human_intent_dropped,
        ),
        AUTOMATION => (
            s.automation_intent_received,
            s.automation_intent_rejected,
            s.automation_intent_dropped,
        ),
        CMD => (
            s.trial_cmd_received,
            s.trial_cmd_rejected,
            s.trial_cmd_dropped,
        ),
        _ => (s.estop_received, s.estop_rejected, 0),
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Figures {
    wheel_per_tick: f64,
    ticks_per_s: f64,
    authority_per_step: f64,
    status_per_s: f64,
    p99_us_median: f64,
    p99_us_max: f64,
    running: bool,
    telemetry_dropped: i64,
    overruns: i64,
}

fn figures(recs: &[(Instant, Rec)], p: &Phase) -> Figures {
    let inside = |t: &Instant| *t >= p.start && *t < p.end;
    let ticks: Vec<i64> = recs
        .iter()
        .filter(|(t, _)| inside(t))
        .filter_map(|(_, r)| match r {
            Rec::Wheel { tick, .. } => Some(*tick),
            _ => None,
        })
        .collect();
    let (lo, hi) = (
        ticks.iter().copied().min().unwrap_or(0),
        ticks.iter().copied().max().unwrap_or(0),
    );
    let span = (hi - lo + 1).max(1) as f64;
    let steps = recs
        .iter()
        .filter(|(t, _)| inside(t))
        .filter(|(_, r)| matches!(r, Rec::Authority { .. }))
        .count() as f64;
    let statuses: Vec<&status_t> = recs
        .iter()
        .filter(|(t, _)| inside(t))
        .filter_map(|(_, r)| match r {
            Rec::Status(s) => Some(&**s),
            _ => None,
        })
        .collect();
    let mut p99: Vec<f64> = statuses.iter().map(|s| s.lateness_p99_us).collect();
    p99.sort_by(f64::total_cmp);
    let secs = (p.end - p.start).as_secs_f64();
    Figures {
        wheel_per_tick: ticks.len() as f64 / span,
        ticks_per_s: span / secs,
        // Ts = 0.1 s at 1 kHz: one controller step per 100 ticks.
        authority_per_step: steps / (span / 100.0),
        status_per_s: statuses.len() as f64 / secs,
        p99_us_median: p99.get(p99.len() / 2).copied().unwrap_or(f64::NAN),
        p99_us_max: p99.last().copied().unwrap_or(f64::NAN),
        running: !statuses.is_empty()
            && statuses.iter().all(|s| s.state == status_t::STATE_RUNNING),
        telemetry_dropped: delta(&statuses, |s| s.telemetry_dropped),
        overruns: delta(&statuses, |s| s.overruns),
    }
}

/// Growth of a cumulative status counter from the first to the last status of a window.
fn delta(statuses: &[&status_t], f: impl Fn(&status_t) -> i64) -> i64 {
    match (statuses.first(), statuses.last()) {
        (Some(a), Some(b)) => f(b) - f(a),
        _ => 0,
    }
}

/// The first ten gaps in a sequence (hscd numbers what it publishes without gaps).
fn gaps(mut seqs: Vec<i64>) -> Vec<(i64, i64)> {
    seqs.sort_unstable();
    seqs.dedup();
    seqs.windows(2)
        .filter(|w| w[1] != w[0] + 1)
        .map(|w| (w[0], w[1]))
        .take(10)
        .collect()
}

#[test]
fn floods_on_every_input_channel_leave_outputs_intact() {
    let _bus = crate::common::bus_alone();
    crate::common::require_netns();
    // HSC_FLOOD_RT_CPU=N (scripts/flood-hscd PIN=1): hscd --rt-cpu N, and this test's own
    // threads (the listener, and this one, which sends the floods) kept off CPU N — this one
    // only after hscd is spawned, which would inherit it.
    let rt_cpu = std::env::var("HSC_FLOOD_RT_CPU").ok();
    let keep_off_cpu: Option<usize> = rt_cpu.as_ref().map(|n| {
        n.parse()
            .unwrap_or_else(|e| panic!("HSC_FLOOD_RT_CPU={n}: {e}"))
    });
    let phase_s = env_f64("HSC_FLOOD_S", 0.5);
    let max_msgs = env_f64("HSC_FLOOD_MAX", 10_000.0) as u64;
    let url = crate::common::url(PORT);
    let recs = Arc::new(Mutex::new(Vec::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let listen = listener(url.clone(), stop.clone(), recs.clone(), keep_off_cpu);
    std::thread::sleep(Duration::from_millis(200));
    // --realtime (SCHED_FIFO when granted): the flood is to load the bus side, not to take
    // the loop's CPU on a 2-CPU machine; refusals are not fatal. HSC_FLOOD_PLAIN=1: without.
    let plain = std::env::var("HSC_FLOOD_PLAIN").as_deref() == Ok("1");
    let mut args = vec!["--sim-scenario", "paper-coop"];
    if !plain {
        args.push("--realtime");
    }
    if let Some(n) = &rt_cpu {
        args.extend(["--rt-cpu", n.as_str()]);
    }
    // HSC_FLOOD_SPIN_US=S (scripts/flood-hscd SPIN=S, with PIN=1): hscd --rt-spin-us S.
    let spin = std::env::var("HSC_FLOOD_SPIN_US").ok();
    if let Some(s) = &spin {
        args.extend(["--rt-spin-us", s.as_str()]);
    }
    let daemon = crate::common::Daemon::start(&url, &args);
    if let Some(cpu) = keep_off_cpu {
        hsc_daemon::runtime::affinity::keep_off(cpu).unwrap_or_else(|e| panic!("{e}"));
    }
    let t0 = Instant::now();
    let first = wait_status(&recs, t0);
    // Let the loop settle (fade-in, first windows) before the unloaded measurement.
    std::thread::sleep(Duration::from_millis(500));
    let _ = first;

    let flooder = Lcm::new(&url).unwrap_or_else(|e| panic!("lcm: {e}"));
    let mut junk = Junk(0x9e37_79b9_7f4a_7c15);
    let mut seq: i64 = 1;
    let mut phases: Vec<Phase> = vec![];
    // HSC_FLOOD_INTERLEAVE=1 (scripts/flood-hscd): before every flood phase and after the
    // last, an unloaded phase and an unloaded-but-busy one (the sender thread spins and sends
    // nothing), so the host's drift shows as the unloaded phases' spread, and a flood can be
    // told apart from merely keeping the machine busy (a busy VM wakes its vCPUs sooner).
    let interleave = std::env::var("HSC_FLOOD_INTERLEAVE").as_deref() == Ok("1");
    let mut unloaded_phases = 0;
    let mut unloaded = |phases: &mut Vec<Phase>| {
        unloaded_phases += 1;
        let open = Open::now(keep_off_cpu);
        std::thread::sleep(Duration::from_secs_f64(phase_s.max(1.0)));
        phases.push(open.close(format!("unloaded #{unloaded_phases}"), 0, 0));
        if interleave {
            let open = Open::now(keep_off_cpu);
            let end = open.start + Duration::from_secs_f64(phase_s.max(1.0));
            while Instant::now() < end {
                std::hint::spin_loop();
            }
            phases.push(open.close(format!("unloaded, busy #{unloaded_phases}"), 0, 0));
        }
    };
    unloaded(&mut phases);
    type Check = (
        String,
        Kind,
        &'static str,
        status_t,
        status_t,
        u64,
        (i64, i64),
    );
    let mut checks: Vec<Check> = vec![];
    for kind in [
        Kind::Valid,
        Kind::Garbage,
        Kind::Oversized,
        Kind::WrongFingerprint,
    ] {
        for channel in [HUMAN, AUTOMATION, CMD, ESTOP] {
            if kind == Kind::Valid && channel == ESTOP {
                continue;
            }
            let cap = if kind == Kind::Oversized {
                (max_msgs / 100).max(10)
            } else {
                max_msgs
            };
            if interleave {
                unloaded(&mut phases);
            }
            let before = wait_status(&recs, Instant::now());
            let first_seq = seq + 1;
            let open = Open::now(keep_off_cpu);
            let deadline = open.start + Duration::from_secs_f64(phase_s);
            let (mut sent, mut errors) = (0u64, 0u64);
            while Instant::now() < deadline && sent < cap {
                seq += 1;
                let data = payload(kind, channel, seq, &mut junk);
                match flooder.publish(channel, &data) {
                    Ok(()) => sent += 1,
                    // The kernel may refuse a burst (ENOBUFS); counted, the flood goes on.
                    Err(_) => errors += 1,
                }
            }
            // Stay in the phase for its whole length even when the count ran out first.
            if let Some(left) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(left);
            }
            let name = format!("{kind:?} {channel}");
            phases.push(open.close(name.clone(), sent, errors));
            // The status after the flood has settled carries its counters: hscd may still be
            // working through a backlog (HSC_TRIAL_CMD's subscription queue is unbounded), and
            // an answer counted below must belong to a command counted here.
            std::thread::sleep(Duration::from_millis(300));
            let after = wait_settled(&recs, channel);
            checks.push((name, kind, channel, before, after, sent, (first_seq, seq)));
        }
    }
    if interleave {
        unloaded(&mut phases);
    }
    let (listener_drops, hscd_drops) =
        (udp_socket_drops(None), udp_socket_drops(Some(daemon.pid())));
    let fin = daemon_stop(daemon);
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
    let _ = listen.join();
    let recs = std::mem::take(&mut *recs.lock().unwrap_or_else(|p| p.into_inner()));

    // --- the report (scripts/flood-hscd shows it; cargo test keeps it unless --nocapture) ---
    let base = figures(&recs, &phases[0]);
    assert!(phases[0].unloaded() && !phases[0].busy());
    println!(
        "{:<34} {:>8} {:>6} {:>9} {:>8} {:>9} {:>8} {:>10} {:>10}",
        "phase",
        "sent",
        "err",
        "wheel/tk",
        "ticks/s",
        "auth/step",
        "status/s",
        "p99 med µs",
        "p99 max µs"
    );
    let mut all = vec![];
    for p in &phases {
        let f = figures(&recs, p);
        println!(
            "{:<38} {:>6} {:>5} {:>8.3} {:>7.0} {:>9.3} {:>8.2} {:>10.0} {:>10.0} {:>6} {:>8}",
            p.name,
            p.sent,
            p.send_errors,
            f.wheel_per_tick,
            f.ticks_per_s,
            f.authority_per_step,
            f.status_per_s,
            f.p99_us_median,
            f.p99_us_max,
            f.telemetry_dropped,
            f.overruns
        );
        all.push((p, f));
    }
    let summary = fin.summary();
    println!("hscd_summary {summary}");
    print_timing(&recs, &phases);

    // --- the assertions (all collected, so one run shows every broken property) ---
    let mut failed: Vec<String> = vec![];
    let mut check = |ok: bool, what: String| {
        if !ok {
            failed.push(what);
        }
    };
    check(
        fin.status.success(),
        format!("hscd exit {:?}: {}", fin.status, fin.stderr),
    );
    check(
        base.running && base.wheel_per_tick > 0.95,
        format!("unloaded phase not sane: {base:?}"),
    );
    for (p, f) in &all {
        check(
            f.wheel_per_tick >= 0.9 * base.wheel_per_tick,
            format!(
                "{}: HSC_WHEEL_STATE {:.3} per tick vs {:.3} unloaded",
                p.name, f.wheel_per_tick, base.wheel_per_tick
            ),
        );
        // HSC_AUTHORITY per phase is reported, not asserted: a host stall can latch OVERRUN
        // and end the trial, and our listener lags behind a 1 MiB flood (its receive times
        // then misplace messages between phases). Its losslessness is the gap check below.
    }
    let answered = |lo: i64, hi: i64| {
        recs.iter()
            .filter(|(_, r)| matches!(r, Rec::Event(e) if e.cmd_seq >= lo && e.cmd_seq <= hi))
            .count() as i64
    };
    let mut cmd_unanswered: Vec<i64> = vec![];
    for (name, kind, channel, before, after, sent, seqs) in &checks {
        let (r0, j0, d0) = counters(before, channel);
        let (r1, j1, d1) = counters(after, channel);
        let (received, rejected, dropped) = (r1 - r0, j1 - j0, d1 - d0);
        check(
            received > 0 && *sent > 0,
            format!("{name}: sent {sent}, hscd received {received}"),
        );
        match kind {
            Kind::Valid => check(rejected == 0, format!("{name}: {rejected} valid rejected")),
            _ => check(
                rejected == received,
                format!("{name}: {received} received, only {rejected} rejected"),
            ),
        }
        if *channel == CMD {
            // Every command that reached hscd is answered (validation rejections too) or
            // counted as dropped by a full command queue: none silently lost.
            // An answer itself can only be lost to a full event queue, which hscd counts in
            // telemetry_dropped (checked below, over the run).
            let a = answered(seqs.0, seqs.1);
            let expect = if *kind == Kind::Valid { received } else { 0 };
            check(
                a + dropped <= expect,
                format!("{name}: {received} received, {a} answered, {dropped} dropped"),
            );
            cmd_unanswered.push(expect - a - dropped);
        }
        check(
            after.state != status_t::STATE_ESTOP,
            format!("{name}: an input E-stopped"),
        );
    }
    // Nothing hscd publishes is lost or out of order.
    let seqs_of = |f: &dyn Fn(&Rec) -> Option<i64>| -> Vec<i64> {
        recs.iter().filter_map(|(_, r)| f(r)).collect()
    };
    let gap_checks: [(&str, Vec<i64>); 4] = [
        (
            "HSC_STATUS seq",
            seqs_of(&|r| match r {
                Rec::Status(s) => Some(s.seq),
                _ => None,
            }),
        ),
        (
            "HSC_EVENT seq",
            seqs_of(&|r| match r {
                Rec::Event(e) => Some(e.seq),
                _ => None,
            }),
        ),
        (
            "HSC_WHEEL_STATE tick",
            seqs_of(&|r| match r {
                Rec::Wheel { tick, .. } => Some(*tick),
                _ => None,
            }),
        ),
        (
            "HSC_AUTHORITY step",
            seqs_of(&|r| match r {
                Rec::Authority { step } => Some(*step),
                _ => None,
            }),
        ),
    ];
    // On the real-time clock a full output queue drops the record and counts it per output
    // (a stalled host, or a starved publisher, does that): that is the only way a wheel state,
    // an event or a status may go missing, and the seqs the loop gave them show the gap. The
    // last status (the loop's final one, published after everything else) has the totals.
    let counted_drops = summary["telemetry_dropped"].as_i64().unwrap_or(i64::MAX);
    let last = recs
        .iter()
        .filter_map(|(_, r)| match r {
            Rec::Status(s) => Some(&**s),
            _ => None,
        })
        .max_by_key(|s| s.seq)
        .cloned()
        .unwrap_or_default();
    let per_output = [
        last.wheel_state_dropped,
        last.authority_dropped,
        last.event_dropped,
        last.status_dropped,
        last.journal_dropped,
    ];
    check(
        last.telemetry_dropped == per_output.iter().sum::<i64>(),
        format!(
            "last status: telemetry_dropped {} is not the sum of the per-output drops \
             {per_output:?}",
            last.telemetry_dropped
        ),
    );
    // The exit summary has the same counters per output; the last status was made before the
    // summary, so each of its counters is at most the summary's.
    let in_summary = |k: &str| summary["dropped"][k].as_i64().unwrap_or(-1);
    let summary_per_output =
        ["wheel_state", "authority", "event", "status", "journal"].map(in_summary);
    check(
        summary_per_output.iter().sum::<i64>() == counted_drops
            && per_output
                .iter()
                .zip(&summary_per_output)
                .all(|(st, su)| st <= su),
        format!(
            "summary drops {summary_per_output:?} (total {counted_drops}) against the last \
             status's {per_output:?}"
        ),
    );
    check(
        last.telemetry_dropped <= counted_drops,
        format!(
            "last status counts {} drops, the summary only {counted_drops}",
            last.telemetry_dropped
        ),
    );
    let mut missing_wheel = 0;
    let mut missing_events = 0;
    for (name, seqs) in gap_checks {
        let gaps = gaps(seqs);
        let missing = gaps.iter().map(|(a, b)| b - a - 1).sum::<i64>();
        let allowed = if name.starts_with("HSC_WHEEL_STATE") {
            missing_wheel = missing;
            last.wheel_state_dropped
        } else if name.starts_with("HSC_EVENT") {
            missing_events = missing;
            last.event_dropped
        } else if name.starts_with("HSC_STATUS") {
            last.status_dropped
        } else {
            // HSC_AUTHORITY: must all arrive (its queue holds 25 s of steps).
            0
        };
        check(
            missing <= allowed,
            format!(
                "{name}: {missing} missing, hscd counted {allowed} dropped; gaps (first ten) \
                 {gaps:?}"
            ),
        );
    }
    let unanswered: i64 = cmd_unanswered.iter().sum();
    println!(
        "kernel drops at UDP sockets: listener {listener_drops}, hscd {hscd_drops} (hscd's are \
         inputs it never received)"
    );
    println!(
        "missing on the bus: {missing_wheel} wheel states, {missing_events} events, \
         {unanswered} command answers; hscd counted telemetry_dropped {counted_drops} \
         (wheel {}, authority {}, event {}, status {}, journal {})",
        last.wheel_state_dropped,
        last.authority_dropped,
        last.event_dropped,
        last.status_dropped,
        last.journal_dropped
    );
    check(
        unanswered <= last.event_dropped,
        format!(
            "{unanswered} command answers missing, but hscd counted only {} events dropped",
            last.event_dropped
        ),
    );
    check(
        missing_wheel + unanswered <= counted_drops,
        format!(
            "{missing_wheel} wheel states and {unanswered} answers missing, but hscd counted \
             only {counted_drops} drops"
        ),
    );
    check(
        summary["published"]["errors"] == 0,
        format!("summary publish errors: {summary}"),
    );
    check(
        summary["published"]["wheel_state"].as_i64().unwrap_or(-1) + counted_drops
            >= summary["ticks"].as_i64().unwrap_or(i64::MAX),
        format!("summary: wheel_state + telemetry_dropped < ticks: {summary}"),
    );
    assert!(
        failed.is_empty(),
        "{} failures:\n{}",
        failed.len(),
        failed.join("\n")
    );
}

/// The lateness table: every phase's p50 / p99 / max over all its ticks and the steal time,
/// each flood phase against the pooled unloaded phases (and their spread), then all flood
/// ticks together against all unloaded ticks.
fn print_timing(recs: &[(Instant, Rec)], phases: &[Phase]) {
    let ticks: Vec<(i64, u64)> = recs
        .iter()
        .filter_map(|(_, r)| match r {
            Rec::Wheel { utime, late_ns, .. } => Some((*utime, *late_ns)),
            _ => None,
        })
        .collect();
    let lat: Vec<timing::Lateness> = phases
        .iter()
        .map(|p| timing::lateness_between(&ticks, p.start_us, p.end_us))
        .collect();
    // 0: idle, 1: busy, 2: flood.
    let class = |p: &Phase| match (p.unloaded(), p.busy()) {
        (true, false) => 0,
        (true, true) => 1,
        _ => 2,
    };
    let pick = |c: usize| -> Vec<&timing::Lateness> {
        phases
            .iter()
            .zip(&lat)
            .filter(|(p, _)| class(p) == c)
            .map(|(_, l)| l)
            .collect()
    };
    let pooled: Vec<timing::Lateness> = (0..3).map(|c| timing::Lateness::pooled(pick(c))).collect();
    let p99s: Vec<Vec<f64>> = (0..2)
        .map(|c| pick(c).iter().map(|l| l.p99_us()).collect())
        .collect();
    println!(
        "lateness {:<32} {:>6} {:>8} {:>8} {:>9} {:>9} {:>7} {:>7}  verdict (against idle; busy)",
        "phase", "ticks", "p50 µs", "p99 µs", "max µs", "steal ms", "p99/idle", "p99/busy"
    );
    let word = |v: timing::Verdict| {
        if v.within_10_percent {
            "within 10 %"
        } else if v.inside_unloaded_spread {
            "> 10 %, inside the spread"
        } else {
            "WORSE than every phase"
        }
    };
    for (p, l) in phases.iter().zip(&lat) {
        let steal = p.steal_ms.map_or("-".to_owned(), |s| format!("{s:.0}"));
        let idle = timing::verdict(l.p99_us(), &p99s[0], pooled[0].p99_us());
        let busy = (!p99s[1].is_empty())
            .then(|| timing::verdict(l.p99_us(), &p99s[1], pooled[1].p99_us()));
        let verdict = match (class(p), busy) {
            (2, Some(b)) => format!("{}; {}", word(idle), word(b)),
            (2, None) => word(idle).to_owned(),
            _ => String::new(),
        };
        println!(
            "lateness {:<32} {:>6} {:>8.1} {:>8.1} {:>9.0} {:>9} {:>8.2} {:>8}  {verdict}",
            p.name,
            l.count(),
            l.p50_us(),
            l.p99_us(),
            l.max_us(),
            steal,
            idle.ratio,
            busy.map_or("-".to_owned(), |b| format!("{:.2}", b.ratio)),
        );
        if !p.irqs.is_empty() {
            println!("lateness   irqs on the loop's CPU: {}", p.irqs);
        }
    }
    let names = ["unloaded", "unloaded, busy", "flooded"];
    for (c, name) in names.iter().enumerate() {
        let l = &pooled[c];
        if l.count() == 0 {
            continue;
        }
        let spread = p99s.get(c).map_or(String::new(), |v| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!(" (phase p99s {lo:.1}–{hi:.1} µs)")
        });
        let vs_busy = if pooled[1].count() > 0 {
            format!(", / busy p99 {:.2}", l.p99_us() / pooled[1].p99_us())
        } else {
            String::new()
        };
        println!(
            "lateness pooled {name}: p50 {:.1} µs, p99 {:.1} µs, max {:.0} µs over {} ticks{spread}; \
             p99 / unloaded p99 {:.2}{vs_busy}",
            l.p50_us(),
            l.p99_us(),
            l.max_us(),
            l.count(),
            l.p99_us() / pooled[0].p99_us(),
        );
    }
}

/// Datagrams the kernel dropped at the UDP sockets of process `pid` (`self` when None): the
/// `drops` column of /proc/net/udp for the socket inodes among its fds. Diagnostic only — it
/// says whether a message missing at the listener was lost at the listener's own socket.
fn udp_socket_drops(pid: Option<i32>) -> u64 {
    let dir = pid.map_or_else(|| "/proc/self/fd".to_owned(), |p| format!("/proc/{p}/fd"));
    let inodes: Vec<String> = std::fs::read_dir(&dir)
        .map(|d| {
            d.filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
                .filter_map(|l| {
                    let l = l.to_string_lossy().into_owned();
                    Some(l.strip_prefix("socket:[")?.strip_suffix(']')?.to_owned())
                })
                .collect()
        })
        .unwrap_or_default();
    let table = std::fs::read_to_string("/proc/net/udp").unwrap_or_default();
    table
        .lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            let (inode, drops) = (f.get(9)?, f.last()?);
            inodes
                .contains(&(*inode).to_owned())
                .then(|| drops.parse::<u64>().ok())?
        })
        .sum()
}

fn daemon_stop(d: crate::common::Daemon) -> crate::common::Finished {
    d.signal(libc::SIGINT);
    d.wait(Duration::from_secs(20))
}
