//! `hsc-log` end to end, against the official LCM tools: the built binary, real UDP multicast
//! inside a private network namespace (`HSC_NETNS=1`, ttl=0, one port per test), the official
//! Python module, lcm-gen, lcm-logger and lcm-logplayer (`HSC_LCM_PYTHON`, `HSC_LCM_BIN`).
//!
//! Run: `scripts/test`, or by hand (see tools/docs/hsc-log.md):
//! `HSC_NETNS=1 HSC_LCM_PYTHON=/tmp/lcmvenv/bin/python HSC_LCM_BIN=/tmp/lcmvenv/bin unshare -n
//!  bash -c 'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo
//!  && cargo test -p hsc-tools --test it hsc_log:: --offline'`

use crate::support::{bus_url as url, check, require_netns as netns, serial};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use lcm::log::{LogEvent, LogReader, LogWriter};
use lcm::{Lcm, SubscribeOptions};
use serde_json::Value as Json;

const HSC_LOG: &str = env!("CARGO_BIN_EXE_hsc-log");

fn env_path(var: &str) -> PathBuf {
    match std::env::var_os(var) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => panic!(
            "{var} is not set: the official LCM peer is required (scripts/test sets it; by hand \
             export HSC_LCM_PYTHON=/tmp/lcmvenv/bin/python HSC_LCM_BIN=/tmp/lcmvenv/bin)"
        ),
    }
}

fn python() -> PathBuf {
    env_path("HSC_LCM_PYTHON")
}

fn official(tool: &str) -> PathBuf {
    let p = env_path("HSC_LCM_BIN").join(tool);
    assert!(p.exists(), "official {tool} not found at {}", p.display());
    p
}

/// Runs a Python script with the official module (and `pythonpath` for generated types).
fn run_py(script: &str, args: &[&str], pythonpath: Option<&Path>) -> String {
    let mut cmd = Command::new(python());
    cmd.arg("-c").arg(script).args(args);
    if let Some(p) = pythonpath {
        cmd.env("PYTHONPATH", p);
    }
    check(&cmd.output().expect("running python"), "python")
}

fn hsc_log(args: &[&str]) -> String {
    check(
        &Command::new(HSC_LOG)
            .args(args)
            .output()
            .expect("running hsc-log"),
        &format!("hsc-log {args:?}"),
    )
}

fn sigint(child: &Child) {
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok, "kill -INT failed");
}

/// A running `hsc-log record`, started once it is subscribed (it says so on stderr).
struct Recording {
    child: Child,
}

impl Recording {
    fn start(port: u16, out: &Path, extra: &[&str]) -> Self {
        let mut child = Command::new(HSC_LOG)
            .arg("record")
            .arg("--lcm-url")
            .arg(url(port))
            .arg("-o")
            .arg(out)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting hsc-log record");
        let stderr = child.stderr.take().expect("stderr");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if line.starts_with("recording ") {
                    let _ = tx.send(());
                }
                eprintln!("[record] {line}");
            }
        });
        rx.recv_timeout(Duration::from_secs(20))
            .expect("hsc-log record did not start");
        Self { child }
    }

    /// SIGINT, then the summary line it prints on stdout.
    fn stop(mut self) -> Json {
        sigint(&self.child);
        self.wait()
    }

    fn wait(&mut self) -> Json {
        let out = self.child.wait_with_output_ref();
        let stdout = check(&out, "hsc-log record");
        serde_json::from_str(stdout.lines().last().expect("summary line")).expect("summary JSON")
    }
}

trait WaitRef {
    fn wait_with_output_ref(&mut self) -> Output;
}

impl WaitRef for Child {
    fn wait_with_output_ref(&mut self) -> Output {
        let mut stdout = Vec::new();
        if let Some(mut s) = self.stdout.take() {
            std::io::Read::read_to_end(&mut s, &mut stdout).expect("reading stdout");
        }
        let status = self.wait().expect("waiting");
        Output {
            status,
            stdout,
            stderr: Vec::new(),
        }
    }
}

fn read_log(path: &Path) -> (Vec<LogEvent>, lcm::log::LogReadStats) {
    let mut r = LogReader::open(path).expect("open log");
    let mut out = Vec::new();
    while let Some(e) = r.next_event().expect("read log") {
        out.push(e);
    }
    (out, r.stats().clone())
}

fn manifest(log: &Path) -> Json {
    let mut p = log.as_os_str().to_owned();
    p.push(".manifest.json");
    serde_json::from_str(&std::fs::read_to_string(PathBuf::from(p)).expect("manifest"))
        .expect("manifest JSON")
}

/// `lcm.EventLog` reads every event: `[[channel, timestamp, hex data], ...]`.
const PY_READ_LOG: &str = r#"
import json, sys, lcm
out = [[e.channel, e.timestamp, e.data.hex()] for e in lcm.EventLog(sys.argv[1], "r")]
print(json.dumps(out))
"#;

fn python_read(path: &Path) -> Vec<(String, i64, Vec<u8>)> {
    let text = run_py(PY_READ_LOG, &[path.to_str().expect("utf-8 path")], None);
    let rows: Vec<(String, i64, String)> = serde_json::from_str(&text).expect("python JSON");
    rows.into_iter()
        .map(|(c, t, h)| (c, t, hex_decode(&h)))
        .collect()
}

fn hex_decode(h: &str) -> Vec<u8> {
    (0..h.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&h[i..i + 2], 16).expect("hex"))
        .collect()
}

