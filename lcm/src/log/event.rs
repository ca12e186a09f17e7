//! One log event and its 28-byte header (all big-endian, no padding, no file header):
//! `sync u32 | eventnum i64 | timestamp_us i64 | channel_len i32 | data_len i32 | channel | data`.

/// Marks the start of every event.
pub const SYNC_WORD: u32 = 0xEDA1_DA01;
/// Bytes before the channel.
pub const HEADER_LEN: usize = 28;
/// Longest channel the official reader accepts (`0 < channel_len < 1000`).
pub const MAX_LOG_CHANNEL_LEN: usize = 999;

/// One event as stored in a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// As stored. Writers number their own events from 0 (liblcm does too, also when
    /// appending), so numbers restart at each appended part.
    pub eventnum: i64,
    /// Microseconds since the Unix epoch, as the writer passed it (not checked for monotonicity).
    pub timestamp_us: i64,
    /// The channel name. Non-UTF-8 bytes (which C writers could store) are replaced with U+FFFD.
    pub channel: String,
    /// The message bytes exactly as received (fingerprint + body for typed messages).
    pub data: Vec<u8>,
}

/// One event borrowed from a reader's window ([`super::LogReader::next_event_ref`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventRef<'a> {
    /// As stored (see [`LogEvent::eventnum`]).
    pub eventnum: i64,
    /// Microseconds since the Unix epoch, as stored.
    pub timestamp_us: i64,
    /// The channel name's bytes as stored (see [`EventRef::channel_lossy`]).
    pub channel: &'a [u8],
    /// The message bytes.
    pub data: &'a [u8],
}

impl<'a> EventRef<'a> {
    /// The channel as [`LogEvent::channel`] has it (non-UTF-8 bytes replaced with U+FFFD).
    pub fn channel_lossy(&self) -> std::borrow::Cow<'a, str> {
        String::from_utf8_lossy(self.channel)
    }

    /// An owned copy.
    pub fn to_owned_event(&self) -> LogEvent {
        LogEvent {
            eventnum: self.eventnum,
            timestamp_us: self.timestamp_us,
            channel: self.channel_lossy().into_owned(),
            data: self.data.to_vec(),
        }
    }
}

/// A header that passed the official reader's sanity checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventHeader {
    /// As stored (see [`LogEvent::eventnum`]).
    pub eventnum: i64,
    /// Microseconds since the Unix epoch, as stored.
    pub timestamp_us: i64,
    /// 1..=999.
    pub channel_len: usize,
    /// 0..=i32::MAX.
    pub data_len: usize,
}

impl EventHeader {
    /// Parses a header at the start of `b`: `None` if `b` is shorter than [`HEADER_LEN`], does
    /// not start with the sync word, or has `channel_len` outside `1..1000` or `data_len < 0`.
    pub fn parse(b: &[u8]) -> Option<Self> {
        let b: &[u8; HEADER_LEN] = b.get(..HEADER_LEN)?.try_into().ok()?;
        let be32 = |at: usize| i32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]);
        let be64 = |at: usize| {
            let mut w = [0; 8];
            w.copy_from_slice(&b[at..at + 8]);
            i64::from_be_bytes(w)
        };
        if be32(0) as u32 != SYNC_WORD {
            return None;
        }
        let channel_len = usize::try_from(be32(20)).ok()?;
        let data_len = usize::try_from(be32(24)).ok()?;
        if channel_len == 0 || channel_len > MAX_LOG_CHANNEL_LEN {
            return None;
        }
        Some(Self {
            eventnum: be64(4),
            timestamp_us: be64(12),
            channel_len,
            data_len,
        })
    }

    /// Bytes the whole event occupies: 28 + channel + data.
    pub fn event_len(&self) -> u64 {
        (HEADER_LEN + self.channel_len) as u64 + self.data_len as u64
    }

    /// The 28 header bytes. Lengths must already be within the log limits.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut h = [0; HEADER_LEN];
        h[0..4].copy_from_slice(&SYNC_WORD.to_be_bytes());
        h[4..12].copy_from_slice(&self.eventnum.to_be_bytes());
        h[12..20].copy_from_slice(&self.timestamp_us.to_be_bytes());
        // The writer checked both lengths fit an i32.
        h[20..24].copy_from_slice(&(self.channel_len as i32).to_be_bytes());
        h[24..28].copy_from_slice(&(self.data_len as i32).to_be_bytes());
        h
    }
}
