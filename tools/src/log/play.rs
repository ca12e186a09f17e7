//! `hsc-log play`: publish a session's events with the original inter-event timing divided by
//! `--speed`, optionally looped, filtered and with channels remapped. The timing ([`Pacer`]) and
//! the channel mapping ([`Remap`]) are pure; the loop around them sleeps and publishes.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Context;
use lcm::Lcm;

use super::args::PlayArgs;
use super::input::{channel_filter, for_each_event, log_files};
use crate::cli::InvalidInput;

/// When each event is due, relative to the start of playback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacer {
    /// 0 = as fast as possible.
    speed: f64,
    /// Timestamp of the first event played in this pass.
    first_us: Option<i64>,
}

impl Pacer {
    /// A pacer at `speed` times the recorded rate (0: as fast as possible).
    pub fn new(speed: f64) -> Self {
        Self {
            speed,
            first_us: None,
        }
    }

    /// Microseconds after the pass started at which the event stamped `t_us` is due. The
    /// first event of a pass is due at once; an event stamped earlier than the first one (a
    /// timestamp going backwards) is due at once too.
    pub fn due_us(&mut self, t_us: i64) -> u64 {
        let first = *self.first_us.get_or_insert(t_us);
        if self.speed == 0.0 {
            return 0;
        }
        let dt = t_us.saturating_sub(first).max(0) as f64;
        (dt / self.speed) as u64
    }
}

/// Exact channel renames from `--remap FROM=TO`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Remap(HashMap<String, String>);

impl Remap {
    /// Parses `FROM=TO` specs; an empty name or a FROM given twice is invalid input.
    pub fn parse(specs: &[String]) -> Result<Self, InvalidInput> {
        let mut map = HashMap::new();
        for s in specs {
            match s.split_once('=') {
                Some((from, to)) if !from.is_empty() && !to.is_empty() => {
                    if map.insert(from.to_owned(), to.to_owned()).is_some() {
                        return Err(InvalidInput(format!("--remap {from}= given twice")));
                    }
                }
                _ => {
                    return Err(InvalidInput(format!(
                        "--remap {s:?}: expected FROM=TO with both names non-empty"
                    )));
                }
            }
        }
        Ok(Self(map))
    }

    /// The channel's new name, or the channel itself.
    pub fn apply<'a>(&'a self, channel: &'a str) -> &'a str {
        self.0.get(channel).map_or(channel, String::as_str)
    }
}

/// `hsc-log play`: publishes the logs' events with their timing scaled, until done or a signal.
pub fn run(args: &PlayArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    if !(args.speed.is_finite() && args.speed >= 0.0) {
        return Err(InvalidInput(format!("--speed must be >= 0, not {}", args.speed)).into());
    }
    let remap = Remap::parse(&args.remap)?;
    let filter = channel_filter(args.channel.as_deref())?;
    let files = log_files(&args.logs);
    let term = hsc_cli::shutdown_flag().context("installing signal handlers")?;
    let lcm = Lcm::new(&args.bus.lcm_url).map_err(|e| InvalidInput(format!("--lcm-url: {e}")))?;

    let mut published: u64 = 0;
    let mut passes: u64 = 0;
    'passes: loop {
        let mut pacer = Pacer::new(args.speed);
        let start = Instant::now();
        let mut this_pass = 0u64;
        for_each_event(&files, |_, ev| {
            if term.load(Ordering::Acquire) {
                return Ok(ControlFlow::Break(()));
            }
            if filter.as_ref().is_some_and(|r| !r.is_match(&ev.channel)) {
                return Ok(ControlFlow::Continue(()));
            }
            let due = Duration::from_micros(pacer.due_us(ev.timestamp_us));
            // Sleep in short steps so a signal is noticed during long silences.
            loop {
                let now = start.elapsed();
                if now >= due || term.load(Ordering::Acquire) {
                    break;
                }
                std::thread::sleep((due - now).min(Duration::from_millis(50)));
            }
            let channel = remap.apply(&ev.channel);
            lcm.publish(channel, &ev.data)
                .with_context(|| format!("publishing on {channel}"))?;
            this_pass += 1;
            Ok(ControlFlow::Continue(()))
        })?;
        published += this_pass;
        passes += 1;
        if !args.looped || term.load(Ordering::Acquire) {
            break 'passes;
        }
        if this_pass == 0 {
            tracing::warn!("nothing to play (no event matches); not looping");
            break 'passes;
        }
    }
    if !quiet {
        eprintln!("published {published} events in {passes} pass(es)");
    }
    println!(
        "{}",
        serde_json::json!({ "published": published, "passes": passes })
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_is_scaled_from_the_first_event() {
        let mut p = Pacer::new(2.0);
        assert_eq!(p.due_us(1_000_000), 0);
        assert_eq!(p.due_us(1_500_000), 250_000);
        assert_eq!(p.due_us(900_000), 0, "backwards: at once");
        let mut fast = Pacer::new(0.0);
        fast.due_us(0);
        assert_eq!(fast.due_us(10_000_000), 0);
    }

    #[test]
    fn remap_is_exact() {
        let r = Remap::parse(&["A=B".into(), "X=Y".into()]).unwrap();
        assert_eq!(r.apply("A"), "B");
        assert_eq!(r.apply("AA"), "AA");
        assert!(Remap::parse(&["A".into()]).is_err());
        assert!(Remap::parse(&["=B".into()]).is_err());
        assert!(Remap::parse(&["A=B".into(), "A=C".into()]).is_err());
    }
}
