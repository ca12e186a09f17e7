//! `memq://` — an in-process bus with the same subscription semantics as udpm, for tests of other
//! crates that must not open sockets.
//!
//! `memq://` (no name) is private to one handle and its clones, as liblcm's memq provider is.
//! `memq://NAME` is shared by every handle in the process that opens the same name, so a daemon
//! and a tool under test can talk. Each handle is a separate member of the bus, like a separate
//! process on a multicast group: its own sequence numbers, its own stats, and it hears its own
//! messages (udpm loops back too). Publishing dispatches synchronously into every member's
//! subscription queues (and runs its handlers on the publishing thread), so a message is queued
//! by the time `publish` returns. A handler may publish, but not on a channel its own pattern
//! matches: that would re-enter it and deadlock on its lock.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock, PoisonError, Weak};

use crate::handle::PublishError;
use crate::subscription::registry::{Incoming, Registry};
use crate::utime::utime_now;
use crate::wire::{self, FrameOptions};

#[derive(Debug, Default)]
struct Bus {
    members: Mutex<Vec<Weak<Registry>>>,
}

/// Named buses of this process; entries die with their last member.
fn named_buses() -> &'static Mutex<HashMap<String, Weak<Bus>>> {
    static BUSES: OnceLock<Mutex<HashMap<String, Weak<Bus>>>> = OnceLock::new();
    BUSES.get_or_init(Default::default)
}

/// One handle's membership of a memq bus.
#[derive(Debug)]
pub(crate) struct MemqTransport {
    bus: Arc<Bus>,
    /// The next sequence number.
    seqno: Mutex<u32>,
}

impl MemqTransport {
    pub(crate) fn new(name: &str, registry: &Arc<Registry>) -> Self {
        let bus = if name.is_empty() {
            Arc::new(Bus::default())
        } else {
            let mut buses = named_buses().lock().unwrap_or_else(PoisonError::into_inner);
            buses.retain(|_, b| b.strong_count() > 0);
            match buses.get(name).and_then(Weak::upgrade) {
                Some(b) => b,
                None => {
                    let b = Arc::new(Bus::default());
                    buses.insert(name.to_owned(), Arc::downgrade(&b));
                    b
                }
            }
        };
        bus.members
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(Arc::downgrade(registry));
        Self {
            bus,
            seqno: Mutex::new(0),
        }
    }

    /// Validates like udpm (channel length, NUL, size limits), then delivers to every member.
    pub(crate) fn publish(
        &self,
        channel: &str,
        payload: &[u8],
        opts: FrameOptions,
    ) -> Result<(), PublishError> {
        let seqno = {
            let mut next = self.seqno.lock().unwrap_or_else(PoisonError::into_inner);
            // Framing is lazy, so this only runs the checks a udpm publish would fail on.
            wire::frame(channel, payload, *next, opts)?;
            let n = *next;
            *next = n.wrapping_add(1);
            n
        };
        // No lock is held while dispatching: a handler may publish on this same handle.
        let members: Vec<Arc<Registry>> = {
            let mut m = self
                .bus
                .members
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            m.retain(|w| w.strong_count() > 0);
            m.iter().filter_map(Weak::upgrade).collect()
        };
        let msg = Incoming {
            channel,
            payload,
            seqno,
            source: None,
            recv_utime: utime_now(),
        };
        for r in &members {
            r.dispatch(msg);
        }
        Ok(())
    }
}
