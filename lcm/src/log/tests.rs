use super::*;
use proptest::prelude::*;
use std::io::Cursor;

type Ev = (i64, String, Vec<u8>);

fn write_all(events: &[Ev]) -> (Vec<u8>, Vec<u64>) {
    let mut w = LogWriter::new(Vec::new());
    let mut offsets = Vec::new();
    for (i, (ts, ch, data)) in events.iter().enumerate() {
        offsets.push(w.bytes_written());
        assert_eq!(w.write_event(*ts, ch, data).expect("write"), i as i64);
    }
    assert_eq!(w.events_written(), events.len() as u64);
    let written = w.bytes_written();
    let bytes = w.into_inner().expect("into_inner");
    assert_eq!(bytes.len() as u64, written);
    (bytes, offsets)
}

fn read_all(bytes: &[u8]) -> (Vec<LogEvent>, LogReadStats) {
    let mut r = LogReader::new(Cursor::new(bytes));
    let events: Vec<LogEvent> = r.by_ref().map(|e| e.expect("read")).collect();
    // Reading past the end stays at the end.
    assert!(r.next_event().expect("read").is_none());
    (events, r.stats().clone())
}

/// The borrowing reader, with a tiny read chunk and with the bulk one.
fn read_all_ref(bytes: &[u8], chunk: usize) -> (Vec<LogEvent>, LogReadStats) {
    let mut r = LogReader::new(Cursor::new(bytes));
    r.set_chunk(chunk);
    let mut events = Vec::new();
    while let Some(e) = r.next_event_ref().expect("read") {
        events.push(e.to_owned_event());
    }
    assert!(r.next_event_ref().expect("read").is_none());
    (events, r.stats().clone())
}

fn ev(eventnum: i64, (ts, ch, data): &Ev) -> LogEvent {
    LogEvent {
        eventnum,
        timestamp_us: *ts,
        channel: ch.clone(),
        data: data.clone(),
    }
}

fn arb_event() -> impl Strategy<Value = Ev> {
    (
        any::<i64>(),
        prop_oneof![
            "[A-Za-z0-9_./]{1,40}",
            Just("C".repeat(999)),
            Just("ü€".to_string())
        ],
        prop_oneof![
            Just(Vec::new()),
            proptest::collection::vec(any::<u8>(), 0..3000)
        ],
    )
}

#[test]
fn spec_example_layout_byte_exact() {
    let ts = 0x0006_629a_68a8_c011;
    let events: Vec<Ev> = vec![
        (ts, "SAMPLE".into(), vec![0x24; 0x66]),
        (ts + 1, "SAMPLE2".into(), vec![1; 100]),
        (ts + 2, "SAMPLE".into(), vec![2; 14]),
        (ts + 3, "EMPTY".into(), Vec::new()),
    ];
    let (bytes, offsets) = write_all(&events);
    assert_eq!(offsets, vec![0, 136, 271, 319]);
    assert_eq!(bytes.len(), 319 + 28 + 5);
    let head: Vec<u8> = [
        &[0xED, 0xA1, 0xDA, 0x01][..],
        &[0; 8],
        &[0x00, 0x06, 0x62, 0x9a, 0x68, 0xa8, 0xc0, 0x11],
        &[0, 0, 0, 6],
        &[0, 0, 0, 0x66],
        b"SAMPLE",
    ]
    .concat();
    assert_eq!(&bytes[..34], &head[..]);
    assert_eq!(
        &bytes[136..148],
        &[0xED, 0xA1, 0xDA, 0x01, 0, 0, 0, 0, 0, 0, 0, 1]
    );
    // The empty event: data_len 0, nothing after the channel.
    assert_eq!(&bytes[319 + 24..319 + 28], &[0, 0, 0, 0]);
    assert_eq!(&bytes[319 + 28..], b"EMPTY");

    let (read, stats) = read_all(&bytes);
    let want: Vec<LogEvent> = events
        .iter()
        .enumerate()
        .map(|(i, e)| ev(i as i64, e))
        .collect();
    assert_eq!(read, want);
    assert_eq!(
        stats,
        LogReadStats {
            events: 4,
            ..LogReadStats::default()
        }
    );
}

