//! The official LCM test suite's client/server exchange (lcm-proj/lcm `test/`: `c/server.c`,
//! `python/client.py`): our `lcmtest-client` and `lcmtest-server` (`lcm/lcmtest`) against each
//! other and against Python peers written on the official `lcm` module with the official
//! lcm-gen's Python of the same schemas (`lcm/lcmtest/python/`), plus the fingerprints of our
//! generated test types against the official lcm-gen.
//!
//! The clients get `--timeout-ms 2000` instead of the official 500 (their default): a reply
//! late on this shared 2-core machine is not a conformance failure, a missing or wrong one is.

use crate::fingerprints::{official_full_fingerprints, official_structs, parse_fingerprint_lines};
use crate::support::{self, ChildGuard, PEER_TIMEOUT, run_to_completion};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::thread;
use std::time::{Duration, Instant};

/// Reply timeout the clients get here (see the module comment).
const TIMEOUT_MS: &str = "2000";

/// The official test schemas as copied into `lcm/lcmtest/types/<package>/*.lcm`.
fn lcmtest_schemas() -> Vec<PathBuf> {
    fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
        let entries =
            std::fs::read_dir(dir).unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()));
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                collect(&path, out);
            } else if path.extension().is_some_and(|e| e == "lcm") {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    collect(
        &support::workspace_root().join("lcm/lcmtest/types"),
        &mut out,
    );
    out.sort();
    assert_eq!(out.len(), 11, "the 11 official test schemas, found {out:?}");
    out
}

fn our_binary(name: &str) -> PathBuf {
    support::workspace_binary("lcm-lcmtest", name)
}

/// A Python peer of `lcm/lcmtest/python/` on the official module, with its types directory.
fn python_peer(script: &str, types: &Path, url: &str, extra: &[&str]) -> Command {
    let mut cmd = Command::new(support::lcm_python());
    cmd.arg("-u")
        .arg(
            support::workspace_root()
                .join("lcm/lcmtest/python")
                .join(script),
        )
        .arg(types)
        .args(["--url", url])
        .args(extra);
    support::peer_env(&mut cmd);
    cmd
}

/// Runs `cmd` to its end (killed after `timeout`), whatever its exit status.
fn run_with_status(name: &str, mut cmd: Command, timeout: Duration) -> (ExitStatus, String) {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd
        .spawn()
        .unwrap_or_else(|e| panic!("could not start {name}: {e}"));
    let readers: Vec<_> = [
        child
            .stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn Read + Send>),
        child
            .stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn Read + Send>),
    ]
    .into_iter()
    .flatten()
    .map(|mut r| {
        thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    })
    .collect();
    let deadline = Instant::now() + timeout;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if Instant::now() < deadline => thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("{name} did not finish within {timeout:?}");
            }
            Err(e) => panic!("{name}: wait failed: {e}"),
        }
    };
    let text: Vec<String> = readers
        .into_iter()
        .map(|h| h.join().unwrap_or_default())
        .collect();
    (status, text.join("\n--- stderr ---\n"))
}

/// A running server that printed `READY`.
fn start_server(name: &str, cmd: Command) -> ChildGuard {
    let mut server = ChildGuard::spawn(name, cmd);
    server.expect_line("READY", PEER_TIMEOUT);
    server
}

/// Publishes on `TEST_QUIT` (what stops official `server.c` too) and returns every line the
/// server printed up to and including its `quit:` summary; then it must exit cleanly.
fn quit_server(server: &mut ChildGuard, url: &str) -> Vec<String> {
    let lcm = lcm::Lcm::new(url).unwrap_or_else(|e| panic!("opening {url}: {e}"));
    let deadline = Instant::now() + PEER_TIMEOUT;
    let mut lines = Vec::new();
    loop {
        lcm.publish("TEST_QUIT", b"")
            .unwrap_or_else(|e| panic!("publishing TEST_QUIT: {e}"));
        // Resent each second: a datagram is allowed to be lost.
        while let Some(line) = server.try_line(Duration::from_secs(1)) {
            let done = line.starts_with("quit:");
            lines.push(line);
            if done {
                server.wait_success(PEER_TIMEOUT);
                return lines;
            }
        }
        assert!(
            Instant::now() < deadline,
            "server printed no quit line; so far: {lines:?}; stderr:\n{}",
            server.stderr()
        );
    }
}

