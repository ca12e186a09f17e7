//! Subscriptions: what a received message looks like, the options of a subscription, and the
//! receive side (blocking, timed, async) of one subscription.
//!
//! Two kinds: a queued [`Subscription`] (the consumer pulls, from any thread or task) and a
//! [`HandlerSubscription`] whose closure runs on the receive thread itself, saving one thread
//! hop per message (the lowest-latency path, e.g. an echo server).
//!
//! Submodules: `queue` (the bounded queue and its overflow policy), `registry` (the handle's
//! subscription table and counters, fed by the transports), `typed` (decoding to a
//! [`Message`](crate::Message) type).
//!
//! Overflow policy: each subscription queues at most `queue_capacity` messages (30 by default, as
//! liblcm). When a message arrives for a full queue, [`Overflow::DropNewest`] (liblcm's behaviour,
//! the default) discards the arriving message, [`Overflow::DropOldest`] discards the oldest queued
//! one. Either way the loss is counted in [`Subscription::dropped`] and in the handle's stats; the
//! transport never blocks on a slow subscriber.

mod queue;
pub(crate) mod registry;
mod typed;

use std::fmt;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use regex::Regex;
use thiserror::Error;

use queue::Queue;
use registry::Registry;
pub use typed::{MessageMeta, TypedSubscription};

/// liblcm's default per-subscription queue capacity.
pub const DEFAULT_QUEUE_CAPACITY: usize = 30;

/// What to discard when a message arrives for a full queue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Overflow {
    /// Discard the arriving message (liblcm's `lcm_try_enqueue_message`).
    #[default]
    DropNewest,
    /// Discard the oldest queued message, so the queue always holds the latest ones.
    DropOldest,
}

/// Options of one subscription.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubscribeOptions {
    /// Most messages held for this subscription; 0 means unlimited (as liblcm's `n <= 0`).
    pub queue_capacity: usize,
    /// Which message is discarded when the queue is full.
    pub overflow: Overflow,
}

impl Default for SubscribeOptions {
    fn default() -> Self {
        Self {
            queue_capacity: DEFAULT_QUEUE_CAPACITY,
            overflow: Overflow::DropNewest,
        }
    }
}

impl SubscribeOptions {
    /// An unbounded queue (nothing is ever dropped by the library; memory is the limit).
    pub fn unlimited() -> Self {
        Self {
            queue_capacity: 0,
            ..Self::default()
        }
    }
    /// A queue of `capacity` that keeps the newest messages.
    pub fn latest(capacity: usize) -> Self {
        Self {
            queue_capacity: capacity,
            overflow: Overflow::DropOldest,
        }
    }
}

/// One message as a subscription receives it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReceivedMessage {
    /// The channel it was published on.
    pub channel: String,
    /// The payload (for typed messages: fingerprint then body).
    pub data: Vec<u8>,
    /// Receive time in µs since the Unix epoch: the kernel `SO_TIMESTAMP` of the datagram for
    /// udpm (of the last fragment for a fragmented message), the publish time for memq.
    pub recv_utime: i64,
    /// The sender's sequence number.
    pub seqno: u32,
    /// The sender's address (udpm); `None` for memq.
    pub source: Option<SocketAddr>,
}

/// A received message borrowed from the transport's buffer, as a handler sees it (no copy).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageRef<'a> {
    /// As [`ReceivedMessage::channel`].
    pub channel: &'a str,
    /// As [`ReceivedMessage::data`].
    pub data: &'a [u8],
    /// As [`ReceivedMessage::recv_utime`].
    pub recv_utime: i64,
    /// As [`ReceivedMessage::seqno`].
    pub seqno: u32,
    /// As [`ReceivedMessage::source`].
    pub source: Option<SocketAddr>,
}

impl MessageRef<'_> {
    /// An owned copy.
    pub fn to_owned_message(&self) -> ReceivedMessage {
        ReceivedMessage {
            channel: self.channel.to_owned(),
            data: self.data.to_vec(),
            recv_utime: self.recv_utime,
            seqno: self.seqno,
            source: self.source,
        }
    }
}

/// Why a receive call returned no message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum RecvError {
    /// Every clone of the [`Lcm`](crate::Lcm) handle was dropped and the queue is drained.
    #[error("the LCM handle was closed")]
    Closed,
}

/// `^(?:pattern)$`, the anchoring liblcm applies to subscription patterns.
pub(crate) fn anchored_regex(pattern: &str) -> Result<Regex, regex::Error> {
    Regex::new(&format!("^(?:{pattern})$"))
}

