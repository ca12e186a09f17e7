//! LCM event-log files (spec section 2), the format lcm-logger writes and lcm-logplayer and
//! `lcm.EventLog` read.
//!
//! - [`event`]: the event header layout and [`LogEvent`].
//! - [`parser`]: the pure scanner that finds the next event in a window of bytes, resyncing over
//!   garbage and recognising a truncated final event.
//! - [`reader`]: [`LogReader`], streaming events out of any `Read + Seek`, with bisection seek.
//! - [`writer`]: [`LogWriter`], appending events with liblcm's own eventnum counter.

pub mod event;
pub mod parser;
pub mod reader;
pub mod writer;

use thiserror::Error;

pub use event::{EventHeader, EventRef, HEADER_LEN, LogEvent, MAX_LOG_CHANNEL_LEN, SYNC_WORD};
pub use reader::{BULK_CHUNK, LogReadStats, LogReader};
pub use writer::LogWriter;

/// Why a log operation failed.
#[derive(Debug, Error)]
pub enum LogError {
    /// Reading or writing the file failed.
    #[error("log I/O: {0}")]
    Io(#[from] std::io::Error),
    /// The official reader rejects `channel_len <= 0`.
    #[error("channel name is empty")]
    EmptyChannel,
    /// The official reader rejects `channel_len >= 1000`.
    #[error("channel name of {len} bytes is too long for a log (at most {MAX_LOG_CHANNEL_LEN})")]
    ChannelTooLong {
        /// The channel's length in bytes.
        len: usize,
    },
    /// `data_len` is an i32 in the file.
    #[error(
        "event data of {len} bytes is too long for a log (at most {})",
        i32::MAX
    )]
    DataTooLong {
        /// The data's length in bytes.
        len: usize,
    },
}

#[cfg(test)]
mod tests;