/// The client's report: a PASSED line per official test, then `all tests passed`.
fn assert_client_passed(out: &str) {
    let tests = [
        ("echo", 100),
        ("test_lcmtest_primitives_t", 1000),
        ("test_lcmtest_primitives_list_t", 100),
        ("test_lcmtest_node_t", 7),
        ("test_lcmtest_multidim_array_t", 5),
        ("test_lcmtest2_cross_package_t", 100),
    ];
    let lines: Vec<&str> = out.lines().collect();
    for (i, (test, n)) in tests.iter().enumerate() {
        let want = format!("{test:<32} : PASSED ({n} iterations)");
        assert_eq!(
            lines.get(i).copied(),
            Some(want.as_str()),
            "client report:\n{out}"
        );
    }
    assert_eq!(lines.get(6).copied(), Some("all tests passed"), "{out}");
}

/// Our server's lines after a full client run: every test counted to the official number.
fn assert_server_answered_everything(lines: &[String]) {
    let text = lines.join("\n");
    for (test, n) in [
        ("test_lcmtest_primitives_t", 1000),
        ("test_lcmtest_primitives_list_t", 100),
        ("test_lcmtest_node_t", 7),
        ("test_lcmtest_multidim_array_t", 5),
        ("test_lcmtest2_cross_package_t", 100),
    ] {
        let want = format!("{test:<32} : {n} requests answered (every request field checked)");
        assert!(lines.contains(&want), "missing {want:?} in:\n{text}");
    }
    assert!(
        text.contains("client run 1 started") && !text.contains("FAILED"),
        "{text}"
    );
    let quit = lines.last().map(String::as_str).unwrap_or_default();
    assert_eq!(
        quit,
        "quit: 1 client runs, echo=100 lcmtest_primitives_t=1000 lcmtest_primitives_list_t=100 \
         lcmtest_node_t=7 lcmtest_multidim_array_t=5 lcmtest2_cross_package_t=100"
    );
}

#[test]
fn lcmtest_types_have_the_official_fingerprints() {
    let schemas = lcmtest_schemas();
    let official = official_structs(&schemas);
    let names: Vec<String> = official.keys().cloned().collect();
    let full = official_full_fingerprints(&schemas, &names);
    assert_eq!(full.len(), 11, "official fingerprints: {full:?}");

    // What our generated code (lcm/lcmtest/build.rs) compiled in, printed by both binaries.
    for bin in ["lcmtest-server", "lcmtest-client"] {
        let mut cmd = Command::new(our_binary(bin));
        cmd.arg("--fingerprints");
        let ours = parse_fingerprint_lines(&run_to_completion(bin, cmd, PEER_TIMEOUT));
        assert_eq!(
            ours, full,
            "{bin} --fingerprints vs the official generated Python"
        );
    }

    // Base hashes (lcm-gen -d) through our library.
    let set = lcm_gen::load(&schemas).unwrap_or_else(|e| panic!("lcm_gen::load: {e}"));
    let bases: BTreeMap<&str, u64> = official
        .iter()
        .map(|(n, s)| (n.as_str(), s.base_hash))
        .collect();
    for (name, base) in bases {
        assert_eq!(set.base_hash(name), Some(base), "{name}: base hash");
    }
}

#[test]
fn our_client_against_our_server() {
    let (_, url) = support::netns_url();
    let mut cmd = Command::new(our_binary("lcmtest-server"));
    cmd.args(["--lcm-url", &url, "--check-requests"]);
    let mut server = start_server("lcmtest-server", cmd);
    let mut client = Command::new(our_binary("lcmtest-client"));
    client.args(["--lcm-url", &url, "--timeout-ms", TIMEOUT_MS]);
    let out = run_to_completion("lcmtest-client", client, PEER_TIMEOUT * 3);
    assert_client_passed(&out);
    assert_server_answered_everything(&quit_server(&mut server, &url));
}

