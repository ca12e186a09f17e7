//! `hsc-log record` in-process: the trial's log through hsc-log's own [`Sink`] (same file
//! format and manifest), on a writer thread, stopped by the trial runner.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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

#[derive(Debug)]
pub struct Recorder {
    stop: Arc<AtomicBool>,
    writer: Option<JoinHandle<anyhow::Result<(u64, u64)>>>,
    pub path: PathBuf,
}

/// What the manifest says about the trial.
#[derive(Debug, Clone)]
pub struct Labels {
    pub participant: String,
    pub condition: String,
    pub trial: String,
}

impl Recorder {
    /// Subscribes on `lcm` (before the trial starts, so nothing is missed) and writes `path`.
    pub fn start(lcm: &Lcm, url: &str, path: &Path, labels: Labels) -> anyhow::Result<Self> {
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
        let mut sink = Sink::open(
            path,
            Rotation::from_args(None, None),
            session,
            false,
            now_us(),
        )?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let writer = std::thread::Builder::new()
            .name("hsc-trial-recorder".into())
            .spawn(move || {
                let result = (|| loop {
                    let stopping = flag.load(Ordering::Acquire);
                    let wait = if stopping {
                        Duration::ZERO
                    } else {
                        Duration::from_millis(20)
                    };
                    match sub.recv_timeout(wait) {
                        Ok(Some(m)) => {
                            sink.write(&m.channel, &m.data, m.recv_utime, now_us(), sub.dropped())?
                        }
                        Ok(None) if stopping => return anyhow::Ok(()),
                        Ok(None) => {}
                        Err(_) => return Ok(()),
                    }
                })();
                let (events, dropped) = (sink.events(), sub.dropped());
                let reason = match &result {
                    Ok(()) => "trial end".to_string(),
                    Err(e) => format!("error: {e:#}"),
                };
                sink.finish(now_us(), &reason, dropped)?;
                result.map(|()| (events, dropped))
            })
            .context("starting the recorder thread")?;
        Ok(Self {
            stop,
            writer: Some(writer),
            path: path.to_path_buf(),
        })
    }

    /// Drains what is queued, flushes, fsyncs, closes the manifest. Returns (events, dropped).
    pub fn finish(mut self) -> anyhow::Result<(u64, u64)> {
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
