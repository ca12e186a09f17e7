//! `hsc-spy` end to end: the built binary on real UDP multicast inside a private network
//! namespace (`HSC_NETNS=1`, ttl=0, its own ports 17751–17753), and `--official-build-only`
//! against the official lcm-gen and lcm.jar (`HSC_LCM_BIN`, `HSC_LCM_JAR`): lcm-spy's own type
//! database must find and decode a message our Rust types encoded.
//!
//! Run: `scripts/test`, or by hand (see tools/docs/hsc-spy.md):
//! `HSC_NETNS=1 HSC_LCM_BIN=/tmp/lcmvenv/bin
//!  HSC_LCM_JAR=/tmp/lcmvenv/lib/python3.11/site-packages/share/java/lcm.jar unshare -n bash -c
//!  'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo &&
//!  cargo test -p hsc-tools --test it hsc_spy:: --offline'`

use crate::support::{bus_url as url, check, require_netns as netns, serial as heavy};
use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use hsc_lcmtypes::{Message, hsc};
use lcm::Lcm;
use serde_json::Value as Json;

const HSC_SPY: &str = env!("CARGO_BIN_EXE_hsc-spy");

// The timing test and the Java build (javac is CPU-heavy) take turns under `heavy()`, so the
// publishers' pacing is not starved by the compiler on a small machine.

fn env_path(var: &str) -> PathBuf {
    match std::env::var_os(var) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => panic!(
            "{var} is not set: the official LCM peer is required (scripts/test sets it; by hand \
             export HSC_LCM_BIN=/tmp/lcmvenv/bin \
             HSC_LCM_JAR=/tmp/lcmvenv/lib/python3.11/site-packages/share/java/lcm.jar)"
        ),
    }
}

/// Publishes `payload(i)` on `channel` at the given gaps (cycled), on absolute deadlines so the
/// mean rate is exact however late single wake-ups are, until `stop`.
fn publisher(
    lcm: Lcm,
    channel: &'static str,
    gaps_ms: &'static [u64],
    stop: Arc<AtomicBool>,
    payload: impl Fn(i64) -> Vec<u8> + Send + 'static,
) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        let mut due = Instant::now();
        let mut i = 0i64;
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            if due > now {
                thread::sleep(due - now);
            }
            lcm.publish(channel, &payload(i)).expect("publish");
            due += Duration::from_millis(gaps_ms[i as usize % gaps_ms.len()]);
            i += 1;
        }
    })
}

fn status(i: i64) -> hsc::status_t {
    hsc::status_t {
        utime: 1_700_000_000_000_000 + i,
        seq: i,
        tick: 1000 * i,
        state: hsc::status_t::STATE_RUNNING,
        fault_flags: hsc::wheel_state_t::FAULT_STALE_INTENT,
        period_us: 1000.0,
        lateness_p99_us: 17.5,
        driver: "sim".into(),
        version: "hscd test".into(),
        ..Default::default()
    }
}

fn find<'a>(doc: &'a Json, channel: &str) -> &'a Json {
    doc["channels"]
        .as_array()
        .and_then(|cs| cs.iter().find(|c| c["channel"] == channel))
        .unwrap_or_else(|| panic!("{channel} missing from {doc:#}"))
}

fn near(got: &Json, want: f64, rel: f64, what: &str) {
    let g = got
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: not a number: {got}"));
    assert!(
        (g - want).abs() <= rel * want,
        "{what}: {g} is not within {:.0} % of {want}",
        rel * 100.0
    );
}

