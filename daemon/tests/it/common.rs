//! Shared by the end-to-end tests: run the built `hscd` on a private bus ([`Daemon`]), or the
//! daemon in this process on a named `memq://` bus ([`InProcess`]), and talk to it with our
//! `lcm` and `hsc-lcmtypes` ([`Bus`]).
#![allow(dead_code)]

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, trial_cmd_t, wheel_state_t};
use lcm::{Lcm, Message, SubscribeOptions, Subscription};

/// The bus tests that run a real-time hscd share the machine; the flood test must have it to
/// itself (its floods take both CPUs, and its loop-timing figures are meant unloaded). When
/// each test file was its own binary, cargo ran the flood binary alone; this keeps it so.
static BUS: RwLock<()> = RwLock::new(());

/// For a bus test that may run beside others (not beside the flood).
pub fn bus_shared() -> RwLockReadGuard<'static, ()> {
    BUS.read().unwrap_or_else(|p| p.into_inner())
}

/// For the flood test: no other bus test runs meanwhile.
pub fn bus_alone() -> RwLockWriteGuard<'static, ()> {
    BUS.write().unwrap_or_else(|p| p.into_inner())
}

/// These tests open UDP multicast sockets: only inside a private network namespace.
pub fn require_netns() {
    if std::env::var("HSC_NETNS").as_deref() != Ok("1") {
        panic!(
            "this test runs hscd on UDP multicast and must run in a private network namespace \
             with HSC_NETNS=1. Run `scripts/test`, or:\n  unshare -n bash -c 'ip link set lo up \
             && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && HSC_NETNS=1 \
             cargo test -p hsc-daemon --offline'"
        );
    }
}

/// A ttl=0 bus of its own for each test (ports 17701..17799 belong to these tests).
pub fn url(port: u16) -> String {
    assert!((17701..17800).contains(&port));
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

/// A config file in a temp dir (kept alive by the returned guard).
pub fn config_file(toml: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let path = dir.path().join("hscd.toml");
    std::fs::write(&path, toml).unwrap_or_else(|e| panic!("write config: {e}"));
    (dir, path)
}

/// A running hscd. Its output is read as it comes (a full pipe would stall its logging).
pub struct Daemon {
    child: Child,
    /// The tolerant default config of [`Daemon::start`], kept alive while hscd runs.
    _config: Option<tempfile::TempDir>,
    stdout: Option<std::thread::JoinHandle<String>>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

fn reader<R: Read + Send + 'static>(r: Option<R>) -> Option<std::thread::JoinHandle<String>> {
    r.map(|mut r| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    })
}

/// How an hscd run ended.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Finished {
    /// The `hscd_summary` JSON object printed on exit.
    pub fn summary(&self) -> serde_json::Value {
        let line = self
            .stdout
            .lines()
            .find(|l| l.contains("hscd_summary"))
            .unwrap_or_else(|| {
                panic!(
                    "no summary line; stdout {}\nstderr {}",
                    self.stdout, self.stderr
                )
            });
        let v: serde_json::Value =
            serde_json::from_str(line).unwrap_or_else(|e| panic!("summary json: {e}: {line}"));
        v["hscd_summary"].clone()
    }
}

