//! Skips reassembling fragmented messages that no subscription of this handle wants.
//!
//! Every process on a group receives every datagram, its own included (an echo server gets its
//! own echoes back). Reassembling a 1 MiB message nobody here subscribed to costs a 1 MiB
//! allocation and copy on the receive thread, delaying the messages that are wanted. The channel
//! is in fragment 0, which every known sender (liblcm, lcm.jar, us) sends first; when it names an
//! unwanted channel, fragment 0 and the rest of that (source, seqno) bypass the reassembler.
//! Pure: the caller passes the datagram, its source and the "is this channel wanted" test.

use std::collections::VecDeque;
use std::net::SocketAddr;

use crate::wire::{self, FragmentHeader};

/// Messages being skipped at once; beyond that the oldest is forgotten (its remaining fragments
/// then go to the reassembler, which expires them: correct, only slower).
const MAX_SKIPPED: usize = 64;

#[derive(Debug, Default)]
pub(crate) struct SkipFilter {
    /// (source, seqno, fragments still expected).
    skipping: VecDeque<(SocketAddr, u32, u16)>,
    skipped: u64,
}

impl SkipFilter {
    /// True if `d` belongs to an unwanted fragmented message and must not be reassembled.
    pub(crate) fn skip(
        &mut self,
        d: &[u8],
        source: SocketAddr,
        wanted: impl FnOnce(&str) -> bool,
    ) -> bool {
        match wire::parse_fragment_header(d, d.len()) {
            Ok(h) => self.skip_header(&h, source, wanted),
            Err(_) => false,
        }
    }

    /// [`SkipFilter::skip`] from a fragment's header alone (read with `MSG_PEEK`), so an
    /// unwanted fragment can be discarded without copying its payload out of the kernel.
    pub(crate) fn skip_header(
        &mut self,
        h: &FragmentHeader<'_>,
        source: SocketAddr,
        wanted: impl FnOnce(&str) -> bool,
    ) -> bool {
        let (seqno, n_fragments) = (h.seqno, h.n_fragments);
        let hit = if let Some(channel) = h.channel {
            if wanted(channel) {
                return false;
            }
            if n_fragments > 1 {
                if self.skipping.len() == MAX_SKIPPED {
                    self.skipping.pop_front();
                }
                self.skipping.push_back((source, seqno, n_fragments - 1));
            }
            true
        } else if let Some(i) = self
            .skipping
            .iter()
            .position(|&(s, q, _)| s == source && q == seqno)
        {
            let left = &mut self.skipping[i].2;
            *left -= 1;
            if *left == 0 {
                self.skipping.remove(i);
            }
            true
        } else {
            false
        };
        if hit {
            self.skipped += 1;
        }
        hit
    }

    /// Datagrams skipped so far.
    pub(crate) fn skipped(&self) -> u64 {
        self.skipped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{FrameOptions, frame};

    fn datagrams(channel: &str, len: usize, seqno: u32) -> Vec<Vec<u8>> {
        let payload = vec![7u8; len];
        let mut f = frame(channel, &payload, seqno, FrameOptions::liblcm()).unwrap();
        let mut out = Vec::new();
        let mut buf = Vec::new();
        while f.next_into(&mut buf) {
            out.push(buf.clone());
        }
        out
    }

    fn src(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn unwanted_fragmented_message_is_skipped_whole() {
        let mut f = SkipFilter::default();
        let d = datagrams("ECHO", 200_000, 5);
        assert_eq!(d.len(), 4);
        for x in &d {
            assert!(f.skip(x, src(1), |c| c == "WANTED"));
        }
        assert_eq!(f.skipped(), 4);
        assert!(f.skipping.is_empty());
    }

    #[test]
    fn wanted_short_and_other_senders_pass() {
        let mut f = SkipFilter::default();
        for x in &datagrams("WANTED", 200_000, 1) {
            assert!(!f.skip(x, src(1), |c| c == "WANTED"));
        }
        // Short messages always pass (they cost nothing to "reassemble").
        assert!(!f.skip(&datagrams("ECHO", 10, 2)[0], src(1), |_| false));
        // Same seqno from another sender is not confused with a skipped one.
        let echo = datagrams("ECHO", 200_000, 9);
        let wanted = datagrams("WANTED", 200_000, 9);
        assert!(f.skip(&echo[0], src(1), |c| c == "WANTED"));
        assert!(!f.skip(&wanted[0], src(2), |c| c == "WANTED"));
        assert!(!f.skip(&wanted[1], src(2), |c| c == "WANTED"));
        assert!(f.skip(&echo[1], src(1), |c| c == "WANTED"));
        // Garbage is left to the reassembler, which counts it.
        assert!(!f.skip(b"junk", src(1), |_| false));
    }

    #[test]
    fn memory_is_bounded() {
        let mut f = SkipFilter::default();
        for seqno in 0..1000 {
            assert!(f.skip(&datagrams("ECHO", 100_000, seqno)[0], src(1), |_| false));
        }
        assert_eq!(f.skipping.len(), MAX_SKIPPED);
    }
}