/// Payload `i` of the deterministic test stream (sizes 0.., one fragmented 70 000-byte one).
fn payload(i: usize) -> Vec<u8> {
    let len = if i == 37 { 70_000 } else { i % 300 };
    (0..len).map(|j| ((i * 7 + j * 13) % 251) as u8).collect()
}

fn channel_of(i: usize) -> String {
    ["ALPHA", "BETA", "HSC_X"][i % 3].to_owned()
}

const PY_PUBLISH_STREAM: &str = r#"
import sys, time, lcm
lc = lcm.LCM(sys.argv[1])
n = int(sys.argv[2])
for i in range(n):
    size = 70000 if i == 37 else i % 300
    data = bytes(((i * 7 + j * 13) % 251) for j in range(size))
    lc.publish(["ALPHA", "BETA", "HSC_X"][i % 3], data)
    time.sleep(0.0005)
time.sleep(0.5)
"#;

#[test]
fn python_publisher_to_record_to_python_eventlog() {
    let _heavy = serial();
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("py.lcm");
    let rec = Recording::start(17711, &log, &["--participant", "P07", "--trial", "2"]);
    // The manifest exists from the start, still open.
    let m = manifest(&log);
    assert_eq!(m["end_utime"], Json::Null);
    assert_eq!(m["participant"], "P07");
    let n = 400;
    run_py(PY_PUBLISH_STREAM, &[&url(17711), &n.to_string()], None);
    std::thread::sleep(Duration::from_millis(500));
    let summary = rec.stop();
    assert_eq!(summary["events"], n, "{summary}");
    assert_eq!(summary["dropped"], 0);

    let events = python_read(&log);
    assert_eq!(events.len(), n);
    for (i, (ch, _, data)) in events.iter().enumerate() {
        assert_eq!(ch, &channel_of(i), "event {i}");
        assert_eq!(data, &payload(i), "event {i}");
    }
    let (ours, stats) = read_log(&log);
    assert_eq!(stats.truncated_tail, None);
    for (o, (_, t, _)) in ours.iter().zip(&events) {
        assert_eq!(o.timestamp_us, *t);
    }
    let m = manifest(&log);
    assert_eq!(m["events"], n);
    assert_eq!(m["participant"], "P07");
    assert_eq!(m["trial"], "2");
    assert_eq!(m["end_reason"], "signal");
    assert!(
        m["end_utime"].as_i64().expect("end time") >= m["start_utime"].as_i64().expect("start")
    );
    let per_channel: u64 = ["ALPHA", "BETA", "HSC_X"]
        .iter()
        .map(|c| m["channels"][c]["count"].as_u64().expect("count"))
        .sum();
    assert_eq!(per_channel, n as u64);
    assert_eq!(m["channels"]["ALPHA"]["count"], n.div_ceil(3));
}

/// Typed messages from the official Python types (generated by the official lcm-gen -p).
const PY_PUBLISH_TYPED: &str = r#"
import math, sys, time, lcm
from hsc import wheel_state_t, human_intent_t, status_t
lc = lcm.LCM(sys.argv[1])
for i in range(60):
    w = wheel_state_t()
    w.utime, w.tick, w.scheduled_ns, w.actual_ns = 1700000000000000 + i, i, i * 1000000, i * 1000000 + 17
    w.angle_rad, w.rate_rad_s = 0.3 * math.sin(i / 7.0), -1.0 / (i + 3)
    w.encoder_counts, w.theta_h_rad, w.theta_a_rad = -i * 1234567, 1e-300 * i, 1e300 * i
    w.torque_requested_nm, w.torque_applied_nm, w.grip_force_n = 0.1 * i, -0.2 * i, 12.5
    w.state, w.fault_flags, w.limiter_flags = i % 6, (1 << (i % 11)), -i
    lc.publish("HSC_WHEEL_STATE", w.encode())
    if i % 3 == 0:
        h = human_intent_t()
        h.utime, h.seq, h.preview_start_utime, h.preview_start_sample = i, i + 1, i * 10, -1
        h.ts_s = 0.1
        h.preview_angle_rad = [math.cos(i + k) for k in range(i % 5)]
        h.n = len(h.preview_angle_rad)
        h.k_h_nm_per_rad, h.b_h_nms_per_rad = 1.0 + i, 0.01
        h.source = ["hsc-intent fig4.toml", "comma, \"quote\"", "ü€ unicode", ""][i % 4]
        lc.publish("HSC_HUMAN_INTENT", h.encode())
    if i % 20 == 0:
        s = status_t()
        s.utime, s.version, s.config_hash, s.driver = i, "hscd 0.1.0", "cafe%02d" % i, "sim"
        s.human_preview_held = (i % 40 == 0)
        lc.publish("HSC_STATUS", s.encode())
    # Slow enough that lcm-logger (liblcm queue of 30) keeps up on a busy CI machine.
    time.sleep(0.01)
# Exiting at once can lose the last datagrams at a liblcm receiver (seen with lcm-logger).
time.sleep(0.5)
"#;

/// The same file decoded by the official types, flattened the way hsc-log names columns.
const PY_DECODE_LOG: &str = r#"
import json, sys, lcm
from hsc import wheel_state_t, human_intent_t, status_t
types = {"HSC_WHEEL_STATE": wheel_state_t, "HSC_HUMAN_INTENT": human_intent_t, "HSC_STATUS": status_t}
# Floats as repr text: exact, whatever the JSON parser on the other side does with digits.
def cell(x):
    return {"float": repr(x)} if isinstance(x, float) else x