#[test]
fn reader_starts_at_offset_zero_whatever_the_position() {
    let (bytes, _) = write_all(&[
        (1, "A".into(), b"x".to_vec()),
        (2, "B".into(), b"y".to_vec()),
    ]);
    let mut c = Cursor::new(bytes);
    c.set_position(17);
    let got: Vec<String> = LogReader::new(c)
        .map(|e| e.expect("read").channel)
        .collect();
    assert_eq!(got, vec!["A", "B"]);
}

/// A reader whose reads fail after `ok_bytes`.
struct Failing {
    inner: Cursor<Vec<u8>>,
    ok_bytes: u64,
}

impl std::io::Read for Failing {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.inner.position() >= self.ok_bytes {
            return Err(std::io::Error::other("disk on fire"));
        }
        let room = (self.ok_bytes - self.inner.position()) as usize;
        let n = buf.len().min(room);
        self.inner.read(&mut buf[..n])
    }
}

impl std::io::Seek for Failing {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(to)
    }
}

#[test]
fn io_errors_surface_and_end_iteration() {
    let events: Vec<Ev> = (0..50)
        .map(|i| (i, "IO".to_string(), vec![1; 5000]))
        .collect();
    let (bytes, _) = write_all(&events);
    let r = LogReader::new(Failing {
        inner: Cursor::new(bytes),
        ok_bytes: 100_000,
    });
    let items: Vec<Result<LogEvent, LogError>> = r.collect();
    let errors = items.iter().filter(|i| i.is_err()).count();
    assert_eq!(errors, 1, "one error, then the iterator ends");
    assert!(matches!(items.last(), Some(Err(LogError::Io(_)))));
    assert!(items.len() > 1, "events before the failure are returned");
}

#[test]
fn writer_rejects_what_the_official_reader_would_not_read() {
    let mut w = LogWriter::new(Vec::new());
    assert!(matches!(
        w.write_event(0, "", b"x"),
        Err(LogError::EmptyChannel)
    ));
    let long = "c".repeat(1000);
    assert!(matches!(
        w.write_event(0, &long, b"x"),
        Err(LogError::ChannelTooLong { len: 1000 })
    ));
    assert_eq!(w.bytes_written(), 0);
    assert_eq!(
        w.write_event(0, &long[..999], b"x").expect("999 is fine"),
        0
    );
    assert_eq!(w.into_inner().expect("inner").len(), 28 + 999 + 1);
}

#[test]
fn append_restarts_eventnums_like_liblcm() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("a.lcmlog");
    let mut w = LogWriter::create(&path).expect("create");
    for i in 0..3 {
        w.write_event(i, "A", &[i as u8]).expect("write");
    }
    w.sync().expect("sync");
    drop(w);
    let mut w = LogWriter::append(&path).expect("append");
    assert_eq!(w.write_event(10, "B", b"").expect("write"), 0);
    assert_eq!(w.write_event(11, "B", b"zz").expect("write"), 1);
    w.flush().expect("flush");
    drop(w);
    let got: Vec<(i64, i64)> = LogReader::open(&path)
        .expect("open")
        .map(|e| e.map(|e| (e.eventnum, e.timestamp_us)))
        .collect::<Result<_, _>>()
        .expect("read");
    assert_eq!(got, vec![(0, 0), (1, 1), (2, 2), (0, 10), (1, 11)]);
}

