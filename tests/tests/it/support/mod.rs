//! Shared fixtures: where the official LCM peers live, the network-namespace guard, fresh
//! multicast URLs, the generated official Python, and (in `child`) a guard type for child
//! processes.
//!
//! Nothing here ever skips: a conformance test that cannot find its official peer panics with a
//! message naming the missing variable or file, because a silently skipped conformance test
//! looks exactly like a passing one.

mod child;

pub use child::{ChildGuard, run_to_completion};

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU16, Ordering};
use std::time::{Duration, Instant};

/// The multicast group every test uses; tests are kept apart by port.
pub const GROUP: &str = "239.255.76.67";

/// How long any single wait for a peer may take before the test fails.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(20);

/// Value of a variable `scripts/test` exports; panics (never skips) when it is missing.
pub fn required_env(name: &str) -> String {
    match std::env::var(name) {
        Ok(v) if !v.is_empty() => v,
        _ => panic!(
            "{name} is not set: the official-LCM conformance tests need it. Run them through \
             scripts/test, or export HSC_LCM_PYTHON, HSC_LCM_BIN, HSC_LCM_JAR, HSC_LCM_LIB and \
             HSC_LCM_INCLUDE yourself (see the top of scripts/test)."
        ),
    }
}

fn required_path(var: &str, join: Option<&str>) -> PathBuf {
    let base = PathBuf::from(required_env(var));
    let path = match join {
        Some(rest) => base.join(rest),
        None => base,
    };
    assert!(
        path.exists(),
        "{} (from {var}) does not exist: the official LCM 1.5.3 install is incomplete",
        path.display()
    );
    path
}

/// The venv python that can `import lcm` (official 1.5.3 bindings).
pub fn lcm_python() -> PathBuf {
    required_path("HSC_LCM_PYTHON", None)
}

/// An official LCM tool (`lcm-gen`, `lcm-logger`, `lcm-logplayer`) from `HSC_LCM_BIN`.
pub fn lcm_tool(name: &str) -> PathBuf {
    required_path("HSC_LCM_BIN", Some(name))
}

/// The official `lcm.jar`.
pub fn lcm_jar() -> PathBuf {
    required_path("HSC_LCM_JAR", None)
}

/// Directory holding the official `liblcm.so`, added to `LD_LIBRARY_PATH` of every peer.
pub fn lcm_lib_dir() -> PathBuf {
    let dir = required_path("HSC_LCM_LIB", None);
    assert!(
        dir.join("liblcm.so").exists(),
        "{} has no liblcm.so (HSC_LCM_LIB)",
        dir.display()
    );
    dir
}

/// Directory holding the official LCM headers (`lcm/lcm.h`).
pub fn lcm_include_dir() -> PathBuf {
    let dir = required_path("HSC_LCM_INCLUDE", None);
    assert!(
        dir.join("lcm/lcm.h").exists(),
        "{} has no lcm/lcm.h (HSC_LCM_INCLUDE)",
        dir.display()
    );
    dir
}

/// `tests/peers/<name>`.
pub fn peer_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("peers")
        .join(name)
}

/// `tests/fixtures/<rel>`.
pub fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
}

/// The workspace root (parent of `tests/`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// The other packages' binaries this suite runs, as (package, binary).
const WORKSPACE_BINARIES: [(&str, &str); 4] = [
    ("lcm-gen", "lcm-gen"),
    ("lcm-bench", "lcm-bench"),
    ("lcm-lcmtest", "lcmtest-server"),
    ("lcm-lcmtest", "lcmtest-client"),
];

