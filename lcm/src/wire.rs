//! LCM UDP datagram framing (spec section 1.2/1.3): turning one message into LC02/LC03 datagrams
//! and parsing the header of one received datagram.
//!
//! Pure: no sockets, no clock. The sender side reproduces liblcm's framing byte for byte (and
//! Java's, with [`FrameOptions::java`]); the receiver side validates everything a single datagram
//! can prove on its own, so the reassembler only has to check consistency *between* fragments.

use thiserror::Error;

/// Magic of a short (single-datagram) message, "LC02".
pub const SHORT_MAGIC: u32 = 0x4C43_3032;
/// Magic of one fragment of a fragmented message, "LC03".
pub const FRAGMENT_MAGIC: u32 = 0x4C43_3033;
/// Longest channel name liblcm sends or accepts (`LCM_MAX_CHANNEL_NAME_LENGTH`).
pub const MAX_CHANNEL_LEN: usize = 63;
/// liblcm sends one datagram iff `channel + NUL + payload <= this` (`LCM_SHORT_MESSAGE_MAX_SIZE`).
pub const SHORT_MESSAGE_MAX_SIZE: usize = 65_499;
/// Bytes of data after the 20-byte header in a full liblcm fragment (`LCM_FRAGMENT_MAX_PAYLOAD`).
pub const FRAGMENT_MAX_PAYLOAD: usize = 65_487;
/// Largest `msg_size` liblcm accepts (`LCM_MAX_MESSAGE_SIZE`, 2^28).
pub const MAX_MESSAGE_SIZE: usize = 1 << 28;
/// Bytes before the channel in a short datagram: magic + seqno.
pub const SHORT_HEADER_LEN: usize = 8;
/// Bytes before the data in a fragment datagram.
pub const FRAGMENT_HEADER_LEN: usize = 20;
/// `n_fragments` is a u16 on the wire.
pub const MAX_FRAGMENTS: usize = u16::MAX as usize;

/// How a sender splits messages into datagrams.
///
/// A message goes out as one datagram iff `channel.len() + (count_nul as usize) + payload.len()
/// <= short_max`; otherwise as fragments of at most `fragment_payload` data bytes each, where
/// fragment 0's data is `channel\0` followed by the first payload bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameOptions {
    /// Short-message threshold (see the type docs for what it is compared against).
    pub short_max: usize,
    /// Data bytes per fragment after the 20-byte header (fragment 0 includes `channel\0`).
    pub fragment_payload: usize,
    /// Whether the channel's NUL counts against `short_max` (liblcm: yes, Java: no).
    pub count_nul: bool,
}

impl FrameOptions {
    /// liblcm on Linux: `c + 1 + n <= 65499` is short; fragments carry 65487 bytes.
    pub const fn liblcm() -> Self {
        Self {
            short_max: SHORT_MESSAGE_MAX_SIZE,
            fragment_payload: FRAGMENT_MAX_PAYLOAD,
            count_nul: true,
        }
    }

    /// `lcm.jar` (UDPMulticastProvider): `c + n <= 64000` is short; fragments carry 64000 bytes.
    pub const fn java() -> Self {
        Self {
            short_max: 64_000,
            fragment_payload: 64_000,
            count_nul: false,
        }
    }
}

impl Default for FrameOptions {
    fn default() -> Self {
        Self::liblcm()
    }
}

/// Why a message cannot be framed.
#[derive(Debug, Clone, Error, PartialEq, Eq)]
pub enum FrameError {
    /// The channel is longer than [`MAX_CHANNEL_LEN`] bytes (liblcm's limit).
    #[error("channel name is {len} bytes, LCM allows at most {MAX_CHANNEL_LEN}")]
    ChannelTooLong {
        /// The channel's length in bytes.
        len: usize,
    },
    /// The channel contains a NUL, which would end it early on the wire.
    #[error("channel name contains a NUL byte")]
    ChannelHasNul,
    /// The message is larger than [`MAX_MESSAGE_SIZE`], which receivers refuse.
    #[error("message of {len} bytes exceeds LCM's maximum of {MAX_MESSAGE_SIZE}")]
    MessageTooLarge {
        /// The message's length in bytes.
        len: usize,
    },
    /// The message would need more than [`MAX_FRAGMENTS`] fragments (the u16 fragment count).
    #[error("message needs {count} fragments, LCM allows at most {MAX_FRAGMENTS}")]
    TooManyFragments {
        /// The fragments it would need.
        count: usize,
    },
    /// Fragment 0 must hold the whole `channel\0`; a smaller fragment size cannot frame this
    /// channel (only reachable with hand-made [`FrameOptions`]).
    #[error(
        "fragment size {fragment_payload} cannot hold a {channel_len}-byte channel and its NUL"
    )]
    FragmentTooSmall {
        /// The options' data bytes per fragment.
        fragment_payload: usize,
        /// The channel's length in bytes.
        channel_len: usize,
    },
}

