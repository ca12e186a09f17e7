//! The pure core of log reading: given a window of the file and how many bytes follow it, find
//! the next event or say what is needed to decide.
//!
//! A candidate is a sync word followed by a header that passes the official reader's checks
//! (`0 < channel_len < 1000`, `data_len >= 0`). A candidate that fails them is garbage: the scan
//! resumes one byte later, like `eventlog.c`. Beyond that:
//! - A candidate that ends exactly at EOF or right before another sync word is an event.
//! - A candidate followed by something else is still an event (garbage may follow a good event),
//!   *unless* a valid header starts inside its claimed span: then it is most likely an event cut
//!   short by a crash, followed by events appended later (liblcm restarts in append mode), and
//!   taking it whole would swallow them. It is then garbage and the scan resumes one byte later.
//! - A candidate whose claimed span runs past EOF is a possible truncated tail ([`Step::Tail`]);
//!   the reader keeps scanning after it and reports it only if no event follows. This decision
//!   needs the file length, not the bytes, so a lying `data_len` costs no memory.

use super::event::{EventHeader, HEADER_LEN, SYNC_WORD};

const SYNC: [u8; 4] = SYNC_WORD.to_be_bytes();

/// What the window holds at its start, after `skipped` bytes that can be discarded as garbage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// An event starts at `skipped`; the window holds all of it.
    Event {
        /// Garbage bytes before the event.
        skipped: usize,
        /// The event's checked header.
        header: EventHeader,
    },
    /// Undecided: the window must hold `need` bytes from `skipped` on (always satisfiable from
    /// the bytes that follow the window).
    NeedMore {
        /// Garbage bytes that can be dropped first.
        skipped: usize,
        /// Bytes the window must hold from `skipped` on before scanning again.
        need: u64,
    },
    /// A candidate at `skipped` claims more bytes than the file has left. The caller decides
    /// whether it is a truncated tail or garbage by scanning on from `skipped + 1`.
    Tail {
        /// Offset of the candidate event in the window.
        skipped: usize,
    },
    /// No sync word in the window and nothing follows it: all `skipped` bytes are garbage.
    End {
        /// The window's length: every byte of it is garbage.
        skipped: usize,
    },
}

/// Scans `window`; `file_left` is how many bytes of the file follow it (0 at EOF).
pub fn step(window: &[u8], file_left: u64) -> Step {
    let total = window.len() as u64 + file_left;
    let mut from = 0;
    loop {
        let Some(s) = find_sync(window, from) else {
            if file_left == 0 {
                return Step::End {
                    skipped: window.len(),
                };
            }
            // The last 3 bytes could be the start of a sync word.
            return Step::NeedMore {
                skipped: from.max(window.len().saturating_sub(3)),
                need: 4,
            };
        };
        if (s + HEADER_LEN) as u64 > total {
            return Step::Tail { skipped: s };
        }
        if s + HEADER_LEN > window.len() {
            return Step::NeedMore {
                skipped: s,
                need: HEADER_LEN as u64,
            };
        }
        let Some(header) = EventHeader::parse(&window[s..]) else {
            from = s + 1;
            continue;
        };
        let end = s as u64 + header.event_len();
        if end > total {
            return Step::Tail { skipped: s };
        }
        // To judge the candidate we need the 4 bytes after it (or EOF).
        let judge_end = (end + 4).min(total);
        if judge_end > window.len() as u64 {
            return Step::NeedMore {
                skipped: s,
                need: judge_end - s as u64,
            };
        }
        // `end <= window.len()` now, so it fits a usize.
        let end = end as usize;
        let terminated = end as u64 == total || window[end..].starts_with(&SYNC);
        if terminated || !has_header_within(window, s + 1, end) {
            return Step::Event { skipped: s, header };
        }
        from = s + 1;
    }
}

/// The first sync word at or after `from`.
fn find_sync(window: &[u8], from: usize) -> Option<usize> {
    window
        .get(from..)?
        .windows(4)
        .position(|w| w == SYNC)
        .map(|p| from + p)
}