/// A live subscription; dropping it unsubscribes.
pub struct Subscription {
    id: u64,
    pattern: String,
    queue: Arc<Queue<ReceivedMessage>>,
    registry: Arc<Registry>,
}

impl fmt::Debug for Subscription {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscription")
            .field("pattern", &self.pattern)
            .field("queued", &self.queue.len())
            .field("dropped", &self.queue.dropped())
            .finish()
    }
}

impl Subscription {
    pub(crate) fn new(
        registry: Arc<Registry>,
        pattern: &str,
        regex: Regex,
        opts: SubscribeOptions,
    ) -> Self {
        let (id, queue) = registry.add(regex, opts);
        Self {
            id,
            pattern: pattern.to_owned(),
            queue,
            registry,
        }
    }

    /// The pattern as given to `subscribe` (before anchoring).
    pub fn pattern(&self) -> &str {
        &self.pattern
    }

    /// The next queued message, if any, without waiting.
    pub fn try_recv(&self) -> Result<Option<ReceivedMessage>, RecvError> {
        self.queue.try_pop()
    }

    /// Waits up to `timeout` for a message; `Ok(None)` on timeout.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<ReceivedMessage>, RecvError> {
        self.queue.pop_timeout(Some(timeout))
    }

    /// Waits for a message for as long as the handle lives.
    pub fn recv_blocking(&self) -> Result<ReceivedMessage, RecvError> {
        match self.queue.pop_timeout(None)? {
            Some(m) => Ok(m),
            // pop_timeout(None) only returns on an item or on close.
            None => Err(RecvError::Closed),
        }
    }

    /// Waits for a message without blocking a thread; works under any executor.
    pub async fn recv(&self) -> Result<ReceivedMessage, RecvError> {
        std::future::poll_fn(|cx| self.queue.poll_pop(cx)).await
    }

    /// Stream-style adapter: the next message, or `None` once the handle is closed.
    pub async fn next(&self) -> Option<ReceivedMessage> {
        self.recv().await.ok()
    }

    /// Messages this subscription lost to a full queue.
    pub fn dropped(&self) -> u64 {
        self.queue.dropped()
    }

    /// Messages put into this subscription's queue so far.
    pub fn delivered(&self) -> u64 {
        self.queue.delivered()
    }

    /// Messages waiting in the queue now.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    pub(crate) fn registry(&self) -> &Registry {
        &self.registry
    }
}

impl Drop for Subscription {
    fn drop(&mut self) {
        self.registry.remove(self.id);
    }
}

/// A handler subscription made by [`Lcm::subscribe_fn`](crate::Lcm::subscribe_fn); dropping it
/// unsubscribes (and drops the handler, with whatever it captured).
pub struct HandlerSubscription {
    id: u64,
    pattern: String,
    registry: Arc<Registry>,
}

impl fmt::Debug for HandlerSubscription {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("HandlerSubscription")
            .field("pattern", &self.pattern)
            .finish()
    }
}

impl HandlerSubscription {
    pub(crate) fn new(
        registry: Arc<Registry>,
        pattern: &str,
        regex: Regex,
        handler: registry::SharedCallback,
    ) -> Self {
        let id = registry.add_callback(regex, handler);
        Self {
            id,
            pattern: pattern.to_owned(),
            registry,
        }
    }

    /// The pattern as given (before anchoring).
    pub fn pattern(&self) -> &str {
        &self.pattern
    }
}

impl Drop for HandlerSubscription {
    fn drop(&mut self) {
        self.registry.remove(self.id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchoring_matches_lcm() {
        let r = anchored_regex("POSE").unwrap();
        assert!(r.is_match("POSE"));
        assert!(!r.is_match("POSE2"));
        assert!(!r.is_match("XPOSE"));
        let r = anchored_regex("POSE.*").unwrap();
        assert!(r.is_match("POSE"));
        assert!(r.is_match("POSE2"));
        // An alternation must be anchored as a whole, not just its first and last branch.
        let r = anchored_regex("A|B").unwrap();
        assert!(r.is_match("B"));
        assert!(!r.is_match("AB"));
        assert!(!r.is_match("BX"));
        assert!(anchored_regex("(").is_err());
    }

    #[test]
    fn defaults_are_liblcm() {
        let o = SubscribeOptions::default();
        assert_eq!(o.queue_capacity, 30);
        assert_eq!(o.overflow, Overflow::DropNewest);
    }
}