#[test]
fn invalid_headers_are_garbage() {
    let events: Vec<Ev> = vec![
        (1, "A".into(), b"one".to_vec()),
        (2, "B".into(), b"two".to_vec()),
    ];
    let (good, offsets) = write_all(&events);
    let mut bytes = Vec::new();
    // A sync word with channel_len 0, then one with data_len -1, then the real events.
    for (c, d) in [(0i32, 3i32), (1000, 3), (1, -1)] {
        bytes.extend_from_slice(&SYNC_WORD.to_be_bytes());
        bytes.extend_from_slice(&[0; 16]);
        bytes.extend_from_slice(&c.to_be_bytes());
        bytes.extend_from_slice(&d.to_be_bytes());
    }
    let junk = bytes.len();
    bytes.extend_from_slice(&good);
    let (read, stats) = read_all(&bytes);
    assert_eq!(read.len(), 2);
    assert_eq!(stats.skipped_bytes, junk as u64);
    assert_eq!(stats.resyncs, 1);
    assert_eq!(offsets.len(), 2);
}

#[test]
fn truncated_tail_is_reported_and_earlier_events_returned() {
    let events: Vec<Ev> = (0..5)
        .map(|i| (i, "T".to_string(), vec![i as u8; 50]))
        .collect();
    let (bytes, offsets) = write_all(&events);
    let last = offsets[4] as usize;
    for cut in [last + 4, last + 10, last + 28, last + 29, bytes.len() - 1] {
        let (read, stats) = read_all(&bytes[..cut]);
        assert_eq!(read.len(), 4, "cut at {cut}");
        assert_eq!(read[3].data, vec![3; 50]);
        assert_eq!(stats.truncated_tail, Some(last as u64), "cut at {cut}");
        assert_eq!(stats.skipped_bytes, 0, "cut at {cut}");
    }
}

#[test]
fn lying_data_len_at_eof_allocates_nothing() {
    let (mut bytes, _) = write_all(&[(5, "OK".into(), b"fine".to_vec())]);
    let at = bytes.len() as u64;
    bytes.extend_from_slice(&SYNC_WORD.to_be_bytes());
    bytes.extend_from_slice(&[0; 16]);
    bytes.extend_from_slice(&1i32.to_be_bytes());
    bytes.extend_from_slice(&i32::MAX.to_be_bytes());
    bytes.extend_from_slice(b"Xten bytes");
    let mut r = LogReader::new(Cursor::new(&bytes));
    assert_eq!(
        r.next_event().expect("read").map(|e| e.data),
        Some(b"fine".to_vec())
    );
    assert!(r.next_event().expect("read").is_none());
    assert_eq!(r.stats().truncated_tail, Some(at));
    assert!(r.buffer_capacity() < 1 << 20, "{}", r.buffer_capacity());
}

#[test]
fn event_cut_short_then_appended_events_are_found() {
    // A logger crashed mid-event and was restarted in append mode. With 2 appended events the
    // cut event's claimed span runs past EOF; with 8 it ends inside the appended events.
    for appended in [2, 8] {
        let (first, _) = write_all(&[(1, "A".into(), vec![1; 40]), (2, "A".into(), vec![2; 400])]);
        let cut = first.len() - 300;
        let later: Vec<Ev> = (0..appended)
            .map(|i| (10 + i, "B".into(), vec![3; 100]))
            .collect();
        let (second, _) = write_all(&later);
        let bytes = [&first[..cut], &second[..]].concat();
        let (read, stats) = read_all(&bytes);
        let got: Vec<(i64, i64)> = read.iter().map(|e| (e.eventnum, e.timestamp_us)).collect();
        let mut want = vec![(0, 1)];
        want.extend((0..appended).map(|i| (i, 10 + i)));
        assert_eq!(got, want, "{appended} appended");
        assert_eq!(stats.skipped_bytes, (cut - (28 + 1 + 40)) as u64);
        assert_eq!(stats.resyncs, 1);
        assert_eq!(stats.truncated_tail, None);
    }
}