impl Daemon {
    /// Starts hscd on `url`. Without a `--config` among `args` it gets the shipped defaults
    /// except `watchdog.overrun_fault_s = 2`: these tests run hscd on the real-time clock on a
    /// shared 2-core machine, where a host stall of 100 ms (the default latch) is not the
    /// behaviour under test. Tests of the OVERRUN latch pass their own config.
    pub fn start(url: &str, args: &[&str]) -> Daemon {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_hscd"));
        let mut config = None;
        if !args.contains(&"--config") {
            let (dir, path) = config_file("[watchdog]\noverrun_fault_s = 2.0\n");
            cmd.arg("--config").arg(path);
            config = Some(dir);
        }
        let mut child = cmd
            .arg("--lcm-url")
            .arg(url)
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("spawning hscd: {e}"));
        let stdout = reader(child.stdout.take());
        let stderr = reader(child.stderr.take());
        Daemon {
            child,
            _config: config,
            stdout,
            stderr,
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Sends a signal (SIGINT, SIGTERM).
    pub fn signal(&self, sig: i32) {
        // SAFETY: plain kill(2) on our own child.
        let rc = unsafe { libc::kill(self.pid(), sig) };
        assert_eq!(rc, 0, "kill failed");
    }

    /// Waits for exit (killing it after `timeout`, which fails the test).
    pub fn wait(mut self, timeout: Duration) -> Finished {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().unwrap_or(None) {
                let join = |h: Option<std::thread::JoinHandle<String>>| {
                    h.and_then(|h| h.join().ok()).unwrap_or_default()
                };
                let stdout = join(self.stdout.take());
                let stderr = join(self.stderr.take());
                return Finished {
                    status,
                    stdout,
                    stderr,
                };
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("hscd did not exit within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A named in-process bus for one test: `memq://NAME` (no sockets, no namespace).
pub fn memq(name: &str) -> String {
    format!("memq://{name}")
}

/// hscd in this process: `hsc_daemon::app::run` on a thread, on the caller's `memq://` bus,
/// from the same flags through the same library code as the binary (`Cli`, its config,
/// `Options::validate`), stopped by setting its shutdown flag as SIGINT would.
pub struct InProcess {
    run: Option<std::thread::JoinHandle<anyhow::Result<hsc_daemon::app::RunReport>>>,
    shutdown: std::sync::Arc<std::sync::atomic::AtomicBool>,
    _config: Option<tempfile::TempDir>,
}

impl InProcess {
    /// Starts the daemon on `url` (a `memq://NAME` the test's [`Bus`] also opens). As
    /// [`Daemon::start`]: without `--config` among `args`, the shipped defaults with
    /// `watchdog.overrun_fault_s = 2`.
    pub fn start(url: &str, args: &[&str]) -> InProcess {
        use clap::Parser as _;
        assert!(
            url.starts_with("memq://"),
            "in-process hscd runs on memq, not {url}"
        );
        let mut argv = vec!["hscd".to_owned(), "--lcm-url".to_owned(), url.to_owned()];
        let mut config = None;
        if !args.contains(&"--config") {
            let (dir, path) = config_file("[watchdog]\noverrun_fault_s = 2.0\n");
            argv.push("--config".to_owned());
            argv.push(path.to_string_lossy().into_owned());
            config = Some(dir);
        }
        argv.extend(args.iter().map(|a| (*a).to_owned()));
        let cli = hsc_daemon::cli::Cli::try_parse_from(&argv)
            .unwrap_or_else(|e| panic!("hscd flags {argv:?}: {e}"));
        let source = cli.config_source();
        let cfg = cli
            .effective_config(&source)
            .unwrap_or_else(|e| panic!("config: {e}"));
        let opts = cli.options(cfg).unwrap_or_else(|e| panic!("flags: {e}"));
        let bus = Lcm::new(url).unwrap_or_else(|e| panic!("lcm {url}: {e}"));
        let shutdown = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = shutdown.clone();
        let run = std::thread::Builder::new()
            .name("hscd-in-process".into())
            .spawn(move || hsc_daemon::app::run(opts, bus, flag))
            .unwrap_or_else(|e| panic!("spawning hscd: {e}"));
        InProcess {
            run: Some(run),
            shutdown,
            _config: config,
        }
    }

    /// What SIGINT/SIGTERM does to hscd: the loop stops cleanly (motor off, queues drained).
    pub fn stop(&self) {
        self.shutdown
            .store(true, std::sync::atomic::Ordering::Release);
    }

    /// Waits for the run to end (stopping it after `timeout`, which fails the test). The
    /// result reads like a process's: exit 0 and the `hscd_summary` line on stdout, or exit 1
    /// and the error on stderr.
    pub fn wait(mut self, timeout: Duration) -> Finished {
        use std::os::unix::process::ExitStatusExt as _;
        let deadline = Instant::now() + timeout;
        let Some(run) = self.run.take() else {
            panic!("waited twice");
        };
        while !run.is_finished() {
            if Instant::now() > deadline {
                self.stop();
                let _ = run.join();
                panic!("in-process hscd did not finish within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        match run.join() {
            Ok(Ok(report)) => Finished {
                status: ExitStatus::from_raw(0),
                stdout: format!("{}\n", report.summary_json()),
                stderr: String::new(),
            },
            Ok(Err(e)) => Finished {
                status: ExitStatus::from_raw(1 << 8),
                stdout: String::new(),
                stderr: format!("{e:#}"),
            },
            Err(_) => panic!("in-process hscd panicked"),
        }
    }
}

impl Drop for InProcess {
    fn drop(&mut self) {
        self.stop();
        if let Some(run) = self.run.take() {
            let _ = run.join();
        }
    }
}

/// Everything hscd published, as our types decode it.
#[derive(Debug, Default)]
pub struct Seen {
    pub wheel: Vec<wheel_state_t>,
    pub authority: Vec<authority_t>,
    pub status: Vec<status_t>,
    pub events: Vec<event_t>,
}

/// Our side of the bus.
pub struct Bus {
    pub lcm: Lcm,
    sub: Subscription,
    pub seen: Seen,
    seq: i64,
}

impl Bus {
    pub fn new(url: &str) -> Bus {
        let lcm = Lcm::new(url).unwrap_or_else(|e| panic!("lcm {url}: {e}"));
        let sub = lcm
            .subscribe(
                "HSC_WHEEL_STATE|HSC_AUTHORITY|HSC_STATUS|HSC_EVENT",
                SubscribeOptions::unlimited(),
            )
            .unwrap_or_else(|e| panic!("subscribe: {e}"));
        Bus {
            lcm,
            sub,
            seen: Seen::default(),
            seq: 1_000,
        }
    }

    /// Receives for up to `timeout` or until `stop` says so (checked after each message).
    pub fn pump_until(&mut self, timeout: Duration, mut stop: impl FnMut(&Seen) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            if stop(&self.seen) {
                return true;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            let Ok(Some(m)) = self.sub.recv_timeout(left.min(Duration::from_millis(20))) else {
                continue;
            };
            let s = &mut self.seen;
            match m.channel.as_str() {
                "HSC_WHEEL_STATE" => s.wheel.extend(wheel_state_t::decode(&m.data).ok()),
                "HSC_AUTHORITY" => s.authority.extend(authority_t::decode(&m.data).ok()),
                "HSC_STATUS" => s.status.extend(status_t::decode(&m.data).ok()),
                "HSC_EVENT" => s.events.extend(event_t::decode(&m.data).ok()),
                _ => {}
            }
        }
    }

    /// Receives everything arriving within `quiet` of the previous message (use it once the
    /// daemon has exited: a running daemon never goes quiet).
    pub fn drain(&mut self, quiet: Duration) {
        while let Ok(Some(m)) = self.sub.recv_timeout(quiet) {
            let s = &mut self.seen;
            match m.channel.as_str() {
                "HSC_WHEEL_STATE" => s.wheel.extend(wheel_state_t::decode(&m.data).ok()),
                "HSC_AUTHORITY" => s.authority.extend(authority_t::decode(&m.data).ok()),
                "HSC_STATUS" => s.status.extend(status_t::decode(&m.data).ok()),
                "HSC_EVENT" => s.events.extend(event_t::decode(&m.data).ok()),
                _ => {}
            }
        }
    }

    /// Waits for the daemon's first status (it is up and subscribed).
    pub fn wait_ready(&mut self) {
        let ok = self.pump_until(Duration::from_secs(20), |s| !s.status.is_empty());
        assert!(ok, "no HSC_STATUS from hscd within 20 s");
    }

    pub fn next_seq(&mut self) -> i64 {
        self.seq += 1;
        self.seq
    }

    /// A trial command with the paper's condition fields.
    pub fn command(&mut self, command: i8) -> trial_cmd_t {
        trial_cmd_t {
            utime: 1,
            seq: self.next_seq(),
            command,
            condition: trial_cmd_t::CONDITION_ADAPTIVE,
            epsilon_nm: 0.1,
            solver: trial_cmd_t::SOLVER_CLAMP,
            fixed_b_a_nms_per_rad: 0.01,
            fixed_k_a_nm_per_rad: 1.0,
            participant_id: "P00".into(),
            session_id: "e2e".into(),
            trial_id: 4,
            source: "daemon-e2e".into(),
        }
    }

    pub fn publish<M: Message>(&self, channel: &str, msg: &M) {
        self.lcm
            .publish_message(channel, msg)
            .unwrap_or_else(|e| panic!("publish {channel}: {e}"));
    }

    /// Publishes a command and waits for the event answering it.
    pub fn send_command(&mut self, cmd: &trial_cmd_t) -> event_t {
        let before = self.seen.events.len();
        self.publish("HSC_TRIAL_CMD", cmd);
        let seq = cmd.seq;
        let answered = |s: &Seen| s.events[before..].iter().any(|e| e.cmd_seq == seq);
        assert!(
            self.pump_until(Duration::from_secs(5), answered),
            "command seq {seq} not answered"
        );
        self.seen.events[before..]
            .iter()
            .find(|e| e.cmd_seq == seq)
            .cloned()
            .unwrap_or_default()
    }

    /// Waits for a wheel state satisfying `pred`, returns it.
    pub fn wait_wheel(
        &mut self,
        timeout: Duration,
        pred: impl Fn(&wheel_state_t) -> bool,
    ) -> wheel_state_t {
        let ok = self.pump_until(timeout, |s| s.wheel.iter().any(&pred));
        assert!(
            ok,
            "no matching wheel state within {timeout:?}; {} seen, last {:?}, last status {:?}",
            self.seen.wheel.len(),
            self.seen.wheel.last(),
            self.seen.status.last()
        );
        self.seen
            .wheel
            .iter()
            .find(|w| pred(w))
            .cloned()
            .unwrap_or_default()
    }
}
