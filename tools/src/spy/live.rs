//! The I/O shell around [`Monitor`]: a handler on the LCM receive thread feeds every message of
//! every channel into a shared monitor; the wall clock is read here and only here.

use std::sync::{Arc, Mutex, MutexGuard};

use anyhow::Context;
use lcm::{HandlerSubscription, Lcm};

use super::monitor::Monitor;

/// A monitor fed from the bus until dropped.
#[derive(Debug)]
pub struct LiveMonitor {
    monitor: Arc<Mutex<Monitor>>,
    // Field order: the subscription goes before the handle it belongs to.
    _sub: HandlerSubscription,
    _lcm: Lcm,
}

impl LiveMonitor {
    /// Opens `url` and subscribes to every channel (`.*`). The handler runs on the receive thread
    /// (the cheapest path; decoding one message is microseconds), so no queue can overflow.
    pub fn start(url: &str, monitor: Monitor) -> anyhow::Result<Self> {
        let lcm = Lcm::new(url).with_context(|| format!("opening the LCM bus {url}"))?;
        let monitor = Arc::new(Mutex::new(monitor));
        let feed = Arc::clone(&monitor);
        let sub = lcm
            .subscribe_fn(".*", move |m| {
                lock(&feed).ingest(m.channel, m.data, m.recv_utime);
            })
            .with_context(|| format!("subscribing on {url}"))?;
        Ok(Self {
            monitor,
            _sub: sub,
            _lcm: lcm,
        })
    }

    /// The monitor, locked (keep it short: the receive thread waits meanwhile).
    pub fn lock(&self) -> MutexGuard<'_, Monitor> {
        lock(&self.monitor)
    }
}

/// A panic while holding the lock leaves counters that are still meaningful: keep going.
fn lock(m: &Mutex<Monitor>) -> MutexGuard<'_, Monitor> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}