#[test]
fn big_events_stream_through_a_small_window() {
    let events: Vec<Ev> = (0..3)
        .map(|i| (i, "BIG".to_string(), vec![i as u8; 300_000]))
        .collect();
    let (bytes, _) = write_all(&events);
    let (read, stats) = read_all(&bytes);
    assert_eq!(read.len(), 3);
    assert!(read.iter().zip(&events).all(|(r, e)| r.data == e.2));
    assert_eq!(stats.skipped_bytes, 0);
}

#[test]
fn corrupt_data_len_mid_file_is_rejected_without_reading_its_span() {
    let events: Vec<Ev> = (0..120)
        .map(|i| (i, "E".to_string(), vec![i as u8; 100_000]))
        .collect();
    let (bytes, offsets) = write_all(&events);
    // A stray header before event 10 whose 5 MiB span ends inside event ~62's data.
    let at = offsets[10] as usize;
    let mut stray = SYNC_WORD.to_be_bytes().to_vec();
    stray.extend_from_slice(&[0; 16]);
    stray.extend_from_slice(&1i32.to_be_bytes());
    stray.extend_from_slice(&(5i32 << 20).to_be_bytes());
    stray.push(b'G');
    let file = [&bytes[..at], &stray[..], &bytes[at..]].concat();
    let mut r = LogReader::new(Cursor::new(&file));
    let mut n = 0;
    while let Some(e) = r.next_event().expect("read") {
        assert_eq!(e.eventnum, n);
        n += 1;
    }
    assert_eq!(n, 120);
    assert_eq!(r.stats().skipped_bytes, stray.len() as u64);
    assert!(r.buffer_capacity() < 2 << 20, "{}", r.buffer_capacity());
}

#[test]
fn large_events_pass_the_precheck() {
    // 3 MiB events: one before another event, one followed by garbage, one at EOF.
    let big: Vec<Ev> = (0..2)
        .map(|i| (i, "L".to_string(), vec![7; 3 << 20]))
        .collect();
    let (bytes, offsets) = write_all(&big);
    let garbage = vec![0x55; 1000];
    let file = [
        &bytes[..offsets[1] as usize],
        &garbage[..],
        &bytes[offsets[1] as usize..],
    ]
    .concat();
    let (read, stats) = read_all(&file);
    assert_eq!(read.len(), 2);
    assert!(read.iter().all(|e| e.data.len() == 3 << 20));
    assert_eq!(stats.skipped_bytes, 1000);
}

/// Monotone (non-decreasing) timestamps with assorted event sizes.
fn timeline(n: usize, seed: u64) -> Vec<Ev> {
    let mut x = seed | 1;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut ts = 1_000;
    (0..n)
        .map(|_| {
            ts += (next() % 3) as i64 * 10; // repeats included
            let len = (next() % 5000) as usize;
            (ts, "S".to_string(), vec![0xED; len])
        })
        .collect()
}

#[test]
fn seek_to_timestamp_lands_on_first_event_at_or_after() {
    let events = timeline(300, 7);
    let (bytes, _) = write_all(&events);
    let mut r = LogReader::new(Cursor::new(&bytes));
    let first_ts = events[0].0;
    let last_ts = events[events.len() - 1].0;
    for target in (first_ts - 25..=last_ts + 25).step_by(5) {
        r.seek_to_timestamp(target).expect("seek");
        let want = events.iter().position(|e| e.0 >= target);
        let got = r.next_event().expect("read");
        match want {
            Some(i) => {
                let got = got.expect("an event");
                assert_eq!(
                    (got.eventnum, got.timestamp_us),
                    (i as i64, events[i].0),
                    "{target}"
                );
            }
            None => assert!(got.is_none(), "{target}"),
        }
    }
    // Before all: the first event; and reading continues sequentially from there.
    r.seek_to_timestamp(i64::MIN).expect("seek");
    assert_eq!(r.by_ref().count(), events.len());
    // After all: the end.
    r.seek_to_timestamp(i64::MAX).expect("seek");
    assert!(r.next_event().expect("read").is_none());
}

