//! The loops that send: `--dry-run` (JSON lines, no bus, no waiting) and real time (absolute
//! deadlines at `--rate-hz`); `--lockstep` is in `super::follow_bus`. Stops at the run length
//! or on SIGINT/SIGTERM.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use hsc_lcmtypes::channels;
use lcm::{Lcm, utime_now};

use super::args::IntentCli;
use super::follow::FollowConfig;
use super::pacing::Pacer;
use super::plan::{Frame, Plan};
use super::{bad_value, follow_bus, output, script};

/// Everything a run needs, validated.
#[derive(Debug, Clone)]
pub struct Job {
    /// What to send.
    pub plan: Plan,
    /// Frames per second per channel in real time (`--rate-hz`).
    pub rate_hz: f64,
    /// Script time of the first frame, s (`--start-at`).
    pub start_at_s: f64,
    /// Script seconds to run from `start_at_s`; None: until stopped.
    pub run_s: Option<f64>,
    /// `--lockstep`: paced by the daemon's ticks instead of the wall clock.
    pub lockstep: bool,
    /// `--wait-trial`: hold the script's start until a trial starts, end with the trial.
    pub wait_trial: bool,
    /// `--lockstep`: give up after this long without a message from the daemon (a wheel
    /// state; inside a trial, a controller step), s.
    pub lockstep_timeout_s: f64,
}

impl Job {
    /// Check the command line's numbers and load the script; a bad value or script is
    /// [`crate::cli::InvalidInput`] (exit 3).
    pub fn from_cli(cli: &IntentCli) -> anyhow::Result<Self> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(bad_value(format!(
                    "{name}: must be finite and > 0, got {v}"
                )))
            }
        };
        let rate_hz = positive("--rate-hz", cli.rate_hz)?;
        if rate_hz > super::MAX_RATE_HZ {
            return Err(bad_value(format!(
                "--rate-hz: at most {} Hz, got {rate_hz}",
                super::MAX_RATE_HZ
            )));
        }
        if !cli.start_at.is_finite() {
            return Err(bad_value(format!(
                "--start-at: must be finite, got {}",
                cli.start_at
            )));
        }
        let lockstep_timeout_s = positive("--lockstep-timeout", cli.lockstep_timeout)?;
        if cli.lockstep && cli.rate_hz != 100.0 {
            tracing::warn!(
                "--rate-hz is ignored with --lockstep (one frame per Ts of daemon time)"
            );
        }
        let s = script::load(&cli.script)?;
        let ts_s = match cli.ts {
            Some(v) if !(v.is_finite() && v > 0.0 && v <= script::MAX_TS_S) => {
                return Err(bad_value(format!(
                    "--ts: must be in (0, {}] s, got {v}",
                    script::MAX_TS_S
                )));
            }
            Some(v) => v,
            None => s.ts_s.unwrap_or(super::DEFAULT_TS_S),
        };
        let np = match cli.np {
            Some(n) if !(1..=script::MAX_NP).contains(&n) => {
                return Err(bad_value(format!(
                    "--np: must be in 1..={}, got {n}",
                    script::MAX_NP
                )));
            }
            Some(n) => n,
            None => s.np.unwrap_or(super::DEFAULT_NP),
        };
        let run_s = match (cli.duration, s.length_s) {
            (Some(d), _) => Some(positive("--duration", d)?),
            (None, Some(len)) if !cli.looping => {
                let left = len - cli.start_at;
                if left <= 0.0 {
                    return Err(bad_value(format!(
                        "--start-at {}: past the end of `{}` ({len} s)",
                        cli.start_at, s.name
                    )));
                }
                Some(left)
            }
            _ => None,
        };
        let source = cli
            .source
            .clone()
            .unwrap_or_else(|| format!("hsc-intent {}", s.name));
        if cli.lockstep {
            // Inside a trial, script time `--start-at` sits at the trial's sample 0: it must
            // be a sample of the script.
            let samples = cli.start_at / ts_s;
            if (samples - samples.round()).abs() > 1e-6 {
                return Err(bad_value(format!(
                    "--start-at {}: must be a multiple of Ts = {ts_s} s with --lockstep",
                    cli.start_at
                )));
            }
        }
        let plan =
            Plan::new(s, ts_s, np, cli.looping, source).map_err(|e| bad_value(e.to_string()))?;
        Ok(Self {
            plan,
            rate_hz,
            start_at_s: cli.start_at,
            run_s,
            lockstep: cli.lockstep,
            wait_trial: cli.wait_trial,
            lockstep_timeout_s,
        })
    }

    /// The `--lockstep` follower's settings.
    pub fn follow_config(&self) -> FollowConfig {
        FollowConfig {
            ts_s: self.plan.ts_s,
            start_at_s: self.start_at_s,
            run_s: self.run_s,
            wait_trial: self.wait_trial,
        }
    }

    /// Frame `j` of a wall-paced run is still inside the run.
    fn within(&self, elapsed_s: f64) -> bool {
        self.run_s.is_none_or(|d| elapsed_s < d - 1e-9)
    }
}

