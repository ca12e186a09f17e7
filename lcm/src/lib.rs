//! Native LCM (Lightweight Communications and Marshalling), wire-compatible with official LCM 1.5.3.
//!
//! Module map:
//! - [`codec`]: big-endian primitive readers/writers used by generated message code.
//! - [`message`]: the [`Message`] trait every generated type implements.
//! - [`wire`]: LC02/LC03 datagram framing and parsing (pure).
//! - [`reassembly`]: fragment reassembler, a pure state machine with bounded memory.
//! - [`log`]: LCM event-log files: streaming reader (resync, truncated tail, seek) and writer.
//! - [`url`]: provider URLs (`udpm://`, `memq://`, `LCM_DEFAULT_URL`), pure.
//! - [`handle`]: [`Lcm`], the handle: publish, subscribe, stats.
//! - [`subscription`]: subscriptions, their bounded queues, blocking/async/typed receive.
//! - [`utime`]: [`utime_now`], the wall clock of `recv_utime` and log timestamps.
//! - `udpm`: the UDP multicast transport (sockets, receive thread); `memq`: the in-process bus.

#![warn(missing_docs)]

pub mod codec;
pub mod log;
pub mod message;
pub mod reassembly;
pub mod wire;

pub mod handle;
mod memq;
pub mod subscription;
mod udpm;
pub mod url;
pub mod utime;

pub use codec::{DecodeError, EncodeError, Reader, Writer};
pub use message::Message;

pub use handle::{Error, Lcm, PublishError, Stats};
pub use subscription::{
    HandlerSubscription, MessageMeta, MessageRef, Overflow, ReceivedMessage, RecvError,
    SubscribeOptions, Subscription, TypedSubscription,
};
pub use url::{LcmUrl, UdpmConfig, UrlError};
pub use utime::utime_now;
