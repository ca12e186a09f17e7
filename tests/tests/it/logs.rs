//! Log files against the official tools: lcm-logger records our traffic and our reader reads
//! it; the Python `lcm.EventLog` reads our writer's file and writes a file our reader reads;
//! lcm-logplayer replays our file to our subscriber.

use crate::support::{self, ChildGuard, PEER_TIMEOUT, hex, unhex};
use hsc_tests::payload::pattern;
use lcm::log::{LogEvent, LogReader, LogWriter};
use lcm::{Lcm, SubscribeOptions};
use serde_json::{Value, json};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// (channel, payload) pairs: empty, small, a fragmented 200 kB one, two channels interleaved.
fn traffic(prefix: &str) -> Vec<(String, Vec<u8>)> {
    let sizes = [0usize, 1, 100, 1000, 65_000, 200_000, 7, 0, 4096, 12];
    sizes
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let ch = if i % 3 == 0 { "A" } else { "B" };
            (format!("{prefix}_{ch}"), pattern(n, i as u8))
        })
        .collect()
}

fn read_all(path: &Path) -> (Vec<LogEvent>, Option<u64>) {
    let mut reader =
        LogReader::open(path).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let mut out = Vec::new();
    while let Some(ev) = reader
        .next_event()
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
    {
        out.push(ev);
    }
    (out, reader.stats().truncated_tail)
}

fn write_log(path: &Path, events: &[(i64, String, Vec<u8>)]) {
    let mut w = LogWriter::create(path).unwrap_or_else(|e| panic!("create log: {e}"));
    for (t, ch, data) in events {
        w.write_event(*t, ch, data)
            .unwrap_or_else(|e| panic!("write_event: {e}"));
    }
    w.flush().unwrap_or_else(|e| panic!("flush log: {e}"));
}

#[test]
fn official_logger_records_our_traffic() {
    let (_, url) = support::netns_url();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let file = dir.path().join("logger.lcmlog");
    let mut cmd = Command::new(support::lcm_tool("lcm-logger"));
    cmd.arg("-f")
        .arg("--flush-interval=50")
        .arg(format!("--lcm-url={url}&recv_buf_size=4194304"))
        .arg(&file);
    support::peer_env(&mut cmd);
    let mut logger = ChildGuard::spawn("lcm-logger", cmd);
    let ours = Lcm::new(&url).unwrap_or_else(|e| panic!("Lcm::new: {e}"));

    // lcm-logger prints nothing when ready; publish a warm-up message until it is on disk.
    let deadline = Instant::now() + PEER_TIMEOUT;
    loop {
        ours.publish("WARMUP", b"w")
            .unwrap_or_else(|e| panic!("publish: {e}"));
        std::thread::sleep(Duration::from_millis(100));
        if file.exists() && read_all(&file).0.iter().any(|e| e.channel == "WARMUP") {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "lcm-logger never logged the warm-up message; stderr:\n{}",
            logger.stderr()
        );
    }

    let sent = traffic("LOGGER");
    let start_us = support::wall_utime();
    for (ch, data) in &sent {
        ours.publish(ch, data)
            .unwrap_or_else(|e| panic!("publish: {e}"));
        std::thread::sleep(Duration::from_millis(10));
    }
    // lcm-logger's write thread flushes (every --flush-interval) only when it writes an event:
    // once traffic stops, the file of 1.5.3 stayed cut mid-event for 20 s, and in one run also
    // after the SIGINT exit. So keep it busy with FLUSH ticks until everything sent is on disk,
    // and only then stop it.
    let deadline = Instant::now() + PEER_TIMEOUT;
    loop {
        ours.publish("FLUSH", b"f")
            .unwrap_or_else(|e| panic!("publish: {e}"));
        let (events, truncated) = read_all(&file);
        let logged = events
            .iter()
            .filter(|e| e.channel.starts_with("LOGGER_"))
            .count();
        if truncated.is_none() && logged >= sent.len() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "lcm-logger logged {logged} of {} messages (truncated tail {truncated:?}); stderr:\n{}",
            sent.len(),
            logger.stderr()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    logger.interrupt();
    logger.wait_success(PEER_TIMEOUT);

    let (events, truncated) = read_all(&file);
    assert_eq!(
        truncated, None,
        "lcm-logger's file ends in a truncated event"
    );
    // lcm-logger numbers events itself, from 0, over everything it logged.
    let nums: Vec<i64> = events.iter().map(|e| e.eventnum).collect();
    assert_eq!(nums, (0..events.len() as i64).collect::<Vec<_>>());
    // lcm-logger stamps each event with its receive time.
    let end_us = support::wall_utime();
    for e in events.iter().filter(|e| e.channel.starts_with("LOGGER_")) {
        assert!(
            (start_us..=end_us).contains(&e.timestamp_us),
            "event {} timestamp {} outside the run [{start_us}, {end_us}]",
            e.eventnum,
            e.timestamp_us
        );
    }
    let got: Vec<(String, Vec<u8>)> = events
        .into_iter()
        .filter(|e| e.channel.starts_with("LOGGER_"))
        .map(|e| (e.channel, e.data))
        .collect();
    assert_eq!(got.len(), sent.len(), "events logged on LOGGER_*");
    for (i, (g, s)) in got.iter().zip(&sent).enumerate() {
        assert_eq!(g.0, s.0, "event {i}: channel");
        assert!(
            g.1 == s.1,
            "event {i} on {}: {} bytes logged, {} sent",
            s.0,
            g.1.len(),
            s.1.len()
        );
    }
}

/// Events with non-monotone timestamps (the format does not require order), an empty payload
/// and a long channel.
fn our_events() -> Vec<(i64, String, Vec<u8>)> {
    let mut events: Vec<(i64, String, Vec<u8>)> = traffic("MINE")
        .into_iter()
        .enumerate()
        .map(|(i, (ch, data))| (1_700_000_000_000_000 + (i as i64) * 1000, ch, data))
        .collect();
    events.push((5, "X".repeat(200), Vec::new()));
    events.push((3, "ü€".into(), vec![0xed, 0xa1, 0xda, 0x01])); // the sync word as data
    events.push((i64::MAX, "Z".into(), pattern(70_000, 3)));
    events
}

#[test]
fn python_eventlog_reads_our_file_completely() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let file = dir.path().join("ours.lcmlog");
    let events = our_events();
    write_log(&file, &events);

    let mut cmd = support::python_command("log_peer.py");
    cmd.arg("read").arg(&file);
    let out = support::run_to_completion("log_peer.py read", cmd, PEER_TIMEOUT);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.last(), Some(&"END"), "log_peer.py did not finish");
    assert_eq!(lines.len() - 1, events.len(), "events read by lcm.EventLog");
    for (i, (line, (t, ch, data))) in lines.iter().zip(&events).enumerate() {
        let v: Value = serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("bad line from log_peer.py ({e}): {line:.200}"));
        assert_eq!(v["eventnum"], json!(i), "event {i}: eventnum");
        assert_eq!(v["timestamp"], json!(t), "event {i}: timestamp");
        assert_eq!(v["channel"], json!(ch), "event {i}: channel");
        assert!(
            unhex(v["data"].as_str().unwrap_or_default()) == *data,
            "event {i}: data differs ({} bytes sent)",
            data.len()
        );
    }
}

