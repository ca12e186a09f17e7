//! `lcm-bench` as `scripts/bench-lcm` runs it: the JSON line it prints is what the comparison
//! parses, so its shape is tested here (flood over memq; ping/pong over udpm in the namespace,
//! port 17650). Its own test binary, so the ping/pong never runs beside lcm's udpm tests.
#![allow(clippy::unwrap_used)] // a failed unwrap is a failed test

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_lcm-bench");

/// The last stdout line that starts with `{`.
fn json_line(out: &[u8]) -> String {
    let text = String::from_utf8_lossy(out);
    text.lines()
        .rfind(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in:\n{text}"))
        .to_owned()
}

fn field<'a>(json: &'a str, key: &str) -> &'a str {
    let at = json
        .find(&format!("\"{key}\":"))
        .unwrap_or_else(|| panic!("{key} missing from {json}"));
    let rest = &json[at + key.len() + 3..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim_matches('"')
}

/// Multicast tests may only run in a private network namespace (scripts/test sets HSC_NETNS=1
/// after `unshare -n`). Never skip silently, never touch the host network.
fn require_netns() {
    if std::env::var("HSC_NETNS").as_deref() != Ok("1") {
        panic!(
            "this test opens UDP multicast sockets and must run in a private network namespace \
             with HSC_NETNS=1. Run `HSC_TEST_ONLY=1 scripts/test -p lcm-bench`"
        );
    }
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn flood_at_a_fixed_rate_over_memq_loses_nothing() {
    let out = Command::new(BIN)
        .args([
            "flood",
            "--lcm-url",
            "memq://bench",
            "--rate",
            "2000",
            "--seconds",
            "0.1",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = json_line(&out.stdout);
    assert_eq!(field(&j, "impl"), "rust");
    assert_eq!(field(&j, "mode"), "flood_rate");
    assert_eq!(field(&j, "sent"), "200");
    assert_eq!(field(&j, "received"), "200");
    assert_eq!(field(&j, "lost"), "0");
}

#[test]
fn bad_url_is_a_clear_error() {
    let out = Command::new(BIN)
        .args(["flood", "--url", "udpm://?tll=0", "--rate", "10"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "a URL lcm refuses is a usage error"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("tll"));
    let out = Command::new(BIN)
        .args(["flood", "--lcm-url", "memq://bench", "--rate", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "--rate 0");
}

#[test]
fn ping_through_pong_over_udpm() {
    require_netns();
    let url = "udpm://239.255.76.67:17650?ttl=0";
    for via in ["handler", "queue"] {
        let mut pong = Command::new(BIN)
            .args(["pong", "--lcm-url", url, "--via", via])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut ready = String::new();
        BufReader::new(pong.stdout.take().unwrap())
            .read_line(&mut ready)
            .unwrap();
        assert_eq!(ready.trim(), "READY");
        let _pong = Kill(pong);
        let out = Command::new(BIN)
            .args(["ping", "--lcm-url", url, "--via", via])
            .args(["--size", "100000", "--count", "20", "--warmup", "2"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j = json_line(&out.stdout);
        assert_eq!(field(&j, "mode"), "ping");
        assert_eq!(field(&j, "via"), via);
        assert_eq!(field(&j, "count"), "20");
        assert_eq!(field(&j, "bad_size"), "0");
        for key in ["p50_us", "p90_us", "p99_us", "p999_us", "max_us"] {
            let us: f64 = field(&j, key).parse().unwrap();
            assert!(
                us > 0.0 && us < Duration::from_secs(1).as_micros() as f64,
                "{key}={us}"
            );
        }
    }
}