/// Whether a valid header (fully inside `window`) starts anywhere in `from..to`.
pub(super) fn has_header_within(window: &[u8], from: usize, to: usize) -> bool {
    let mut at = from;
    while let Some(q) = find_sync(window, at) {
        if q >= to {
            return false;
        }
        if EventHeader::parse(&window[q..]).is_some() {
            return true;
        }
        at = q + 1;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(eventnum: i64, channel: &str, data: &[u8]) -> Vec<u8> {
        let h = EventHeader {
            eventnum,
            timestamp_us: 0,
            channel_len: channel.len(),
            data_len: data.len(),
        };
        let mut v = h.encode().to_vec();
        v.extend_from_slice(channel.as_bytes());
        v.extend_from_slice(data);
        v
    }

    #[test]
    fn finds_an_event_at_eof() {
        let e = event(3, "CH", b"abc");
        let Step::Event { skipped, header } = step(&e, 0) else {
            panic!("no event")
        };
        assert_eq!(skipped, 0);
        assert_eq!(header.eventnum, 3);
        assert_eq!(header.event_len(), e.len() as u64);
    }

    #[test]
    fn asks_for_more_before_judging() {
        let e = event(0, "CH", &[0; 100]);
        assert_eq!(
            step(&e[..10], 200),
            Step::NeedMore {
                skipped: 0,
                need: 28
            }
        );
        // Needs the whole event plus the 4 bytes after it.
        assert_eq!(
            step(&e[..40], 200),
            Step::NeedMore {
                skipped: 0,
                need: e.len() as u64 + 4
            }
        );
        // A partial sync word at the end of the window is kept.
        let mut g = vec![7u8; 10];
        g.extend_from_slice(&SYNC[..3]);
        assert_eq!(
            step(&g, 5),
            Step::NeedMore {
                skipped: 10,
                need: 4
            }
        );
        assert_eq!(step(&g, 0), Step::End { skipped: 13 });
    }

    #[test]
    fn lying_lengths() {
        let mut e = event(0, "CH", b"abc");
        // data_len past EOF: a possible truncated tail, decided from the length alone.
        e[24..28].copy_from_slice(&1_000_000i32.to_be_bytes());
        assert_eq!(step(&e, 0), Step::Tail { skipped: 0 });
        assert_eq!(step(&e[..30], 10), Step::Tail { skipped: 0 });
        // Insane header fields are garbage.
        e[24..28].copy_from_slice(&(-1i32).to_be_bytes());
        assert_eq!(step(&e, 0), Step::End { skipped: e.len() });
        e[20..24].copy_from_slice(&1000i32.to_be_bytes());
        e[24..28].copy_from_slice(&3i32.to_be_bytes());
        assert_eq!(step(&e, 0), Step::End { skipped: e.len() });
    }

    #[test]
    fn cut_short_event_followed_by_appended_events_is_garbage() {
        // An event claiming 50 data bytes, cut after 5 by a crash, then a new event appended.
        let mut cut = event(7, "A", &[1; 50]);
        cut.truncate(28 + 1 + 5);
        let next = event(0, "B", &[2; 60]);
        let mut file = cut.clone();
        file.extend_from_slice(&next);
        let Step::Event { skipped, header } = step(&file, 0) else {
            panic!("no event")
        };
        assert_eq!(skipped, cut.len());
        assert_eq!(header.eventnum, 0);
    }

    #[test]
    fn good_event_followed_by_garbage_is_kept() {
        let mut file = event(1, "A", b"payload");
        let len = file.len();
        file.extend_from_slice(b"garbage!garbage!");
        file.extend_from_slice(&event(2, "A", b"x"));
        assert!(matches!(step(&file, 0), Step::Event { skipped: 0, .. }));
        let Step::Event { skipped, header } = step(&file[len..], 0) else {
            panic!("no event")
        };
        assert_eq!((skipped, header.eventnum), (16, 2));
    }
}