#[test]
fn seek_on_empty_and_tailed_files() {
    let mut r = LogReader::new(Cursor::new(Vec::new()));
    r.seek_to_timestamp(0).expect("seek");
    assert!(r.next_event().expect("read").is_none());

    let events = timeline(20, 3);
    let (bytes, offsets) = write_all(&events);
    let cut = &bytes[..offsets[19] as usize + 30];
    let mut r = LogReader::new(Cursor::new(cut));
    r.seek_to_timestamp(events[19].0 + 1).expect("seek");
    assert!(r.next_event().expect("read").is_none());
    assert_eq!(r.stats().truncated_tail, Some(offsets[19]));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn write_read_identity(events in proptest::collection::vec(arb_event(), 0..30)) {
        let (bytes, _) = write_all(&events);
        let (read, stats) = read_all(&bytes);
        let want: Vec<LogEvent> = events.iter().enumerate().map(|(i, e)| ev(i as i64, e)).collect();
        prop_assert_eq!(read, want);
        prop_assert_eq!(stats.skipped_bytes, 0);
        prop_assert_eq!(stats.truncated_tail, None);
    }

    /// Garbage before, between and after events is skipped and counted exactly.
    #[test]
    fn garbage_between_events_is_resynced(
        events in proptest::collection::vec(arb_event(), 1..15),
        junk in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..200), 16),
    ) {
        let (bytes, offsets) = write_all(&events);
        let mut bounds: Vec<usize> = offsets.iter().map(|&o| o as usize).collect();
        bounds.push(bytes.len());
        let mut file = Vec::new();
        let mut runs = 0;
        let mut total = 0;
        for i in 0..events.len() {
            // Garbage must not itself contain a sync word (it would be a candidate event).
            let g: Vec<u8> = junk[i].iter().map(|&b| if b == 0xED { 0 } else { b }).collect();
            file.extend_from_slice(&g);
            runs += usize::from(!g.is_empty());
            total += g.len();
            file.extend_from_slice(&bytes[bounds[i]..bounds[i + 1]]);
        }
        let tail: Vec<u8> = junk[15].iter().map(|&b| if b == 0xED { 0 } else { b }).collect();
        runs += usize::from(!tail.is_empty());
        total += tail.len();
        file.extend_from_slice(&tail);

        let (read, stats) = read_all(&file);
        let want: Vec<LogEvent> = events.iter().enumerate().map(|(i, e)| ev(i as i64, e)).collect();
        for chunk in [7, BULK_CHUNK] {
            prop_assert_eq!(read_all_ref(&file, chunk), (want.clone(), stats.clone()));
        }
        prop_assert_eq!(read, want);
        prop_assert_eq!(stats.skipped_bytes, total as u64);
        prop_assert_eq!(stats.resyncs, runs as u64);
        prop_assert_eq!(stats.truncated_tail, None);
    }

    /// Any bytes at all: reading never panics or errors and never returns more events than the
    /// file could hold.
    #[test]
    fn arbitrary_bytes_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..400), at in 0usize..400) {
        // Plant a sync word so the header paths run, not only the scan.
        if bytes.len() >= 4 {
            let at = at % (bytes.len() - 3);
            bytes[at..at + 4].copy_from_slice(&SYNC_WORD.to_be_bytes());
        }
        let mut r = LogReader::new(Cursor::new(&bytes));
        let mut n = 0;
        let mut owned = Vec::new();
        while let Some(e) = r.next_event().expect("no I/O errors on a Cursor") {
            n += 1;
            owned.push(e);
        }
        prop_assert!(n * 29 <= bytes.len());
        for chunk in [5, BULK_CHUNK] {
            prop_assert_eq!(read_all_ref(&bytes, chunk), (owned.clone(), r.stats().clone()));
        }
        let _ = r.seek_to_timestamp(0);
    }
}