/// A binary of another workspace package, built (a no-op when it is up to date) with the
/// profile of this test binary, so the test never runs a stale copy. `cargo test -p hsc-tests`
/// alone does not build other packages' binaries.
///
/// All of [`WORKSPACE_BINARIES`] are built by one `cargo build`, once per test process: the
/// first caller builds, the others wait for it (no queue of cargo runs on cargo's lock).
/// `--workspace` (with `--bin` choosing the targets) resolves features for the whole workspace,
/// as scripts/test's `cargo build --workspace --all-targets` does, and `HSC_CARGO_FEATURES`
/// (which scripts/test sets to its build's `--features`) adds the same features; so after that
/// build this one is a no-op. With `-p PACKAGE` instead, cargo resolves the features of that package
/// alone, which differ (proc-macro2, syn, clap, thiserror, lcm, lcm-gen: a second build of
/// each), and CI compiled them inside the test phase, in about a minute of this binary's time.
pub fn workspace_binary(package: &str, bin: &str) -> PathBuf {
    assert!(
        WORKSPACE_BINARIES.contains(&(package, bin)),
        "{package}/{bin} is not in support::WORKSPACE_BINARIES: add it there"
    );
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    let profile_dir = BUILT.get_or_init(build_workspace_binaries);
    let path = profile_dir.join(bin);
    assert!(
        path.exists(),
        "{} missing after building {package}",
        path.display()
    );
    path
}

/// Builds every one of [`WORKSPACE_BINARIES`]; returns the profile dir they are in.
fn build_workspace_binaries() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("current_exe: {e}"));
    // target/<profile>/deps/it-<hash>
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .unwrap_or_else(|| panic!("unexpected test binary location {}", exe.display()));
    let profile = profile_dir
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("debug");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(workspace_root())
        .args(["build", "--offline", "--quiet", "--workspace"]);
    for (_, bin) in WORKSPACE_BINARIES {
        cmd.args(["--bin", bin]);
    }
    // A test target (lcm-bench's small `cli`, the only one of that name) makes cargo resolve
    // features with the dev-dependencies, as the build step's `--all-targets` does: without
    // it serde lacks the `alloc` that criterion (a dev-dependency) adds, and serde, lcm,
    // lcm-gen and lcm-lcmtest would be built a second time.
    cmd.args(["--test", "cli"]);
    match std::env::var("HSC_CARGO_FEATURES") {
        Ok(f) if !f.is_empty() => {
            cmd.args(["--features", &f]);
        }
        _ => {}
    }
    match profile {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        other => {
            cmd.args(["--profile", other]);
        }
    }
    cmd.env(
        "CARGO_TARGET_DIR",
        profile_dir.parent().unwrap_or(profile_dir),
    );
    run_to_completion(
        "cargo build (the suite's workspace binaries)",
        cmd,
        PEER_TIMEOUT * 15,
    );
    profile_dir.to_path_buf()
}

/// Panics unless the test runs inside the private network namespace `scripts/test` creates.
/// Every test that opens a multicast socket calls this first.
pub fn require_netns() {
    if std::env::var("HSC_NETNS").as_deref() != Ok("1") {
        panic!(
            "this test opens UDP multicast sockets and must run inside a private network \
             namespace with HSC_NETNS=1. Use scripts/test, or: HSC_NETNS=1 unshare -n bash -c \
             'ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo \
             && cargo test -p hsc-tests --offline'"
        );
    }
}

static NEXT_PORT: AtomicU16 = AtomicU16::new(7810);

/// A multicast port no other test in this binary uses (tests run in parallel).
pub fn fresh_port() -> u16 {
    NEXT_PORT.fetch_add(1, Ordering::Relaxed)
}

/// `udpm://239.255.76.67:PORT?ttl=0` for the given port.
pub fn udpm_url(port: u16) -> String {
    format!("udpm://{GROUP}:{port}?ttl=0")
}

/// Checks the namespace guard and hands out a fresh URL in one step.
pub fn netns_url() -> (u16, String) {
    require_netns();
    let port = fresh_port();
    (port, udpm_url(port))
}

/// A `Command` for the official python with the peer environment set.
pub fn python_command(script: &str) -> Command {
    let mut cmd = Command::new(lcm_python());
    cmd.arg("-u").arg(peer_file(script));
    peer_env(&mut cmd);
    cmd
}

