//! Log writer. Like `lcm_eventlog_write_event`, it ignores any caller eventnum and numbers
//! events itself from 0 for every writer, including one opened with [`LogWriter::append`], so an
//! appended part restarts at 0 exactly as liblcm's does.
//!
//! A write that fails half-way leaves a cut-short event in the file; readers (ours and the
//! official one) stop or resync there, and ours also finds events written after it.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::Path;

use super::LogError;
use super::event::{EventHeader, MAX_LOG_CHANNEL_LEN};

/// Buffer size for file writers: large enough that a 1 kHz stream of small events costs few
/// syscalls.
const FILE_BUFFER: usize = 256 * 1024;

/// Writes LCM log events to `W`.
#[derive(Debug)]
pub struct LogWriter<W: Write> {
    inner: W,
    next_eventnum: i64,
    events: u64,
    bytes: u64,
}

impl LogWriter<BufWriter<File>> {
    /// Creates (or truncates) a log file.
    pub fn create(path: impl AsRef<Path>) -> io::Result<Self> {
        Ok(Self::new(BufWriter::with_capacity(
            FILE_BUFFER,
            File::create(path)?,
        )))
    }

    /// Opens a log file for appending (creating it if missing). Eventnums restart at 0.
    pub fn append(path: impl AsRef<Path>) -> io::Result<Self> {
        let file = OpenOptions::new().append(true).create(true).open(path)?;
        Ok(Self::new(BufWriter::with_capacity(FILE_BUFFER, file)))
    }

    /// Flushes the buffer and asks the OS to put the data on disk (`fdatasync`).
    pub fn sync(&mut self) -> io::Result<()> {
        self.inner.flush()?;
        self.inner.get_ref().sync_data()
    }
}

impl<W: Write> LogWriter<W> {
    /// A writer appending to `w` at its current position, numbering events from 0 (as liblcm
    /// does, also when appending to an existing log).
    pub fn new(w: W) -> Self {
        Self {
            inner: w,
            next_eventnum: 0,
            events: 0,
            bytes: 0,
        }
    }

    /// Appends one event and returns the eventnum it was given. Rejects what the official reader
    /// would not read back: an empty channel, a channel of 1000 bytes or more, data longer than
    /// `i32::MAX`. Nothing is written when it rejects.
    pub fn write_event(
        &mut self,
        timestamp_us: i64,
        channel: &str,
        data: &[u8],
    ) -> Result<i64, LogError> {
        if channel.is_empty() {
            return Err(LogError::EmptyChannel);
        }
        if channel.len() > MAX_LOG_CHANNEL_LEN {
            return Err(LogError::ChannelTooLong { len: channel.len() });
        }
        if i32::try_from(data.len()).is_err() {
            return Err(LogError::DataTooLong { len: data.len() });
        }
        let header = EventHeader {
            eventnum: self.next_eventnum,
            timestamp_us,
            channel_len: channel.len(),
            data_len: data.len(),
        };
        self.inner.write_all(&header.encode())?;
        self.inner.write_all(channel.as_bytes())?;
        self.inner.write_all(data)?;
        self.next_eventnum += 1;
        self.events += 1;
        self.bytes += header.event_len();
        Ok(header.eventnum)
    }

    /// Flushes `W`'s buffer (not to disk: see `sync` on a file writer).
    pub fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }

    /// Events written by this writer.
    pub fn events_written(&self) -> u64 {
        self.events
    }

    /// Bytes written by this writer (28 + channel + data per event).
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// The underlying writer.
    pub fn get_ref(&self) -> &W {
        &self.inner
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(mut self) -> Result<W, LogError> {
        self.inner.flush()?;
        Ok(self.inner)
    }
}
