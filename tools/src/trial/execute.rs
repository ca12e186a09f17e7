//! One trial against hscd: recording, ARM, SET_CONDITION, the intent script, START_TRIAL,
//! the fault/E-stop watch for the trial's length, STOP_TRIAL, DISARM, metrics from the log.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_lcmtypes::hsc::trial_cmd_t;

use super::bar::TrialBars;
use super::bus::{CmdFields, Daemon, Stop};
use super::drive::{self, View, World, WorldArgs};
use super::intents::IntentPlayer;
use super::lockstep::{Samples, StepWatch};
use super::metrics;
use super::order::PlannedTrial;
use hsc_control::{Condition, Solver};

use super::protocol::{Protocol, ScenarioSource};
use super::recorder::{Labels, Recorder, Stamps};
use super::results::{RECORD_FORMAT, TrialRecord};
use super::runner::RunOptions;
use super::spawn::SpawnedDaemon;
use crate::intent::plan::Plan;
use crate::intent::script;
use lcm::utime_now;

/// Intents run this long before START_TRIAL, so the daemon sees them fresh.
const INTENT_LEAD_S: f64 = 0.3;
/// After the last intent, how long the recorder keeps listening for the daemon's last messages.
const RECORD_TAIL: Duration = Duration::from_millis(200);

/// How a trial ended.
pub(super) enum Outcome {
    Done(Box<TrialRecord>),
    Failed(Box<TrialRecord>, String),
    Interrupted,
}

/// What every trial of a run shares: the protocol, the options, the daemon link, the stop
/// flag and the daemon's Ts/Np and config hash.
pub(super) struct Ctx<'a> {
    pub(super) p: &'a Protocol,
    /// The progress bars (hidden under -q or off a terminal): told each trial's length.
    pub(super) bars: &'a TrialBars,
    pub(super) opts: &'a RunOptions,
    pub(super) daemon: Daemon,
    pub(super) spawned: Option<SpawnedDaemon>,
    pub(super) term: Arc<AtomicBool>,
    pub(super) ts_s: f64,
    pub(super) np: usize,
    pub(super) config_hash: String,
    /// `--rehearse --start-daemon`: hscd runs `--clock manual --lockstep`; full-length trials
    /// driven sample by sample (`lockstep.rs`).
    pub(super) lockstep: bool,
    /// The daemon's `limits.fade_in_s` (waited out in daemon time before a lockstep trial).
    pub(super) fade_in_s: f64,
}