/// Environment every official peer gets: liblcm on the library path, no stray default URL.
pub fn peer_env(cmd: &mut Command) {
    let lib = lcm_lib_dir();
    let ld = match std::env::var("LD_LIBRARY_PATH") {
        Ok(old) if !old.is_empty() => format!("{}:{old}", lib.display()),
        _ => lib.display().to_string(),
    };
    cmd.env("LD_LIBRARY_PATH", ld);
    // Peers are always given an explicit URL; this keeps a forgotten one off the default port.
    cmd.env("LCM_DEFAULT_URL", "udpm://239.255.76.67:7666?ttl=0");
}

/// Official Python for `schemas` (one lcm-gen call per file, because the `package` directive
/// leaks across files in one call), all in one temporary directory usable as a `sys.path` entry.
pub fn official_python_types(schemas: &[PathBuf]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let lcmgen = lcm_tool("lcm-gen");
    for file in schemas {
        let mut cmd = Command::new(&lcmgen);
        cmd.arg("-p").arg("--ppath").arg(dir.path()).arg(file);
        peer_env(&mut cmd);
        run_to_completion("lcm-gen -p", cmd, PEER_TIMEOUT);
    }
    dir
}

/// The six fixture schemas under `tests/fixtures/lcm`.
pub fn fixture_schemas() -> Vec<PathBuf> {
    [
        "demo/point_t",
        "demo/sample_t",
        "demo/matrix_t",
        "extra/plain_t",
        "extra/tree_t",
        "extra/wrap_t",
    ]
    .iter()
    .map(|n| fixture(&format!("lcm/{n}.lcm")))
    .collect()
}

/// Wall-clock microseconds since the Unix epoch (the unit of `recv_utime` and log timestamps).
pub fn wall_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
}

/// Lower-case hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        s.push(char::from(DIGITS[usize::from(b >> 4)]));
        s.push(char::from(DIGITS[usize::from(b & 0xf)]));
    }
    s
}

/// Bytes of a hex string; panics on malformed hex (only our own peers produce it).
pub fn unhex(text: &str) -> Vec<u8> {
    assert!(
        text.len() % 2 == 0,
        "odd-length hex from a peer: {text:.80}"
    );
    (0..text.len())
        .step_by(2)
        .map(|i| {
            u8::from_str_radix(&text[i..i + 2], 16)
                .unwrap_or_else(|e| panic!("bad hex from a peer at {i}: {e}"))
        })
        .collect()
}

/// Sends with `send` and waits for the pattern message (`channel`, `size`, `salt`) on `sub`,
/// sending again (up to 5 tries) when nothing arrives within 2 s: the kernel may drop a burst
/// of fragments under load, which is not a conformance failure, but a wrong channel or wrong
/// bytes is. Messages that are exact copies of an earlier expected one (a late retry) are
/// skipped; anything else fails the test.
pub fn expect_pattern_message(
    sub: &lcm::Subscription,
    channel: &str,
    size: usize,
    salt: u8,
    earlier: &[(String, usize, u8)],
    mut send: impl FnMut(),
) -> lcm::ReceivedMessage {
    for _attempt in 0..5 {
        send();
        let deadline = Instant::now() + Duration::from_secs(2);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            let msg = match sub.recv_timeout(left) {
                Ok(Some(m)) => m,
                Ok(None) => break,
                Err(e) => panic!("subscription failed: {e}"),
            };
            let is = |c: &str, n: usize, s: u8| {
                msg.channel == c && hsc_tests::payload::first_mismatch(&msg.data, n, s).is_none()
            };
            if is(channel, size, salt) {
                return msg;
            }
            if earlier.iter().any(|(c, n, s)| is(c, *n, *s)) {
                continue;
            }
            panic!(
                "expected {size} pattern bytes (salt {salt}) on {channel:?}, got {} bytes on {:?} \
                 (first difference at byte {:?})",
                msg.data.len(),
                msg.channel,
                hsc_tests::payload::first_mismatch(&msg.data, size, salt)
            );
        }
    }
    panic!("no {size}-byte message on {channel:?} after 5 sends")
}