#[test]
fn we_read_a_file_python_eventlog_wrote() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let file = dir.path().join("python.lcmlog");
    let events = our_events();
    let mut peer = {
        let mut cmd = support::python_command("log_peer.py");
        cmd.arg("write").arg(&file);
        ChildGuard::spawn("log_peer.py write", cmd)
    };
    for (t, ch, data) in &events {
        peer.send_line(&json!({"timestamp": t, "channel": ch, "data": hex(data)}).to_string());
    }
    peer.close_stdin();
    peer.expect_line("END", PEER_TIMEOUT);
    peer.wait_success(PEER_TIMEOUT);

    let (got, truncated) = read_all(&file);
    assert_eq!(truncated, None);
    assert_eq!(got.len(), events.len());
    for (i, (g, (t, ch, data))) in got.iter().zip(&events).enumerate() {
        assert_eq!(
            (g.eventnum, g.timestamp_us, &g.channel),
            (i as i64, *t, ch),
            "event {i}"
        );
        assert!(g.data == *data, "event {i}: data");
    }

    // Seeking in the official file lands on the first event at or after the target among the
    // monotone prefix (events 0..10 are 1 ms apart).
    let mut reader = LogReader::open(&file).unwrap_or_else(|e| panic!("open: {e}"));
    reader
        .seek_to_timestamp(events[4].0 - 500)
        .unwrap_or_else(|e| panic!("seek: {e}"));
    let ev = reader.next_event().ok().flatten();
    assert_eq!(ev.map(|e| e.eventnum), Some(4), "seek_to_timestamp");
}

#[test]
fn official_logplayer_replays_our_file() {
    let (_, url) = support::netns_url();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let file = dir.path().join("replay.lcmlog");
    // 2 ms apart so the player paces them; the 200 kB message is fragmented on replay.
    let events: Vec<(i64, String, Vec<u8>)> = traffic("PLAY")
        .into_iter()
        .enumerate()
        .map(|(i, (ch, data))| (1_000_000 + (i as i64) * 2000, ch, data))
        .collect();
    write_log(&file, &events);

    let ours = Lcm::new(&url).unwrap_or_else(|e| panic!("Lcm::new: {e}"));
    let sub = ours
        .subscribe("PLAY_.*", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let mut cmd = Command::new(support::lcm_tool("lcm-logplayer"));
    cmd.arg(format!("--lcm-url={url}")).arg(&file);
    support::peer_env(&mut cmd);
    let mut player = ChildGuard::spawn("lcm-logplayer", cmd);

    let mut got = Vec::new();
    let deadline = Instant::now() + PEER_TIMEOUT;
    while got.len() < events.len() && Instant::now() < deadline {
        if let Ok(Some(m)) = sub.recv_timeout(Duration::from_millis(100)) {
            got.push(m);
        }
    }
    player.wait_success(PEER_TIMEOUT);
    assert_eq!(
        got.len(),
        events.len(),
        "replayed messages received; stderr of lcm-logplayer:\n{}",
        player.stderr()
    );
    for (i, (m, (_, ch, data))) in got.iter().zip(&events).enumerate() {
        assert_eq!(&m.channel, ch, "message {i}: channel");
        assert!(
            m.data == *data,
            "message {i}: {} bytes, {} logged",
            m.data.len(),
            data.len()
        );
    }
}