/// The datagrams one message becomes, produced one at a time into a caller-owned buffer so a
/// sender reuses one allocation for every datagram.
#[derive(Debug, Clone)]
pub struct Frames<'a> {
    channel: &'a str,
    payload: &'a [u8],
    seqno: u32,
    /// Data bytes per fragment; unused for a short message.
    fragment_payload: usize,
    /// Number of datagrams in total.
    count: usize,
    /// Whether this is a single LC02 datagram.
    short: bool,
    /// Index of the next datagram to produce.
    next: usize,
    /// Payload offset of the next fragment's payload bytes.
    offset: usize,
}

impl<'a> Frames<'a> {
    /// Number of datagrams in total (including ones already produced).
    pub fn len(&self) -> usize {
        self.count
    }

    /// Never true: every message is at least one datagram. Provided for clippy's `len` rule.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Whether the message goes out as LC03 fragments.
    pub fn is_fragmented(&self) -> bool {
        !self.short
    }

    /// Datagrams not produced yet.
    pub fn remaining(&self) -> usize {
        self.count - self.next
    }

    /// Clears `out` and writes the next datagram into it; returns false (leaving `out` empty)
    /// once every datagram has been produced. Same bytes as [`Frames::next_parts`], joined.
    pub fn next_into(&mut self, out: &mut Vec<u8>) -> bool {
        out.clear();
        let mut header = HeaderBuf::default();
        let Some(body) = self.next_parts(&mut header) else {
            return false;
        };
        out.reserve(header.len + body.len());
        out.extend_from_slice(header.as_slice());
        out.extend_from_slice(body);
        true
    }

    /// Produces the next datagram as two parts, without copying the payload: the header bytes
    /// (magic, seqno, fragment fields, and `channel\0` where the datagram carries it) written
    /// into `header`, and the slice of the payload that follows them. The datagram is
    /// `header.as_slice()` then the returned slice, so a sender can hand both to one
    /// `sendmsg` as an iovec. Returns `None` once every datagram has been produced.
    pub fn next_parts(&mut self, header: &mut HeaderBuf) -> Option<&'a [u8]> {
        header.len = 0;
        if self.next >= self.count {
            return None;
        }
        if self.short {
            header.put(&SHORT_MAGIC.to_be_bytes());
            header.put(&self.seqno.to_be_bytes());
            header.put(self.channel.as_bytes());
            header.put(&[0]);
            self.next = 1;
            return Some(self.payload);
        }
        let fragment_no = self.next;
        let room = if fragment_no == 0 {
            self.fragment_payload - (self.channel.len() + 1)
        } else {
            self.fragment_payload
        };
        let take = room.min(self.payload.len() - self.offset);
        header.put(&FRAGMENT_MAGIC.to_be_bytes());
        header.put(&self.seqno.to_be_bytes());
        // Both casts are lossless: `frame` checked payload <= 2^28 and count <= 65535.
        header.put(&(self.payload.len() as u32).to_be_bytes());
        header.put(&(self.offset as u32).to_be_bytes());
        header.put(&(fragment_no as u16).to_be_bytes());
        header.put(&(self.count as u16).to_be_bytes());
        if fragment_no == 0 {
            header.put(self.channel.as_bytes());
            header.put(&[0]);
        }
        let body = &self.payload[self.offset..self.offset + take];
        self.offset += take;
        self.next += 1;
        Some(body)
    }
}

/// Longest header part of a datagram [`Frames::next_parts`] produces: a fragment header plus a
/// 63-byte channel and its NUL (a short datagram's 8 + 64 is shorter).
pub const MAX_HEADER_PART_LEN: usize = FRAGMENT_HEADER_LEN + MAX_CHANNEL_LEN + 1;