out = []
for e in lcm.EventLog(sys.argv[1], "r"):
    if e.channel not in types:
        continue
    msg = types[e.channel].decode(e.data)
    cols = {}
    for name in msg.__slots__:
        v = getattr(msg, name)
        if isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                cols["%s[%d]" % (name, i)] = cell(x)
        else:
            cols[name] = cell(v)
    out.append({"channel": e.channel, "t": e.timestamp, "cols": cols})
print(json.dumps(out))
"#;

fn same_cell(csv: &str, py: &Json) -> bool {
    match py {
        Json::Bool(b) => csv == if *b { "true" } else { "false" },
        Json::String(s) => csv == s,
        Json::Number(n) if n.is_i64() => csv == n.to_string(),
        Json::Object(f) => match f.get("float").and_then(Json::as_str) {
            // Both parsed by Rust's correctly rounded parser: equal means the same bits.
            Some(py) => csv.parse::<f64>().ok() == py.parse::<f64>().ok(),
            None => false,
        },
        _ => false,
    }
}

#[test]
fn official_logger_file_info_and_export_match_python_decoding() {
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let types = dir.path().join("py");
    let schemas: Vec<PathBuf> =
        std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../lcmtypes/hsc"))
            .expect("schemas")
            .map(|e| e.expect("entry").path())
            .collect();
    check(
        &Command::new(official("lcm-gen"))
            .arg("-p")
            .arg("--ppath")
            .arg(&types)
            .args(&schemas)
            .output()
            .expect("lcm-gen"),
        "lcm-gen -p",
    );
    let log = dir.path().join("official.lcm");
    let logger = crate::support::default_signals(&mut Command::new(official("lcm-logger")))
        .arg(format!("--lcm-url={}", url(17712)))
        .arg("-q")
        .arg(&log)
        .spawn()
        .expect("lcm-logger");
    // lcm-logger is ready once a probe shows up in its file (it flushes every 100 ms).
    let probe = Lcm::new(&url(17712)).expect("lcm");
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::fs::metadata(&log).map_or(0, |m| m.len()) == 0 {
        assert!(Instant::now() < deadline, "lcm-logger never wrote its file");
        probe.publish("PROBE", b"x").expect("probe");
        std::thread::sleep(Duration::from_millis(100));
    }
    run_py(PY_PUBLISH_TYPED, &[&url(17712)], Some(&types));
    // Then until the file stops growing.
    let mut last = 0;
    loop {
        std::thread::sleep(Duration::from_millis(400));
        let len = std::fs::metadata(&log).map_or(0, |m| m.len());
        if len == last {
            break;
        }
        last = len;
    }
    sigint(&logger);
    let mut logger = logger;
    logger.wait().expect("lcm-logger");
    assert!(log.exists(), "lcm-logger wrote no file");

    let decoded: Vec<Json> = serde_json::from_str(&run_py(
        PY_DECODE_LOG,
        &[log.to_str().expect("path")],
        Some(&types),
    ))
    .expect("python JSON");
    // lcm-logger (liblcm's 30-message queue) can lose messages when the machine is busy with
    // the other tests; what matters is that we read its file exactly as Python does.
    let count = |ch: &str| decoded.iter().filter(|d| d["channel"] == ch).count();
    assert!(
        decoded.len() >= 40,
        "lcm-logger kept only {} of 83",
        decoded.len()
    );
    assert!(
        count("HSC_HUMAN_INTENT") >= 8,
        "too few human intents to check"
    );

    let info: Json =
        serde_json::from_str(&hsc_log(&["info", "--json", log.to_str().expect("path")]))
            .expect("info JSON");
    let probes = info["channels"]["PROBE"]["count"].as_u64().expect("probes");
    assert_eq!(info["events"].as_u64(), Some(decoded.len() as u64 + probes));
    assert_eq!(info["files"][0]["truncated_tail"], Json::Null);
    for (ch, ty) in [
        ("HSC_WHEEL_STATE", "hsc.wheel_state_t"),
        ("HSC_HUMAN_INTENT", "hsc.human_intent_t"),
        ("HSC_STATUS", "hsc.status_t"),
    ] {
        let n = count(ch);
        let c = &info["channels"][ch];
        assert_eq!(c["count"], n, "{ch}");
        let types = c["types"].as_object().expect("types");
        assert_eq!(types.len(), 1);
        let (_, t) = types.iter().next().expect("one type");
        assert_eq!(t["name"], ty);
        assert_eq!(t["count"], n);
    }

    let out = dir.path().join("csv");
    hsc_log(&[
        "export",
        log.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
        "-q",
    ]);
    let mut rows_by_channel: BTreeMap<String, Vec<&Json>> = BTreeMap::new();
    for d in &decoded {
        rows_by_channel
            .entry(d["channel"].as_str().expect("channel").to_owned())
            .or_default()
            .push(d);
    }
    for (ch, expected) in &rows_by_channel {
        let mut rdr = csv::Reader::from_path(out.join(format!("{ch}.csv"))).expect("csv");
        let header: Vec<String> = rdr
            .headers()
            .expect("header")
            .iter()
            .map(str::to_owned)
            .collect();
        assert_eq!(header[0], "log_timestamp_us");
        let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.expect("row")).collect();
        assert_eq!(rows.len(), expected.len(), "{ch}");
        for (row, py) in rows.iter().zip(expected) {
            assert_eq!(row.len(), header.len());
            assert_eq!(row[0], py["t"].to_string(), "{ch} timestamp");
            let cols = py["cols"].as_object().expect("cols");
            for (name, want) in cols {
                let at = header
                    .iter()
                    .position(|h| h == name)
                    .unwrap_or_else(|| panic!("{ch}: no column {name} in {header:?}"));
                assert!(
                    same_cell(&row[at], want),
                    "{ch}.{name}: csv {:?} vs python {want}",
                    &row[at]
                );
            }
            // Columns this row does not have (shorter preview) are empty.
            for (i, h) in header.iter().enumerate().skip(1) {
                if !cols.contains_key(h) {
                    assert_eq!(&row[i], "", "{ch}.{h} should be empty");
                }
            }
        }
    }
    // Variable arrays are as wide as the longest seen.
    let widest = decoded
        .iter()
        .filter(|d| d["channel"] == "HSC_HUMAN_INTENT")
        .map(|d| d["cols"]["n"].as_u64().expect("n"))
        .max()
        .expect("intents");
    let mut rdr = csv::Reader::from_path(out.join("HSC_HUMAN_INTENT.csv")).expect("csv");
    let header = rdr.headers().expect("header").clone();
    let has = |c: String| header.iter().any(|h| h == c);
    assert!(widest == 0 || has(format!("preview_angle_rad[{}]", widest - 1)));
    assert!(!has(format!("preview_angle_rad[{widest}]")));
    // JSON lines: one per message, with the decoded value.
    let jl = std::fs::read_to_string(out.join("HSC_STATUS.jsonl")).expect("jsonl");
    let lines: Vec<Json> = jl
        .lines()
        .map(|l| serde_json::from_str(l).expect("line"))
        .collect();
    let statuses: Vec<&Json> = decoded
        .iter()
        .filter(|d| d["channel"] == "HSC_STATUS")
        .collect();
    assert_eq!(lines.len(), statuses.len());
    for (l, py) in lines.iter().zip(&statuses) {
        assert_eq!(l["type"], "hsc.status_t");
        assert_eq!(l["timestamp_us"], py["t"]);
        assert_eq!(l["value"]["config_hash"], py["cols"]["config_hash"]);
        assert_eq!(
            l["value"]["human_preview_held"],
            py["cols"]["human_preview_held"]
        );
    }
}

