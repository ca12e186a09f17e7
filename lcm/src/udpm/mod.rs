//! The `udpm://` transport, wire-compatible with liblcm 1.5.3 and lcm.jar.
//!
//! - `sockets`: socket creation with liblcm's options.
//! - `recvmsg`: one receive with the kernel timestamp.
//! - `receiver`: the receive thread feeding the reassembler and the subscriptions.
//! - `skip`: bypasses reassembly of fragmented messages no subscription wants.
//!
//! Sending happens on the caller's thread under one lock, which makes the per-sender sequence
//! number (+1 per message, short or fragmented, wrapping, starting at 0 — exactly liblcm) and the
//! back-to-back order of a message's fragments atomic. Each datagram leaves with one `sendmsg`
//! whose iovec is the header (on the stack) and the caller's payload slice, so the payload is
//! never copied in user space (the kernel's copy into its buffer is the only one, as in liblcm).
//!
//! Unlike liblcm we never publish `LCM_SELF_TEST` when the receive side starts (it burns
//! sequence numbers and every other listener sees it); a received `LCM_SELF_TEST` from a liblcm
//! peer is an ordinary channel, delivered to whoever subscribes to it.

mod receiver;
mod recvmsg;
mod skip;
mod sockets;

use std::io::IoSlice;
use std::net::{SocketAddrV4, UdpSocket};
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use crate::handle::{Error, PublishError};
use crate::reassembly::{Reassembler, ReassemblerConfig, ReassemblyStats};
use crate::subscription::registry::Registry;
use crate::url::UdpmConfig;
use crate::wire::{self, FrameOptions, HeaderBuf};
use socket2::{SockAddr, SockRef};

#[derive(Debug)]
struct SendState {
    seqno: u32,
}

#[derive(Debug)]
struct ReceiverHandle {
    reassembler: Arc<Mutex<Reassembler>>,
    stop: Arc<AtomicBool>,
    skipped: Arc<AtomicU64>,
    /// What the kernel granted for SO_RCVBUF (Linux reports twice the usable size).
    granted_recv_buf: usize,
}

#[derive(Debug)]
pub(crate) struct UdpmTransport {
    cfg: UdpmConfig,
    dest: SockAddr,
    socket: UdpSocket,
    send: Mutex<SendState>,
    receiver: Mutex<Option<ReceiverHandle>>,
}

impl UdpmTransport {
    pub(crate) fn new(cfg: UdpmConfig) -> Result<Self, Error> {
        Ok(Self {
            cfg,
            dest: SockAddr::from(SocketAddrV4::new(cfg.group, cfg.port)),
            socket: sockets::send_socket(&cfg)?,
            send: Mutex::new(SendState { seqno: 0 }),
            receiver: Mutex::new(None),
        })
    }

    pub(crate) fn publish(
        &self,
        channel: &str,
        payload: &[u8],
        opts: FrameOptions,
    ) -> Result<(), PublishError> {
        let mut guard = self.send.lock().unwrap_or_else(PoisonError::into_inner);
        let SendState { seqno } = &mut *guard;
        let mut frames = wire::frame(channel, payload, *seqno, opts)?;
        // The number is used up once framing succeeded, even if a send then fails, as in liblcm.
        *seqno = seqno.wrapping_add(1);
        let socket = SockRef::from(&self.socket);
        let mut header = HeaderBuf::default();
        while let Some(body) = frames.next_parts(&mut header) {
            let parts = [IoSlice::new(header.as_slice()), IoSlice::new(body)];
            let want = header.as_slice().len() + body.len();
            let sent = socket.send_to_vectored(&parts, &self.dest)?;
            if sent != want {
                // UDP sends a datagram whole or not at all; anything else is a kernel surprise
                // that must not pass for success.
                return Err(
                    std::io::Error::other(format!("sendmsg sent {sent} of {want} bytes")).into(),
                );
            }
        }
        Ok(())
    }

    /// Opens the receive socket and starts its thread on the first call; later calls are free.
    pub(crate) fn ensure_receiver(&self, registry: &Arc<Registry>) -> Result<(), Error> {
        let mut slot = self.receiver.lock().unwrap_or_else(PoisonError::into_inner);
        if slot.is_some() {
            return Ok(());
        }
        let (socket, granted_recv_buf) = sockets::recv_socket(&self.cfg)?;
        let reassembler = Arc::new(Mutex::new(Reassembler::new(ReassemblerConfig::default())));
        let stop = Arc::new(AtomicBool::new(false));
        let skipped = Arc::new(AtomicU64::new(0));
        let lp = receiver::ReceiveLoop {
            skipped: Arc::clone(&skipped),
            socket,
            registry: Arc::clone(registry),
            reassembler: Arc::clone(&reassembler),
            stop: Arc::clone(&stop),
        };
        std::thread::Builder::new()
            .name(format!("lcm-udpm-rx:{}", self.cfg.port))
            .spawn(move || {
                // Should the loop ever panic, end the subscriptions (they report Closed) instead
                // of leaving consumers waiting forever on a dead thread.
                let registry = Arc::clone(&lp.registry);
                if panic::catch_unwind(AssertUnwindSafe(|| lp.run())).is_err() {
                    registry.close();
                }
            })
            .map_err(Error::io("spawning the receive thread"))?;
        *slot = Some(ReceiverHandle {
            reassembler,
            stop,
            skipped,
            granted_recv_buf,
        });
        Ok(())
    }

    pub(crate) fn reassembly_stats(&self) -> Option<ReassemblyStats> {
        let slot = self.receiver.lock().unwrap_or_else(PoisonError::into_inner);
        slot.as_ref().map(|h| {
            h.reassembler
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .stats()
                .clone()
        })
    }

    /// Fragments skipped because no subscription wanted their message.
    pub(crate) fn skipped_fragments(&self) -> u64 {
        let slot = self.receiver.lock().unwrap_or_else(PoisonError::into_inner);
        slot.as_ref()
            .map_or(0, |h| h.skipped.load(Ordering::Relaxed))
    }

    /// SO_RCVBUF as granted by the kernel, once the receive socket exists.
    pub(crate) fn granted_recv_buf(&self) -> Option<usize> {
        let slot = self.receiver.lock().unwrap_or_else(PoisonError::into_inner);
        slot.as_ref().map(|h| h.granted_recv_buf)
    }
}

impl Drop for UdpmTransport {
    fn drop(&mut self) {
        // The thread notices within RECV_POLL and exits, closing its socket; we don't join, so
        // dropping a handle never blocks.
        let slot = self
            .receiver
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner);
        if let Some(h) = slot.as_ref() {
            h.stop.store(true, Ordering::Release);
        }
    }
}