#[test]
fn once_json_reports_types_rates_jitter_and_undecodable() {
    netns();
    let _turn = heavy();
    let port = 17751;
    let lcm = Lcm::new(&url(port)).expect("open bus");
    let stop = Arc::new(AtomicBool::new(false));
    let wheel_len = hsc::wheel_state_t::default().encoded_len();
    let pubs = vec![
        // 100 Hz wheel states.
        publisher(lcm.clone(), "HSC_WHEEL_STATE", &[10], stop.clone(), |i| {
            let w = hsc::wheel_state_t {
                tick: i,
                angle_rad: 0.001 * i as f64,
                ..Default::default()
            };
            w.encode().expect("encode")
        }),
        // 10 Hz status.
        publisher(lcm.clone(), "HSC_STATUS", &[100], stop.clone(), |i| {
            status(i).encode().expect("encode")
        }),
        // 25 Hz on average with gaps alternating 20 and 60 ms: jitter (std-dev) 20 ms.
        publisher(lcm.clone(), "MYSTERY", &[20, 60], stop.clone(), |i| {
            let mut b = 0x0123_4567_89ab_cdef_u64.to_be_bytes().to_vec();
            b.extend_from_slice(&i.to_le_bytes());
            b
        }),
        // 5 Hz of a known type with its body cut short.
        publisher(lcm.clone(), "BROKEN", &[200], stop.clone(), |i| {
            let b = status(i).encode().expect("encode");
            b[..20].to_vec()
        }),
    ];
    // Let the publishers settle so the spy sees steady streams from its first moment.
    thread::sleep(Duration::from_millis(300));
    let out = Command::new(HSC_SPY)
        .args(["--once", "--json", "--lcm-url", &url(port)])
        .output()
        .expect("running hsc-spy");
    stop.store(true, Ordering::Relaxed);
    for p in pubs {
        p.join().expect("publisher");
    }
    let text = check(&out, "hsc-spy --once --json");
    assert_eq!(text.lines().count(), 1, "one JSON object: {text}");
    let doc: Json = serde_json::from_str(&text).expect("JSON");
    assert_eq!(doc["seconds"], 2.0, "--seconds defaults to 2");
    assert_eq!(doc["url"], url(port));

    let w = find(&doc, "HSC_WHEEL_STATE");
    assert_eq!(w["type"], "hsc.wheel_state_t");
    assert_eq!(
        w["fingerprint"],
        format!("{:#018x}", hsc::wheel_state_t::FINGERPRINT)
    );
    assert_eq!(w["undecodable"], 0);
    near(&w["count"], 200.0, 0.15, "wheel count over 2 s");
    near(&w["rate_hz"], 100.0, 0.1, "wheel rate");
    near(&w["overall_rate_hz"], 100.0, 0.1, "wheel overall rate");
    near(
        &w["bandwidth_bps"],
        100.0 * wheel_len as f64,
        0.1,
        "wheel bandwidth",
    );
    let w_jitter = w["jitter_us"].as_f64().expect("jitter");
    // Well under a period even with the odd late wake-up on a loaded machine.
    assert!(
        w_jitter < 10_000.0,
        "a steady 100 Hz stream: jitter {w_jitter} µs"
    );

    let s = find(&doc, "HSC_STATUS");
    assert_eq!(s["type"], "hsc.status_t");
    assert_eq!(s["undecodable"], 0);
    near(&s["count"], 20.0, 0.15, "status count");
    near(&s["rate_hz"], 10.0, 0.1, "status rate");

    let m = find(&doc, "MYSTERY");
    assert_eq!(m["type"], Json::Null, "unknown fingerprint has no type");
    assert_eq!(m["fingerprint"], "0x0123456789abcdef");
    assert_eq!(m["undecodable"], m["count"], "every message undecodable");
    near(&m["rate_hz"], 25.0, 0.15, "mystery rate");
    near(&m["jitter_us"], 20_000.0, 0.25, "mystery jitter");
    near(&m["mean_gap_us"], 40_000.0, 0.1, "mystery mean gap");
    assert!(
        m["last_error"]
            .as_str()
            .is_some_and(|e| e.contains("unknown fingerprint")),
        "{m}"
    );

    let b = find(&doc, "BROKEN");
    assert_eq!(
        b["type"], "hsc.status_t",
        "typed by fingerprint even when the body fails"
    );
    assert_eq!(b["undecodable"], b["count"]);
    near(&b["count"], 10.0, 0.25, "broken count");

    // The header's source: the newest HSC_STATUS, decoded field by field.
    let st = &doc["status"];
    assert_eq!(st["state"], 3, "{st}");
    assert_eq!(st["fault_flags"], hsc::wheel_state_t::FAULT_STALE_INTENT);
    assert_eq!(st["driver"], "sim");
    assert_eq!(st["lateness_p99_us"], 17.5);
    let seq = st["seq"].as_i64().expect("seq");
    assert_eq!(st["tick"], 1000 * seq);
    assert_eq!(doc["link"], Json::Null, "the simulated set has no link");
}

