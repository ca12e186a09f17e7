//! The receive thread: blocking `recvmsg` → skip filter → [`Reassembler`] → subscription
//! dispatch.
//!
//! This is the thin I/O layer around the pure reassembler, so it is the one place that reads
//! `Instant::now()` (for partial-message ageing). It runs on a plain std thread, so blocking
//! users need no async runtime; a stop flag checked every [`RECV_POLL`](super::sockets::RECV_POLL)
//! ends it after the handle is dropped.

use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use super::recvmsg::recv_datagram;
use super::skip::SkipFilter;
use crate::reassembly::{DropReason, Outcome, Reassembler};
use crate::subscription::registry::{Counters, Incoming, Registry};
use crate::subscription::wall_clock_utime;
use crate::wire::MAX_CHANNEL_LEN;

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

impl ReceiveLoop {
    pub(crate) fn run(self) {
        let mut buf = vec![0u8; RECV_BUF_BYTES];
        let mut skip = SkipFilter::default();
        let fd = self.socket.as_raw_fd();
        let unknown_source = SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0));
        while !self.stop.load(Ordering::Acquire) {
            let d = match recv_datagram(fd, &mut buf) {
                Ok(d) => d,
                Err(e) if is_timeout(&e) => {
                    // Idle: let partials whose missing fragments never came expire now rather
                    // than at the next datagram.
                    self.reassembler
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .expire(Instant::now());
                    continue;
                }
                Err(_) => {
                    // Unexpected (e.g. ENOMEM): don't spin, don't die; the next call may work.
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                }
            };
            if d.truncated {
                Counters::bump(&self.registry.counters.malformed);
                continue;
            }
            // Read both clocks here, in the I/O layer; the wall clock only if the kernel gave
            // no timestamp.
            let recv_utime = d.kernel_utime.unwrap_or_else(wall_clock_utime);
            let now = Instant::now();
            let source = d.source.unwrap_or(unknown_source);
            let datagram = &buf[..d.len];
            if skip.skip(datagram, source, |channel| self.registry.wants(channel)) {
                self.skipped.store(skip.skipped(), Ordering::Relaxed);
                continue;
            }
            let mut r = self
                .reassembler
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            match r.push(datagram, source, now) {
                Outcome::Complete {
                    channel,
                    payload,
                    seqno,
                } => {
                    // The parser already refuses long channels; this keeps the 63-byte rule
                    // local to the transport regardless.
                    if channel.len() > MAX_CHANNEL_LEN {
                        Counters::bump(&self.registry.counters.malformed);
                        continue;
                    }
                    self.registry.dispatch(Incoming {
                        channel,
                        payload,
                        seqno,
                        source: d.source,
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
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}