/// Publishes `n` messages `[seq u64 BE | pad]` on `channel`, paced at `rate` per second.
fn publish_paced(lcm: &Lcm, channel: &str, n: u64, rate: f64, size: usize) {
    let start = Instant::now();
    let mut buf = vec![0u8; size.max(8)];
    for i in 0..n {
        let due = Duration::from_secs_f64(i as f64 / rate);
        loop {
            let left = due.saturating_sub(start.elapsed());
            if left.is_zero() {
                break;
            }
            if left > Duration::from_micros(500) {
                std::thread::sleep(left - Duration::from_micros(300));
            } else {
                std::hint::spin_loop();
            }
        }
        buf[..8].copy_from_slice(&i.to_be_bytes());
        lcm.publish(channel, &buf).expect("publish");
    }
}

fn seq_of(data: &[u8]) -> u64 {
    u64::from_be_bytes(data[..8].try_into().expect("8 bytes"))
}

#[test]
fn our_record_is_replayed_by_official_logplayer() {
    let _heavy = serial();
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("ours.lcm");
    let rec = Recording::start(17713, &log, &[]);
    let tx = Lcm::new(&url(17713)).expect("lcm");
    publish_paced(&tx, "REC_A", 150, 2000.0, 64);
    publish_paced(&tx, "REC_B", 50, 2000.0, 3000);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(rec.stop()["events"], 200);
    let (recorded, _) = read_log(&log);

    let rx = Lcm::new(&url(17723)).expect("lcm");
    let sub = rx
        .subscribe("REC_.*", SubscribeOptions::unlimited())
        .expect("subscribe");
    std::thread::sleep(Duration::from_millis(200));
    let out = Command::new(official("lcm-logplayer"))
        .arg(format!("--lcm-url={}", url(17723)))
        .arg("--speed=4")
        .arg(&log)
        .output()
        .expect("lcm-logplayer");
    check(&out, "lcm-logplayer");
    let mut got = Vec::new();
    while let Some(m) = sub.recv_timeout(Duration::from_millis(500)).expect("recv") {
        got.push(m);
    }
    assert_eq!(got.len(), recorded.len(), "lcm-logplayer replay incomplete");
    for (g, r) in got.iter().zip(&recorded) {
        assert_eq!((&g.channel, &g.data), (&r.channel, &r.data));
    }
}

fn write_log(path: &Path, events: &[(i64, &str, Vec<u8>)]) {
    let mut w = LogWriter::create(path).expect("create");
    for (t, ch, d) in events {
        w.write_event(*t, ch, d).expect("write");
    }
    w.sync().expect("sync");
}

