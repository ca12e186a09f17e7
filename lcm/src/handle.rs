//! [`Lcm`], the public handle: open a provider URL, publish, subscribe, read the counters.
//!
//! The handle is an `Arc` inside: clones share one transport, one sequence-number counter and
//! one subscription table. When the last clone is dropped the transport stops and every
//! subscription drains its queue and then reports [`RecvError::Closed`](crate::RecvError).
//!
//! ```
//! use std::time::Duration;
//! use lcm::{Lcm, SubscribeOptions};
//!
//! let lcm = Lcm::new("memq://")?; // in-process; "udpm://239.255.76.67:7667?ttl=0" for the bus
//! let sub = lcm.subscribe("POSE.*", SubscribeOptions::default())?;
//! lcm.publish("POSE2", b"hello")?;
//! let m = sub.recv_timeout(Duration::from_secs(1))?.expect("a message");
//! assert_eq!((m.channel.as_str(), m.data.as_slice(), m.seqno), ("POSE2", &b"hello"[..], 0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fmt;
use std::io;
use std::sync::{Arc, Mutex};

use thiserror::Error;

use crate::codec::EncodeError;
use crate::memq::MemqTransport;
use crate::message::Message;
use crate::reassembly::ReassemblyStats;
use crate::subscription::registry::{Registry, SharedCallback};
use crate::subscription::{
    HandlerSubscription, MessageRef, SubscribeOptions, Subscription, TypedSubscription,
    anchored_regex,
};
use crate::udpm::UdpmTransport;
use crate::url::{self, LcmUrl, UrlError};
use crate::wire::{FrameError, FrameOptions};

/// Why a handle could not be created or a subscription made.
#[derive(Debug, Error)]
pub enum Error {
    /// The provider URL was refused.
    #[error(transparent)]
    Url(#[from] UrlError),
    /// A subscription's channel pattern is not a regex (patterns match the whole channel).
    #[error("subscription pattern {pattern:?} is not a valid regex: {source}")]
    Pattern {
        /// The pattern as given.
        pattern: String,
        /// The regex crate's complaint (boxed: it is large and rare).
        #[source]
        source: Box<regex::Error>,
    },
    /// A socket operation of the udpm transport failed.
    #[error("udpm: {what}: {source}")]
    Io {
        /// Which step failed (e.g. "creating the send socket"), for the message.
        what: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },
}

impl Error {
    pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(io::Error) -> Self {
        let what = what.into();
        move |source| Error::Io { what, source }
    }
}

/// Why a publish failed.
#[derive(Debug, Error)]
pub enum PublishError {
    /// Channel too long or containing NUL, message too large: nothing was sent.
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// The message could not be encoded: nothing was sent.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// The socket refused a datagram (a fragmented message may be partly sent).
    #[error("udpm send failed: {0}")]
    Io(#[from] io::Error),
}

/// A snapshot of a handle's counters (all monotonic since the handle was opened).
#[derive(Debug, Clone, Default)]
pub struct Stats {
    /// Complete messages the transport received, wanted or not (fragmented ones only if wanted:
    /// see `skipped_fragments`).
    pub received: u64,
    /// Message copies put into subscription queues, plus handler calls.
    pub delivered: u64,
    /// Message copies lost to full subscription queues.
    pub dropped: u64,
    /// Messages typed subscriptions could not decode (fingerprint mismatch included).
    pub undecodable: u64,
    /// Datagrams refused by the udpm receiver (bad magic, too short, truncated, bad fragment,
    /// channel longer than 63 bytes, ...).
    pub malformed: u64,
    /// Fragments of messages on channels no subscription matched when fragment 0 arrived, which
    /// were therefore not reassembled (udpm; such messages are not in `received` either).
    pub skipped_fragments: u64,
    /// Handler calls ([`Lcm::subscribe_fn`]) that panicked.
    pub handler_panics: u64,
    /// The fragment reassembler's own counters (udpm with a receive socket only).
    pub reassembly: Option<ReassemblyStats>,
}

enum Transport {
    Udpm(UdpmTransport),
    Memq(MemqTransport),
}

struct Inner {
    url: LcmUrl,
    registry: Arc<Registry>,
    transport: Transport,
}

impl Drop for Inner {
    fn drop(&mut self) {
        // Wake every blocked receiver now; the udpm transport's own Drop stops its thread.
        self.registry.close();
    }
}

/// An open LCM handle. `Send + Sync`; clone it to share.
#[derive(Clone)]
pub struct Lcm {
    inner: Arc<Inner>,
}

impl fmt::Debug for Lcm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Lcm")
            .field("url", &self.inner.url.to_string())
            .field("subscriptions", &self.inner.registry.subscription_count())
            .finish()
    }
}

