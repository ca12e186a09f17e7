//! The subscription table of one handle and its handle-wide counters: transports call
//! [`Registry::dispatch`] with each complete message, and it lands in every matching queue or
//! handler.

use std::fmt;
use std::net::SocketAddr;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError, RwLock};

use regex::Regex;

use super::queue::{PushOutcome, Queue};
use super::{MessageRef, ReceivedMessage, SubscribeOptions};

/// Handle-wide counters, all monotonic.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    /// Complete messages handed to dispatch (whether or not anyone subscribed).
    pub(crate) received: AtomicU64,
    /// Copies enqueued into subscription queues.
    pub(crate) delivered: AtomicU64,
    /// Copies lost because a subscription queue was full.
    pub(crate) dropped: AtomicU64,
    /// Messages a typed subscription could not decode (fingerprint mismatch included).
    pub(crate) undecodable: AtomicU64,
    /// Datagrams the transport refused (bad magic, short, bad fragment, channel too long, ...).
    pub(crate) malformed: AtomicU64,
    /// Handler calls that panicked (the panic is caught; the receive thread goes on).
    pub(crate) handler_panics: AtomicU64,
}

impl Counters {
    pub(crate) fn bump(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }
}

/// Where a matching message goes.
#[derive(Clone)]
enum Sink {
    Queue(Arc<Queue<ReceivedMessage>>),
    Callback(SharedCallback),
}

/// A handler run on the transport's receive thread (memq: the publisher's thread).
pub(crate) type SharedCallback = Arc<Mutex<dyn FnMut(&MessageRef<'_>) + Send>>;

#[derive(Clone)]
struct Entry {
    id: u64,
    regex: Regex,
    sink: Sink,
}

impl fmt::Debug for Entry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.sink {
            Sink::Queue(_) => "queue",
            Sink::Callback(_) => "callback",
        };
        write!(f, "Entry({}, {:?}, {kind})", self.id, self.regex.as_str())
    }
}

/// One incoming message, borrowed from the transport's buffers until it is copied per subscriber.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Incoming<'a> {
    pub(crate) channel: &'a str,
    pub(crate) payload: &'a [u8],
    pub(crate) seqno: u32,
    pub(crate) source: Option<SocketAddr>,
    pub(crate) recv_utime: i64,
}

#[derive(Debug, Default)]
pub(crate) struct Registry {
    /// Copy-on-write: dispatch clones the `Arc` and releases the lock at once, so a handler may
    /// publish (memq re-enters dispatch) or subscribe without deadlocking, and subscribing never
    /// waits for a slow dispatch.
    subs: RwLock<Arc<Vec<Entry>>>,
    next_id: AtomicU64,
    closed: AtomicBool,
    pub(crate) counters: Counters,
}

impl Registry {
    fn insert(&self, regex: Regex, sink: Sink) -> u64 {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let mut subs = self.subs.write().unwrap_or_else(PoisonError::into_inner);
        // Checked under the lock so a concurrent close() cannot miss this queue.
        if self.closed.load(Ordering::Acquire) {
            if let Sink::Queue(q) = &sink {
                q.close();
            }
        }
        let mut v = Vec::clone(&subs);
        v.push(Entry { id, regex, sink });
        *subs = Arc::new(v);
        id
    }

    /// Adds a queued subscription; the caller passes the already anchored regex.
    pub(crate) fn add(
        &self,
        regex: Regex,
        opts: SubscribeOptions,
    ) -> (u64, Arc<Queue<ReceivedMessage>>) {
        let queue = Arc::new(Queue::new(opts.queue_capacity, opts.overflow));
        let id = self.insert(regex, Sink::Queue(Arc::clone(&queue)));
        (id, queue)
    }

    /// Adds a handler subscription.
    pub(crate) fn add_callback(&self, regex: Regex, f: SharedCallback) -> u64 {
        self.insert(regex, Sink::Callback(f))
    }

    pub(crate) fn remove(&self, id: u64) {
        let mut subs = self.subs.write().unwrap_or_else(PoisonError::into_inner);
        let v: Vec<Entry> = subs.iter().filter(|e| e.id != id).cloned().collect();
        *subs = Arc::new(v);
    }

    /// Copies `msg` into every matching queue and runs every matching handler.
    ///
    /// `received` is counted last, so once it reads n, the first n messages have been fully
    /// dispatched (tests and benchmarks wait on it).
    pub(crate) fn dispatch(&self, msg: Incoming<'_>) {
        if !self.closed.load(Ordering::Acquire) {
            self.dispatch_open(msg);
        }
        Counters::bump(&self.counters.received);
    }

