//! Fixtures: the namespace check, the rig (hscd + hsc-drive + hsc-view), a bus listener, raw
//! HTTP.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use hsc_lcmtypes::channels;
use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t, vehicle_state_t};
use lcm::{Lcm, Message, ReceivedMessage, SubscribeOptions, Subscription};
use serde_json::Value;

/// One rig at a time (hscd, hsc-drive, hsc-view and a browser on 2 CPUs).
static HEAVY: Mutex<()> = Mutex::new(());

pub fn serial() -> MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|p| p.into_inner())
}

pub fn require_netns() {
    assert!(
        std::env::var("HSC_NETNS").as_deref() == Ok("1"),
        "this test opens UDP multicast sockets and must run inside a private network namespace \
         with HSC_NETNS=1: run scripts/test, or HSC_TEST_ONLY=1 scripts/test -p hsc-view-tool"
    );
}

pub fn bus_url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

pub fn hsc_view() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_hsc-view"))
}

/// A workspace binary beside ours (scripts/test builds the workspace first).
pub fn sibling(name: &str) -> PathBuf {
    let bin = hsc_view().with_file_name(name);
    assert!(
        bin.is_file(),
        "{} is missing: `cargo build -p hsc-daemon -p hsc-drive-tool` (scripts/test does)",
        bin.display()
    );
    bin
}

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A child process killed when dropped.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(cmd: &mut Command, log: &Path) -> Proc {
    let f = std::fs::File::create(log).expect("log file");
    Proc(
        cmd.stdout(Stdio::null())
            .stderr(f)
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {cmd:?}: {e}")),
    )
}

/// hscd on the simulated set taking road torque and hands from the bus, hsc-drive in real
/// time, hsc-view on 127.0.0.1 (a free port).
pub struct Rig {
    pub dir: tempfile::TempDir,
    pub url: String,
    pub base: String,
    pub port: u16,
    pub view: Proc,
    _drive: Proc,
    _hscd: Proc,
}

impl Rig {
    pub fn start(bus_port: u16, scenario: &Path, view_args: &[&str]) -> Self {
        let dir = tempfile::tempdir().expect("tmp");
        let url = bus_url(bus_port);
        let cfg = dir.path().join("hscd.toml");
        std::fs::write(
            &cfg,
            "[road]\nsource = \"bus\"\n[sim_human]\nsource = \"bus\"\n",
        )
        .expect("config");
        let hscd = spawn(
            Command::new(sibling("hscd"))
                .args(["--lcm-url", &url, "--config"])
                .arg(&cfg),
            &dir.path().join("hscd.log"),
        );
        let drive = spawn(
            Command::new(sibling("hsc-drive"))
                .arg("run")
                .arg(scenario)
                .args(["--lcm-url", &url]),
            &dir.path().join("hsc-drive.log"),
        );
        let log = std::fs::File::create(dir.path().join("hsc-view.log")).expect("log");
        let mut child = Command::new(hsc_view())
            .arg(scenario)
            .args(["--bind", "127.0.0.1:0", "--lcm-url", &url])
            .args(view_args)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("spawning hsc-view");
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        let mut reader = BufReader::new(stdout);
        reader.read_line(&mut line).expect("hsc-view's first line");
        std::thread::spawn(move || std::io::copy(&mut reader, &mut std::io::sink()));
        let base = line
            .trim()
            .strip_prefix("hsc-view listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_string();
        let port = base
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .expect("port");
        assert!(base.starts_with("http://127.0.0.1:"), "{base}");
        let rig = Self {
            dir,
            url,
            base,
            port,
            view: Proc(child),
            _drive: drive,
            _hscd: hscd,
        };
        let t0 = Instant::now();
        while rig.stats()["bus"]["vehicle"].as_u64().unwrap_or(0) < 50 {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "no vehicle states reached hsc-view\n{}",
                rig.logs()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        rig
    }

    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.path().join(name)).unwrap_or_default()
    }

    pub fn logs(&self) -> String {
        ["hscd.log", "hsc-drive.log", "hsc-view.log"]
            .iter()
            .map(|n| format!("--- {n}\n{}", self.log(n)))
            .collect()
    }

    /// GET /api/stats.
    pub fn stats(&self) -> Value {
        let r = http(
            self.port,
            "GET /api/stats HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
        );
        serde_json::from_str(&r.body).unwrap_or_else(|e| panic!("stats {e}: {r:?}"))
    }

    /// Vehicle states over a window of at least `n` of them (or 60 s, a failure bound): how
    /// many the bus carried (this test's own subscriber `bus`) and how many hsc-view took in.
    /// A comparison, not a rate: a loaded machine slows the publisher, not the two counts'
    /// agreement. hsc-view's window brackets the subscriber's (its counter is read before and
    /// after), so a lossless hsc-view takes in at least what the subscriber saw, less what its
    /// bus thread had not yet counted when it was asked.
    pub fn vehicle_intake(&self, bus: &mut Bus, n: usize) -> (f64, f64) {
        let count = |rig: &Self| rig.stats()["bus"]["vehicle"].as_f64().unwrap_or(0.0);
        bus.drain();
        let view0 = count(self);
        bus.drain();
        let seen0 = bus.vehicles_seen;
        let end = Instant::now() + Duration::from_secs(60);
        while bus.vehicles_seen < seen0 + n as u64 && Instant::now() < end {
            bus.pump(Duration::from_millis(100));
        }
        bus.drain();
        let seen1 = bus.vehicles_seen;
        let view1 = count(self);
        ((seen1 - seen0) as f64, view1 - view0)
    }
}

/// An HTTP answer.
#[derive(Debug)]
pub struct Answer {
    pub status: u16,
    pub head: String,
    pub body: String,
}

