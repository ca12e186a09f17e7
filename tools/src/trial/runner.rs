//! `hsc-trial run`: the protocol, trial by trial, against hscd over LCM; resumable.
//!
//! Per trial: start recording, ARM, start the intent script, START_TRIAL with the condition,
//! run for the trial's length, STOP_TRIAL, DISARM, stop recording, compute the metrics from
//! the log, write `trial.json`, mark it done in `progress.json`, rebuild the results table.
//! A fault or E-stop ends the trial as failed and stops the protocol; SIGINT/SIGTERM stops the
//! trial cleanly and leaves it unfinished (rerun from its start next time).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_daemon_config::Config;
use hsc_lcmtypes::hsc::status_t;

use super::bar::TrialBars;
use super::bus::{Daemon, state_name};
use super::envelope::{DaemonLimits, config_hash, violations};
use super::execute::{Ctx, Outcome, run_trial};
use super::order::{PlannedTrial, schedule};
use super::progress::{Progress, TrialState, move_aside};
use super::protocol::Protocol;
use super::results::{TrialRecord, format_table, write_table};
use super::spawn::{SpawnedDaemon, default_hscd, generated_config};
use crate::cli::{Exit, InvalidInput};

/// `hsc-trial run`'s settings (from [`super::args::RunArgs`]).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The protocol TOML.
    pub protocol: PathBuf,
    /// Output folder (an existing one with progress.json is continued).
    pub out: PathBuf,
    /// `--start-daemon`: spawn hscd on the simulated set with a generated config.
    pub start_daemon: bool,
    /// `--rehearse`: the dress rehearsal (lockstep with `start_daemon`, shortened otherwise).
    pub rehearse: bool,
    /// The running daemon's config file, for the envelope check.
    pub daemon_config: Option<PathBuf>,
    /// The hscd binary for `start_daemon` (None: next to hsc-trial).
    pub hscd: Option<PathBuf>,
    /// The bus URL.
    pub url: String,
    /// `-q`: no progress bar or summary.
    pub quiet: bool,
    /// Skip the report plots at the end (the table is still written).
    pub no_report: bool,
    /// Rerun trials an earlier run marked failed.
    pub retry_failed: bool,
    /// `--view`: serve hsc-view on this address for the drive trials.
    pub view: Option<String>,
}

