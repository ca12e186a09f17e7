//! The receive thread: blocking `recvmsg` → skip filter → [`Reassembler`] → subscription
//! dispatch. While fragments flow, each datagram's header is peeked first so that unwanted
//! fragments are dropped in the kernel and wanted ones land in their reassembly buffer directly
//! (`try_zero_copy`); a large message then costs one kernel copy per fragment and no user copy.
//!
//! This is the thin I/O layer around the pure reassembler, so it is the one place that reads
//! `Instant::now()` (for partial-message ageing). It runs on a plain std thread, so blocking
//! users need no async runtime; a stop flag checked every [`RECV_POLL`](super::sockets::RECV_POLL)
//! ends it after the handle is dropped.

use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::{AsRawFd, RawFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use super::recvmsg::{peek_datagram, recv_datagram, recv_parts};
use super::skip::SkipFilter;
use crate::reassembly::{DropReason, Outcome, Reassembler};
use crate::subscription::registry::{Counters, Incoming, Registry};
use crate::utime::utime_now;
use crate::wire::{self, MAX_CHANNEL_LEN, MAX_HEADER_PART_LEN};

/// Larger than any IPv4 UDP payload (65507), so a datagram is never truncated.
const RECV_BUF_BYTES: usize = 65_536;

pub(crate) struct ReceiveLoop {
    pub(crate) socket: UdpSocket,
    pub(crate) registry: Arc<Registry>,
    /// Shared with the handle so `Lcm::stats` can read the reassembler's counters.
    pub(crate) reassembler: Arc<Mutex<Reassembler>>,
    pub(crate) stop: Arc<AtomicBool>,
    /// Fragments of unwanted messages not reassembled (see `skip`), for `Lcm::stats`.
    pub(crate) skipped: Arc<AtomicU64>,
}

/// What [`ReceiveLoop::try_zero_copy`] did with the datagram at the head of the queue.
enum Peeked {
    /// Received (straight into its partial) or discarded: nothing left to do.
    Consumed,
    /// A fragment that must take the ordinary path (received into `buf`, then `push`).
    Fragment,
    /// Not a valid fragment (a short message, garbage): ordinary path, and stop peeking.
    NotFragment,
}

impl ReceiveLoop {
    pub(crate) fn run(self) {
        let mut buf = vec![0u8; RECV_BUF_BYTES];
        let mut skip = SkipFilter::default();
        let fd = self.socket.as_raw_fd();
        // Peek at headers while fragments are flowing (the previous datagram was one), so their
        // payloads are received straight into place; short-message traffic never pays the
        // extra (cheap) peek.
        let mut peek_mode = false;
        while !self.stop.load(Ordering::Acquire) {
            if peek_mode {
                match self.try_zero_copy(fd, &mut skip) {
                    Ok(Peeked::Consumed) => continue,
                    Ok(Peeked::Fragment) => {}
                    Ok(Peeked::NotFragment) => peek_mode = false,
                    Err(e) => {
                        self.on_error(&e);
                        continue;
                    }
                }
            }
            let d = match recv_datagram(fd, &mut buf) {
                Ok(d) => d,
                Err(e) => {
                    self.on_error(&e);
                    continue;
                }
            };
            if d.truncated {
                Counters::bump(&self.registry.counters.malformed);
                continue;
            }
            // Read both clocks here, in the I/O layer; the wall clock only if the kernel gave
            // no timestamp.
            let recv_utime = d.kernel_utime.unwrap_or_else(utime_now);
            let now = Instant::now();
            let source = d.source.unwrap_or(UNKNOWN_SOURCE);
            let datagram = &buf[..d.len];
            peek_mode = wire::fragment_seqno(datagram).is_some();
            if skip.skip(datagram, source, |channel| self.registry.wants(channel)) {
                self.skipped.store(skip.skipped(), Ordering::Relaxed);
                continue;
            }
            let mut r = self
                .reassembler
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            let outcome = r.push(datagram, source, now);
            self.deliver(outcome, d.source, recv_utime);
        }
    }

    /// A receive failed: a timeout is the idle tick, anything else must not spin or kill us.
    fn on_error(&self, e: &io::Error) {
        if is_timeout(e) {
            // Idle: let partials whose missing fragments never came expire now rather than at
            // the next datagram.
            self.reassembler
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .expire(Instant::now());
        } else {
            // Unexpected (e.g. ENOMEM): don't spin, don't die; the next call may work.
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Peeks at the next datagram's header. An unwanted fragment (see `skip`) is discarded
    /// without its payload ever being copied out of the kernel; a new in-order fragment of a
    /// wanted message is received with one `recvmsg` whose iovec puts its payload straight
    /// into the reassembly buffer (no copy in user space). Everything else is left queued for
    /// the ordinary path.
    fn try_zero_copy(&self, fd: RawFd, skip: &mut SkipFilter) -> io::Result<Peeked> {
        let mut head = [0u8; MAX_HEADER_PART_LEN];
        let p = peek_datagram(fd, &mut head)?;
        let prefix = &head[..p.len.min(head.len())];
        let Ok(h) = wire::parse_fragment_header(prefix, p.len) else {
            return Ok(Peeked::NotFragment);
        };
        let source = p.source.unwrap_or(UNKNOWN_SOURCE);
        if skip.skip_header(&h, source, |channel| self.registry.wants(channel)) {
            // A zero-length receive dequeues the datagram; the kernel drops its bytes.
            recv_datagram(fd, &mut [])?;
            self.skipped.store(skip.skipped(), Ordering::Relaxed);
            return Ok(Peeked::Consumed);
        }
        let now = Instant::now();
        let mut r = self
            .reassembler
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let Some(landing) = r.landing(&h, source, now) else {
            return Ok(Peeked::Fragment);
        };
        let mut got = [0u8; MAX_HEADER_PART_LEN];
        let d = recv_parts(fd, &mut got[..h.header_len], landing, 0)?;
        if d.len != p.len || got[..h.header_len] != head[..h.header_len] || d.source != p.source {
            // Not the datagram we peeked at (impossible with one reader per socket): book
            // nothing, count it, go on.
            Counters::bump(&self.registry.counters.malformed);
            return Ok(Peeked::Consumed);
        }
        let recv_utime = d.kernel_utime.unwrap_or_else(utime_now);
        // SAFETY: recvmsg wrote all `p.len` = header_len + payload_len bytes, header_len into
        // `got`, so the `payload_len` after them filled the whole landing slice.
        match unsafe { r.commit_landed(&h, source, now) } {
            Some(outcome) => self.deliver(outcome, d.source, recv_utime),
            None => Counters::bump(&self.registry.counters.malformed),
        }
        Ok(Peeked::Consumed)
    }

    /// Hands a complete message to the subscriptions; counts what the transport refuses.
    fn deliver(&self, outcome: Outcome<'_>, source: Option<SocketAddr>, recv_utime: i64) {
        match outcome {
            Outcome::Complete {
                channel,
                payload,
                seqno,
            } => {
                // The parser already refuses long channels; this keeps the 63-byte rule local
                // to the transport regardless.
                if channel.len() > MAX_CHANNEL_LEN {
                    Counters::bump(&self.registry.counters.malformed);
                    return;
                }
                self.registry.dispatch(Incoming {
                    channel,
                    payload,
                    seqno,
                    source,
                    recv_utime,
                });
            }
            // Duplicates, inconsistent fragments and oversized messages are counted by the
            // reassembler's own stats; "malformed" is what a datagram proves on its own.
            Outcome::Dropped(DropReason::Malformed(_)) => {
                Counters::bump(&self.registry.counters.malformed);
            }
            Outcome::Pending | Outcome::Dropped(_) => {}
        }
    }
}

/// Stands in for a sender address the kernel did not report (never happens for IPv4 UDP).
const UNKNOWN_SOURCE: SocketAddr = SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0));

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}