/// The header part of one datagram (see [`Frames::next_parts`]), on the stack.
#[derive(Debug, Clone, Copy)]
pub struct HeaderBuf {
    bytes: [u8; MAX_HEADER_PART_LEN],
    len: usize,
}

impl Default for HeaderBuf {
    fn default() -> Self {
        Self {
            bytes: [0; MAX_HEADER_PART_LEN],
            len: 0,
        }
    }
}

impl HeaderBuf {
    /// The header bytes written so far.
    pub fn as_slice(&self) -> &[u8] {
        &self.bytes[..self.len]
    }

    /// Appends; `frame` checked the channel length, so the total never exceeds the array.
    fn put(&mut self, b: &[u8]) {
        self.bytes[self.len..self.len + b.len()].copy_from_slice(b);
        self.len += b.len();
    }
}

/// Checks a channel name the way liblcm's publish does (plus NUL, which would truncate it).
pub fn check_channel(channel: &str) -> Result<(), FrameError> {
    if channel.len() > MAX_CHANNEL_LEN {
        return Err(FrameError::ChannelTooLong { len: channel.len() });
    }
    if channel.as_bytes().contains(&0) {
        return Err(FrameError::ChannelHasNul);
    }
    Ok(())
}

/// Plans the datagrams for one message with sequence number `seqno`.
pub fn frame<'a>(
    channel: &'a str,
    payload: &'a [u8],
    seqno: u32,
    opts: FrameOptions,
) -> Result<Frames<'a>, FrameError> {
    check_channel(channel)?;
    let n = payload.len();
    if n > MAX_MESSAGE_SIZE {
        return Err(FrameError::MessageTooLarge { len: n });
    }
    let c = channel.len();
    let short_size = c + usize::from(opts.count_nul) + n;
    let mut frames = Frames {
        channel,
        payload,
        seqno,
        fragment_payload: opts.fragment_payload,
        count: 1,
        short: true,
        next: 0,
        offset: 0,
    };
    if short_size <= opts.short_max {
        return Ok(frames);
    }
    if opts.fragment_payload < c + 1 {
        return Err(FrameError::FragmentTooSmall {
            fragment_payload: opts.fragment_payload,
            channel_len: c,
        });
    }
    // Fragment 0 takes what fits after `channel\0`; the rest go in full-size fragments. This is
    // ceil((c + 1 + n) / F), the count liblcm and Java both compute.
    let first = (opts.fragment_payload - (c + 1)).min(n);
    let rest = n - first;
    let count = 1 + rest.div_ceil(opts.fragment_payload);
    if count > MAX_FRAGMENTS {
        return Err(FrameError::TooManyFragments { count });
    }
    frames.short = false;
    frames.count = count;
    Ok(frames)
}

/// The parsed header of one received datagram, borrowing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Datagram<'a> {
    /// An LC02 datagram: a whole message.
    Short {
        /// The sender's message sequence number.
        seqno: u32,
        /// The channel name.
        channel: &'a str,
        /// The whole message.
        payload: &'a [u8],
    },
    /// An LC03 datagram. For `fragment_no == 0`, `data` is `channel\0` followed by payload bytes
    /// (split it with [`split_channel`]); otherwise it is payload bytes only. `offset` locates the
    /// *payload* bytes inside the message payload.
    Fragment {
        /// The sender's message sequence number (the same in every fragment of a message).
        seqno: u32,
        /// The whole message payload's size in bytes (without the channel).
        msg_size: u32,
        /// Where this fragment's payload bytes go in the message payload.
        offset: u32,
        /// This fragment's number, `0..n_fragments`.
        fragment_no: u16,
        /// How many fragments the message has.
        n_fragments: u16,
        /// The bytes after the 20-byte fragment header.
        data: &'a [u8],
    },
}