    fn dispatch_open(&self, msg: Incoming<'_>) {
        let subs = Arc::clone(&self.subs.read().unwrap_or_else(PoisonError::into_inner));
        for e in subs.iter().filter(|e| e.regex.is_match(msg.channel)) {
            match &e.sink {
                Sink::Queue(q) => self.enqueue(q, msg),
                Sink::Callback(f) => {
                    let view = MessageRef {
                        channel: msg.channel,
                        data: msg.payload,
                        recv_utime: msg.recv_utime,
                        seqno: msg.seqno,
                        source: msg.source,
                    };
                    let mut f = f.lock().unwrap_or_else(PoisonError::into_inner);
                    // A panicking handler must not take the receive thread (and every other
                    // subscription) down with it.
                    let ran = panic::catch_unwind(AssertUnwindSafe(|| (*f)(&view)));
                    if ran.is_ok() {
                        Counters::bump(&self.counters.delivered);
                    } else {
                        Counters::bump(&self.counters.handler_panics);
                    }
                }
            }
        }
    }

    fn enqueue(&self, q: &Queue<ReceivedMessage>, msg: Incoming<'_>) {
        let item = ReceivedMessage {
            channel: msg.channel.to_owned(),
            data: msg.payload.to_vec(),
            recv_utime: msg.recv_utime,
            seqno: msg.seqno,
            source: msg.source,
        };
        q.push_then(item, |outcome| match outcome {
            PushOutcome::Queued => Counters::bump(&self.counters.delivered),
            PushOutcome::DroppedNewest => Counters::bump(&self.counters.dropped),
            PushOutcome::DroppedOldest => {
                // The new copy went in; an older one was lost.
                Counters::bump(&self.counters.delivered);
                Counters::bump(&self.counters.dropped);
            }
            PushOutcome::Closed => {}
        });
    }

    /// Ends every subscription: queues drain, then report closed; handlers stop being called.
    /// Later subscriptions start closed.
    pub(crate) fn close(&self) {
        let subs = self.subs.write().unwrap_or_else(PoisonError::into_inner);
        self.closed.store(true, Ordering::Release);
        for e in subs.iter() {
            if let Sink::Queue(q) = &e.sink {
                q.close();
            }
        }
    }

    /// Whether any subscription (queue or handler) matches `channel` right now.
    pub(crate) fn wants(&self, channel: &str) -> bool {
        let subs = Arc::clone(&self.subs.read().unwrap_or_else(PoisonError::into_inner));
        subs.iter().any(|e| e.regex.is_match(channel))
    }

    pub(crate) fn subscription_count(&self) -> usize {
        self.subs
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::subscription::{Overflow, anchored_regex};

    fn msg(channel: &str) -> Incoming<'_> {
        Incoming {
            channel,
            payload: b"x",
            seqno: 0,
            source: None,
            recv_utime: 0,
        }
    }

    fn sub(r: &Registry, pattern: &str, cap: usize) -> (u64, Arc<Queue<ReceivedMessage>>) {
        let opts = SubscribeOptions {
            queue_capacity: cap,
            overflow: Overflow::DropNewest,
        };
        r.add(anchored_regex(pattern).unwrap(), opts)
    }

    #[test]
    fn dispatch_respects_anchoring_and_counts() {
        let r = Registry::default();
        let (_, exact) = sub(&r, "POSE", 30);
        let (_, prefix) = sub(&r, "POSE.*", 1);
        for ch in ["POSE", "POSE2", "XPOSE", "POSE3"] {
            r.dispatch(msg(ch));
        }
        assert_eq!(exact.len(), 1);
        assert_eq!(prefix.len(), 1);
        assert_eq!(prefix.dropped(), 2);
        assert_eq!(r.counters.received.load(Ordering::Relaxed), 4);
        assert_eq!(r.counters.delivered.load(Ordering::Relaxed), 2);
        assert_eq!(r.counters.dropped.load(Ordering::Relaxed), 2);
    }

    #[test]
    fn removed_and_closed_subscriptions_get_nothing() {
        let r = Registry::default();
        let (id, q) = sub(&r, "A", 30);
        r.remove(id);
        r.dispatch(msg("A"));
        assert_eq!(q.len(), 0);
        assert_eq!(r.subscription_count(), 0);
        let (_, q2) = sub(&r, "A", 30);
        r.close();
        r.dispatch(msg("A"));
        assert_eq!(q2.try_pop(), Err(crate::subscription::RecvError::Closed));
        let (_, q3) = sub(&r, "A", 30);
        assert_eq!(q3.try_pop(), Err(crate::subscription::RecvError::Closed));
    }
}