impl Lcm {
    /// Opens `url` (`udpm://…` or `memq://…`; empty means the liblcm default).
    pub fn new(url: &str) -> Result<Self, Error> {
        Self::open(url::parse(url)?)
    }

    /// Opens the URL in `LCM_DEFAULT_URL`, or the liblcm default when it is unset or empty.
    pub fn from_env() -> Result<Self, Error> {
        let value = std::env::var(url::ENV_DEFAULT_URL).ok();
        Self::new(url::resolve_default(value.as_deref()))
    }

    /// Opens an already parsed URL.
    pub fn open(url: LcmUrl) -> Result<Self, Error> {
        let registry = Arc::new(Registry::default());
        let transport = match &url {
            LcmUrl::Udpm(cfg) => Transport::Udpm(UdpmTransport::new(*cfg)?),
            LcmUrl::Memq { name } => Transport::Memq(MemqTransport::new(name, &registry)),
        };
        Ok(Self {
            inner: Arc::new(Inner {
                url,
                registry,
                transport,
            }),
        })
    }

    /// The URL this handle was opened with.
    pub fn url(&self) -> &LcmUrl {
        &self.inner.url
    }

    /// Publishes raw bytes on `channel`, framed as liblcm frames them.
    pub fn publish(&self, channel: &str, payload: &[u8]) -> Result<(), PublishError> {
        self.publish_with(channel, payload, FrameOptions::liblcm())
    }

    /// Publishes with explicit framing (e.g. [`FrameOptions::java`] to send what lcm.jar sends).
    pub fn publish_with(
        &self,
        channel: &str,
        payload: &[u8],
        opts: FrameOptions,
    ) -> Result<(), PublishError> {
        match &self.inner.transport {
            Transport::Udpm(t) => t.publish(channel, payload, opts),
            Transport::Memq(t) => t.publish(channel, payload, opts),
        }
    }

    /// Encodes `msg` (fingerprint and body) and publishes it.
    pub fn publish_message<M: Message>(&self, channel: &str, msg: &M) -> Result<(), PublishError> {
        let buf = msg.encode()?;
        self.publish(channel, &buf)
    }

    /// Subscribes to every channel matching `pattern`, anchored as LCM does (`^(?:pattern)$`), so
    /// `POSE` matches only `POSE` and `POSE.*` also matches `POSE2`. On udpm the first
    /// subscription opens the receive socket and thread.
    pub fn subscribe(&self, pattern: &str, opts: SubscribeOptions) -> Result<Subscription, Error> {
        let regex = self.compile(pattern)?;
        Ok(Subscription::new(
            Arc::clone(&self.inner.registry),
            pattern,
            regex,
            opts,
        ))
    }