/// What feeds a lockstep trial's samples.
enum Feed<'a> {
    /// hsc-trial sends the script's intents, one sample after the other.
    Script(&'a Plan),
    /// A drive scenario's world sends the intents (and road torque and hands); hsc-trial
    /// waits for the controller's steps. The world sends nothing past the trial's length, so
    /// the daemon waits at that sample gate, where STOP_TRIAL lands in every rehearsal alike.
    World(&'a mut World),
}

/// A lockstep trial: ARM, SET_CONDITION, the fade-in run through in daemon time (a CMD_PING
/// for its end: the held daemon runs there and answers), START_TRIAL, then the samples until
/// `planned_s / Ts` were taken in, STOP_TRIAL, DISARM. `times`: the ARM and the DISARM
/// answers' utimes (the trial's start and end on the daemon's timeline).
fn lockstep_trial(
    ctx: &mut Ctx<'_>,
    feed: Feed<'_>,
    fields: &CmdFields,
    planned_s: f64,
    times: &mut (i64, i64),
) -> anyhow::Result<Result<bool, Stop>> {
    let armed = ctx.daemon.command(trial_cmd_t::CMD_ARM, fields)?;
    times.0 = armed.utime;
    ctx.daemon.command(trial_cmd_t::CMD_SET_CONDITION, fields)?;
    // Fade-in plus a margin, in daemon time: every trial starts at full torque scale (the
    // daemon reset the simulated wheel to rest at ARM; it rests through the fade-in).
    let fade_us = ((ctx.fade_in_s + 0.5) * 1e6) as i64;
    ctx.daemon
        .command_at(trial_cmd_t::CMD_PING, fields, Some(armed.utime + fade_us))?;
    let steps = StepWatch::open(ctx.daemon.lcm())?;
    let started = ctx.daemon.command(trial_cmd_t::CMD_START_TRIAL, fields)?;
    let samples = (planned_s / ctx.ts_s).round().max(0.0) as u64;
    let spawned = &mut ctx.spawned;
    let outcome = match feed {
        Feed::Script(plan) => steps.run(
            &mut ctx.daemon,
            plan,
            started.utime,
            samples,
            fields.trial_id,
            &ctx.term,
            || spawned.as_mut().and_then(SpawnedDaemon::exited),
        )?,
        Feed::World(world) => {
            steps.wait_steps(&mut ctx.daemon, samples, fields.trial_id, &ctx.term, || {
                spawned
                    .as_mut()
                    .and_then(SpawnedDaemon::exited)
                    .map(|how| format!("hscd exited ({how})"))
                    .or_else(|| {
                        world
                            .exited()
                            .map(|how| format!("hsc-drive exited ({how})"))
                    })
            })?
        }
    };
    match outcome {
        Samples::Done { last_utime } => ctx.daemon.acted_on(last_utime),
        Samples::Stopped(stop) => return Ok(Err(stop)),
        Samples::Interrupted => return Ok(Ok(false)),
    }
    ctx.daemon.command(trial_cmd_t::CMD_STOP_TRIAL, fields)?;
    let disarmed = ctx.daemon.command(trial_cmd_t::CMD_DISARM, fields)?;
    times.1 = disarmed.utime;
    Ok(Ok(true))
}

pub(super) fn run_trial(
    ctx: &mut Ctx<'_>,
    t: &PlannedTrial,
    folder: &Path,
) -> anyhow::Result<Outcome> {
    let p = ctx.p;
    let cond = &p.conditions[t.condition];
    let scen = &p.scenarios[t.scenario];
    std::fs::create_dir_all(folder).with_context(|| format!("creating {}", folder.display()))?;
    // The full length: the script's or the drive scenario's, capped by the protocol.
    let (full_s, plan, drive_path) = match &scen.source {
        ScenarioSource::Script(path) => {
            let s = script::load(path)?;
            let script_len = s.length_s;
            let full = p.trial_s.or(script_len).unwrap_or(30.0);
            let full = script_len.map_or(full, |l| full.min(l));
            let plan = Plan::new(s, ctx.ts_s, ctx.np, false, "hsc-trial".to_string())
                .map_err(anyhow::Error::msg)?;
            (full, Some(plan), None)
        }
        ScenarioSource::Drive { path, duration_s } => (
            p.trial_s.map_or(*duration_s, |t| t.min(*duration_s)),
            None,
            Some(path.clone()),
        ),
    };
    let planned_s = if ctx.opts.rehearse && !ctx.lockstep {
        full_s.min(p.rehearse_trial_s)
    } else {
        full_s
    };
    ctx.bars.planned(planned_s, ctx.lockstep);
    let log_name = "log.lcm";
    let recorder = Recorder::start(
        ctx.daemon.lcm(),
        &ctx.opts.url,
        &folder.join(log_name),
        Labels {
            participant: t.participant.clone(),
            condition: cond.name.clone(),
            trial: t.trial_id.to_string(),
        },
        match ctx.daemon.stamp() {
            Some(open_utime) if ctx.lockstep => Stamps::Daemon { open_utime },
            _ => Stamps::Receive,
        },
    )?;
    let fields = CmdFields {
        condition: match cond.kind {
            Condition::Adaptive => trial_cmd_t::CONDITION_ADAPTIVE,
            Condition::Fixed => trial_cmd_t::CONDITION_FIXED,
        },
        epsilon_nm: cond.eps_nm,
        solver: match cond.solver {
            Solver::Clamp => trial_cmd_t::SOLVER_CLAMP,
            Solver::Bounded => trial_cmd_t::SOLVER_BOUNDED,
        },
        fixed_b_a_nms_per_rad: cond.z_a.b_nms_per_rad,
        fixed_k_a_nm_per_rad: cond.z_a.k_nm_per_rad,
        participant_id: t.participant.clone(),
        session_id: p.session.clone(),
        trial_id: t.trial_id as i32,
    };
    let mut start_utime = utime_now();
    // Lockstep: the trial's start and end on the daemon's timeline (ARM and DISARM answers).
    let mut times = (0i64, 0i64);
    let mut player: Option<IntentPlayer> = None;
    // The screens first (pages connect while the world starts), then the world, before ARM
    // so it sees the trial start.
    let _view = match (&drive_path, &ctx.opts.view) {
        (Some(path), Some(bind)) => Some(View::start(path, folder, &ctx.opts.url, bind)?),
        _ => None,
    };
    let mut world = match &drive_path {
        Some(path) => {
            let participant = drive::participant(p, t, path)?;
            Some(World::start(&WorldArgs {
                scenario: path,
                folder,
                participant: &participant,
                seed: drive::noise_seed(p, t),
                lockstep: ctx.lockstep,
                url: &ctx.opts.url,
                ts_s: ctx.ts_s,
                np: ctx.np,
                duration_s: planned_s,
            })?)
        }
        None => None,
    };
    // The trial proper; Err(Stop) ends it as failed, Ok(false) interrupted.
    let result: anyhow::Result<Result<bool, Stop>> = (|| {
        if ctx.lockstep {
            let feed = match (&plan, world.as_mut()) {
                (Some(plan), _) => Feed::Script(plan),
                (None, Some(w)) => Feed::World(w),
                (None, None) => bail!("a scenario without a script or a world"),
            };
            return lockstep_trial(ctx, feed, &fields, planned_s, &mut times);
        }
        ctx.daemon.command(trial_cmd_t::CMD_ARM, &fields)?;
        ctx.daemon
            .command(trial_cmd_t::CMD_SET_CONDITION, &fields)?;
        if let Some(plan) = plan.clone() {
            let origin = utime_now() + (INTENT_LEAD_S * 1e6) as i64;
            player = Some(IntentPlayer::start(ctx.daemon.lcm().clone(), plan, origin)?);
            std::thread::sleep(Duration::from_secs_f64(INTENT_LEAD_S));
        }
        ctx.daemon.command(trial_cmd_t::CMD_START_TRIAL, &fields)?;
        let end = Instant::now() + Duration::from_secs_f64(planned_s);
        while Instant::now() < end {
            if let Some(stop) = ctx.daemon.take_stop() {
                return Ok(Err(stop));
            }
            if ctx.term.load(Ordering::Acquire) {
                return Ok(Ok(false));
            }
            if player.as_ref().is_some_and(IntentPlayer::failed) {
                bail!("the intent script stopped early");
            }
            if let Some(how) = ctx.spawned.as_mut().and_then(SpawnedDaemon::exited) {
                bail!("hscd exited during the trial ({how}); see hscd.log");
            }
            if let Some(how) = world.as_mut().and_then(World::exited) {
                bail!("hsc-drive exited during the trial ({how}); see hsc-drive.log");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        ctx.daemon.command(trial_cmd_t::CMD_STOP_TRIAL, &fields)?;
        ctx.daemon.command(trial_cmd_t::CMD_DISARM, &fields)?;
        Ok(Ok(true))
    })();
    // Leave the rig disarmed whatever happened (refused harmlessly when already idle or
    // faulted; the daemon zeroes torque on faults by itself).
    let cleanup = |d: &mut Daemon| {
        let _ = d.command(trial_cmd_t::CMD_STOP_TRIAL, &fields);
        let _ = d.command(trial_cmd_t::CMD_DISARM, &fields);
    };
    if !matches!(result, Ok(Ok(true))) {
        cleanup(&mut ctx.daemon);
    }
    // The world writes its metrics when the daemon ends the trial, then exits; a trial that
    // failed or was interrupted keeps none.
    let drive_metrics = match world.take() {
        Some(w) if matches!(result, Ok(Ok(true))) => w.finish()?,
        _ => None,
    };
    if let Some(pl) = player.take() {
        if let Err(e) = pl.finish() {
            tracing::warn!("intent script: {e:#}");
        }
    }
    std::thread::sleep(RECORD_TAIL);
    let stamp = ctx.daemon.stamp().filter(|_| ctx.lockstep);
    let (events, dropped) = recorder.finish(stamp)?;
    let mut end_utime = utime_now();
    if let Some(now) = stamp {
        // Daemon time: the ARM answer (or, had it failed, the time before it) and the last
        // daemon utime acted on (the DISARM answer).
        start_utime = if times.0 > 0 { times.0 } else { now };
        end_utime = if times.1 > 0 { times.1 } else { now };
    }
    let (outcome, reason) = match &result {
        Ok(Ok(true)) => ("done", String::new()),
        Ok(Ok(false)) => return Ok(Outcome::Interrupted),
        Ok(Err(stop)) => ("failed", stop.to_string()),
        Err(e) => ("failed", format!("{e:#}")),
    };
    let m = metrics::from_log(&folder.join(log_name), t.trial_id as i32, ctx.ts_s)?;
    let rec = TrialRecord {
        format: RECORD_FORMAT.to_string(),
        trial_id: t.trial_id,
        participant: t.participant.clone(),
        condition: cond.name.clone(),
        condition_kind: cond.kind.name().to_string(),
        scenario: scen.name.clone(),
        repetition: t.repetition,
        position: t.position,
        outcome: outcome.to_string(),
        reason: reason.clone(),
        start_utime,
        end_utime,
        planned_s,
        folder: folder
            .strip_prefix(&ctx.opts.out)
            .unwrap_or(folder)
            .display()
            .to_string(),
        log: log_name.to_string(),
        ts_s: ctx.ts_s,
        events,
        dropped,
        daemon_config_hash: ctx.config_hash.clone(),
        rehearsal: ctx.opts.rehearse,
        metrics: m,
        drive: drive_metrics,
    };
    Ok(if outcome == "done" {
        Outcome::Done(Box::new(rec))
    } else {
        Outcome::Failed(Box::new(rec), reason)
    })
}
