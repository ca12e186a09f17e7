//! `hsc-drive run`: the [`Link`] on the bus. One thread: one subscription to the wheel states
//! and the events (one queue, so they arrive in the order hscd published them), unbounded so a
//! lockstep run never loses a wheel state; everything the link returns is published at once.

use std::io::Write;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use hsc_drive::World;
use hsc_lcmtypes::channels;
use hsc_lcmtypes::hsc::{event_t, wheel_state_t};
use lcm::{Lcm, Message, SubscribeOptions};

use crate::args::RunArgs;
use crate::link::{Link, LinkConfig, Mode, Out, TrialDone};
use crate::load;

/// How long an ended trial waits for wheel states still on their way.
const ENDING_TIMEOUT: Duration = Duration::from_secs(1);

/// `hsc-drive run`: loads the scenario, opens the bus and serves the link until interrupted
/// or `--exit-after-trials` trials have ended.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = load::scenario(&args.scenario)?;
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!(hsc_cli::InvalidInput(format!(
                "--duration-s must be positive, got {d}"
            )));
        }
        scenario.duration_s = scenario.duration_s.min(d);
    }
    let participant = match (&args.participant, args.participant_index) {
        (Some(path), _) => load::participant(path)?,
        (None, Some(i)) => scenario
            .participant_spread
            .draw(&scenario.participant, args.seed, i),
        (None, None) => scenario.participant.clone(),
    };
    if !(args.tick_hz.is_finite() && args.tick_hz > 0.0) {
        anyhow::bail!(hsc_cli::InvalidInput(format!(
            "--tick-hz must be positive, got {}",
            args.tick_hz
        )));
    }
    let dt_s = 1.0 / args.tick_hz;
    let source = crate::link::source_of(&scenario);
    let world = World::new(scenario, participant, args.seed, dt_s);
    let cfg = LinkConfig {
        mode: if args.lockstep {
            Mode::Lockstep
        } else {
            Mode::RealTime
        },
        dt_s,
        ts_s: args.ts_s,
        np: args.np,
        block_ticks: args.block_ticks,
        vehicle_every: args.vehicle_every,
        source,
    };
    let mut link = Link::new(cfg, world).map_err(|e| hsc_cli::InvalidInput(e.to_string()))?;
    let stop = hsc_cli::shutdown_flag().context("installing signal handlers")?;
    let lcm =
        Lcm::new(&args.bus.lcm_url).with_context(|| format!("opening {}", args.bus.lcm_url))?;
    let pattern = format!(
        "{}|{}",
        channels::WHEEL_STATE.name(),
        channels::EVENT.name()
    );
    let sub = lcm
        .subscribe(&pattern, SubscribeOptions::unlimited())
        .context("subscribing")?;
    // A trial driver that starts this process waits for this line: from here on no wheel
    // state or event is missed, and in real time the world's road torque and hands are on the
    // bus (the line follows its first block, sent on the daemon's wheel states), so a trial
    // armed after it always finds them in force, whatever the machine's load. (Before, the
    // ARM usually beat the first block, but not always: and a trial whose first world input
    // came before its ARM needs the run's history to replay.)
    let mut ready = false;
    if args.lockstep {
        announce_ready()?;
        ready = true;
    }
    tracing::info!(
        scenario = %link.world().scenario().name,
        mode = if args.lockstep { "lockstep" } else { "real time" },
        url = %args.bus.lcm_url,
        "hsc-drive running"
    );
    let mut out = Vec::with_capacity(8);
    let mut done = 0u64;
    // An ended trial waits this long at most for its last wheel states.
    let mut ending_since: Option<std::time::Instant> = None;
    while !stop.load(Ordering::Acquire) {
        let m = sub
            .recv_timeout(Duration::from_millis(50))
            .context("receiving")?;
        if link.is_ending() {
            let since = *ending_since.get_or_insert_with(std::time::Instant::now);
            if m.is_none() && since.elapsed() > ENDING_TIMEOUT {
                tracing::warn!(
                    "the trial's last wheel states did not arrive; finishing without them"
                );
                if let Some(t) = link.finish_pending() {
                    report(args, &t)?;
                    done += 1;
                    if args.exit_after_trials.is_some_and(|n| done >= n) {
                        break;
                    }
                }
            }
        } else {
            ending_since = None;
        }
        let Some(m) = m else {
            continue;
        };
        let mut finished = None;
        if m.channel == channels::WHEEL_STATE.name() {
            match wheel_state_t::decode(&m.data) {
                Ok(ws) => finished = link.on_wheel(&ws, &mut out),
                Err(e) => tracing::debug!(error = %e, "undecodable wheel state"),
            }
        } else {
            match event_t::decode(&m.data) {
                Ok(ev) => finished = link.on_event(&ev, &mut out),
                Err(e) => tracing::debug!(error = %e, "undecodable event"),
            }
        }
        let sent = !out.is_empty();
        for msg in out.drain(..) {
            publish(&lcm, &msg)?;
        }
        if sent && !ready {
            announce_ready()?;
            ready = true;
        }
        if let Some(t) = finished {
            report(args, &t)?;
            done += 1;
            if args.exit_after_trials.is_some_and(|n| done >= n) {
                break;
            }
        }
    }
    if link.gaps() > 0 {
        tracing::warn!(
            gaps = link.gaps(),
            "wheel states arrived with ticks missing (decimation or a full socket)"
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The `ready` line a trial driver waits for.
fn announce_ready() -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready").context("writing to stdout")?;
    out.flush().context("writing to stdout")?;
    Ok(())
}

fn publish(lcm: &Lcm, msg: &Out) -> anyhow::Result<()> {
    let r = match msg {
        Out::Road(m) => channels::ROAD_TORQUE.publish(lcm, m),
        Out::Hands(m) => channels::SIM_HUMAN.publish(lcm, m),
        Out::Human(m) => channels::HUMAN_INTENT.publish(lcm, m),
        Out::Automation(m) => channels::AUTOMATION_INTENT.publish(lcm, m),
        Out::Vehicle(m) => channels::VEHICLE_STATE.publish(lcm, m),
    };
    r.context("publishing")
}

fn report(args: &RunArgs, t: &TrialDone) -> anyhow::Result<()> {
    let m = &t.metrics;
    tracing::info!(
        trial = t.trial_id,
        ticks = t.ticks,
        lane_rms_m = m.lane_rms_m,
        human_path_rms_m = m.human_path_rms_m,
        departures = m.lane_departures,
        collisions = m.collisions,
        reason = %t.reason,
        "trial ended"
    );
    if let Some(path) = &args.metrics_out {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let line = serde_json::to_string(t).context("encoding the metrics")?;
        writeln!(f, "{line}").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
