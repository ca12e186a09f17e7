//! `hsc-log record`: subscribe with an unlimited queue, write on a dedicated thread, stop on
//! SIGINT/SIGTERM or `--duration`, then flush, fsync and write the final manifest.
//!
//! Threads: the `lcm` receive thread fills the subscription queue (unbounded, so the bus side
//! never waits for the disk); the writer thread here drains it into the [`Sink`]; the main
//! thread only watches the stop conditions. A second SIGINT/SIGTERM exits at once (status 1);
//! the file is then still valid up to the last event the OS received.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use anyhow::Context;
use lcm::{Lcm, RecvError, SubscribeOptions, Subscription};

use super::args::RecordArgs;
use super::manifest::{RotationInfo, SessionInfo};
use super::rotation::Rotation;
use super::sink::{STATUS_CHANNEL, Sink};
use crate::cli::InvalidInput;

/// How often buffered events are pushed to the OS even when no limit is reached.
const FLUSH_EVERY: Duration = Duration::from_millis(500);
/// How long the writer waits for a message before checking the stop flag.
const POLL: Duration = Duration::from_millis(20);

/// The trial recorder's name for [`lcm::utime_now`].
pub use lcm::utime_now as now_us;

/// `hsc-log record`: records the bus into log parts with manifests until a signal or `--duration`.
pub fn run(args: &RecordArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    for (flag, v) in [
        ("--max-size-mb", args.max_size_mb),
        ("--max-duration-s", args.max_duration_s),
        ("--duration", args.duration),
    ] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(InvalidInput(format!("{flag} must be a positive number, not {v}")).into());
        }
    }
    if args.bundle && (args.max_size_mb.is_some() || args.max_duration_s.is_some()) {
        return Err(InvalidInput("--bundle records one log file: no rotation".into()).into());
    }
    regex::Regex::new(&args.channel).map_err(|e| {
        InvalidInput(format!(
            "--channel {:?} is not a valid regex: {e}",
            args.channel
        ))
    })?;
    let base = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(default_name(now_us())));
    let rotation = Rotation::from_args(args.max_size_mb, args.max_duration_s);
    let session = SessionInfo {
        participant: args.participant.clone(),
        condition: args.condition.clone(),
        trial: args.trial.clone(),
        lcm_url: args.bus.lcm_url.clone(),
        channel_regex: args.channel.clone(),
        rotation: RotationInfo {
            max_size_bytes: rotation.max_bytes,
            max_duration_s: args.max_duration_s,
        },
    };

    // Signals first, so a SIGINT during start-up is not lost. The conditional shutdown is
    // registered before the flag so that the first signal only sets the flag.
    let term = hsc_cli::shutdown_flag().context("installing signal handlers")?;

    let lcm = Lcm::new(&args.bus.lcm_url).map_err(|e| InvalidInput(format!("--lcm-url: {e}")))?;
    let sub = lcm
        .subscribe(&args.channel, SubscribeOptions::unlimited())
        .context("subscribing")?;
    // The daemon identity goes into the manifest even when HSC_STATUS is not recorded.
    let status_sub = if regex::Regex::new(&format!("^(?:{})$", args.channel))
        .is_ok_and(|r| r.is_match(STATUS_CHANNEL))
    {
        None
    } else {
        Some(
            lcm.subscribe(STATUS_CHANNEL, SubscribeOptions::latest(1))
                .context("subscribing")?,
        )
    };
    let sink = Sink::open(&base, rotation, session, args.force, now_us())?;
    if !quiet {
        eprintln!(
            "recording {:?} from {} into {}",
            args.channel,
            args.bus.lcm_url,
            base.display()
        );
    }

    let stop = Arc::new(AtomicBool::new(false));
    let writer = {
        let stop = Arc::clone(&stop);
        thread::Builder::new()
            .name("hsc-log-writer".into())
            .spawn(move || write_loop(sub, status_sub, sink, &stop))
            .context("starting the writer thread")?
    };

    let started = Instant::now();
    let deadline = args.duration.map(Duration::from_secs_f64);
    let reason = loop {
        if term.load(Ordering::Acquire) {
            break "signal";
        }
        if deadline.is_some_and(|d| started.elapsed() >= d) {
            break "duration";
        }
        if writer.is_finished() {
            break "error";
        }
        thread::sleep(Duration::from_millis(10));
    };
    stop.store(true, Ordering::Release);
    let (sink, dropped, result) = writer
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?;
    let reason = match &result {
        Err(e) => format!("error: {e:#}"),
        Ok(()) => reason.to_owned(),
    };
    let events = sink.events();
    let files = sink.finish(now_us(), &reason, dropped)?;
    result?;
    drop(lcm);
    if args.bundle {
        // One file (no rotation: checked above); its folder becomes the bundle.
        let (Some(log), Some(cfg), Some(journal)) =
            (files.first(), &args.daemon_config, &args.journal)
        else {
            anyhow::bail!("--bundle: no log file was written");
        };
        let dir = crate::bundle::write_recording_bundle(log, cfg, journal, &args.bus.lcm_url)?;
        if !quiet {
            eprintln!("session bundle: {}", dir.display());
        }
    }

    let summary = serde_json::json!({
        "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "events": events,
        "dropped": dropped,
        "end_reason": reason,
    });
    println!("{summary}");
    if dropped > 0 {
        tracing::warn!("{dropped} messages were dropped by the subscription queue");
    }
    if !quiet {
        eprintln!(
            "recorded {events} events into {} file(s), {dropped} dropped ({reason})",
            files.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The writer thread. Returns the sink (closed by the caller, also after an error so the
/// manifest says what happened), the drop count, and how writing went.
fn write_loop(
    sub: Subscription,
    status_sub: Option<Subscription>,
    mut sink: Sink,
    stop: &AtomicBool,
) -> (Sink, u64, anyhow::Result<()>) {
    let result = (|| {
        let mut last_flush = Instant::now();
        loop {
            // Read the flag before draining: whatever was queued when it was set gets written.
            let stopping = stop.load(Ordering::Acquire);
            let first = match sub.recv_timeout(if stopping { Duration::ZERO } else { POLL }) {
                Ok(m) => m,
                Err(RecvError::Closed) => return Ok(()),
            };
            if let Some(m) = first {
                let now = now_us();
                sink.write(&m.channel, &m.data, m.recv_utime, now, sub.dropped())?;
                // Drain what is queued without waiting, then flush at most every FLUSH_EVERY.
                while let Ok(Some(m)) = sub.try_recv() {
                    sink.write(&m.channel, &m.data, m.recv_utime, now, sub.dropped())?;
                }
            } else if stopping {
                return Ok(());
            }
            if let Some(s) = &status_sub {
                while let Ok(Some(m)) = s.try_recv() {
                    sink.note_status(&m.data);
                }
            }
            if last_flush.elapsed() >= FLUSH_EVERY {
                sink.flush()?;
                last_flush = Instant::now();
            }
        }
    })();
    let dropped = sub.dropped();
    (sink, dropped, result)
}

/// `hsc-YYYYMMDD-HHMMSS.lcm` for a UTC time in µs.
pub fn default_name(utime: i64) -> String {
    let secs = utime.div_euclid(1_000_000);
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "hsc-{y:04}{m:02}{d:02}-{:02}{:02}{:02}.lcm",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    )
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_names_are_utc_dates() {
        assert_eq!(default_name(0), "hsc-19700101-000000.lcm");
        // 2026-12-14 16:53:35 UTC
        assert_eq!(
            default_name(1_797_267_215_000_000),
            "hsc-20261214-165335.lcm"
        );
        assert_eq!(default_name(951_782_400_000_000), "hsc-20000229-000000.lcm");
    }
}
