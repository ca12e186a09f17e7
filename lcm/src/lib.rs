//! Native LCM (Lightweight Communications and Marshalling), wire-compatible with official LCM 1.5.3.
//!
//! Module map:
//! - [`codec`]: big-endian primitive readers/writers used by generated message code.
//! - [`message`]: the [`Message`] trait every generated type implements.
//! - [`wire`]: LC02/LC03 datagram framing and parsing (pure).
//! - [`reassembly`]: fragment reassembler, a pure state machine with bounded memory.
//!
//! Transport, fragment reassembly and log files are added by later modules (see `lcm/README.md`).

pub mod codec;
pub mod message;
pub mod reassembly;
pub mod wire;

pub use codec::{DecodeError, EncodeError, Reader, Writer};
pub use message::Message;