/// Sends raw bytes to 127.0.0.1:`port` and reads the answer: to the end of its body when it
/// has a `Content-Length`, else to close (or 5 s). Reading every answer to close waited the
/// full 5 s on each one that keeps its connection alive (a 404 or 405 to a well-formed request,
/// a refused WebSocket upgrade): the bad-request test took 47 s, 6 s now.
pub fn http_bytes(port: u16, req: &[u8]) -> Answer {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    let _ = s.write_all(req);
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    loop {
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
        }
        if answer_complete(&buf) {
            break;
        }
    }
    let text = String::from_utf8_lossy(&buf).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    Answer {
        status,
        head: head.to_string(),
        body: body.to_string(),
    }
}

/// Whether `buf` holds a whole answer: its head and the `Content-Length` bytes after it.
fn answer_complete(buf: &[u8]) -> bool {
    let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") else {
        return false;
    };
    let head = String::from_utf8_lossy(&buf[..end]);
    let len = head.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        k.trim()
            .eq_ignore_ascii_case("content-length")
            .then(|| v.trim().parse::<usize>().ok())
            .flatten()
    });
    len.is_some_and(|n| buf.len() >= end + 4 + n)
}

pub fn http(port: u16, req: &str) -> Answer {
    http_bytes(port, req.as_bytes())
}

/// A POST /api/estop with `headers` (each ending in \r\n) and `body`.
pub fn estop_request(port: u16, headers: &str, body: &str) -> Answer {
    http(
        port,
        &format!(
            "POST /api/estop HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\
             Content-Length: {}\r\n{headers}\r\n{body}",
            body.len()
        ),
    )
}

/// The test's own view of the bus, and its trial commands.
pub struct Bus {
    pub lcm: Lcm,
    sub: Subscription,
    seq: i64,
    pub vehicles: Vec<vehicle_state_t>,
    /// Vehicle states received in all (`vehicles` keeps the last 10,000-20,000).
    pub vehicles_seen: u64,
    pub statuses: Vec<status_t>,
    pub events: Vec<event_t>,
}

impl Bus {
    pub fn new(url: &str) -> Self {
        let lcm = Lcm::new(url).expect("bus");
        let sub = lcm
            .subscribe(
                "HSC_(EVENT|VEHICLE_STATE|STATUS)",
                SubscribeOptions::unlimited(),
            )
            .expect("subscribe");
        Self {
            lcm,
            sub,
            seq: 1_000,
            vehicles: Vec::new(),
            vehicles_seen: 0,
            statuses: Vec::new(),
            events: Vec::new(),
        }
    }

    pub fn pump(&mut self, d: Duration) {
        let end = Instant::now() + d;
        while Instant::now() < end {
            if let Ok(Some(m)) = self.sub.recv_timeout(Duration::from_millis(10)) {
                self.take(&m);
            }
        }
        self.trim();
    }

    /// Takes in everything queued now (however long a loaded machine's backlog is).
    pub fn drain(&mut self) {
        while let Ok(Some(m)) = self.sub.recv_timeout(Duration::from_millis(1)) {
            self.take(&m);
        }
        self.trim();
    }

    fn take(&mut self, m: &ReceivedMessage) {
        match m.channel.as_str() {
            "HSC_VEHICLE_STATE" => {
                self.vehicles_seen += 1;
                self.vehicles.extend(vehicle_state_t::decode(&m.data).ok());
            }
            "HSC_STATUS" => self.statuses.extend(status_t::decode(&m.data).ok()),
            "HSC_EVENT" => self.events.extend(event_t::decode(&m.data).ok()),
            _ => {}
        }
    }

    fn trim(&mut self) {
        if self.vehicles.len() > 20_000 {
            self.vehicles.drain(..10_000);
        }
    }

    /// The daemon's state now (from a status newer than the call).
    pub fn daemon_state(&mut self) -> i8 {
        let n = self.statuses.len();
        let end = Instant::now() + Duration::from_secs(20);
        while self.statuses.len() == n && Instant::now() < end {
            self.pump(Duration::from_millis(50));
        }
        self.statuses.last().map_or(-1, |s| s.state)
    }

    /// Sends a trial command and waits until it is accepted.
    pub fn command(&mut self, command: i8, trial_id: i32, participant: &str) {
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
            participant_id: participant.into(),
            session_id: "view-test".into(),
            trial_id,
            source: "hsc-view test".into(),
        };
        channels::TRIAL_CMD
            .publish(&self.lcm, &cmd)
            .expect("publish");
        let seq = self.seq;
        // A failure bound, generous for a loaded machine.
        let end = Instant::now() + Duration::from_secs(30);
        while Instant::now() < end {
            if let Some(e) = self.events.iter().find(|e| e.cmd_seq == seq) {
                assert_eq!(
                    e.kind,
                    event_t::KIND_COMMAND_ACCEPTED,
                    "command {command}: {e:?}"
                );
                return;
            }
            self.pump(Duration::from_millis(20));
        }
        panic!("command {command} not answered");
    }
}

/// Where screenshots go: target/hsc-view-screenshots/ always; the README's (`docs`) into
/// docs/ too with HSC_VIEW_UPDATE_DOCS=1.
pub fn save_screenshot(name: &str, png: &[u8], docs: bool) {
    let dir = root().join("target/hsc-view-screenshots");
    std::fs::create_dir_all(&dir).expect("screenshot dir");
    std::fs::write(dir.join(name), png).expect("screenshot");
    if docs && std::env::var("HSC_VIEW_UPDATE_DOCS").as_deref() == Ok("1") {
        std::fs::write(root().join("docs").join(name), png).expect("docs screenshot");
    }
}