/// Run (or continue) the protocol: every unfinished trial in order, each trial's folder,
/// progress.json after every change, results.csv and the report at the end. Exit 0 when
/// every trial is done, 1 when one failed, 130 when interrupted; a bad protocol or envelope
/// is [`InvalidInput`] (exit 3).
pub fn run(opts: &RunOptions) -> anyhow::Result<ExitCode> {
    let p = super::protocol::load(&opts.protocol).map_err(|e| InvalidInput(e.to_string()))?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let mut progress = Progress::load_or_new(&opts.out, &p.text_hash)?;
    let plan = schedule(&p);
    if opts.retry_failed {
        // Unfinished again (attempts kept); the failed folder is moved aside like an
        // interrupted one.
        for e in progress.trials.values_mut() {
            if e.state == TrialState::Failed {
                e.state = TrialState::Running;
            }
        }
    }

    let term = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&term))
            .context("installing signal handlers")?;
        signal_hook::flag::register(sig, Arc::clone(&term))
            .context("installing signal handlers")?;
    }

    // The daemon's config: generated, or the one the running daemon was started with.
    let cfg_path = if opts.start_daemon {
        let path = opts.out.join("hscd.toml");
        std::fs::write(
            &path,
            generated_config(
                &opts.url,
                opts.rehearse,
                p.scenarios.iter().any(|s| s.drive().is_some()),
            ),
        )
        .with_context(|| format!("writing {}", path.display()))?;
        path
    } else {
        opts.daemon_config.clone().ok_or_else(|| {
            InvalidInput(
                "the safety envelope needs the daemon's config: pass --daemon-config FILE (the \
                 file hscd runs with), or --start-daemon"
                    .to_string(),
            )
        })?
    };
    let cfg = Config::load(&cfg_path)
        .map_err(|e| InvalidInput(format!("{e}")))?
        .with_effective_lcm_url(Some(&opts.url))
        .map_err(|e| InvalidInput(format!("{e}")))?;
    let bad = violations(&p.envelope, &DaemonLimits::of(&cfg), &p);
    if !bad.is_empty() {
        return Err(InvalidInput(format!(
            "refusing to start: outside the protocol's safety envelope ({}):\n  {}",
            opts.protocol.display(),
            bad.join("\n  ")
        ))
        .into());
    }
    let spawned = if opts.start_daemon {
        let hscd = match &opts.hscd {
            Some(h) => h.clone(),
            None => default_hscd()?,
        };
        Some(SpawnedDaemon::start(
            &hscd,
            &cfg_path,
            &opts.out.join("hscd.log"),
            opts.rehearse,
            Some(&opts.out.join(super::bundles::RUN_JOURNAL)),
        )?)
    } else {
        None
    };
    let mut daemon = Daemon::connect(&opts.url)?;
    let lockstep = opts.rehearse && opts.start_daemon;
    let mut status = if lockstep {
        // hscd --lockstep-hold publishes only when asked to run: stamps on its timeline.
        daemon.start_daemon_clock(Duration::from_secs(10))?
    } else {
        daemon.wait_status(Duration::from_secs(10))?
    };
    // A daemon just started reports INIT until its drivers are checked.
    let init_deadline = Instant::now() + Duration::from_secs(5);
    while status.state == status_t::STATE_INIT && Instant::now() < init_deadline {
        status = daemon.wait_status(Duration::from_secs(2))?;
    }
    let want = config_hash(&cfg);
    if status.config_hash != want {
        bail!(
            "the daemon on {} runs config {} but {} is {}: not the config checked against the \
             envelope (start hscd with exactly that file and no overriding flags)",
            opts.url,
            status.config_hash,
            cfg_path.display(),
            want
        );
    }
    if status.state != status_t::STATE_IDLE {
        bail!(
            "the daemon is {} (fault flags {:#x}), not IDLE: acknowledge or restart it first",
            state_name(status.state),
            status.fault_flags
        );
    }
    let total = plan.len();
    let finished_before = plan
        .iter()
        .filter(|t| progress.is_finished(t.trial_id))
        .count();
    let rest_s = if opts.rehearse { 0.0 } else { p.rest_s };
    let bars = TrialBars::new(total, finished_before, rest_s, opts.quiet);
    let mut ctx = Ctx {
        p: &p,
        bars: &bars,
        opts,
        daemon,
        spawned,
        term,
        ts_s: cfg.controller().ts_s,
        np: cfg.controller().np as usize,
        config_hash: want,
        lockstep,
        fade_in_s: cfg.limits().fade_in_s,
    };
    if !opts.quiet {
        bars.say(&format!(
            "hsc-trial: {} — {} trials ({} already finished), {} participants, daemon {} ({}){}",
            p.name,
            total,
            finished_before,
            p.participants.len(),
            status.version,
            status.driver,
            if opts.rehearse { ", REHEARSAL" } else { "" }
        ));
        if let Some(bind) = &opts.view {
            bars.say(&format!(
                "hsc-view (drive trials): http://{bind}/ the participant's screen, \
                 http://{bind}/experimenter the experimenter's view"
            ));
        }
    }
    let mut exit = Exit::Success;
    let mut ran_any = false;
    // Trials that ran (done or failed) in this invocation: bundled once the daemon stopped.
    let mut ran: Vec<&PlannedTrial> = Vec::new();
    let daemon_version = status.version.clone();
    for t in &plan {
        if progress.is_finished(t.trial_id) {
            continue;
        }
        if ctx.term.load(Ordering::Acquire) {
            break;
        }
        if ran_any && !opts.rehearse && p.rest_s > 0.0 {
            if !opts.quiet {
                bars.say(&format!("rest {:.0} s", p.rest_s));
            }
            bars.resting(p.rest_s);
            if !sleep_unless(&ctx.term, Duration::from_secs_f64(p.rest_s)) {
                break;
            }
        }
        let folder = trial_folder(&opts.out, &p, t);
        if let Some(aside) = move_aside(&folder)? {
            tracing::warn!(
                "trial {} was interrupted before: its partial folder is now {}",
                t.trial_id,
                aside.display()
            );
        }
        progress.set(t.trial_id, TrialState::Running);
        progress.save(&opts.out)?;
        let label = format!(
            "trial {} {} {} {}",
            t.trial_id, t.participant, p.conditions[t.condition].name, p.scenarios[t.scenario].name
        );
        if !opts.quiet {
            bars.say(&format!("[{}/{}] {label} ...", t.trial_id + 1, total));
        }
        ran_any = true;
        bars.begins(&label);
        let outcome = run_trial(&mut ctx, t, &folder)?;
        bars.ends(matches!(outcome, Outcome::Done(_)));
        if !matches!(outcome, Outcome::Interrupted) {
            ran.push(t);
        }
        match outcome {
            Outcome::Done(rec) => {
                rec.save(&folder)?;
                progress.set(t.trial_id, TrialState::Done);
                progress.save(&opts.out)?;
                if !opts.quiet {
                    bars.say(&format!(
                        "      done: mean|d| {:.4} N·m, share {:.3}, {} events",
                        rec.metrics.mean_abs_differential_torque_nm,
                        rec.metrics.mean_authority_share,
                        rec.events
                    ));
                }
            }
            Outcome::Failed(rec, why) => {
                rec.save(&folder)?;
                progress.set(t.trial_id, TrialState::Failed);
                progress.save(&opts.out)?;
                bars.say(&format!("      FAILED: {why}; stopping the protocol"));
                exit = Exit::Failure;
                rebuild_table(&opts.out, &p, &plan)?;
                break;
            }
            Outcome::Interrupted => {
                bars.say(&format!(
                    "      interrupted: trial {} will be rerun on resume",
                    t.trial_id
                ));
                break;
            }
        }
        rebuild_table(&opts.out, &p, &plan)?;
    }
    let started_daemon = ctx.spawned.is_some();
    if let Some(mut d) = ctx.spawned.take() {
        d.stop();
    }
    // The bundles are for replaying the sessions later: a failure to write them is reported,
    // never a reason to fail a study whose trials ran (hsc-replay then finds no bundle.json).
    if let Err(e) = write_bundles(
        opts,
        &p,
        &ran,
        &cfg,
        &ctx.config_hash,
        ctx.lockstep,
        started_daemon,
        daemon_version,
    ) {
        tracing::warn!("session bundles not written: {e:#}");
    }
    // The bars off the screen before the table and the report are printed.
    drop(ctx);
    drop(bars);
    let records = rebuild_table(&opts.out, &p, &plan)?;
    let all_done = plan.iter().all(|t| progress.is_finished(t.trial_id));
    if !opts.quiet {
        print!("{}", format_table(&records));
        println!(
            "results: {} and {}",
            opts.out.join("results.csv").display(),
            opts.out.join("results.json").display()
        );
    }
    if all_done && !opts.no_report {
        let written = super::report::write(&opts.out)?;
        if !opts.quiet {
            print!("{}", super::report::summary_text(&records));
            print!("{}", written.stats_text);
            for f in written.files {
                println!("{}: {}", super::report::report_kind(&f), f.display());
            }
        }
    }
    if !all_done && exit == Exit::Success {
        // Interrupted: not a failure of the machine, but the protocol is not complete.
        eprintln!("protocol not finished: rerun the same command to continue with the next trial");
        return Ok(ExitCode::from(130));
    }
    Ok(exit.into())
}

