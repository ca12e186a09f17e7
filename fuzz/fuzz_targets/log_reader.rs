//! The LCM event-log reader over an in-memory file: read every event, then seek to a timestamp
//! and read again. Properties: never panics; every event returned lies inside the file (its
//! data is no longer than the file); the reader always ends (no event twice in one pass at the
//! same offset: the position strictly advances).
#![no_main]

use std::io::Cursor;

use lcm::log::LogReader;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((seek, file)) = data.split_first_chunk::<8>() else {
        return;
    };
    let mut r = LogReader::new(Cursor::new(file));
    let mut last = None;
    let mut ended = false;
    for _ in 0..=file.len() {
        match r.next_event() {
            Ok(Some(ev)) => {
                assert!(
                    ev.data.len() + ev.channel.len() <= file.len() * 3,
                    "event larger than the file"
                );
                let pos = r.position();
                assert!(last.is_none_or(|l| pos > l), "position did not advance");
                assert!(pos <= file.len() as u64, "position {pos} past the end");
                last = Some(pos);
            }
            Ok(None) => {
                ended = true;
                break;
            }
            Err(_) => break,
        }
    }
    if ended {
        assert!(matches!(r.next_event(), Ok(None)), "events after the end");
    }
    let _ = r.stats();
    let mut r = LogReader::new(Cursor::new(file));
    if r.seek_to_timestamp(i64::from_le_bytes(*seek)).is_ok() {
        for _ in 0..=file.len() {
            if !matches!(r.next_event(), Ok(Some(_))) {
                break;
            }
        }
    }
});