#[test]
fn our_server_against_an_official_python_client() {
    let (_, url) = support::netns_url();
    let types = support::official_python_types(&lcmtest_schemas());
    let mut cmd = Command::new(our_binary("lcmtest-server"));
    cmd.args(["--lcm-url", &url, "--check-requests"]);
    let mut server = start_server("lcmtest-server", cmd);
    let client = python_peer(
        "lcmtest_client.py",
        types.path(),
        &url,
        &["--timeout-ms", TIMEOUT_MS],
    );
    let out = run_to_completion("lcmtest_client.py", client, PEER_TIMEOUT * 6);
    assert_client_passed(&out);
    assert_server_answered_everything(&quit_server(&mut server, &url));
}

#[test]
fn our_client_against_an_official_python_server() {
    let (_, url) = support::netns_url();
    let types = support::official_python_types(&lcmtest_schemas());
    let mut server = start_server(
        "lcmtest_server.py",
        python_peer("lcmtest_server.py", types.path(), &url, &[]),
    );
    let mut client = Command::new(our_binary("lcmtest-client"));
    client.args(["--lcm-url", &url, "--timeout-ms", TIMEOUT_MS]);
    let out = run_to_completion("lcmtest-client", client, PEER_TIMEOUT * 3);
    assert_client_passed(&out);
    let lines = quit_server(&mut server, &url);
    assert_eq!(
        lines.last().map(String::as_str),
        Some(
            "quit: lcmtest_primitives_t=1000 lcmtest_primitives_list_t=100 lcmtest_node_t=7 \
             lcmtest_multidim_array_t=5 lcmtest2_cross_package_t=100"
        )
    );
}

#[test]
fn our_client_names_the_first_wrong_reply_field_and_fails() {
    // The Python server answers iteration 2 of multidim_array_t with data[2][2][2] = 27.
    let (_, url) = support::netns_url();
    let types = support::official_python_types(&lcmtest_schemas());
    let _server = start_server(
        "lcmtest_server.py --corrupt 2",
        python_peer("lcmtest_server.py", types.path(), &url, &["--corrupt", "2"]),
    );
    let mut client = Command::new(our_binary("lcmtest-client"));
    client.args(["--lcm-url", &url, "--timeout-ms", TIMEOUT_MS]);
    let (status, out) = run_with_status("lcmtest-client", client, PEER_TIMEOUT * 3);
    assert_eq!(status.code(), Some(1), "{out}");
    let want = format!(
        "{:<32} : FAILED at iteration 2: lcmtest.multidim_array_t (reply for 3): field \
         data[2][2][2]: expected 26, actual 27",
        "test_lcmtest_multidim_array_t"
    );
    assert!(out.lines().any(|l| l == want), "want {want:?} in:\n{out}");
    assert!(
        out.contains("test_lcmtest_node_t              : PASSED") && !out.contains("cross_package"),
        "the tests before ran, none after:\n{out}"
    );
}

#[test]
fn our_server_names_the_first_wrong_request_field_and_fails() {
    // The Python client sends iteration 3 of primitives_list_t with items[2].name "-2x".
    let (_, url) = support::netns_url();
    let types = support::official_python_types(&lcmtest_schemas());
    let mut cmd = Command::new(our_binary("lcmtest-server"));
    cmd.args(["--lcm-url", &url, "--check-requests"]);
    let mut server = start_server("lcmtest-server", cmd);
    let client = python_peer(
        "lcmtest_client.py",
        types.path(),
        &url,
        &["--timeout-ms", "1000", "--corrupt", "3"],
    );
    let (status, out) = run_with_status("lcmtest_client.py", client, PEER_TIMEOUT * 6);
    // The server stops answering there, so the client times out at that iteration.
    assert_eq!(status.code(), Some(1), "{out}");
    assert!(out.contains("FAILED at iteration 3: no reply"), "{out}");
    let mut lines = Vec::new();
    loop {
        let line = server.line(PEER_TIMEOUT);
        let done = line.starts_with("FAILED");
        lines.push(line);
        if done {
            break;
        }
    }
    let want = "FAILED: lcmtest.primitives_list_t request at iteration 3: field items[2].name: \
                expected \"-2\", actual \"-2x\"";
    assert_eq!(lines.last().map(String::as_str), Some(want), "{lines:?}");
    assert_eq!(server.wait(PEER_TIMEOUT), "exit status: 1");
}
