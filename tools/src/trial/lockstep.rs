//! The trial's intents in lockstep with `hscd --clock manual --lockstep` (`--rehearse
//! --start-daemon`): for each controller sample k the daemon waits for, the intent for k is
//! sent, stamped on the daemon's timeline; the daemon's HSC_AUTHORITY step k says it took it
//! in and sample k + 1 is wanted next. So a full-length trial runs as fast as the machine
//! allows, and the same protocol gives the same Z_A sequence (hscd's `runtime::lockstep`).
//!
//! Sample 0's time on the daemon's timeline is the `utime` of the START_TRIAL answer: the
//! daemon stamps events with epoch + loop time of their tick, and the trial starts on the
//! tick that answers the command.
//!
//! Stamps (daemon/README.md, "Stamps and sequence numbers under the manual clock"): the
//! intents of sample k carry the `utime` of the daemon message they answer (the START_TRIAL
//! answer for sample 0, HSC_AUTHORITY step k − 1 after it) and seq = max(last seq + 1, that
//! utime), so two rehearsals send the same bytes.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_lcmtypes::channels;
use hsc_lcmtypes::hsc::authority_t;
use lcm::{Lcm, Message, SubscribeOptions, Subscription};

use super::bus::{Daemon, Stop};
use crate::intent::plan::Plan;
use crate::intent::send::publish_frame;

/// Wall time to wait for the daemon's answer (its authority step) to one sample's intents.
pub const STEP_TIMEOUT: Duration = Duration::from_secs(10);

/// Listens for the daemon's controller steps; open it before START_TRIAL.
pub struct StepWatch {
    sub: Subscription,
}

impl std::fmt::Debug for StepWatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepWatch").finish()
    }
}

/// How a lockstep trial's samples ended.
#[derive(Debug)]
pub enum Samples {
    /// Every sample was taken in; the `utime` of the last HSC_AUTHORITY step.
    Done {
        /// The last step's `utime` (daemon timeline).
        last_utime: i64,
    },
    /// A fault or E-stop stopped the trial.
    Stopped(Stop),
    /// SIGINT/SIGTERM.
    Interrupted,
}

impl StepWatch {
    /// Subscribe to HSC_AUTHORITY (unbounded: no step may be lost).
    pub fn open(lcm: &Lcm) -> anyhow::Result<Self> {
        let sub = lcm
            .subscribe(channels::AUTHORITY.name(), SubscribeOptions::unlimited())
            .context("subscribing to HSC_AUTHORITY")?;
        Ok(Self { sub })
    }

    /// Sends sample k's intents for k in 0..samples, each after the daemon took in the one
    /// before. `origin_utime`: sample 0 on the daemon's timeline; `exited`: whether the
    /// daemon process is gone (checked while waiting).
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        daemon: &mut Daemon,
        plan: &Plan,
        origin_utime: i64,
        samples: u64,
        trial_id: i32,
        term: &AtomicBool,
        mut exited: impl FnMut() -> Option<String>,
    ) -> anyhow::Result<Samples> {
        let lcm = daemon.lcm().clone();
        // Stamped on the daemon's timeline: utime = the daemon message answered, seq from it
        // (strictly increasing, also across the trials of one daemon run).
        let mut answered_utime = origin_utime;
        let mut seq = 0i64;
        for k in 0..samples {
            seq = (seq + 1).max(answered_utime);
            let f = plan
                .frame(k as f64 * plan.ts_s, origin_utime, answered_utime, seq)
                .map_err(anyhow::Error::msg)?;
            publish_frame(&lcm, &f)?;
            let deadline = Instant::now() + STEP_TIMEOUT;
            loop {
                if let Some(stop) = daemon.take_stop() {
                    return Ok(Samples::Stopped(stop));
                }
                if term.load(Ordering::Acquire) {
                    return Ok(Samples::Interrupted);
                }
                if let Some(how) = exited() {
                    bail!("hscd exited during the trial ({how}); see hscd.log");
                }
                if Instant::now() > deadline {
                    bail!(
                        "hscd did not take in sample {k}'s intents within {:.0} s (lockstep)",
                        STEP_TIMEOUT.as_secs_f64()
                    );
                }
                let Ok(Some(m)) = self.sub.recv_timeout(Duration::from_millis(20)) else {
                    continue;
                };
                if let Ok(a) = authority_t::decode(&m.data)
                    && a.trial_id == trial_id
                    && a.step == k as i64
                {
                    answered_utime = a.utime;
                    break;
                }
            }
        }
        Ok(Samples::Done {
            last_utime: answered_utime,
        })
    }

    /// A drive scenario's trial: the world (hsc-drive) sends the intents; waits until the
    /// daemon's controller has taken `samples` steps of trial `trial_id` (step k within
    /// [`STEP_TIMEOUT`] of step k − 1). `exited`: whether hscd or the world is gone.
    pub fn wait_steps(
        &self,
        daemon: &mut Daemon,
        samples: u64,
        trial_id: i32,
        term: &AtomicBool,
        mut exited: impl FnMut() -> Option<String>,
    ) -> anyhow::Result<Samples> {
        let mut last_utime = 0i64;
        let mut next = 0u64;
        let mut deadline = Instant::now() + STEP_TIMEOUT;
        while next < samples {
            if let Some(stop) = daemon.take_stop() {
                return Ok(Samples::Stopped(stop));
            }
            if term.load(Ordering::Acquire) {
                return Ok(Samples::Interrupted);
            }
            if let Some(how) = exited() {
                bail!("{how} during the trial; see hscd.log and hsc-drive.log");
            }
            if Instant::now() > deadline {
                bail!(
                    "hscd took no controller step {next} within {:.0} s (lockstep with hsc-drive)",
                    STEP_TIMEOUT.as_secs_f64()
                );
            }
            let Ok(Some(m)) = self.sub.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            if let Ok(a) = authority_t::decode(&m.data)
                && a.trial_id == trial_id
                && a.step >= next as i64
            {
                next = a.step as u64 + 1;
                last_utime = a.utime;
                deadline = Instant::now() + STEP_TIMEOUT;
            }
        }
        Ok(Samples::Done { last_utime })
    }
}
