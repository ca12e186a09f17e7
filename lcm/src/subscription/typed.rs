//! A subscription that decodes every message as one [`Message`] type.
//!
//! Messages that do not decode (wrong fingerprint, truncated, bad lengths) are never returned:
//! they are counted and skipped, because a bus carries whatever any process publishes and a
//! consumer should act only on what it understands.

use std::fmt;
use std::marker::PhantomData;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::registry::Counters;
use super::{ReceivedMessage, RecvError, Subscription};
use crate::codec::DecodeError;
use crate::message::Message;

/// Everything about a received message except its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageMeta {
    /// The channel it was published on.
    pub channel: String,
    /// µs since the Unix epoch (see [`ReceivedMessage::recv_utime`]).
    pub recv_utime: i64,
    /// The sender's sequence number.
    pub seqno: u32,
    /// The sender's address (udpm); `None` for memq.
    pub source: Option<SocketAddr>,
    /// Encoded size in bytes (fingerprint included).
    pub data_len: usize,
}

impl MessageMeta {
    fn of(m: &ReceivedMessage) -> Self {
        Self {
            channel: m.channel.clone(),
            recv_utime: m.recv_utime,
            seqno: m.seqno,
            source: m.source,
            data_len: m.data.len(),
        }
    }
}

/// A [`Subscription`] decoding to `M`; dropping it unsubscribes.
pub struct TypedSubscription<M> {
    inner: Subscription,
    undecodable: AtomicU64,
    fingerprint_mismatches: AtomicU64,
    // fn() -> M: the subscription never holds an M, so it is Send + Sync whatever M is.
    _type: PhantomData<fn() -> M>,
}

impl<M> fmt::Debug for TypedSubscription<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TypedSubscription")
            .field("type", &std::any::type_name::<M>())
            .field("inner", &self.inner)
            .field("undecodable", &self.undecodable.load(Ordering::Relaxed))
            .finish()
    }
}

impl<M: Message> TypedSubscription<M> {
    pub(crate) fn new(inner: Subscription) -> Self {
        Self {
            inner,
            undecodable: AtomicU64::new(0),
            fingerprint_mismatches: AtomicU64::new(0),
            _type: PhantomData,
        }
    }

    /// Decodes, or counts the failure and returns `None`.
    fn decode(&self, m: ReceivedMessage) -> Option<(MessageMeta, M)> {
        match M::decode(&m.data) {
            Ok(v) => Some((MessageMeta::of(&m), v)),
            Err(e) => {
                if matches!(e, DecodeError::FingerprintMismatch { .. }) {
                    self.fingerprint_mismatches.fetch_add(1, Ordering::Relaxed);
                }
                self.undecodable.fetch_add(1, Ordering::Relaxed);
                Counters::bump(&self.inner.registry().counters.undecodable);
                None
            }
        }
    }

    /// The next decodable queued message, without waiting.
    pub fn try_recv(&self) -> Result<Option<(MessageMeta, M)>, RecvError> {
        while let Some(m) = self.inner.try_recv()? {
            if let Some(v) = self.decode(m) {
                return Ok(Some(v));
            }
        }
        Ok(None)
    }

    /// Waits up to `timeout` for a decodable message; `Ok(None)` on timeout.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<(MessageMeta, M)>, RecvError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            let left = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => timeout,
            };
            let Some(m) = self.inner.recv_timeout(left)? else {
                return Ok(None);
            };
            if let Some(v) = self.decode(m) {
                return Ok(Some(v));
            }
        }
    }

    /// Waits for a decodable message for as long as the handle lives.
    pub fn recv_blocking(&self) -> Result<(MessageMeta, M), RecvError> {
        loop {
            if let Some(v) = self.decode(self.inner.recv_blocking()?) {
                return Ok(v);
            }
        }
    }

    /// Async receive of the next decodable message.
    pub async fn recv(&self) -> Result<(MessageMeta, M), RecvError> {
        loop {
            if let Some(v) = self.decode(self.inner.recv().await?) {
                return Ok(v);
            }
        }
    }

    /// Stream-style adapter: the next decodable message, or `None` once the handle is closed.
    pub async fn next(&self) -> Option<(MessageMeta, M)> {
        self.recv().await.ok()
    }

    /// Messages skipped because they did not decode as `M` (fingerprint mismatches included).
    pub fn undecodable(&self) -> u64 {
        self.undecodable.load(Ordering::Relaxed)
    }

    /// The part of [`undecodable`](Self::undecodable) that carried another type's fingerprint.
    pub fn fingerprint_mismatches(&self) -> u64 {
        self.fingerprint_mismatches.load(Ordering::Relaxed)
    }

    /// Messages lost to a full queue (before decoding).
    pub fn dropped(&self) -> u64 {
        self.inner.dropped()
    }

    /// The untyped subscription underneath.
    pub fn untyped(&self) -> &Subscription {
        &self.inner
    }
}