/// Every trial of `ran` as a session bundle (`bundles.rs`), from the run's journal when this
/// run started the daemon (which has stopped: the journal is complete).
#[allow(clippy::too_many_arguments)]
fn write_bundles(
    opts: &RunOptions,
    p: &Protocol,
    ran: &[&PlannedTrial],
    cfg: &Config,
    config_hash: &str,
    lockstep: bool,
    started_daemon: bool,
    daemon_version: String,
) -> anyhow::Result<()> {
    use super::bundles::{RUN_JOURNAL, RunFacts, write_trial_bundle};
    let journal = if started_daemon {
        let path = opts.out.join(RUN_JOURNAL);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading the daemon's journal {}", path.display()))?;
        Some(crate::bundle::parse_journal(&text).map_err(anyhow::Error::msg)?)
    } else {
        None
    };
    let config_text = cfg.to_toml_string();
    let facts = RunFacts {
        config_text: &config_text,
        config_hash: config_hash.to_string(),
        seed: cfg.drivers().sim.seed,
        driver_set: match cfg.drivers().set {
            hsc_daemon_config::DriverSet::Sim => "sim",
            hsc_daemon_config::DriverSet::Hardware => "hardware",
        }
        .to_string(),
        lockstep,
        epoch_utime: lockstep.then_some(super::spawn::REHEARSAL_EPOCH_UTIME),
        daemon_version,
        journal,
    };
    for (i, t) in ran.iter().enumerate() {
        let previous = i.checked_sub(1).map(|j| ran[j]);
        write_trial_bundle(&trial_folder(&opts.out, p, t), p, t, previous, &facts)?;
    }
    Ok(())
}

/// `OUT/<participant>/<trial folder name>`.
pub fn trial_folder(out: &Path, p: &Protocol, t: &PlannedTrial) -> PathBuf {
    out.join(&t.participant).join(t.folder_name(p))
}

/// Records of every finished trial in schedule order; writes the table.
fn rebuild_table(
    out: &Path,
    p: &Protocol,
    plan: &[PlannedTrial],
) -> anyhow::Result<Vec<TrialRecord>> {
    let records: Vec<TrialRecord> = plan
        .iter()
        .filter_map(|t| TrialRecord::load(&trial_folder(out, p, t)).ok())
        .collect();
    write_table(out, &records)?;
    Ok(records)
}

/// Sleeps unless `term` is set first; false when interrupted.
fn sleep_unless(term: &AtomicBool, d: Duration) -> bool {
    let until = Instant::now() + d;
    while Instant::now() < until {
        if term.load(Ordering::Acquire) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    !term.load(Ordering::Acquire)
}
