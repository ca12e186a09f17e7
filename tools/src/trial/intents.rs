//! The trial's intent script on the bus, in real time: hsc-intent's [`Plan`] evaluated on a
//! thread at a fixed rate with absolute deadlines, script time 0 at the trial's start.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use lcm::{Lcm, utime_now};

use crate::intent::plan::Plan;
use crate::intent::send::publish_frame;

/// Frames per second on each intent channel (hsc-intent's default).
pub const RATE_HZ: f64 = 100.0;

/// A script trial's intents, published at [`RATE_HZ`] on a thread of their own until
/// [`IntentPlayer::finish`].
#[derive(Debug)]
pub struct IntentPlayer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<anyhow::Result<u64>>>,
}

impl IntentPlayer {
    /// Starts publishing. `origin_utime`: wall µs of script time 0 (frames before it send the
    /// script's start, so intents are fresh when the trial starts).
    pub fn start(lcm: Lcm, plan: Plan, origin_utime: i64) -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("hsc-trial-intents".into())
            .spawn(move || {
                let started = Instant::now();
                let mut seq = utime_now();
                let mut sent = 0u64;
                let period = Duration::from_secs_f64(1.0 / RATE_HZ);
                let mut j = 0u32;
                while !flag.load(Ordering::Acquire) {
                    let now = utime_now();
                    let t_s = ((now - origin_utime) as f64 * 1e-6).max(0.0);
                    let f = plan
                        .frame(t_s, origin_utime, now, seq)
                        .map_err(anyhow::Error::msg)?;
                    publish_frame(&lcm, &f)?;
                    seq += 1;
                    sent += 1;
                    j += 1;
                    let due = started + period * j;
                    if let Some(wait) = due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                }
                Ok(sent)
            })
            .context("starting the intent thread")?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    /// Whether the thread stopped by itself (an error).
    pub fn failed(&self) -> bool {
        self.thread.as_ref().is_some_and(JoinHandle::is_finished)
    }

    /// Stops; returns the frames sent.
    pub fn finish(mut self) -> anyhow::Result<u64> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| anyhow::anyhow!("the intent thread panicked"))?,
            None => Ok(0),
        }
    }
}

impl Drop for IntentPlayer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
