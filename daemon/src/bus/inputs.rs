//! The input tasks: one per channel, each subscribed with its own bounded queue. A message is
//! decoded (fingerprint checked), validated, counted, and either forwarded to the loop's queue
//! or refused. Refusals are counted per channel (status_t.*_rejected) and never acted on.
//!
//! A subscription's `recv` is ready at once while its queue holds messages, so a task under a
//! flood would never hand the (single-threaded) runtime back: each task yields after
//! [`BUDGET`] messages, so that a flood on one channel cannot hold up another (HSC_ESTOP).
//!
//! After each input handed to the loop (queued, or a flag set) a task wakes the loop thread
//! (`Inputs::wake_loop`): under lockstep the loop parks while it waits for exactly these inputs,
//! and the wake ends its wait at once instead of at its next poll. On the real-time clock no
//! loop thread is registered and the wake is one atomic load.
//!
//! Under lockstep the driving world's inputs (HSC_ROAD_TORQUE, HSC_SIM_HUMAN) skip the task:
//! they are validated and handed over by a handler on the bus's receive thread
//! (`Lcm::subscribe_fn`), the same code as the task runs. A lockstep world waits for hscd's
//! next wheel state after every block, so each block's hand-off is on the critical path of the
//! round trip, and the task's wake-up on the runtime thread was about 35–45 µs of it on the
//! 2-CPU machine (daemon/README.md, "Threads"). Handling a message is a decode, a check and a
//! wait-free push (a few µs), so other channels wait no longer than that behind it. On the
//! real-time clock both stay tasks, budgeted like every other channel.

use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use hsc_lcmtypes::channels::names::{
    AUTOMATION_INTENT, ESTOP, HUMAN_INTENT, ROAD_TORQUE, SIM_HUMAN, TRIAL_CMD,
};
use hsc_lcmtypes::hsc::{
    automation_intent_t, estop_t, event_t, human_intent_t, road_torque_t, sim_human_t, trial_cmd_t,
};
use lcm::{HandlerSubscription, Lcm, Message, MessageRef, SubscribeOptions, Subscription};

use super::validate::{self, CommandLimits, RoadLimits, SeqTracker};
use crate::config::{Config, DriverSet, RoadSource, SimHumanSource};
use crate::runtime::io::{ChannelCounters, IntentSample, LoopCommand, Shared};

/// The input subscriptions, made before the loop starts so nothing sent after "ready" is
/// missed.
#[derive(Debug)]
pub struct InputSubscriptions {
    human: Subscription,
    automation: Subscription,
    trial_cmd: Subscription,
    estop: Subscription,
    road: WorldSubscription,
    sim_human: WorldSubscription,
}

/// How one of the driving world's inputs is taken in.
#[derive(Debug)]
enum WorldSubscription {
    /// A queue drained by a task on the runtime (real time).
    Task(Subscription),
    /// A handler on the bus's receive thread, already handing messages to the loop (lockstep).
    Handler(HandlerSubscription),
}

impl WorldSubscription {
    /// Under lockstep (`lockstep_world` given) a handler feeding `make`'s intake from now on;
    /// else a queue of `queue` for the task [`Self::spawn`] starts.
    fn new<I: WorldIntake>(
        lcm: &Lcm,
        channel: &str,
        queue: SubscribeOptions,
        lockstep_world: &Option<(Arc<Shared>, WorldOptions)>,
        make: fn(Arc<Shared>, WorldOptions) -> I,
    ) -> Result<Self, lcm::Error> {
        Ok(match lockstep_world {
            Some((shared, world)) => {
                let mut intake = make(shared.clone(), *world);
                Self::Handler(lcm.subscribe_fn(channel, move |m| intake.take(m))?)
            }
            None => Self::Task(lcm.subscribe(channel, queue)?),
        })
    }

    /// A queue gets its task (with the intake `make` gives); a handler is kept in `handlers`.
    fn spawn<I: WorldIntake>(self, handlers: &mut WorldHandlers, make: impl FnOnce() -> I) {
        match self {
            Self::Task(sub) => {
                tokio::spawn(world_task(sub, make()));
            }
            Self::Handler(h) => handlers.0.push(h),
        }
    }
}

