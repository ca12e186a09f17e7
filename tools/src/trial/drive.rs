//! Drive scenarios: the trial's world is an `hsc-drive` process (found next to this binary,
//! like hscd), started for the trial with the participant's parameters and stopped after it.
//! It sends both intents, the road torque and the simulated participant's hands; hsc-trial
//! only commands the daemon, and reads the world's driving metrics when it exits.
//!
//! Who the participant is: participant i (in the order of `participants`) is
//! `spread.draw(nominal, seed, i)` with the protocol's `[simulated_participants]` spread (and
//! nominal, if it gives one) or else the scenario's own `[participant_spread]`, around the
//! scenario's `[participant]`: the same draw, so the same person, in every scenario. The
//! motor noise is seeded by (protocol seed, participant, scenario, repetition), so the two
//! conditions of a cell pair see the same noise: the comparison between conditions is
//! within-participant down to the noise (common random numbers).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_drive::metrics::DriveSummary;
use hsc_drive::participant::ParticipantParams;

use super::order::PlannedTrial;
use super::protocol::Protocol;

/// How long hsc-drive may take to load its scenario and subscribe.
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// How long it may take to write its metrics and exit after the trial ends.
const EXIT_TIMEOUT: Duration = Duration::from_secs(10);

/// The participant file hsc-trial writes into the trial folder (and hsc-drive reads).
pub const PARTICIPANT_FILE: &str = "participant.toml";
/// The world's metrics line, in the trial folder.
pub const METRICS_FILE: &str = "drive.jsonl";
/// The drive scenario as run, copied into the trial folder (with the track file it names, if
/// any): the folder says what was driven, and the report reads it.
pub const SCENARIO_FILE: &str = "scenario.toml";

/// `hsc-drive` next to the running executable, else on PATH.
pub fn hsc_drive_bin() -> anyhow::Result<PathBuf> {
    sibling_bin("hsc-drive")
}

/// The participant of trial `t` in the drive scenario at `path` (see the module doc).
pub fn participant(
    p: &Protocol,
    t: &PlannedTrial,
    path: &str,
) -> anyhow::Result<ParticipantParams> {
    let index = participant_index(p, t);
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {path}"))?;
    let dir = Path::new(path)
        .parent()
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let scn = hsc_drive::Scenario::from_toml(&text, path, |f| std::fs::read_to_string(dir.join(f)))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let (nominal, spread) = match &p.simulated {
        Some(sim) => (sim.nominal.clone().unwrap_or(scn.participant), sim.spread),
        None => (scn.participant, scn.participant_spread),
    };
    Ok(spread.draw(&nominal, p.seed, index))
}

fn participant_index(p: &Protocol, t: &PlannedTrial) -> u64 {
    p.participants
        .iter()
        .position(|x| *x == t.participant)
        .unwrap_or(0) as u64
}

/// The motor-noise seed of trial `t`: the same for both conditions of a cell pair.
pub fn noise_seed(p: &Protocol, t: &PlannedTrial) -> u64 {
    let index = participant_index(p, t);
    p.seed
        ^ (index + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (t.scenario as u64 + 1).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ u64::from(t.repetition).wrapping_mul(0x1656_67B1_9E37_79F9)
}

/// Copies the scenario (and a track file it names) into the trial folder.
fn copy_scenario(scenario: &str, folder: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(scenario).with_context(|| format!("reading {scenario}"))?;
    std::fs::write(folder.join(SCENARIO_FILE), &text)
        .with_context(|| format!("writing {}", folder.join(SCENARIO_FILE).display()))?;
    let file = toml::from_str::<toml::Table>(&text)
        .ok()
        .and_then(|t| t.get("track")?.get("file")?.as_str().map(str::to_owned));
    if let Some(name) = file {
        let src = Path::new(scenario)
            .parent()
            .unwrap_or(Path::new("."))
            .join(&name);
        let dst = folder.join(&name);
        if let Some(parent) = dst.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        std::fs::copy(&src, &dst)
            .with_context(|| format!("copying {} into the trial folder", src.display()))?;
    }
    Ok(())
}

/// A running world.
#[derive(Debug)]
pub struct World {
    child: Child,
    metrics: PathBuf,
}

/// What the world is told.
#[derive(Debug)]
pub struct WorldArgs<'a> {
    /// The drive scenario file (copied into the trial folder).
    pub scenario: &'a str,
    /// The trial folder: the participant file, hsc-drive.log and the driving metrics go here.
    pub folder: &'a Path,
    /// The simulated participant of this trial.
    pub participant: &'a ParticipantParams,
    /// hsc-drive's `--seed` (its motor noise).
    pub seed: u64,
    /// Run the world in lockstep with the daemon's manual clock.
    pub lockstep: bool,
    /// The bus URL.
    pub url: &'a str,
    /// The controller's Ts, s (the intents' preview spacing).
    pub ts_s: f64,
    /// The controller's Np (preview samples).
    pub np: usize,
    /// The trial's length: the world stops there.
    pub duration_s: f64,
}

#[derive(serde::Serialize)]
struct ParticipantFile<'a> {
    participant: &'a ParticipantParams,
}