/// `--dry-run`: every frame the real-time run would send, at its nominal times, as JSON lines
/// on stdout (at once; nothing is paced or published).
pub fn dry_run(job: &Job) -> anyhow::Result<()> {
    let start_utime = utime_now();
    let origin_utime = start_utime - (job.start_at_s * 1e6).round() as i64;
    let pacer = Pacer::new(job.rate_hz);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut j = 0u64;
    while job.within(pacer.elapsed_s(j)) {
        let elapsed = pacer.elapsed_s(j);
        let utime = start_utime + (elapsed * 1e6).round() as i64;
        let seq = start_utime + j as i64;
        let frame = job
            .plan
            .frame(job.start_at_s + elapsed, origin_utime, utime, seq)
            .map_err(|e| bad_value(e.to_string()))?;
        for line in output::frame_lines(&frame) {
            // Serialise first so a closed stdout surfaces as the io::Error main_with expects.
            let mut text = serde_json::to_string(&line)?;
            text.push('\n');
            out.write_all(text.as_bytes())?;
        }
        j += 1;
    }
    out.flush()?;
    Ok(())
}

/// Publishes on the bus until the run length or a signal; real time or lockstep.
pub fn publish(job: &Job, url: &str) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handlers")?;
    }
    let lcm = Lcm::new(url).with_context(|| format!("opening the bus at {url}"))?;
    let p = &job.plan;
    tracing::info!(
        script = %p.script.name,
        url,
        ts_s = p.ts_s,
        np = p.np,
        preview = p.preview_len(),
        mode = if job.lockstep { "lockstep" } else { "real time" },
        "hsc-intent sending"
    );
    let mut sender = Sender {
        lcm: &lcm,
        seq: utime_now(),
        sent: 0,
    };
    if job.lockstep {
        follow_bus::run(job, &lcm, &mut sender, &stop, url)
    } else {
        real_time(job, &mut sender, &stop)
    }
}

/// Publishes a frame's messages, the human intent first (hsc-intent and both of hsc-trial's
/// intent senders go through here).
pub fn publish_frame(lcm: &Lcm, f: &Frame) -> anyhow::Result<()> {
    if let Some(h) = &f.human {
        channels::HUMAN_INTENT
            .publish(lcm, h)
            .context("publishing HSC_HUMAN_INTENT")?;
    }
    if let Some(a) = &f.automation {
        channels::AUTOMATION_INTENT
            .publish(lcm, a)
            .context("publishing HSC_AUTOMATION_INTENT")?;
    }
    Ok(())
}

pub(super) struct Sender<'a> {
    lcm: &'a Lcm,
    /// Starts at the wall time in µs so a rerun under the same source keeps increasing.
    seq: i64,
    pub(super) sent: u64,
}

impl Sender<'_> {
    pub(super) fn send(&mut self, job: &Job, t_s: f64, origin_utime: i64) -> anyhow::Result<()> {
        let f: Frame = job
            .plan
            .frame(t_s, origin_utime, utime_now(), self.seq)
            .map_err(|e| bad_value(e.to_string()))?;
        publish_frame(self.lcm, &f)?;
        self.seq += 1;
        self.sent += 1;
        Ok(())
    }
}

/// Sleeps until `deadline` in short slices so a signal ends the wait promptly; false if
/// stopped.
fn sleep_until(deadline: Instant, stop: &AtomicBool) -> bool {
    loop {
        if stop.load(Ordering::Relaxed) {
            return false;
        }
        let now = Instant::now();
        if now >= deadline {
            return true;
        }
        std::thread::sleep((deadline - now).min(Duration::from_millis(50)));
    }
}

fn real_time(job: &Job, sender: &mut Sender<'_>, stop: &AtomicBool) -> anyhow::Result<()> {
    let start = Instant::now();
    let origin_utime = utime_now() - (job.start_at_s * 1e6).round() as i64;
    let mut pacer = Pacer::new(job.rate_hz);
    loop {
        let due = pacer.next_frame();
        if !job.within(pacer.elapsed_s(due)) {
            break;
        }
        if !sleep_until(start + Duration::from_nanos(pacer.deadline_ns(due)), stop) {
            break;
        }
        let now_ns = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let j = pacer.take(now_ns);
        if !job.within(pacer.elapsed_s(j)) {
            break;
        }
        sender.send(job, job.start_at_s + pacer.elapsed_s(j), origin_utime)?;
    }
    tracing::info!(
        frames = sender.sent,
        missed = pacer.missed(),
        "hsc-intent done"
    );
    Ok(())
}