/// The lockstep world handlers; dropping this unsubscribes them (keep it while the loop runs).
#[derive(Debug, Default)]
#[must_use = "dropping it unsubscribes the lockstep world inputs"]
pub struct WorldHandlers(Vec<HandlerSubscription>);

/// What the driving world's input tasks need from the config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldOptions {
    /// `[road] source = "bus"`: forward HSC_ROAD_TORQUE (else count it as ignored).
    pub road_from_bus: bool,
    /// `[road]` gain and bound, applied to every forwarded road torque.
    pub road: RoadLimits,
    /// Forward HSC_SIM_HUMAN: the simulated set with `[sim_human] source` other than
    /// "intent" (else count it as ignored, and say so once in the log).
    pub sim_human_accepted: bool,
    /// Why HSC_SIM_HUMAN is ignored, for that log line.
    pub sim_human_ignored_why: &'static str,
}

impl WorldOptions {
    /// The options a validated config gives.
    pub fn from_config(cfg: &Config) -> Self {
        let hardware = cfg.drivers().set == DriverSet::Hardware;
        let intent_only = cfg.sim_human().source == SimHumanSource::Intent;
        Self {
            road_from_bus: cfg.road().source == RoadSource::Bus,
            road: RoadLimits {
                gain: cfg.road().gain,
                max_nm: cfg.road().max_nm,
            },
            sim_human_accepted: !hardware && !intent_only,
            sim_human_ignored_why: if hardware {
                "the hardware set has no simulated human"
            } else {
                "[sim_human] source = intent"
            },
        }
    }
}

impl InputSubscriptions {
    /// Every input through a task (`spawn`).
    pub fn new(lcm: &Lcm) -> Result<Self, lcm::Error> {
        Self::with_world(lcm, None)
    }

    /// `lockstep_world`: under lockstep, the world inputs go to the loop from a handler on the
    /// receive thread (subscribed here, so they flow from now on) instead of a task.
    pub fn with_world(
        lcm: &Lcm,
        lockstep_world: Option<(Arc<Shared>, WorldOptions)>,
    ) -> Result<Self, lcm::Error> {
        // Intents: the newest few matter. Commands and E-stops: never drop one in the library.
        let latest = SubscribeOptions::latest(8);
        let world_queue = SubscribeOptions {
            queue_capacity: crate::runtime::io::WORLD_QUEUE,
            ..SubscribeOptions::default()
        };
        Ok(Self {
            human: lcm.subscribe(HUMAN_INTENT, latest)?,
            automation: lcm.subscribe(AUTOMATION_INTENT, latest)?,
            trial_cmd: lcm.subscribe(TRIAL_CMD, SubscribeOptions::unlimited())?,
            estop: lcm.subscribe(ESTOP, SubscribeOptions::unlimited())?,
            // A lockstep world sends a block of messages at once: keep them in order, as many
            // as the loop's FIFO holds (a flood beyond that is dropped by the library).
            road: WorldSubscription::new(
                lcm,
                ROAD_TORQUE,
                world_queue,
                &lockstep_world,
                RoadIntake::new,
            )?,
            sim_human: WorldSubscription::new(
                lcm,
                SIM_HUMAN,
                world_queue,
                &lockstep_world,
                SimHumanIntake::new,
            )?,
        })
    }