impl World {
    /// Writes the participant file, starts hsc-drive (its log in the folder) and waits until
    /// it has subscribed.
    pub fn start(a: &WorldArgs<'_>) -> anyhow::Result<Self> {
        let participant_path = a.folder.join(PARTICIPANT_FILE);
        let text = toml::to_string(&ParticipantFile {
            participant: a.participant,
        })
        .context("writing the participant file")?;
        std::fs::write(&participant_path, text)
            .with_context(|| format!("writing {}", participant_path.display()))?;
        copy_scenario(a.scenario, a.folder)?;
        let metrics = a.folder.join(METRICS_FILE);
        // A rerun of an interrupted trial starts from an empty metrics file.
        let _ = std::fs::remove_file(&metrics);
        let log = std::fs::File::create(a.folder.join("hsc-drive.log"))
            .context("creating hsc-drive.log")?;
        let mut cmd = Command::new(hsc_drive_bin()?);
        cmd.arg("run")
            .arg(a.scenario)
            .arg("--participant")
            .arg(&participant_path)
            .arg("--seed")
            .arg(a.seed.to_string())
            .args(["--exit-after-trials", "1", "--lcm-url", a.url])
            .arg("--ts-s")
            .arg(a.ts_s.to_string())
            .arg("--np")
            .arg(a.np.to_string())
            .arg("--duration-s")
            .arg(a.duration_s.to_string())
            .arg("--metrics-out")
            .arg(&metrics)
            .arg("-q")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log);
        if a.lockstep {
            cmd.arg("--lockstep");
        }
        let mut child = cmd.spawn().context("starting hsc-drive")?;
        let stdout = child.stdout.take().context("hsc-drive's stdout")?;
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let ok = BufReader::new(stdout).read_line(&mut line).is_ok() && line.trim() == "ready";
            let _ = tx.send(ok);
        });
        let mut world = Self { child, metrics };
        match rx.recv_timeout(READY_TIMEOUT) {
            Ok(true) => Ok(world),
            _ => {
                world.kill();
                bail!(
                    "hsc-drive did not get ready within {:.0} s; see {}",
                    READY_TIMEOUT.as_secs_f64(),
                    a.folder.join("hsc-drive.log").display()
                )
            }
        }
    }

    /// Whether the process is gone, and how.
    pub fn exited(&mut self) -> Option<String> {
        match self.child.try_wait() {
            Ok(Some(status)) => Some(status.to_string()),
            _ => None,
        }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Waits for the world to exit after its trial ended and reads its metrics (None when it
    /// wrote none: the trial did not start, or it was killed).
    pub fn finish(mut self) -> anyhow::Result<Option<DriveSummary>> {
        let end = Instant::now() + EXIT_TIMEOUT;
        while self.exited().is_none() {
            if Instant::now() > end {
                tracing::warn!("hsc-drive did not exit after the trial; stopping it");
                self.kill();
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let text = match std::fs::read_to_string(&self.metrics) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("reading {}", self.metrics.display())),
        };
        let Some(line) = text.lines().rfind(|l| !l.trim().is_empty()) else {
            return Ok(None);
        };
        #[derive(serde::Deserialize)]
        struct Line {
            metrics: DriveSummary,
        }
        let l: Line = serde_json::from_str(line)
            .with_context(|| format!("parsing {}", self.metrics.display()))?;
        Ok(Some(l.metrics))
    }
}

impl Drop for World {
    fn drop(&mut self) {
        if self.exited().is_none() {
            self.kill();
        }
    }
}

/// `--view`: hsc-view (found like hsc-drive) serving the trial's scenario, for the participant's
/// screen and the experimenter's view; restarted with each drive trial's scenario (the pages
/// reload when their scene changes) and stopped after it.
#[derive(Debug)]
pub struct View {
    child: Child,
}

impl View {
    /// Starts hsc-view on `bind` for `scenario`, its log in the trial folder.
    pub fn start(scenario: &str, folder: &Path, url: &str, bind: &str) -> anyhow::Result<Self> {
        let bin = sibling_bin("hsc-view")?;
        let log =
            std::fs::File::create(folder.join("hsc-view.log")).context("creating hsc-view.log")?;
        let child = Command::new(bin)
            .arg(scenario)
            .args(["--bind", bind, "--lcm-url", url])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .context("starting hsc-view")?;
        Ok(Self { child })
    }
}

impl Drop for View {
    fn drop(&mut self) {
        // SIGTERM lets it close its pages' sockets; then make sure it is gone.
        // SAFETY: kill(2) on our own child's pid; no memory is touched.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A tool binary next to the running executable, else on PATH.
fn sibling_bin(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("finding this executable")?;
    let dir = exe.parent().context("no folder above this executable")?;
    let on_path = std::env::var_os("PATH")
        .map(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(name))
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    [dir.join(name), dir.join("..").join(name)]
        .into_iter()
        .chain(on_path)
        .find(|c| c.is_file())
        .with_context(|| {
            format!(
                "{name} not found next to {} nor on PATH (build it: `cargo build --bins`)",
                exe.display()
            )
        })
}