#[test]
fn play_filters_remaps_scales_time_and_loops() {
    let _heavy = serial();
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("play.lcm");
    // 30 events 100 ms apart on A, B, C: 2.9 s of log.
    let events: Vec<(i64, &str, Vec<u8>)> = (0..30)
        .map(|i| {
            (
                1_000_000 + i * 100_000,
                ["A", "B", "C"][i as usize % 3],
                vec![i as u8; 10],
            )
        })
        .collect();
    write_log(&log, &events);
    let rx = Lcm::new(&url(17714)).expect("lcm");
    let sub = rx
        .subscribe(".*", SubscribeOptions::unlimited())
        .expect("subscribe");
    let started = Instant::now();
    let out = hsc_log(&[
        "play",
        "--lcm-url",
        &url(17714),
        "--speed",
        "4",
        "--channel",
        "A|B",
        "--remap",
        "A=AA",
        log.to_str().expect("path"),
    ]);
    let elapsed = started.elapsed();
    let summary: Json = serde_json::from_str(out.lines().last().expect("summary")).expect("json");
    assert_eq!(summary["published"], 20);
    let mut got = Vec::new();
    while let Some(m) = sub.recv_timeout(Duration::from_millis(300)).expect("recv") {
        got.push(m);
    }
    let want: Vec<(String, Vec<u8>)> = events
        .iter()
        .filter(|(_, c, _)| *c != "C")
        .map(|(_, c, d)| (if *c == "A" { "AA" } else { "B" }.to_owned(), d.clone()))
        .collect();
    let got_pairs: Vec<(String, Vec<u8>)> = got
        .iter()
        .map(|m| (m.channel.clone(), m.data.clone()))
        .collect();
    assert_eq!(got_pairs, want);
    // First to last played event: 2.8 s of log at 4x = 0.7 s. Never sooner (each event waits
    // for its due time); later only by the last send's lateness, which a loaded machine can
    // make long: up to 2 s still tells 4x (0.7 s) from 1x (2.8 s).
    let span_us = got.last().expect("last").recv_utime - got[0].recv_utime;
    assert!((600_000..2_000_000).contains(&span_us), "span {span_us} us");
    assert!(elapsed >= Duration::from_millis(650), "{elapsed:?}");

    // Looping: more than two passes arrive, then SIGINT ends it with status 0.
    let child = Command::new(HSC_LOG)
        .args([
            "play",
            "--lcm-url",
            &url(17714),
            "--speed",
            "0",
            "--loop",
            "--channel",
            "C",
        ])
        .arg(&log)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("play --loop");
    let mut n = 0;
    let deadline = Instant::now() + Duration::from_secs(20);
    while n < 25 && Instant::now() < deadline {
        if let Some(m) = sub.recv_timeout(Duration::from_millis(100)).expect("recv") {
            assert_eq!(m.channel, "C");
            n += 1;
        }
    }
    assert!(n >= 25, "only {n} looped events");
    sigint(&child);
    let mut child = child;
    let out = child.wait_with_output_ref();
    let summary: Json =
        serde_json::from_str(check(&out, "play --loop").lines().last().expect("line"))
            .expect("json");
    assert!(
        summary["passes"].as_u64().expect("passes") >= 2,
        "{summary}"
    );
}

#[test]
fn rotation_by_size_gives_complete_parts() {
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let base = dir.path().join("rot.lcm");
    // 16 KiB parts, 300 events of 28 + 5 + 500 bytes: about 10 parts.
    let rec = Recording::start(17715, &base, &["--max-size-mb", "0.015625"]);
    let tx = Lcm::new(&url(17715)).expect("lcm");
    publish_paced(&tx, "ROT_X", 300, 2000.0, 500);
    std::thread::sleep(Duration::from_millis(300));
    let summary = rec.stop();
    let files: Vec<PathBuf> = summary["files"]
        .as_array()
        .expect("files")
        .iter()
        .map(|f| PathBuf::from(f.as_str().expect("path")))
        .collect();
    assert!(files.len() >= 8, "{summary}");
    let mut seqs = Vec::new();
    for (i, f) in files.iter().enumerate() {
        assert_eq!(f, &dir.path().join(format!("rot.lcm.{i:02}")));
        assert!(std::fs::metadata(f).expect("size").len() <= 16 * 1024);
        let (events, stats) = read_log(f);
        assert_eq!(stats.truncated_tail, None);
        assert_eq!(stats.resyncs, 0);
        let py = python_read(f);
        assert_eq!(py.len(), events.len(), "python reads part {i}");
        let m = manifest(f);
        assert_eq!(m["events"].as_u64(), Some(events.len() as u64));
        assert_eq!(m["part"].as_u64(), Some(i as u64));
        assert!(m["end_utime"].is_i64());
        seqs.extend(events.iter().map(|e| seq_of(&e.data)));
    }
    assert_eq!(seqs, (0..300).collect::<Vec<u64>>());
    // info reads the parts as one session (the glob also matches manifests, which it skips).
    let mut args = vec!["info".to_owned(), "--json".to_owned()];
    for e in std::fs::read_dir(dir.path()).expect("dir") {
        args.push(e.expect("entry").path().display().to_string());
    }
    args[2..].sort();
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let info: Json = serde_json::from_str(&hsc_log(&argv)).expect("info");
    assert_eq!(info["events"], 300);
    assert_eq!(info["files"].as_array().expect("files").len(), files.len());
}