    /// Spawns one task per channel on the current tokio runtime (the world inputs: unless they
    /// have handlers, which the returned guard keeps subscribed).
    pub fn spawn(
        self,
        shared: Arc<Shared>,
        limits: CommandLimits,
        world: WorldOptions,
    ) -> WorldHandlers {
        let mut handlers = WorldHandlers::default();
        self.road
            .spawn(&mut handlers, || RoadIntake::new(shared.clone(), world));
        self.sim_human
            .spawn(&mut handlers, || SimHumanIntake::new(shared.clone(), world));
        tokio::spawn(intent_task(self.human, shared.clone(), Agent::Human));
        tokio::spawn(intent_task(
            self.automation,
            shared.clone(),
            Agent::Automation,
        ));
        tokio::spawn(command_task(self.trial_cmd, shared.clone(), limits));
        tokio::spawn(estop_task(self.estop, shared));
        handlers
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Agent {
    Human,
    Automation,
}

/// Messages a task handles before it lets the other tasks run.
pub const BUDGET: u32 = 64;

/// Counts messages and yields to the runtime every [`BUDGET`].
#[derive(Debug, Default)]
struct Budget(u32);

impl Budget {
    async fn spend(&mut self) {
        self.0 += 1;
        if self.0 >= BUDGET {
            self.0 = 0;
            tokio::task::yield_now().await;
        }
    }
}

fn reject(c: &ChannelCounters, channel: &str, why: &str) {
    c.rejected.fetch_add(1, Ordering::Relaxed);
    tracing::debug!(channel, why, "input rejected");
}

/// The tail both world intakes share, for a message that decoded and passed its checks: the
/// per-source seq check (rejected when not increasing), then the receive stamp and the push
/// onto the loop's queue (`push` returns false when the queue is full: counted as dropped).
/// Returns whether the message was accepted, so the caller wakes the loop and counts its own
/// extras only then.
fn hand_over(
    seqs: &mut SeqTracker,
    counters: &ChannelCounters,
    channel: &str,
    source: &str,
    seq: i64,
    recv_utime: i64,
    push: impl FnOnce() -> bool,
) -> bool {
    if !seqs.check(source, seq) {
        reject(counters, channel, "seq not increasing");
        return false;
    }
    counters
        .last_accepted_utime
        .store(recv_utime, Ordering::Relaxed);
    if !push() {
        counters.dropped.fetch_add(1, Ordering::Relaxed);
    }
    true
}

async fn intent_task(sub: Subscription, shared: Arc<Shared>, agent: Agent) {
    let mut seqs = SeqTracker::default();
    let (counters, queue, channel) = match agent {
        Agent::Human => (
            &shared.counters.human_intent,
            &shared.inputs.human,
            HUMAN_INTENT,
        ),
        Agent::Automation => (
            &shared.counters.automation_intent,
            &shared.inputs.automation,
            AUTOMATION_INTENT,
        ),
    };
    let mut budget = Budget::default();
    while let Ok(msg) = sub.recv().await {
        budget.spend().await;
        counters.received.fetch_add(1, Ordering::Relaxed);
        let decoded: Result<(IntentSample, String), &str> = match agent {
            Agent::Human => human_intent_t::decode(&msg.data)
                .map_err(|_| "undecodable or wrong fingerprint")
                .and_then(|m| Ok((validate::human_intent(&m, msg.recv_utime)?, m.source))),
            Agent::Automation => automation_intent_t::decode(&msg.data)
                .map_err(|_| "undecodable or wrong fingerprint")
                .and_then(|m| Ok((validate::automation_intent(&m, msg.recv_utime)?, m.source))),
        };
        let (sample, source) = match decoded {
            Ok(v) => v,
            Err(why) => {
                reject(counters, channel, why);
                continue;
            }
        };
        if !seqs.check(&source, sample.seq) {
            reject(counters, channel, "seq not increasing");
            continue;
        }
        counters
            .last_accepted_utime
            .store(sample.recv_utime, Ordering::Relaxed);
        // Latest value: the newest always replaces the one before; if the loop never took
        // that one, it is handed back here and counted as dropped.
        if queue.force_push(sample).is_some() {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
        }
        shared.inputs.wake_loop.wake();
    }
}

async fn command_task(sub: Subscription, shared: Arc<Shared>, limits: CommandLimits) {
    let mut seqs = SeqTracker::default();
    let counters = &shared.counters.trial_cmd;
    let mut budget = Budget::default();
    while let Ok(msg) = sub.recv().await {
        budget.spend().await;
        counters.received.fetch_add(1, Ordering::Relaxed);
        let Ok(m) = trial_cmd_t::decode(&msg.data) else {
            // Nothing trustworthy to answer (not even a seq): count only.
            reject(counters, TRIAL_CMD, "undecodable or wrong fingerprint");
            continue;
        };
        let fresh = seqs.check(&m.source, m.seq);
        let (cmd, refused) = loop_command(&m, msg.recv_utime, fresh, &limits);
        match refused {
            None => counters
                .last_accepted_utime
                .store(msg.recv_utime, Ordering::Relaxed),
            Some(why) => reject(counters, TRIAL_CMD, why),
        }
        // A CMD_ESTOP is queued before its flag is set: whichever the loop sees first, it
        // E-stops on that tick and answers on the same tick (flag first and queue second could
        // put the answer a tick after the transition, were the loop to run in between).
        let queued = shared.inputs.commands.push(cmd).is_ok();
        if m.command == trial_cmd_t::CMD_ESTOP {
            // Like HSC_ESTOP: any decodable one E-stops, whatever its seq, through the flag
            // (no queue state can delay or lose it, a full queue included); the queued command
            // only carries the answer.
            if shared.inputs.raise_estop(m.seq, true) {
                tracing::warn!(source = %m.source, seq = m.seq, "E-STOP (HSC_TRIAL_CMD)");
            }
        }
        if !queued {
            counters.dropped.fetch_add(1, Ordering::Relaxed);
            tracing::warn!("trial command queue full; command dropped unanswered");
        }
        shared.inputs.wake_loop.wake();
    }
}

/// The loop's form of one decoded trial command (`fresh`: its seq is greater than its sender's
/// last): validated and, for START_TRIAL / SET_CONDITION, with its controller built. A refused
/// command is still forwarded (the loop answers it on HSC_EVENT); the second value is why it
/// was refused. Pure apart from building the controller; `crate::replay` uses it too.
pub fn loop_command(
    m: &trial_cmd_t,
    recv_utime: i64,
    fresh: bool,
    limits: &CommandLimits,
) -> (LoopCommand, Option<&'static str>) {
    let verdict = if fresh || m.command == trial_cmd_t::CMD_ESTOP {
        validate::trial_command(m, limits)
    } else {
        Err((
            event_t::REASON_STALE_SEQ,
            "seq not greater than the last one seen",
        ))
    };
    match verdict {
        Ok(v) => (
            LoopCommand {
                seq: m.seq,
                command: m.command,
                verdict: Ok(v.kind),
                params: v.params,
                controller: v.controller,
                recv_utime,
                utime: m.utime,
            },
            None,
        ),
        Err(refusal) => (
            LoopCommand {
                seq: m.seq,
                command: m.command,
                verdict: Err(refusal),
                params: None,
                controller: None,
                recv_utime,
                utime: m.utime,
            },
            Some(refusal.1),
        ),
    }
}

/// One of the driving world's intakes: the same code behind the real-time task
/// ([`world_task`]) and the lockstep handler on the receive thread.
trait WorldIntake: Send + 'static {
    fn take(&mut self, msg: &MessageRef<'_>);
}

/// The real-time task of a world input: every message through its intake, budgeted.
async fn world_task(sub: Subscription, mut intake: impl WorldIntake) {
    let mut budget = Budget::default();
    while let Ok(msg) = sub.recv().await {
        budget.spend().await;
        intake.take(&MessageRef {
            channel: &msg.channel,
            data: &msg.data,
            recv_utime: msg.recv_utime,
            seqno: msg.seqno,
            source: msg.source,
        });
    }
}

/// The head both world intakes share: count the message, and when the world does not take
/// this input, count it as ignored and warn once (`said` remembers that). Returns whether the
/// message goes on to be decoded.
fn taken_or_ignored(
    counters: &ChannelCounters,
    taken: bool,
    ignored: &AtomicU64,
    said: &mut bool,
    warn: impl FnOnce(),
) -> bool {
    counters.received.fetch_add(1, Ordering::Relaxed);
    if taken {
        return true;
    }
    ignored.fetch_add(1, Ordering::Relaxed);
    if !*said {
        *said = true;
        warn();
    }
    false
}

/// What a world intake keeps between messages; `K` ([`Road`], [`SimHuman`]) picks the channel
/// and with it the [`WorldIntake`] impl.
struct Intake<K> {
    shared: Arc<Shared>,
    world: WorldOptions,
    seqs: SeqTracker,
    said_ignored: bool,
    channel: PhantomData<K>,
}

impl<K> Intake<K> {
    fn new(shared: Arc<Shared>, world: WorldOptions) -> Self {
        Self {
            shared,
            world,
            seqs: SeqTracker::default(),
            said_ignored: false,
            channel: PhantomData,
        }
    }
}

/// HSC_ROAD_TORQUE's [`Intake`].
enum Road {}
/// HSC_SIM_HUMAN's [`Intake`].
enum SimHuman {}

/// HSC_ROAD_TORQUE, one message at a time (from [`world_task`] or the lockstep handler).
type RoadIntake = Intake<Road>;
/// HSC_SIM_HUMAN, one message at a time (from [`world_task`] or the lockstep handler).
type SimHumanIntake = Intake<SimHuman>;

impl WorldIntake for RoadIntake {
    fn take(&mut self, msg: &MessageRef<'_>) {
        let shared = &self.shared;
        let c = &shared.counters;
        let counters = &c.road_torque;
        if !taken_or_ignored(
            counters,
            self.world.road_from_bus,
            &c.road_torque_ignored,
            &mut self.said_ignored,
            || {
                tracing::warn!(
                    channel = ROAD_TORQUE,
                    "road torque received but [road] source = none: ignored (counted in \
                     status_t.road_torque_ignored)"
                );
            },
        ) {
            return;
        }
        let checked = road_torque_t::decode(msg.data)
            .map_err(|_| "undecodable or wrong fingerprint")
            .and_then(|m| {
                let (s, clipped) = validate::road_torque(&m, msg.recv_utime, &self.world.road)?;
                Ok((s, clipped, m.source))
            });
        let (sample, clipped, source) = match checked {
            Ok(v) => v,
            Err(why) => {
                reject(counters, ROAD_TORQUE, why);
                return;
            }
        };
        let (seq, recv_utime) = (sample.seq, sample.recv_utime);
        let accepted = hand_over(
            &mut self.seqs,
            counters,
            ROAD_TORQUE,
            &source,
            seq,
            recv_utime,
            || shared.inputs.road.push(sample).is_ok(),
        );
        if accepted && clipped {
            c.road_torque_clipped.fetch_add(1, Ordering::Relaxed);
        }
        if accepted {
            shared.inputs.wake_loop.wake();
        }
    }
}

impl WorldIntake for SimHumanIntake {
    fn take(&mut self, msg: &MessageRef<'_>) {
        let shared = &self.shared;
        let c = &shared.counters;
        let counters = &c.sim_human;
        let why = self.world.sim_human_ignored_why;
        if !taken_or_ignored(
            counters,
            self.world.sim_human_accepted,
            &c.sim_human_ignored,
            &mut self.said_ignored,
            || {
                tracing::warn!(
                    channel = SIM_HUMAN,
                    why,
                    "simulated-human messages ignored (counted in status_t.sim_human_ignored)"
                );
            },
        ) {
            return;
        }
        let checked = sim_human_t::decode(msg.data)
            .map_err(|_| "undecodable or wrong fingerprint")
            .and_then(|m| Ok((validate::sim_human(&m, msg.recv_utime)?, m.source)));
        let (sample, source) = match checked {
            Ok(v) => v,
            Err(why) => {
                reject(counters, SIM_HUMAN, why);
                return;
            }
        };
        let (seq, recv_utime) = (sample.seq, sample.recv_utime);
        if hand_over(
            &mut self.seqs,
            counters,
            SIM_HUMAN,
            &source,
            seq,
            recv_utime,
            || shared.inputs.sim_human.push(sample).is_ok(),
        ) {
            shared.inputs.wake_loop.wake();
        }
    }
}

async fn estop_task(sub: Subscription, shared: Arc<Shared>) {
    let counters = &shared.counters.estop;
    let mut budget = Budget::default();
    while let Ok(msg) = sub.recv().await {
        counters.received.fetch_add(1, Ordering::Relaxed);
        match estop_t::decode(&msg.data) {
            Ok(m) => {
                counters
                    .last_accepted_utime
                    .store(msg.recv_utime, Ordering::Relaxed);
                if shared.inputs.raise_estop(m.seq, false) {
                    shared.inputs.wake_loop.wake();
                    tracing::warn!(source = %m.source, reason = %m.reason, "E-STOP");
                }
            }
            Err(_) => reject(counters, ESTOP, "undecodable or wrong fingerprint"),
        }
        // After the message, not before: an E-stop is never kept waiting by the yield.
        budget.spend().await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::controller_config;

    fn limits() -> CommandLimits {
        let cfg = Config::default();
        CommandLimits {
            torque_max_nm: cfg.limits().torque_max_nm,
            z_max: cfg.controller().z_max,
            controller: controller_config(&cfg),
        }
    }

    /// Lockstep: the world inputs reach the loop's queues from the handler (on memq, the
    /// publisher's own thread: no runtime at all), validated and counted like the task does,
    /// and the loop thread is woken.
    #[test]
    fn lockstep_world_inputs_are_handed_over_without_a_task() {
        let lcm = Lcm::new("memq://").unwrap_or_else(|e| panic!("lcm: {e}"));
        let shared = Arc::new(Shared::new(16));
        let world = WorldOptions {
            road_from_bus: true,
            sim_human_accepted: true,
            ..WorldOptions::from_config(&Config::default())
        };
        let subs = InputSubscriptions::with_world(&lcm, Some((shared.clone(), world)))
            .unwrap_or_else(|e| panic!("subscribe: {e}"));
        shared.inputs.wake_loop.register_current();
        let road = |seq: i64, torque_nm: f64| road_torque_t {
            utime: 1,
            seq,
            tick: 100,
            valid_ticks: 10,
            wheel_tick: 99,
            trial_id: 3,
            torque_nm,
            source: "test".into(),
        };
        for m in [road(1, 0.5), road(1, 0.6), road(2, f64::NAN)] {
            lcm.publish(ROAD_TORQUE, &m.encode().unwrap_or_else(|e| panic!("{e}")))
                .unwrap_or_else(|e| panic!("publish: {e}"));
        }
        let got = shared
            .inputs
            .road
            .pop()
            .unwrap_or_else(|| panic!("no road sample"));
        assert_eq!(
            (got.seq, got.tick, got.valid_ticks, got.trial_id),
            (1, 100, 10, 3)
        );
        assert!(
            shared.inputs.road.pop().is_none(),
            "the stale seq and the NaN were refused"
        );
        let c = &shared.counters.road_torque;
        assert_eq!(c.received.load(Ordering::Relaxed), 3);
        assert_eq!(c.rejected.load(Ordering::Relaxed), 2);
        // The wake is pending: this park returns at once.
        let t = std::time::Instant::now();
        std::thread::park_timeout(std::time::Duration::from_secs(10));
        assert!(t.elapsed() < std::time::Duration::from_secs(5));
        drop(subs);
    }

    /// A backlog of junk on HSC_TRIAL_CMD queued ahead of an E-stop: with the per-task budget
    /// the E-stop task runs after at most one budget of commands, not after the whole backlog.
    #[test]
    fn a_flood_on_one_channel_does_not_hold_up_the_estop_task() {
        const BACKLOG: i64 = 20_000;
        let lcm = Lcm::new("memq://").unwrap_or_else(|e| panic!("lcm: {e}"));
        let subs = InputSubscriptions::new(&lcm).unwrap_or_else(|e| panic!("subscribe: {e}"));
        for i in 0..BACKLOG {
            let junk = [0xa5u8, (i & 0xff) as u8, 3, 4, 5, 6, 7, 8, 9];
            lcm.publish(TRIAL_CMD, &junk)
                .unwrap_or_else(|e| panic!("publish: {e}"));
        }
        let stop = estop_t {
            utime: 1,
            seq: 7,
            source: "test".into(),
            reason: "flood".into(),
        };
        lcm.publish(ESTOP, &stop.encode().unwrap_or_else(|e| panic!("{e}")))
            .unwrap_or_else(|e| panic!("publish: {e}"));

        let shared = Arc::new(Shared::new(16));
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap_or_else(|e| panic!("runtime: {e}"));
        let commands_before_estop = rt.block_on(async {
            let _handlers = subs.spawn(
                shared.clone(),
                limits(),
                WorldOptions::from_config(&Config::default()),
            );
            // Spawned last: runs once every input task has had its turn.
            let s = shared.clone();
            let watcher = tokio::spawn(async move {
                loop {
                    if s.inputs.estop.load(Ordering::Acquire) {
                        return s.counters.trial_cmd.received.load(Ordering::Relaxed);
                    }
                    tokio::task::yield_now().await;
                }
            });
            watcher.await.unwrap_or_else(|e| panic!("watcher: {e}"))
        });
        assert_eq!(shared.inputs.estop_seq.load(Ordering::Acquire), 7);
        assert!(
            commands_before_estop <= (4 * u64::from(BUDGET)).min(BACKLOG as u64 / 10),
            "{commands_before_estop} of {BACKLOG} junk commands handled before the E-stop"
        );
    }
}
