//! Fixtures: the namespace check, bus URLs, binaries, a small hscd driver.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use hsc_lcmtypes::channels;
use hsc_lcmtypes::hsc::{event_t, trial_cmd_t, vehicle_state_t, wheel_state_t};
use lcm::{Lcm, Message, SubscribeOptions, Subscription};

/// One heavy test at a time (hscd + hsc-drive on 2 CPUs).
static HEAVY: Mutex<()> = Mutex::new(());

pub fn serial() -> MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|p| p.into_inner())
}

/// Bus tests run only inside scripts/test's private network namespace.
pub fn require_netns() {
    assert!(
        std::env::var("HSC_NETNS").as_deref() == Ok("1"),
        "this test opens UDP multicast sockets and must run inside a private network namespace \
         with HSC_NETNS=1: run scripts/test, or HSC_TEST_ONLY=1 scripts/test -p hsc-drive-tool"
    );
}

/// The test bus on `port`: ttl=0, nothing leaves the namespace.
pub fn bus_url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

pub fn hsc_drive() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_hsc-drive"))
}

/// The workspace's hscd beside our binary (scripts/test builds the workspace first).
pub fn hscd() -> PathBuf {
    let bin = hsc_drive().with_file_name("hscd");
    assert!(
        bin.is_file(),
        "{} is missing: `cargo build -p hsc-daemon --bin hscd` (scripts/test does)",
        bin.display()
    );
    bin
}

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A child process killed when dropped (a failing test leaves nothing running).
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn spawn(cmd: &mut Command, log: &Path) -> Proc {
    let f = std::fs::File::create(log).expect("log file");
    let child = cmd
        .stdout(Stdio::null())
        .stderr(f)
        .spawn()
        .unwrap_or_else(|e| panic!("spawning {cmd:?}: {e}"));
    Proc(child)
}

/// What the test saw on the bus.
#[derive(Debug, Default)]
pub struct Seen {
    pub events: Vec<event_t>,
    pub wheels: Vec<wheel_state_t>,
    pub vehicles: Vec<vehicle_state_t>,
    pub statuses: Vec<hsc_lcmtypes::hsc::status_t>,
}

/// A trial driver: arms hscd, starts and stops trials, records what comes back.
pub struct Driver {
    pub lcm: Lcm,
    sub: Subscription,
    seq: i64,
    pub seen: Seen,
}

impl Driver {
    pub fn new(url: &str) -> Self {
        let lcm = Lcm::new(url).expect("bus");
        let sub = lcm
            .subscribe(
                "HSC_(EVENT|WHEEL_STATE|VEHICLE_STATE|STATUS)",
                SubscribeOptions::unlimited(),
            )
            .expect("subscribe");
        Self {
            lcm,
            sub,
            seq: 1000,
            seen: Seen::default(),
        }
    }

    /// Takes in messages until `done` holds or `timeout` passes; whether it held.
    pub fn pump_until(&mut self, timeout: Duration, mut done: impl FnMut(&Seen) -> bool) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if done(&self.seen) {
                return true;
            }
            let Ok(Some(m)) = self.sub.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            match m.channel.as_str() {
                "HSC_EVENT" => self.seen.events.extend(event_t::decode(&m.data).ok()),
                "HSC_WHEEL_STATE" => self.seen.wheels.extend(wheel_state_t::decode(&m.data).ok()),
                "HSC_VEHICLE_STATE" => self
                    .seen
                    .vehicles
                    .extend(vehicle_state_t::decode(&m.data).ok()),
                "HSC_STATUS" => self
                    .seen
                    .statuses
                    .extend(hsc_lcmtypes::hsc::status_t::decode(&m.data).ok()),
                _ => {}
            }
        }
        done(&self.seen)
    }

    /// Sends a command and waits for its answer; panics unless accepted.
    pub fn command(&mut self, command: i8, trial_id: i32) {
        self.seq += 1;
        let cmd = trial_cmd_t {
            utime: 1,
            seq: self.seq,
            command,
            condition: trial_cmd_t::CONDITION_ADAPTIVE,
            epsilon_nm: 0.1,
            solver: trial_cmd_t::SOLVER_CLAMP,
            fixed_b_a_nms_per_rad: 0.01,
            fixed_k_a_nm_per_rad: 1.0,
            participant_id: "P01".into(),
            session_id: "drive-e2e".into(),
            trial_id,
            source: "hsc-drive e2e".into(),
        };
        channels::TRIAL_CMD
            .publish(&self.lcm, &cmd)
            .expect("publish");
        let seq = self.seq;
        assert!(
            self.pump_until(Duration::from_secs(10), |s| s
                .events
                .iter()
                .any(|e| e.cmd_seq == seq)),
            "command {command} not answered"
        );
        let ev = self
            .seen
            .events
            .iter()
            .find(|e| e.cmd_seq == seq)
            .cloned()
            .unwrap_or_default();
        assert_eq!(
            ev.kind,
            event_t::KIND_COMMAND_ACCEPTED,
            "command {command}: {ev:?}"
        );
    }
}

/// hscd on `url` with `config` and `args`, its log in `dir/hscd.log`; returns once the driver
/// has seen its first status.
pub fn start_hscd(
    driver: &mut Driver,
    url: &str,
    config: &Path,
    args: &[&str],
    dir: &Path,
) -> Proc {
    let p = spawn(
        Command::new(hscd())
            .args(args)
            .args(["--lcm-url", url, "--config"])
            .arg(config),
        &dir.join("hscd.log"),
    );
    assert!(
        driver.pump_until(Duration::from_secs(20), |s| !s.statuses.is_empty()),
        "no HSC_STATUS from hscd"
    );
    p
}

/// The official peer's types: lcm-gen's Python output of every hsc schema, in `dir/py`.
pub fn python_types(dir: &Path) -> PathBuf {
    let bin = std::env::var("HSC_LCM_BIN").expect("HSC_LCM_BIN (scripts/test sets it)");
    let types = dir.join("py");
    let schemas: Vec<_> = std::fs::read_dir(root().join("lcmtypes/hsc"))
        .expect("schemas")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    let out = Command::new(Path::new(&bin).join("lcm-gen"))
        .arg("-p")
        .arg("--ppath")
        .arg(&types)
        .args(&schemas)
        .output()
        .expect("lcm-gen");
    assert!(
        out.status.success(),
        "lcm-gen: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    types
}