#[test]
fn sigint_mid_record_leaves_a_valid_file_and_a_final_manifest() {
    let _heavy = serial();
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("int.lcm");
    // Only INT is recorded; HSC_STATUS is still watched for the manifest's daemon identity.
    let rec = Recording::start(17716, &log, &["--channel", "INT"]);
    let status = hsc_lcmtypes::hsc::status_t {
        utime: 42,
        version: "hscd 0.1.0 (test)".into(),
        config_hash: "feedbeef".into(),
        driver: "sim".into(),
        ..Default::default()
    };
    Lcm::new(&url(17716))
        .expect("lcm")
        .publish_message("HSC_STATUS", &status)
        .expect("status");
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let tx = Lcm::new(&url(17716)).expect("lcm");
            let mut i: u64 = 0;
            while !stop.load(Ordering::Relaxed) {
                let mut d = i.to_be_bytes().to_vec();
                d.resize(200 + (i % 1000) as usize, 7);
                tx.publish("INT", &d).expect("publish");
                i += 1;
                std::thread::sleep(Duration::from_micros(200));
            }
            i
        })
    };
    std::thread::sleep(Duration::from_millis(1200));
    let summary = rec.stop(); // while the publisher is still going
    stop.store(true, Ordering::Relaxed);
    let sent = publisher.join().expect("publisher");
    assert_eq!(summary["end_reason"], "signal");
    let (events, stats) = read_log(&log);
    assert_eq!(stats.truncated_tail, None);
    assert_eq!(stats.resyncs, 0);
    assert!(
        events.len() > 100 && (events.len() as u64) < sent,
        "{} of {sent}",
        events.len()
    );
    let seqs: Vec<u64> = events.iter().map(|e| seq_of(&e.data)).collect();
    assert_eq!(
        seqs,
        (seqs[0]..seqs[0] + seqs.len() as u64).collect::<Vec<_>>()
    );
    assert_eq!(python_read(&log).len(), events.len());
    let m = manifest(&log);
    assert_eq!(m["events"].as_u64(), Some(events.len() as u64));
    assert_eq!(m["end_reason"], "signal");
    assert!(m["end_utime"].as_i64().expect("end time") > m["start_utime"].as_i64().expect("start"));
    assert_eq!(
        m["last_event_utime"].as_i64(),
        events.last().map(|e| e.timestamp_us)
    );
}

#[test]
fn load_10k_messages_per_second_zero_drops() {
    let _heavy = serial();
    netns();
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("load.lcm");
    let rec = Recording::start(17717, &log, &[]);
    let tx = Lcm::new(&url(17717)).expect("lcm");
    let n = 30_000;
    let started = Instant::now();
    publish_paced(&tx, "LOAD", n, 10_000.0, 100);
    let took = started.elapsed();
    std::thread::sleep(Duration::from_millis(500));
    let summary = rec.stop();
    eprintln!("published {n} in {took:?}: {summary}");
    assert_eq!(summary["dropped"], 0);
    assert_eq!(summary["events"], n);
    let (events, _) = read_log(&log);
    let seqs: Vec<u64> = events.iter().map(|e| seq_of(&e.data)).collect();
    assert_eq!(seqs, (0..n).collect::<Vec<u64>>());
    assert_eq!(manifest(&log)["dropped"], 0);
}

/// A user schema with what the hsc types lack: nested structs, fixed 2-D arrays, arrays of
/// structs sized by a member, bytes, floats, booleans.
const USER_SCHEMA: &str = "package demo;
struct point_t { double x; float y; string label; }
struct grid_t {
    const int32_t ROWS = 2;
    int64_t utime;
    point_t origin;
    double m[ROWS][3];
    int16_t n;
    point_t pts[n];
    byte raw[2];
    boolean ok;
}
";

/// Official Python types write a log directly (`lcm.EventLog` in "w" mode).
const PY_WRITE_USER_LOG: &str = r#"
import sys, lcm
from demo import grid_t, point_t
log = lcm.EventLog(sys.argv[1], "w", overwrite=True)
for i in range(12):
    g = grid_t()
    g.utime = 1000 + i
    g.origin = point_t(); g.origin.x, g.origin.y, g.origin.label = i / 3.0, 0.1 * i, "o%d" % i
    g.m = [[r * 10 + c + i / 7.0 for c in range(3)] for r in range(2)]
    g.pts = []
    for k in range(i % 4):
        p = point_t(); p.x, p.y, p.label = -k - i / 9.0, k * 0.5, "p,%d\"" % k
        g.pts.append(p)
    g.n = len(g.pts)
    g.raw = bytes([i, 255 - i])
    g.ok = (i % 2 == 0)
    log.write_event(5_000_000 + i * 1000, "GRID", g.encode())
log.close()
"#;

/// The same log decoded by the official types, flattened recursively the way hsc-log names
/// columns (`origin.x`, `m[1][2]`, `pts[0].label`).
const PY_FLATTEN_USER_LOG: &str = r#"
import json, sys, lcm
from demo import grid_t
def flat(prefix, v, out):
    if hasattr(v, "__slots__"):
        for name in v.__slots__:
            flat(name if not prefix else prefix + "." + name, getattr(v, name), out)
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            flat("%s[%d]" % (prefix, i), x, out)
    elif isinstance(v, bytes):
        for i, x in enumerate(v):
            out["%s[%d]" % (prefix, i)] = x
    elif isinstance(v, float):
        out[prefix] = {"float": repr(v)}
    else:
        out[prefix] = v
rows = []
for e in lcm.EventLog(sys.argv[1], "r"):
    cols = {}
    flat("", grid_t.decode(e.data), cols)
    rows.append({"t": e.timestamp, "cols": cols})
print(json.dumps(rows))
"#;

