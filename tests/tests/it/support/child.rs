//! A guard type for child processes (official peers, tools): killed and reaped on drop, stdout
//! as lines on a channel, stderr collected for failure messages, every wait bounded.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::CommandExt;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

/// A running child process that is killed (and reaped) when the guard is dropped, so a failing
/// assertion never leaves a peer behind. Its stdout arrives line by line on a channel and its
/// stderr is collected for failure messages.
#[derive(Debug)]
pub struct ChildGuard {
    name: String,
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<String>,
    stderr: Arc<Mutex<String>>,
}

impl ChildGuard {
    /// Spawns `cmd` with piped stdin/stdout/stderr.
    pub fn spawn(name: &str, mut cmd: Command) -> Self {
        cmd.stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        // A test run started in the background (`scripts/test &`, nohup) has SIGINT ignored,
        // and children inherit that; the official lcm-logger is a Python script that then never
        // sees the SIGINT [`Self::interrupt`] sends (Python installs no handler for a signal
        // ignored at start-up) — CI once waited 20 s for it. Peers start with the default.
        // SAFETY: signal(2) is async-signal-safe, as pre_exec requires; no allocation.
        unsafe {
            cmd.pre_exec(|| {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                libc::signal(libc::SIGTERM, libc::SIG_DFL);
                Ok(())
            });
        }
        let mut child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("could not start {name} ({cmd:?}): {e}"));
        let stdin = child.stdin.take();
        let (tx, lines) = mpsc::channel();
        if let Some(out) = child.stdout.take() {
            thread::spawn(move || {
                for line in BufReader::new(out).lines() {
                    let Ok(line) = line else { break };
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        let stderr = Arc::new(Mutex::new(String::new()));
        if let Some(mut err) = child.stderr.take() {
            let sink = Arc::clone(&stderr);
            thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while let Ok(n) = err.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    if let Ok(mut s) = sink.lock() {
                        s.push_str(&String::from_utf8_lossy(&buf[..n]));
                    }
                }
            });
        }
        Self {
            name: name.to_owned(),
            child,
            stdin,
            lines,
            stderr,
        }
    }

    /// What the child wrote to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// The next stdout line, or a panic naming the child and its stderr after `timeout`.
    pub fn line(&mut self, timeout: Duration) -> String {
        match self.lines.recv_timeout(timeout) {
            Ok(line) => line,
            Err(RecvTimeoutError::Timeout) => panic!(
                "{}: no output line within {timeout:?}; stderr:\n{}",
                self.name,
                self.stderr()
            ),
            Err(RecvTimeoutError::Disconnected) => {
                let status = self.wait(Duration::from_secs(2));
                panic!(
                    "{}: stdout closed ({status}) before the expected line; stderr:\n{}",
                    self.name,
                    self.stderr()
                )
            }
        }
    }

    /// The next stdout line, or `None` after `timeout` of silence; panics if stdout closed.
    pub fn try_line(&mut self, timeout: Duration) -> Option<String> {
        match self.lines.recv_timeout(timeout) {
            Ok(line) => Some(line),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => {
                let status = self.wait(Duration::from_secs(2));
                panic!(
                    "{}: stdout closed ({status}); stderr:\n{}",
                    self.name,
                    self.stderr()
                )
            }
        }
    }

    /// Reads lines until one equals `want` (peers announce readiness this way).
    pub fn expect_line(&mut self, want: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if self.line(left) == want {
                return;
            }
        }
    }

    /// Writes one line to the child's stdin.
    pub fn send_line(&mut self, line: &str) {
        let name = self.name.clone();
        let stdin = self
            .stdin
            .as_mut()
            .unwrap_or_else(|| panic!("{name}: stdin already closed"));
        if let Err(e) = writeln!(stdin, "{line}") {
            panic!(
                "{name}: writing to stdin failed: {e}; stderr:\n{}",
                self.stderr()
            );
        }
    }

    /// Closes stdin, which tells line-driven peers that the input is over.
    pub fn close_stdin(&mut self) {
        self.stdin = None;
    }

    /// Sends SIGINT (how lcm-logger is told to flush and exit).
    pub fn interrupt(&self) {
        let Ok(pid) = libc::pid_t::try_from(self.child.id()) else {
            return;
        };
        // SAFETY: kill(2) on a pid we spawned and have not reaped yet; no memory is involved.
        unsafe {
            libc::kill(pid, libc::SIGINT);
        }
    }

    /// Waits up to `timeout` for the child to exit; kills it if it does not. Returns a
    /// description of how it ended.
    pub fn wait(&mut self, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return status.to_string(),
                Ok(None) if Instant::now() < deadline => thread::sleep(Duration::from_millis(20)),
                Ok(None) => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    return format!("killed after {timeout:?}");
                }
                Err(e) => return format!("wait failed: {e}"),
            }
        }
    }

    /// Waits for a clean exit and panics (with stderr) on anything else.
    pub fn wait_success(&mut self, timeout: Duration) {
        self.close_stdin();
        let deadline = Instant::now() + timeout;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) if status.success() => return,
                Ok(Some(status)) => panic!(
                    "{} exited with {status}; stderr:\n{}",
                    self.name,
                    self.stderr()
                ),
                Ok(None) if Instant::now() < deadline => thread::sleep(Duration::from_millis(20)),
                Ok(None) => panic!(
                    "{} did not exit within {timeout:?}; stderr:\n{}",
                    self.name,
                    self.stderr()
                ),
                Err(e) => panic!("{}: wait failed: {e}", self.name),
            }
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.stdin = None;
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// Runs a command to completion with a timeout and returns its stdout; panics with its stderr
/// when it fails.
pub fn run_to_completion(name: &str, cmd: Command, timeout: Duration) -> String {
    let mut guard = ChildGuard::spawn(name, cmd);
    guard.close_stdin();
    let mut out = Vec::new();
    let deadline = Instant::now() + timeout;
    loop {
        match guard
            .lines
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
        {
            Ok(line) => out.push(line),
            Err(RecvTimeoutError::Disconnected) => break,
            Err(RecvTimeoutError::Timeout) => {
                panic!(
                    "{name} did not finish within {timeout:?}; stderr:\n{}",
                    guard.stderr()
                )
            }
        }
    }
    guard.wait_success(deadline.saturating_duration_since(Instant::now()) + Duration::from_secs(1));
    out.join("\n")
}
