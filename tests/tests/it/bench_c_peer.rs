//! Smoke test of the C benchmark peer `peers/c/lcm_bench_c.c` that `scripts/bench-lcm` runs
//! against the official liblcm: it compiles with the official headers, and a short ping-pong
//! through it prints the JSON line the script parses, also against our `lcm-bench pong`. The
//! benchmark itself is too slow for CI.

use crate::support::{self, ChildGuard, PEER_TIMEOUT, run_to_completion};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Compiles the C peer into `dir` with the official headers and library.
fn compile_c_peer(dir: &Path) -> PathBuf {
    let bin = dir.join("lcm_bench_c");
    let (include, lib) = (support::lcm_include_dir(), support::lcm_lib_dir());
    let mut cc = Command::new("gcc");
    cc.arg("-O2")
        .arg("-Wall")
        .arg("-Werror")
        .arg(format!("-I{}", include.display()))
        .arg(support::peer_file("c/lcm_bench_c.c"))
        .arg(format!("-L{}", lib.display()))
        .arg("-llcm")
        .arg("-lpthread")
        .arg("-o")
        .arg(&bin);
    run_to_completion("gcc lcm_bench_c.c", cc, PEER_TIMEOUT * 3);
    bin
}

/// Runs a short C ping against whatever pong listens on `url` and checks its JSON line.
fn c_ping(bin: &Path, url: &str) {
    let mut ping = Command::new(bin);
    ping.args([
        "ping", "--url", url, "--size", "200", "--count", "200", "--warmup", "20",
    ]);
    support::peer_env(&mut ping);
    let out = run_to_completion("lcm_bench_c ping", ping, PEER_TIMEOUT);
    let json = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line from lcm_bench_c ping:\n{out}"));
    let v: Value = serde_json::from_str(json).unwrap_or_else(|e| panic!("bad JSON ({e}): {json}"));
    assert_eq!(v["impl"], "c");
    assert_eq!(v["mode"], "ping");
    assert_eq!(v["size"], 200);
    assert_eq!(v["count"], 200);
    assert_eq!(v["bad_size"], 0, "echoes of the wrong size: {json}");
    let p50 = v["p50_us"].as_f64().unwrap_or(-1.0);
    let max = v["max_us"].as_f64().unwrap_or(-1.0);
    assert!(p50 > 0.0 && p50 <= max, "implausible percentiles: {json}");
}

#[test]
fn c_bench_peer_compiles_and_answers_pings() {
    let (_, url) = support::netns_url();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let bin = compile_c_peer(dir.path());
    let mut pong_cmd = Command::new(&bin);
    pong_cmd.args(["pong", "--url", &url]);
    support::peer_env(&mut pong_cmd);
    let mut pong = ChildGuard::spawn("lcm_bench_c pong", pong_cmd);
    pong.expect_line("READY", PEER_TIMEOUT);
    c_ping(&bin, &url);
}

#[test]
fn c_ping_through_our_lcm_bench_pong() {
    // The two benchmark programs speak the same protocol: liblcm's ping is echoed by ours.
    let (_, url) = support::netns_url();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let bin = compile_c_peer(dir.path());
    let mut pong_cmd = Command::new(support::workspace_binary("lcm-bench", "lcm-bench"));
    pong_cmd.args(["--lcm-url", &url, "pong"]);
    let mut pong = ChildGuard::spawn("lcm-bench pong", pong_cmd);
    pong.expect_line("READY", PEER_TIMEOUT);
    c_ping(&bin, &url);
}
