//! `hsc-log record` in-process: the trial's log through hsc-log's own [`Sink`] (same file
//! format and manifest), on a writer thread, stopped by the trial runner.
//!
//! In a lockstep rehearsal ([`Stamps::Daemon`]) the log is stamped on the daemon's timeline
//! instead of the receive clock: each event's timestamp is its message's own `utime` (the
//! first field of every `hsc` type), and the events are written in (timestamp, channel)
//! order when the trial ends (arrival order within a channel), so the file does not depend
//! on how the daemon's outputs and hsc-trial's own messages interleaved on the bus; the
//! manifest's open/close times are the daemon times given. The file stays an ordinary LCM
//! log (timestamps never decrease).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use lcm::{Lcm, SubscribeOptions};

use crate::log::manifest::{RotationInfo, SessionInfo};
use crate::log::record::now_us;
use crate::log::rotation::Rotation;
use crate::log::sink::Sink;

/// Every hsc channel.
pub const CHANNELS: &str = "HSC_.*";

/// How the log's events and manifest are stamped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stamps {
    /// As `hsc-log record`: receive time, wall clock, written as received.
    Receive,
    /// A lockstep rehearsal: each message's own utime, written in order at the end; the
    /// manifest opened at this daemon utime.
    Daemon {
        /// The daemon utime the manifest opens at.
        open_utime: i64,
    },
}

/// The `utime` a message carries: every `hsc` type starts with `int64_t utime`, right after
/// the 8-byte fingerprint (big-endian, as LCM encodes it).
pub fn message_utime(data: &[u8]) -> Option<i64> {
    let b: [u8; 8] = data.get(8..16)?.try_into().ok()?;
    Some(i64::from_be_bytes(b))
}

/// Events in the order a rehearsal log holds them: by stamp, then channel, arrival order kept.
fn sort_events(events: &mut [(i64, String, Vec<u8>)]) {
    events.sort_by(|a, b| (a.0, &a.1).cmp(&(b.0, &b.1)));
}

/// A trial's log being written by its own thread (see [`Recorder::start`]).
#[derive(Debug)]
pub struct Recorder {
    stop: Arc<AtomicBool>,
    /// Daemon stamps: the manifest's close time, set by [`Recorder::finish`].
    end_utime: Arc<AtomicI64>,
    writer: Option<JoinHandle<anyhow::Result<(u64, u64)>>>,
    /// The log file.
    pub path: PathBuf,
}

/// What the manifest says about the trial.
#[derive(Debug, Clone)]
pub struct Labels {
    /// Participant code.
    pub participant: String,
    /// The condition's name.
    pub condition: String,
    /// The trial id, as text.
    pub trial: String,
}

impl Recorder {
    /// Subscribes on `lcm` (before the trial starts, so nothing is missed) and writes `path`.
    pub fn start(
        lcm: &Lcm,
        url: &str,
        path: &Path,
        labels: Labels,
        stamps: Stamps,
    ) -> anyhow::Result<Self> {
        let sub = lcm
            .subscribe(CHANNELS, SubscribeOptions::unlimited())
            .context("subscribing the recorder")?;
        let session = SessionInfo {
            participant: Some(labels.participant),
            condition: Some(labels.condition),
            trial: Some(labels.trial),
            lcm_url: url.to_string(),
            channel_regex: CHANNELS.to_string(),
            rotation: RotationInfo {
                max_size_bytes: None,
                max_duration_s: None,
            },
        };
        let open_us = match stamps {
            Stamps::Receive => now_us(),
            Stamps::Daemon { open_utime } => open_utime,
        };
        let mut sink = Sink::open(
            path,
            Rotation::from_args(None, None),
            session,
            false,
            open_us,
        )?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let end_utime = Arc::new(AtomicI64::new(open_us));
        let end = Arc::clone(&end_utime);
        let deferred = matches!(stamps, Stamps::Daemon { .. });
        let writer = std::thread::Builder::new()
            .name("hsc-trial-recorder".into())
            .spawn(move || {
                let mut held: Vec<(i64, String, Vec<u8>)> = Vec::new();
                let mut last_utime = open_us;
                let result = (|| loop {
                    let stopping = flag.load(Ordering::Acquire);
                    let wait = if stopping {
                        Duration::ZERO
                    } else {
                        Duration::from_millis(20)
                    };
                    match sub.recv_timeout(wait) {
                        Ok(Some(m)) if deferred => {
                            // A message without a utime keeps the stamp of the one before.
                            last_utime = message_utime(&m.data).unwrap_or(last_utime);
                            held.push((last_utime, m.channel, m.data));
                        }
                        Ok(Some(m)) => {
                            sink.write(&m.channel, &m.data, m.recv_utime, now_us(), sub.dropped())?
                        }
                        Ok(None) if stopping => break anyhow::Ok(()),
                        Ok(None) => {}
                        Err(_) => break Ok(()),
                    }
                })();
                let dropped = sub.dropped();
                let result = result.and_then(|()| {
                    sort_events(&mut held);
                    for (utime, channel, data) in &held {
                        sink.write(channel, data, *utime, *utime, dropped)?;
                    }
                    Ok(())
                });
                let events = sink.events();
                let reason = match &result {
                    Ok(()) => "trial end".to_string(),
                    Err(e) => format!("error: {e:#}"),
                };
                let close_us = if deferred {
                    end.load(Ordering::Acquire)
                } else {
                    now_us()
                };
                sink.finish(close_us, &reason, dropped)?;
                result.map(|()| (events, dropped))
            })
            .context("starting the recorder thread")?;
        Ok(Self {
            stop,
            end_utime,
            writer: Some(writer),
            path: path.to_path_buf(),
        })
    }

    /// Drains what is queued, flushes, fsyncs, closes the manifest (with daemon stamps: at
    /// `end_utime`). Returns (events, dropped).
    pub fn finish(mut self, end_utime: Option<i64>) -> anyhow::Result<(u64, u64)> {
        if let Some(u) = end_utime {
            self.end_utime.store(u, Ordering::Release);
        }
        self.stop.store(true, Ordering::Release);
        match self.writer.take() {
            Some(w) => w
                .join()
                .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))?,
            None => Ok((0, 0)),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_lcmtypes::hsc::event_t;
    use lcm::Message;

    #[test]
    fn the_utime_is_read_from_any_hsc_message_and_events_sort_by_it() {
        let ev = event_t {
            utime: 1_767_225_600_123_456,
            ..Default::default()
        };
        let data = ev.encode().unwrap_or_default();
        assert_eq!(message_utime(&data), Some(1_767_225_600_123_456));
        assert_eq!(message_utime(&data[..12]), None);
        let mut e = vec![
            (5, "B".to_string(), vec![1]),
            (3, "Z".to_string(), vec![2]),
            (5, "A".to_string(), vec![3]),
            (5, "B".to_string(), vec![4]),
        ];
        sort_events(&mut e);
        let order: Vec<u8> = e.iter().map(|x| x.2[0]).collect();
        assert_eq!(order, [2, 3, 1, 4], "by stamp, then channel, arrival kept");
    }
}