/// Why a datagram was rejected on its own merits.
#[derive(Debug, Clone, Copy, Error, PartialEq, Eq)]
pub enum Malformed {
    /// Fewer bytes than the header (or, before the magic is known, the shortest header)
    /// needs.
    #[error("datagram of {len} bytes is shorter than its header")]
    TooShort {
        /// The datagram's length in bytes.
        len: usize,
    },
    /// Neither LC02 (short) nor LC03 (fragment): not an LCM datagram.
    #[error("unknown magic {magic:#010x}")]
    BadMagic {
        /// The first four bytes, big-endian.
        magic: u32,
    },
    /// No NUL ends the channel name within the datagram.
    #[error("channel name is not NUL-terminated")]
    NoNul,
    /// The channel name is longer than [`MAX_CHANNEL_LEN`] bytes.
    #[error("channel name of {len} bytes is longer than {MAX_CHANNEL_LEN}")]
    ChannelTooLong {
        /// The channel's length in bytes (up to the first NUL, or the data's end).
        len: usize,
    },
    /// The channel name is not UTF-8 (our channels are `&str`; liblcm would accept it).
    #[error("channel name is not UTF-8")]
    BadUtf8Channel,
    /// A fragment header with `n_fragments == 0`.
    #[error("fragment header says the message has 0 fragments")]
    ZeroFragments,
    /// `fragment_no >= n_fragments`.
    #[error("fragment number {fragment_no} is not below the fragment count {n_fragments}")]
    FragmentNoOutOfRange {
        /// The fragment's number.
        fragment_no: u16,
        /// The message's fragment count.
        n_fragments: u16,
    },
    /// The announced message size is above [`MAX_MESSAGE_SIZE`].
    #[error("message size {msg_size} exceeds LCM's maximum of {MAX_MESSAGE_SIZE}")]
    MessageTooLarge {
        /// The announced size in bytes.
        msg_size: u32,
    },
    /// The fragment's payload bytes do not lie inside `[0, msg_size)`.
    #[error("fragment data [{offset}, {offset}+{len}) lies outside the {msg_size}-byte message")]
    FragmentOutOfBounds {
        /// Where the fragment's payload bytes start in the message.
        offset: u32,
        /// How many payload bytes it carries.
        len: usize,
        /// The announced message size.
        msg_size: u32,
    },
    /// A fragment other than 0 with no data: no sender produces one, and it could never
    /// contribute a byte.
    #[error("fragment {fragment_no} carries no data")]
    EmptyFragment {
        /// The fragment's number.
        fragment_no: u16,
    },
}

fn be_u32(d: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]])
}

fn be_u16(d: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([d[at], d[at + 1]])
}

/// Splits `channel\0rest` (a short datagram's body or fragment 0's data) at the first NUL and
/// checks the channel the way liblcm's receiver does, plus UTF-8 (our channels are `&str`).
pub fn split_channel(data: &[u8]) -> Result<(&str, &[u8]), Malformed> {
    // liblcm stops at the first NUL; a longer scan would only find the same answer later.
    let nul = data.iter().take(MAX_CHANNEL_LEN + 1).position(|&b| b == 0);
    let Some(nul) = nul else {
        return Err(if data.len() > MAX_CHANNEL_LEN {
            Malformed::ChannelTooLong {
                len: data.iter().position(|&b| b == 0).unwrap_or(data.len()),
            }
        } else {
            Malformed::NoNul
        });
    };
    let channel = std::str::from_utf8(&data[..nul]).map_err(|_| Malformed::BadUtf8Channel)?;
    Ok((channel, &data[nul + 1..]))
}

/// Parses and validates one datagram. Never panics, never allocates.
///
/// Checks: length, magic, the channel of short datagrams and of fragment 0 (NUL, length ≤ 63,
/// UTF-8), `n_fragments > 0`, `fragment_no < n_fragments`, `msg_size ≤ 2^28`, and that the
/// fragment's payload bytes lie inside `[0, msg_size)`. An empty channel is accepted (liblcm
/// accepts it too).
pub fn parse_datagram(d: &[u8]) -> Result<Datagram<'_>, Malformed> {
    if d.len() < SHORT_HEADER_LEN {
        return Err(Malformed::TooShort { len: d.len() });
    }
    let magic = be_u32(d, 0);
    let seqno = be_u32(d, 4);
    match magic {
        SHORT_MAGIC => {
            let (channel, payload) = split_channel(&d[SHORT_HEADER_LEN..])?;
            Ok(Datagram::Short {
                seqno,
                channel,
                payload,
            })
        }
        FRAGMENT_MAGIC => {
            let h = parse_fragment_header(d, d.len())?;
            Ok(Datagram::Fragment {
                seqno,
                msg_size: h.msg_size,
                offset: h.offset,
                fragment_no: h.fragment_no,
                n_fragments: h.n_fragments,
                data: &d[FRAGMENT_HEADER_LEN..],
            })
        }
        _ => Err(Malformed::BadMagic { magic }),
    }
}