    /// Runs `handler` for every message on a channel matching `pattern`, on the transport's own
    /// thread: the udpm receive thread (memq: the publisher's thread, synchronously), with the
    /// message borrowed from the receive buffer. It saves the hand-off to a consumer thread, so
    /// it is the lowest-latency path, but the handler delays every other subscription of this
    /// handle while it runs: keep it short and never block in it. It may publish. A panic in it
    /// is caught and counted. If it captures a clone of this `Lcm`, the handle stays open until
    /// the returned guard is dropped.
    pub fn subscribe_fn<F>(&self, pattern: &str, handler: F) -> Result<HandlerSubscription, Error>
    where
        F: FnMut(&MessageRef<'_>) + Send + 'static,
    {
        let regex = self.compile(pattern)?;
        let handler: SharedCallback = Arc::new(Mutex::new(handler));
        Ok(HandlerSubscription::new(
            Arc::clone(&self.inner.registry),
            pattern,
            regex,
            handler,
        ))
    }

    fn compile(&self, pattern: &str) -> Result<regex::Regex, Error> {
        let regex = anchored_regex(pattern).map_err(|e| Error::Pattern {
            pattern: pattern.to_owned(),
            source: Box::new(e),
        })?;
        if let Transport::Udpm(t) = &self.inner.transport {
            t.ensure_receiver(&self.inner.registry)?;
        }
        Ok(regex)
    }

    /// Subscribes and decodes every message as `M`; undecodable ones are counted and skipped.
    pub fn subscribe_typed<M: Message>(
        &self,
        pattern: &str,
        opts: SubscribeOptions,
    ) -> Result<TypedSubscription<M>, Error> {
        Ok(TypedSubscription::new(self.subscribe(pattern, opts)?))
    }

    /// `SO_RCVBUF` as the kernel granted it (Linux reports twice the usable bytes), once a udpm
    /// subscription has opened the receive socket; `None` before that and for memq.
    pub fn recv_buffer_bytes(&self) -> Option<usize> {
        match &self.inner.transport {
            Transport::Udpm(t) => t.granted_recv_buf(),
            Transport::Memq(_) => None,
        }
    }

    /// A snapshot of the handle-wide counters.
    pub fn stats(&self) -> Stats {
        use std::sync::atomic::Ordering::Relaxed;
        // The reassembler first: the receive thread updates the counters below while it holds
        // the reassembler's lock, so they are at least as new as the reassembler's own.
        let (reassembly, skipped_fragments) = match &self.inner.transport {
            Transport::Udpm(t) => (t.reassembly_stats(), t.skipped_fragments()),
            Transport::Memq(_) => (None, 0),
        };
        let c = &self.inner.registry.counters;
        Stats {
            received: c.received.load(Relaxed),
            delivered: c.delivered.load(Relaxed),
            dropped: c.dropped.load(Relaxed),
            undecodable: c.undecodable.load(Relaxed),
            malformed: c.malformed.load(Relaxed),
            handler_panics: c.handler_panics.load(Relaxed),
            skipped_fragments,
            reassembly,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn handle_and_subscriptions_are_send_sync() {
        assert_send_sync::<Lcm>();
        assert_send_sync::<Subscription>();
        assert_send_sync::<HandlerSubscription>();
        assert_send_sync::<TypedSubscription<NotSync>>();
    }

    // A message type that is neither Send nor Sync must still give a Send + Sync subscription.
    #[allow(dead_code)]
    struct NotSync(std::rc::Rc<()>);
    impl Message for NotSync {
        const TYPE_NAME: &'static str = "x";
        const FINGERPRINT: u64 = 1;
        const MIN_BODY_SIZE: usize = 0;
        fn encode_body(&self, _: &mut crate::Writer<'_>) -> Result<(), EncodeError> {
            Ok(())
        }
        fn decode_body(_: &mut crate::Reader<'_>) -> Result<Self, crate::DecodeError> {
            Ok(NotSync(Default::default()))
        }
        fn body_len(&self) -> usize {
            0
        }
    }

    #[test]
    fn receive_futures_are_send_so_they_can_be_spawned() {
        fn assert_send<T: Send>(_: &T) {}
        let lcm = Lcm::new("memq://").unwrap();
        let sub = lcm.subscribe("A", SubscribeOptions::default()).unwrap();
        let typed = lcm
            .subscribe_typed::<NotSync>("A", SubscribeOptions::default())
            .unwrap();
        assert_send(&sub.recv());
        assert_send(&sub.next());
        assert_send(&typed.untyped().recv());
    }

    #[test]
    fn bad_pattern_is_named() {
        let lcm = Lcm::new("memq://").unwrap();
        let err = lcm.subscribe("(", SubscribeOptions::default()).unwrap_err();
        assert!(err.to_string().contains("\"(\""), "{err}");
    }
}