#[test]
fn once_json_reports_the_hardware_link() {
    netns();
    let port = 17753;
    let lcm = Lcm::new(&url(port)).expect("open bus");
    let stop = Arc::new(AtomicBool::new(false));
    // What hscd publishes with the hardware driver set: counters growing with the sequence.
    let publisher = publisher(lcm, "HSC_STATUS", &[20], stop.clone(), |i| {
        hsc::status_t {
            seq: i,
            driver: "hardware".into(),
            link_connected: true,
            link_rtt_samples: 10 * i,
            link_rtt_mean_us: 850.5,
            link_rtt_last_us: 799.25,
            link_rtt_max_us: 4096.0,
            link_frames_rx: 1000 * i,
            link_frames_tx: 1000 * i - 3,
            link_crc_errors: 2,
            link_frame_errors: 1,
            link_reconnects: 1,
            ..status(i)
        }
        .encode()
        .expect("encode")
    });
    thread::sleep(Duration::from_millis(100));
    let out = Command::new(HSC_SPY)
        .args([
            "--once",
            "--json",
            "--seconds",
            "0.5",
            "--lcm-url",
            &url(port),
        ])
        .output()
        .expect("running hsc-spy");
    stop.store(true, Ordering::Relaxed);
    publisher.join().expect("publisher");
    let doc: Json = serde_json::from_str(&check(&out, "hsc-spy")).expect("JSON");
    let link = &doc["link"];
    let seq = doc["status"]["seq"].as_i64().expect("a status arrived");
    assert_eq!(link["connected"], true, "{doc}");
    assert_eq!(link["rtt_samples"], 10 * seq, "{link}");
    assert_eq!(link["rtt_mean_us"], 850.5);
    assert_eq!(link["rtt_last_us"], 799.25);
    assert_eq!(link["rtt_max_us"], 4096.0);
    assert_eq!(link["frames_rx"], 1000 * seq);
    assert_eq!(link["frames_tx"], 1000 * seq - 3);
    assert_eq!(link["crc_errors"], 2);
    assert_eq!(link["frame_errors"], 1);
    assert_eq!(link["reconnects"], 1);
    assert_eq!(link["missing_samples"], 0);
}

#[test]
fn once_json_on_a_quiet_bus_is_an_empty_snapshot() {
    netns();
    let out = Command::new(HSC_SPY)
        .args([
            "--once",
            "--json",
            "--seconds",
            "0.3",
            "--lcm-url",
            &url(17752),
        ])
        .output()
        .expect("running hsc-spy");
    let doc: Json = serde_json::from_str(&check(&out, "hsc-spy")).expect("JSON");
    assert_eq!(doc["channels"], Json::Array(vec![]));
    assert_eq!(doc["status"], Json::Null);
    assert_eq!(doc["link"], Json::Null);
    assert_eq!(doc["seconds"], 0.3);
}

#[test]
fn help_documents_examples_and_exit_codes() {
    let out = Command::new(HSC_SPY).arg("--help").output().expect("help");
    let help = check(&out, "hsc-spy --help");
    for needle in [
        "--lcm-url",
        "--once",
        "--json",
        "--types",
        "--official",
        "--official-build-only",
        "Examples:",
        "Exit codes:",
        "-v",
        "-q",
    ] {
        assert!(help.contains(needle), "{needle} missing from:\n{help}");
    }
}

#[test]
fn a_bad_schema_under_types_exits_3_naming_file_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        dir.path().join("broken.lcm"),
        "package x;\nstruct a_t {\n  int32_t ;\n}\n",
    )
    .expect("write");
    // The schemas load before the bus opens, so this needs no network namespace.
    let out = Command::new(HSC_SPY)
        .args(["--once", "--json", "--lcm-url", "memq://", "--types"])
        .arg(dir.path())
        .output()
        .expect("running hsc-spy");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("broken.lcm:3"), "{err}");
}

#[test]
fn usage_errors_exit_2() {
    let out = Command::new(HSC_SPY)
        .args(["--once"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2), "--once without --json");
}

/// Decodes `args[1]` (a file of message bytes) with lcm-spy's own machinery: the type database
/// lcm.spy.Spy builds from the classpath, then the `(DataInput)` constructor Spy calls.
const JAVA_CHECK: &str = r#"
import java.io.*;
import java.nio.file.*;
import java.nio.ByteBuffer;
import lcm.spy.LCMTypeDatabase;