/// The header of one LC03 datagram, parsed from its first bytes alone (see
/// [`parse_fragment_header`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FragmentHeader<'a> {
    /// The sender's message sequence number.
    pub seqno: u32,
    /// The whole message payload's size in bytes.
    pub msg_size: u32,
    /// Where the payload bytes go in the message.
    pub offset: u32,
    /// This fragment's number, `0..n_fragments`.
    pub fragment_no: u16,
    /// How many fragments the message has.
    pub n_fragments: u16,
    /// Fragment 0's channel; `None` for the others.
    pub channel: Option<&'a str>,
    /// Bytes before the payload bytes: 20, plus `channel\0` in fragment 0.
    pub header_len: usize,
    /// Payload bytes the datagram carries after `header_len`.
    pub payload_len: usize,
}

/// Validates an LC03 datagram of `datagram_len` bytes from a `prefix` of it that holds at least
/// its header (all of it, or at least [`MAX_HEADER_PART_LEN`] bytes), exactly as
/// [`parse_datagram`] validates the whole datagram — it is the same code. Lets a receiver read a
/// fragment's header before its payload (`recvmsg` with `MSG_PEEK`) and then receive the payload
/// straight into place. `Err(TooShort)` also when the prefix is too short to tell.
pub fn parse_fragment_header(
    prefix: &[u8],
    datagram_len: usize,
) -> Result<FragmentHeader<'_>, Malformed> {
    // The checks in parse_datagram's order, so both give the same reason.
    if datagram_len < SHORT_HEADER_LEN || prefix.len() < SHORT_HEADER_LEN {
        return Err(Malformed::TooShort { len: datagram_len });
    }
    let magic = be_u32(prefix, 0);
    if magic != FRAGMENT_MAGIC {
        return Err(Malformed::BadMagic { magic });
    }
    if datagram_len < FRAGMENT_HEADER_LEN || prefix.len() < FRAGMENT_HEADER_LEN {
        return Err(Malformed::TooShort { len: datagram_len });
    }
    let seqno = be_u32(prefix, 4);
    let msg_size = be_u32(prefix, 8);
    let offset = be_u32(prefix, 12);
    let fragment_no = be_u16(prefix, 16);
    let n_fragments = be_u16(prefix, 18);
    if n_fragments == 0 {
        return Err(Malformed::ZeroFragments);
    }
    if fragment_no >= n_fragments {
        return Err(Malformed::FragmentNoOutOfRange {
            fragment_no,
            n_fragments,
        });
    }
    if msg_size as usize > MAX_MESSAGE_SIZE {
        return Err(Malformed::MessageTooLarge { msg_size });
    }
    let data_len = datagram_len - FRAGMENT_HEADER_LEN;
    let (channel, header_len) = if fragment_no == 0 {
        let data = &prefix[FRAGMENT_HEADER_LEN..];
        // A prefix that ends before the NUL while the datagram goes on cannot be judged here
        // (only a shorter-than-header prefix can do that; callers peek MAX_HEADER_PART_LEN).
        if prefix.len() < datagram_len && data.len() <= MAX_CHANNEL_LEN && !data.contains(&0) {
            return Err(Malformed::TooShort { len: prefix.len() });
        }
        let (c, _) = split_channel(data)?;
        (Some(c), FRAGMENT_HEADER_LEN + c.len() + 1)
    } else if data_len == 0 {
        return Err(Malformed::EmptyFragment { fragment_no });
    } else {
        (None, FRAGMENT_HEADER_LEN)
    };
    let payload_len = datagram_len - header_len;
    if offset as u64 + payload_len as u64 > msg_size as u64 {
        return Err(Malformed::FragmentOutOfBounds {
            offset,
            len: payload_len,
            msg_size,
        });
    }
    Ok(FragmentHeader {
        seqno,
        msg_size,
        offset,
        fragment_no,
        n_fragments,
        channel,
        header_len,
        payload_len,
    })
}

/// The seqno of an LC03 datagram whose 20-byte header is present, valid or not. Lets the
/// reassembler drop the partial a malformed fragment belongs to, as liblcm does.
pub fn fragment_seqno(d: &[u8]) -> Option<u32> {
    (d.len() >= FRAGMENT_HEADER_LEN && be_u32(d, 0) == FRAGMENT_MAGIC).then(|| be_u32(d, 4))
}

#[cfg(test)]
mod tests;