#[test]
fn export_with_user_types_flattens_nested_and_multidimensional_members() {
    let dir = tempfile::tempdir().expect("tempdir");
    let schemas = dir.path().join("schemas");
    std::fs::create_dir_all(schemas.join("sub")).expect("mkdir");
    let schema = schemas.join("sub").join("grid.lcm");
    std::fs::write(&schema, USER_SCHEMA).expect("schema");
    let py = dir.path().join("py");
    check(
        &Command::new(official("lcm-gen"))
            .arg("-p")
            .arg("--ppath")
            .arg(&py)
            .arg(&schema)
            .output()
            .expect("lcm-gen"),
        "lcm-gen -p",
    );
    let log = dir.path().join("grid.lcm");
    let log_s = log.to_str().expect("path");
    run_py(PY_WRITE_USER_LOG, &[log_s], Some(&py));
    let rows: Vec<Json> =
        serde_json::from_str(&run_py(PY_FLATTEN_USER_LOG, &[log_s], Some(&py))).expect("json");
    assert_eq!(rows.len(), 12);

    // Without --types the type is unknown: no CSV, but JSON lines say so.
    let out = dir.path().join("plain");
    hsc_log(&["export", log_s, "--out", out.to_str().expect("path"), "-q"]);
    assert!(!out.join("GRID.csv").exists());
    let first = std::fs::read_to_string(out.join("GRID.jsonl")).expect("jsonl");
    let first: Json = serde_json::from_str(first.lines().next().expect("line")).expect("json");
    assert_eq!(first["type"], Json::Null);

    let info: Json = serde_json::from_str(&hsc_log(&[
        "info",
        "--json",
        "--types",
        schemas.to_str().expect("path"),
        log_s,
    ]))
    .expect("info");
    let types = info["channels"]["GRID"]["types"]
        .as_object()
        .expect("types");
    assert_eq!(types.values().next().expect("type")["name"], "demo.grid_t");

    let out = dir.path().join("typed");
    hsc_log(&[
        "export",
        log_s,
        "--out",
        out.to_str().expect("path"),
        "--types",
        schemas.to_str().expect("path"),
        "--format",
        "csv",
        "-q",
    ]);
    assert!(!out.join("GRID.jsonl").exists(), "--format csv only");
    let mut rdr = csv::Reader::from_path(out.join("GRID.csv")).expect("csv");
    let header: Vec<String> = rdr
        .headers()
        .expect("header")
        .iter()
        .map(str::to_owned)
        .collect();
    assert_eq!(
        &header[..6],
        [
            "log_timestamp_us",
            "utime",
            "origin.x",
            "origin.y",
            "origin.label",
            "m[0][0]"
        ]
    );
    for want in ["m[1][2]", "pts[2].label", "raw[1]", "ok"] {
        assert!(header.iter().any(|h| h == want), "no {want} in {header:?}");
    }
    assert!(!header.iter().any(|h| h == "pts[3].x"), "3 points at most");
    let got: Vec<csv::StringRecord> = rdr.records().map(|r| r.expect("row")).collect();
    assert_eq!(got.len(), rows.len());
    for (row, py) in got.iter().zip(&rows) {
        assert_eq!(row[0], py["t"].to_string());
        let cols = py["cols"].as_object().expect("cols");
        for (i, h) in header.iter().enumerate().skip(1) {
            match cols.get(h) {
                Some(want) => assert!(same_cell(&row[i], want), "{h}: {:?} vs {want}", &row[i]),
                None => assert_eq!(&row[i], "", "{h} should be empty"),
            }
        }
        assert_eq!(cols.len(), header.len() - 1 - empty_cells(row));
    }
}

fn empty_cells(row: &csv::StringRecord) -> usize {
    row.iter().skip(1).filter(|c| c.is_empty()).count()
}

#[test]
fn info_reports_a_truncated_tail_and_export_keeps_the_events_before_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("cut.lcm");
    write_log(
        &log,
        &[
            (10, "A", vec![1; 50]),
            (20, "A", vec![2; 50]),
            (30, "B", vec![3; 50]),
        ],
    );
    let full = std::fs::metadata(&log).expect("len").len();
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(&log)
        .expect("open");
    f.set_len(full - 20).expect("truncate");
    let info: Json =
        serde_json::from_str(&hsc_log(&["info", "--json", log.to_str().expect("path")]))
            .expect("info");
    assert_eq!(info["events"], 2);
    assert_eq!(info["files"][0]["truncated_tail"], 2 * (28 + 1 + 50));
    assert_eq!(info["channels"]["A"]["count"], 2);
    assert!(info["channels"]["B"].is_null());
    let text = hsc_log(&["info", log.to_str().expect("path")]);
    assert!(text.contains("truncated tail at offset 158"), "{text}");
}

/// A fixed-size user type (decoded by offset from its compiled plan, not walked): nested struct
/// arrays, a 2-D array, every integer width at its extremes, NaN and infinities.
const FIXED_SCHEMA: &str = "package fx;
struct vec_t { double x; float y; }
struct pose_t {
    int64_t utime;
    vec_t corners[2];
    double m[2][3];
    int8_t a; int16_t b; int32_t c; byte d[2]; boolean ok;
}
";

const PY_WRITE_FIXED_LOG: &str = r#"
import sys, lcm
from fx import pose_t, vec_t
special = [float("nan"), float("inf"), float("-inf"), -0.0, 1e-7, 1e16, 5e-324, 1.7976931348623157e308]
log = lcm.EventLog(sys.argv[1], "w", overwrite=True)
for i in range(40):
    p = pose_t()
    p.utime = [-2**63, 2**63 - 1, 0][i % 3] if i < 6 else 1000 + i
    p.corners = []
    for k in range(2):
        v = vec_t(); v.x = special[(i + k) % len(special)] if i % 2 else i / 7.0 - k; v.y = [float("nan"), 0.1 * i, float("inf")][(i + k) % 3]
        p.corners.append(v)
    p.m = [[special[(i + r * 3 + c) % len(special)] if i % 3 == 0 else r * 10 + c + i / 9.0 for c in range(3)] for r in range(2)]
    p.a, p.b, p.c = [(-128, -32768, -2**31), (127, 32767, 2**31 - 1)][i % 2]
    p.d = bytes([i % 256, 255 - i % 256])
    p.ok = i % 2 == 0
    log.write_event(7_000_000 + i, "POSE", p.encode())