public class SpyDecode {
    public static void main(String[] args) throws Exception {
        byte[] bytes = Files.readAllBytes(Paths.get(args[0]));
        long fingerprint = ByteBuffer.wrap(bytes, 0, 8).getLong();
        LCMTypeDatabase db = new LCMTypeDatabase();
        Class<?> cls = db.getClassByFingerprint(fingerprint);
        if (cls == null) {
            System.out.println("NOTFOUND " + Long.toHexString(fingerprint));
            System.exit(2);
        }
        Object msg = cls.getConstructor(DataInput.class)
            .newInstance(new DataInputStream(new ByteArrayInputStream(bytes)));
        System.out.println("class=" + cls.getName());
        for (String f : new String[] {"seq", "tick", "state", "fault_flags", "lateness_p99_us", "driver", "version"}) {
            System.out.println(f + "=" + cls.getField(f).get(msg));
        }
    }
}
"#;

#[test]
fn official_types_jar_lets_lcm_spy_decode_a_daemon_message() {
    let _turn = heavy();
    let bin = env_path("HSC_LCM_BIN");
    let lcm_jar = env_path("HSC_LCM_JAR");
    assert!(
        bin.join("lcm-gen").exists(),
        "no lcm-gen in {}",
        bin.display()
    );
    assert!(lcm_jar.exists(), "no lcm.jar at {}", lcm_jar.display());
    let dir = tempfile::tempdir().expect("tempdir");
    let out_dir = dir.path().join("out");

    let out = Command::new(HSC_SPY)
        .arg("--official-build-only")
        .arg(&out_dir)
        .output()
        .expect("running hsc-spy");
    let printed = check(&out, "hsc-spy --official-build-only");
    let jar = out_dir.join("hsc_types.jar");
    assert_eq!(printed.trim(), jar.display().to_string());
    assert!(jar.is_file());
    let listing = check(
        &Command::new("jar")
            .arg("tf")
            .arg(&jar)
            .output()
            .expect("jar tf"),
        "jar tf",
    );
    for class in [
        "hsc/status_t.class",
        "hsc/wheel_state_t.class",
        "hsc/event_t.class",
    ] {
        assert!(listing.contains(class), "{class} missing from:\n{listing}");
    }

    // A daemon status message, encoded by our generated Rust type.
    let msg = hsc::status_t {
        seq: 41,
        tick: 123_456,
        state: hsc::status_t::STATE_ARMED,
        fault_flags: hsc::wheel_state_t::FAULT_MOTOR | hsc::wheel_state_t::FAULT_GRIP,
        lateness_p99_us: 12.25,
        driver: "serial".into(),
        version: "hscd 0.1.0 (git test)".into(),
        ..Default::default()
    };
    let bytes_path = dir.path().join("status.bin");
    std::fs::write(&bytes_path, msg.encode().expect("encode")).expect("write");

    let java_dir = dir.path().join("check");
    std::fs::create_dir_all(&java_dir).expect("mkdir");
    std::fs::write(java_dir.join("SpyDecode.java"), JAVA_CHECK).expect("write");
    check(
        &Command::new("javac")
            .arg("-cp")
            .arg(&lcm_jar)
            .arg("-d")
            .arg(&java_dir)
            .arg(java_dir.join("SpyDecode.java"))
            .output()
            .expect("javac (a JDK is required)"),
        "javac SpyDecode.java",
    );
    let cp = std::env::join_paths([&lcm_jar, &jar, &java_dir]).expect("classpath");
    let out = Command::new("java")
        .arg("-cp")
        .arg(&cp)
        .arg("SpyDecode")
        .arg(&bytes_path)
        .env_remove("CLASSPATH")
        .output()
        .expect("java");
    let text = check(&out, "java SpyDecode");
    for line in [
        "class=hsc.status_t",
        "seq=41",
        "tick=123456",
        "state=2",
        "fault_flags=6",
        "lateness_p99_us=12.25",
        "driver=serial",
        "version=hscd 0.1.0 (git test)",
    ] {
        assert!(
            text.lines().any(|l| l == line),
            "{line} missing from:\n{text}"
        );
    }
}
