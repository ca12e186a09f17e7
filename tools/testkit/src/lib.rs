//! Fixtures shared by the integration tests of the tool packages (hsc-tools, hsc-rig-tools):
//! a dev-dependency only, so each package's test binary keeps its own copy of the one lock
//! and none of this reaches a shipped binary.
//!
//! Module map: [`serial`] (the heavy-test lock), [`require_netns`] and [`bus_url`] (bus tests
//! only in the private namespace, ttl=0), [`workspace_bin`] and [`hscd_bin`] (other packages'
//! binaries in the shared target dir), [`check`] (a run that must succeed),
//! [`default_signals`] (children that a SIGINT can stop); `tmp.rs`: [`process_dir`]
//! (process-lifetime fixtures under the target dir, removed once their process is gone).

#![warn(missing_docs)]

mod tmp;

pub use tmp::process_dir;

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};

/// One lock for the CPU-heavy tests of every module of one test binary (daemons, emulators,
/// whole protocols): when each tool had its own test binary, cargo ran them one after another,
/// so two heavy tests of different tools never overlapped on the 2-CPU CI machine; this keeps
/// it so within a binary (cargo still runs the binaries one after another).
static HEAVY: Mutex<()> = Mutex::new(());

/// Holds the heavy-test lock for the caller's test (a panicking holder does not poison it for
/// the rest).
pub fn serial() -> MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|p| p.into_inner())
}

/// Bus tests run only inside a private network namespace (`scripts/test` makes one and sets
/// `HSC_NETNS=1`); anywhere else they fail, on purpose, with how to run them.
pub fn require_netns() {
    assert!(
        std::env::var("HSC_NETNS").as_deref() == Ok("1"),
        "this test opens UDP multicast sockets and must run inside a private network namespace \
         with HSC_NETNS=1: run `HSC_TEST_ONLY=1 scripts/test -p PACKAGE FILTER`, or HSC_NETNS=1 \
         unshare -n bash -c 'ip link set lo up && ip link set lo multicast on && ip route add \
         224.0.0.0/4 dev lo && cargo test -p PACKAGE --test it MODULE:: --offline'"
    );
}

/// The test bus on `port`: the test group, ttl=0 (nothing leaves the namespace).
pub fn bus_url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

/// A binary of any workspace package, in the target dir the running test binary lives in
/// (`target/debug/deps/it-…` → `target/debug/NAME`). `CARGO_BIN_EXE_*` names only the test's own
/// package's binaries and a dev-dependency builds only a library, so other packages' binaries
/// must be built first: `cargo build --workspace`, as scripts/test does. `package` names the
/// package to build in the failure message.
pub fn workspace_bin(name: &str, package: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("current_exe: {e}"));
    let bin = exe
        .parent()
        .and_then(std::path::Path::parent)
        .map(|d| d.join(name))
        .unwrap_or_else(|| panic!("no target dir above {}", exe.display()));
    assert!(
        bin.is_file(),
        "{} is missing: build it first (`cargo build -p {package} --bin {name}`; scripts/test does)",
        bin.display()
    );
    bin
}

/// The workspace's `hscd` (see [`workspace_bin`]).
pub fn hscd_bin() -> PathBuf {
    workspace_bin("hscd", "hsc-daemon")
}

/// The stdout of a run that must have succeeded (else its status, stdout and stderr).
pub fn check(out: &Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Starts `cmd`'s process with SIGINT and SIGTERM at their defaults. A test run started in the
/// background (`scripts/test &`, nohup) has SIGINT ignored and children inherit that; the
/// official lcm-logger is a Python script, which then never ends on the SIGINT a test sends
/// (Python installs no handler for a signal ignored at start-up). Our own binaries install
/// their handlers whatever they inherit.
pub fn default_signals(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: signal(2) is async-signal-safe, as pre_exec requires; nothing is allocated.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            Ok(())
        })
    }
}