log.close()
"#;

const PY_FLATTEN_FIXED_LOG: &str = r#"
import json, math, sys, lcm
from fx import pose_t
def flat(prefix, v, out):
    if hasattr(v, "__slots__"):
        for name in v.__slots__:
            flat(name if not prefix else prefix + "." + name, getattr(v, name), out)
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            flat("%s[%d]" % (prefix, i), x, out)
    elif isinstance(v, bytes):
        for i, x in enumerate(v):
            out["%s[%d]" % (prefix, i)] = x
    elif isinstance(v, float):
        out[prefix] = {"float": repr(v)}
    else:
        out[prefix] = v
rows = []
for e in lcm.EventLog(sys.argv[1], "r"):
    cols = {}
    flat("", pose_t.decode(e.data), cols)
    rows.append({"t": e.timestamp, "cols": cols})
print(json.dumps(rows))
"#;

/// Floats compared by value, NaN equal to NaN (Python prints `nan`, the CSV `NaN`).
fn same_value(csv: &str, py: &Json) -> bool {
    match py.get("float").and_then(Json::as_str) {
        Some(p) => match (csv.parse::<f64>(), p.parse::<f64>()) {
            (Ok(a), Ok(b)) => a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
            _ => false,
        },
        None => same_cell(csv, py),
    }
}

#[test]
fn export_of_a_fixed_size_type_matches_python_in_csv_and_json_lines() {
    let dir = tempfile::tempdir().expect("tempdir");
    let schemas = dir.path().join("schemas");
    std::fs::create_dir_all(&schemas).expect("mkdir");
    let schema = schemas.join("fx.lcm");
    std::fs::write(&schema, FIXED_SCHEMA).expect("schema");
    let py = dir.path().join("py");
    check(
        &Command::new(official("lcm-gen"))
            .arg("-p")
            .arg("--ppath")
            .arg(&py)
            .arg(&schema)
            .output()
            .expect("lcm-gen"),
        "lcm-gen -p",
    );
    let log = dir.path().join("pose.lcm");
    let log_s = log.to_str().expect("path");
    run_py(PY_WRITE_FIXED_LOG, &[log_s], Some(&py));
    let rows: Vec<Json> =
        serde_json::from_str(&run_py(PY_FLATTEN_FIXED_LOG, &[log_s], Some(&py))).expect("json");
    assert_eq!(rows.len(), 40);
    let types = schemas.to_str().expect("path");
    let mut outs = Vec::new();
    for jobs in ["1", "2"] {
        let out = dir.path().join(format!("out{jobs}"));
        let out_s = out.to_str().expect("path").to_owned();
        hsc_log(&[
            "export", log_s, "--out", &out_s, "--types", types, "-j", jobs, "-q",
        ]);
        outs.push(out);
    }
    for name in ["POSE.csv", "POSE.jsonl"] {
        let a = std::fs::read(outs[0].join(name)).expect("file");
        let b = std::fs::read(outs[1].join(name)).expect("file");
        assert!(a == b, "{name}: -j 1 and -j 2 differ");
    }
    let mut rdr = csv::Reader::from_path(outs[0].join("POSE.csv")).expect("csv");
    let header: Vec<String> = rdr
        .headers()
        .expect("header")
        .iter()
        .map(str::to_owned)
        .collect();
    assert_eq!(
        &header[..5],
        [
            "log_timestamp_us",
            "utime",
            "corners[0].x",
            "corners[0].y",
            "corners[1].x"
        ]
    );
    let got: Vec<csv::StringRecord> = rdr.records().map(|r| r.expect("row")).collect();
    assert_eq!(got.len(), rows.len());
    let jsonl = std::fs::read_to_string(outs[0].join("POSE.jsonl")).expect("jsonl");
    let lines: Vec<Json> = jsonl
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), rows.len());
    for ((row, py), line) in got.iter().zip(&rows).zip(&lines) {
        assert_eq!(row[0], py["t"].to_string());
        assert_eq!(line["timestamp_us"], py["t"]);
        assert_eq!(line["type"], "fx.pose_t");
        let cols = py["cols"].as_object().expect("cols");
        assert_eq!(cols.len(), header.len() - 1);
        for (i, h) in header.iter().enumerate().skip(1) {
            let want = &cols[h];
            assert!(same_value(&row[i], want), "{h}: {:?} vs {want}", &row[i]);
        }
        // JSON: the same values (non-finite floats as strings).
        let v = &line["value"];
        assert_eq!(v["utime"], cols["utime"]);
        assert_eq!(v["c"], cols["c"]);
        // The floats from the line's own text (serde_json's parser is not correctly rounded).
        let raw = jsonl
            .lines()
            .nth(got.iter().position(|r| r == row).expect("row"))
            .expect("line");
        let m = &raw[raw.find("\"m\":[[").expect("m") + 6..];
        let m = &m[..m.find("]]").expect("m end")];
        let cells: Vec<&str> = m.split("],[").flat_map(|r| r.split(',')).collect();
        assert_eq!(cells.len(), 6);
        for (k, cell) in cells.iter().enumerate() {
            let want = &cols[&format!("m[{}][{}]", k / 3, k % 3)];
            assert!(
                same_value(cell.trim_matches('"'), want),
                "m #{k}: {cell} vs {want}"
            );
        }
    }
    assert!(jsonl.contains("\"NaN\"") && jsonl.contains("\"-inf\""));
}
