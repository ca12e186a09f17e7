//! `--lockstep` on the bus: feeds the daemon's HSC_WHEEL_STATE, HSC_EVENT (trial start and
//! end) and HSC_AUTHORITY (controller steps) to the pure [`Follow`] and sends what it asks for.
//!
//! Events and steps share one subscription so they are seen in the order the daemon published
//! them (a trial's start before its steps); wheel states, which a free-running manual clock
//! publishes far faster than we need, have their own latest-value queue so they never crowd
//! the events out.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use hsc_lcmtypes::channels::{self, names};
use hsc_lcmtypes::hsc::{authority_t, event_t, wheel_state_t};
use lcm::{Lcm, Message, ReceivedMessage, SubscribeOptions};

use super::follow::{Action, Finish, Follow};
use super::send::{Job, Sender};

/// Runs until the run length, the trial's end (`--wait-trial`), a signal, or the timeout.
pub(super) fn run(
    job: &Job,
    lcm: &Lcm,
    sender: &mut Sender<'_>,
    stop: &AtomicBool,
    url: &str,
) -> anyhow::Result<()> {
    let ticks = lcm
        .subscribe_typed::<wheel_state_t>(
            channels::WHEEL_STATE.name(),
            SubscribeOptions::latest(64),
        )
        .context("subscribing to HSC_WHEEL_STATE")?;
    let control = lcm
        .subscribe(
            &format!("{}|{}", names::EVENT, names::AUTHORITY),
            SubscribeOptions::unlimited(),
        )
        .context("subscribing to HSC_EVENT and HSC_AUTHORITY")?;
    let mut follow = Follow::new(job.follow_config());
    let timeout = Duration::from_secs_f64(job.lockstep_timeout_s);
    let mut last_seen = Instant::now();
    let mut finish = None;
    'run: while !stop.load(Ordering::Relaxed) {
        // Control messages first, in arrival order.
        loop {
            let m = if follow.in_trial() {
                control.recv_timeout(Duration::from_millis(20))
            } else {
                control.try_recv()
            }
            .context("receiving HSC_EVENT / HSC_AUTHORITY")?;
            let Some(m) = m else { break };
            last_seen = Instant::now();
            match act(job, sender, on_control(&mut follow, &m))? {
                Some(f) => {
                    finish = Some(f);
                    break 'run;
                }
                None => continue,
            }
        }
        if !follow.in_trial() {
            let tick = ticks
                .recv_timeout(Duration::from_millis(2))
                .context("receiving HSC_WHEEL_STATE")?;
            if let Some((_, ws)) = tick {
                last_seen = Instant::now();
                let scheduled = u64::try_from(ws.scheduled_ns).unwrap_or(0);
                let actual = u64::try_from(ws.actual_ns).unwrap_or(0);
                if let Some(f) = act(job, sender, follow.on_tick(ws.utime, scheduled, actual))? {
                    finish = Some(f);
                    break;
                }
            }
        }
        if last_seen.elapsed() > timeout {
            let what = if follow.in_trial() {
                "no HSC_AUTHORITY step of the running trial"
            } else {
                "no HSC_WHEEL_STATE"
            };
            anyhow::bail!(
                "--lockstep: {what} for {} s on {url} (is hscd running?)",
                job.lockstep_timeout_s
            );
        }
    }
    tracing::info!(
        frames = sender.sent,
        trials = follow.trials(),
        skipped_samples = follow.skipped(),
        daemon_restarts = follow.restarts(),
        finished = ?finish,
        "hsc-intent done"
    );
    Ok(())
}

/// One HSC_EVENT or HSC_AUTHORITY message (undecodable ones are ignored: not ours to judge).
fn on_control(follow: &mut Follow, m: &ReceivedMessage) -> Action {
    if m.channel == names::EVENT {
        let Ok(ev) = event_t::decode(&m.data) else {
            return Action::Wait;
        };
        match ev.kind {
            event_t::KIND_TRIAL_START => {
                tracing::info!(trial = ev.trial_id, "trial started: following its samples");
                follow.on_trial_start(ev.trial_id, ev.utime)
            }
            event_t::KIND_TRIAL_END => {
                let a = follow.on_trial_end(ev.trial_id);
                tracing::info!(trial = ev.trial_id, text = %ev.text, "trial ended");
                a
            }
            _ => Action::Wait,
        }
    } else {
        match authority_t::decode(&m.data) {
            Ok(a) => follow.on_step(a.trial_id, a.step),
            Err(_) => Action::Wait,
        }
    }
}

/// Sends a frame, or says the run is over.
fn act(job: &Job, sender: &mut Sender<'_>, a: Action) -> anyhow::Result<Option<Finish>> {
    match a {
        Action::Wait => Ok(None),
        Action::Send(s) => {
            sender.send(job, s.t_s, s.origin_utime)?;
            Ok(None)
        }
        Action::Finished(f) => Ok(Some(f)),
    }
}
