//! Session bundles (issue 14): a folder that holds everything an offline replay of a session
//! needs — the log, the daemon's input journal, the exact hscd config — and says so in its
//! `bundle.json`: each file with its SHA-256, the config hash, the simulated set's seed, the
//! condition, lockstep or real time, the driver set, and each program's version and commit.
//! Written by `hsc-trial` into every trial folder, by `hsc-log record --bundle`, and by
//! `hsc-replay counterfactual`; read by `hsc-replay`, which refuses an incomplete bundle
//! ([`check`]) with the name of what is missing.
//!
//! Pure apart from [`write()`], [`load`], [`check`] and [`file_entry`] (file reads and writes).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The manifest's file name inside a bundle folder.
pub const BUNDLE_FILE: &str = "bundle.json";
/// Identifies the format for every tool that reads bundles.
pub const BUNDLE_FORMAT: &str = "hsc-bundle/1";
/// The files a replay cannot do without (roles in [`Bundle::files`]).
pub const REQUIRED: [&str; 3] = ["log", "journal", "config"];
/// The git commit of a build that did not record one (see [`Program::commit`]).
pub const UNKNOWN_COMMIT: &str = "unknown";

/// `bundle.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bundle {
    /// [`BUNDLE_FORMAT`] (another is refused).
    pub format: String,
    /// `"trial"` (hsc-trial), `"recording"` (hsc-log record), `"counterfactual"` (hsc-replay).
    pub kind: String,
    /// Role → file: `log`, `journal`, `config` (required); `scenario`, `drive`,
    /// `participant`, `trial` (when the session had them).
    pub files: BTreeMap<String, FileEntry>,
    /// hscd's hash of the config in force (`status_t.config_hash`), 16 hex digits.
    pub config_hash: String,
    /// The simulated set's seed (`[drivers.sim] seed` of the config) the session ran with.
    pub seed: u64,
    /// `"sim"` or `"hardware"`.
    pub driver_set: String,
    /// `"realtime"`, `"lockstep"` (manual clock, `--lockstep`) or `"lockstep-hold"` (and
    /// `--lockstep-hold`, as hsc-trial's rehearsals run).
    pub clock: String,
    /// Wall-clock µs at the daemon's loop time 0 when known (a rehearsal's `--epoch-utime`);
    /// `null`: taken from the log's wheel states.
    pub epoch_utime: Option<i64>,
    /// `"adaptive"` / `"fixed"` (and the protocol's condition name), when one trial.
    pub condition: Option<String>,
    /// The protocol's name for the condition, when one trial.
    pub condition_name: Option<String>,
    /// The trial's id, when one trial.
    pub trial_id: Option<i32>,
    /// The participant code, when one trial.
    pub participant: Option<String>,
    /// The participant's parameters (a drive scenario's simulated participant), as written.
    pub participant_params: Option<serde_json::Value>,
    /// The scenario's name and source (a script path or paper name, a drive scenario file).
    pub scenario: Option<String>,
    /// The driving world's noise seed (drive trials).
    pub world_seed: Option<u64>,
    /// Every program that made the session: name, version, git commit.
    pub software: Vec<Program>,
    /// Set on a counterfactual: what it was made from and what was changed.
    pub counterfactual: Option<CounterfactualInfo>,
    /// The condition fields in force in the daemon before the session's first input (the
    /// previous trial's, when one daemon ran several); `null`: the config's. Outside a trial
    /// they decide the impedance rendered while armed, so a replay restores them.
    pub carried: Option<CarriedCommand>,
}

/// Condition fields as a trial command carries them (trial_cmd_t codes and units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarriedCommand {
    /// trial_cmd_t.CONDITION_*.
    pub condition: i8,
    /// Safety floor eps, N·m.
    pub epsilon_nm: f64,
    /// trial_cmd_t.SOLVER_*.
    pub solver: i8,
    /// Fixed B_A (adaptive: the start), N·m·s/rad.
    pub fixed_b_a_nms_per_rad: f64,
    /// Fixed K_A (adaptive: the start), N·m/rad.
    pub fixed_k_a_nm_per_rad: f64,
}

/// One file of the bundle, relative to the folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// Path relative to the bundle folder.
    pub path: String,
    /// SHA-256 of its contents, lower-case hex (a replay refuses a changed file).
    pub sha256: String,
}

/// One program's identity.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Program {
    /// The binary's name (`hscd`, `hsc-trial`, …).
    pub name: String,
    /// Its package version.
    pub version: String,
    /// `git rev-parse HEAD` at build time, or [`UNKNOWN_COMMIT`] when the build recorded none.
    pub commit: String,
}

/// What a counterfactual bundle was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CounterfactualInfo {
    /// The original bundle's folder, as given.
    pub source: String,
    /// The original's log SHA-256 (identifies it even if the folder moves).
    pub source_log_sha256: String,
    /// The changes, `NAME=VALUE` as given (`condition=fixed`, `eps=0.2`, ...).
    pub changes: Vec<String>,
}

/// Why a bundle cannot be replayed.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum BundleError {
    /// No bundle.json in the folder.
    #[error("{dir}: not a session bundle: {BUNDLE_FILE} is missing")]
    NoManifest {
        /// The folder.
        dir: String,
    },
    /// bundle.json does not parse, or has another format.
    #[error("{dir}/{BUNDLE_FILE}: {why}")]
    BadManifest {
        /// The folder.
        dir: String,
        /// The parse error or format mismatch.
        why: String,
    },
    /// A required file is not listed or does not exist.
    #[error("{dir}: incomplete bundle: the {role} is missing{detail}")]
    Missing {
        /// The folder.
        dir: String,
        /// The file's role (`log`, `journal`, `config`).
        role: String,
        /// Which: not listed, or its path does not exist (with a leading separator).
        detail: String,
    },
    /// A listed file's SHA-256 is not the manifest's.
    #[error(
        "{dir}: the {role} ({path}) is not the file the bundle was made with: SHA-256 {actual}, the manifest says {expected}"
    )]
    Changed {
        /// The folder.
        dir: String,
        /// The file's role.
        role: String,
        /// Its path in the bundle.
        path: String,
        /// The manifest's SHA-256.
        expected: String,
        /// The file's SHA-256 now.
        actual: String,
    },
    /// A file could not be read (the I/O error, with its path).
    #[error("{0}")]
    Io(String),
}

impl Bundle {
    /// The path of the file with `role`, if the bundle has one.
    pub fn path_of(&self, dir: &Path, role: &str) -> Option<PathBuf> {
        self.files.get(role).map(|f| dir.join(&f.path))
    }
}

/// Reads `DIR/bundle.json` (no completeness check: see [`check`]).
pub fn load(dir: &Path) -> Result<Bundle, BundleError> {
    let d = dir.display().to_string();
    let path = dir.join(BUNDLE_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(BundleError::NoManifest { dir: d });
        }
        Err(e) => return Err(BundleError::Io(format!("{}: {e}", path.display()))),
    };
    let b: Bundle = serde_json::from_str(&text).map_err(|e| BundleError::BadManifest {
        dir: d.clone(),
        why: e.to_string(),
    })?;
    if b.format != BUNDLE_FORMAT {
        return Err(BundleError::BadManifest {
            dir: d,
            why: format!("format {:?}, this build reads {BUNDLE_FORMAT:?}", b.format),
        });
    }
    Ok(b)
}

/// [`load`], then every required role present and every listed file there with its SHA-256.
/// The first thing missing is named (the journal, the config, ...).
pub fn check(dir: &Path) -> Result<Bundle, BundleError> {
    let b = load(dir)?;
    let d = dir.display().to_string();
    for role in REQUIRED {
        if !b.files.contains_key(role) {
            return Err(BundleError::Missing {
                dir: d,
                role: role.to_string(),
                detail: format!(" (no \"{role}\" entry in {BUNDLE_FILE})"),
            });
        }
    }
    // Required roles first, so that the refusal names the most important missing file.
    let mut roles: Vec<&String> = b.files.keys().collect();
    roles.sort_by_key(|r| (!REQUIRED.contains(&r.as_str()), r.as_str()));
    for role in roles {
        let f = &b.files[role];
        let path = dir.join(&f.path);
        let actual = match sha256_file(&path) {
            Ok(h) => h,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(BundleError::Missing {
                    dir: d,
                    role: role.clone(),
                    detail: format!(": {} does not exist", f.path),
                });
            }
            Err(e) => return Err(BundleError::Io(format!("{}: {e}", path.display()))),
        };
        if actual != f.sha256 {
            return Err(BundleError::Changed {
                dir: d,
                role: role.clone(),
                path: f.path.clone(),
                expected: f.sha256.clone(),
                actual,
            });
        }
    }
    Ok(b)
}

/// Writes `DIR/bundle.json` (atomically: a temporary file renamed over it).
pub fn write(dir: &Path, b: &Bundle) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(b).map_err(std::io::Error::other)?;
    let tmp = dir.join(format!("{BUNDLE_FILE}.tmp"));
    std::fs::write(&tmp, text + "\n")?;
    std::fs::rename(tmp, dir.join(BUNDLE_FILE))
}

/// The entry of `DIR/name` (its SHA-256 read now).
pub fn file_entry(dir: &Path, name: &str) -> std::io::Result<FileEntry> {
    Ok(FileEntry {
        path: name.to_string(),
        sha256: sha256_file(&dir.join(name))?,
    })
}

/// One line of hscd's input journal (`hscd --input-journal`): the input `seq` on `channel`
/// took effect at `tick`; its payload is in the session log (matched by channel and seq).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct JournalLine {
    /// The control-loop tick the input took effect at.
    pub tick: u64,
    /// The input's channel name.
    pub channel: String,
    /// The input message's `seq` (with `channel`, the key into the log).
    pub seq: i64,
    /// When hscd received it, µs since the epoch (its clock).
    pub recv_utime: i64,
}

/// Parses a journal (one JSON object per line; blank lines skipped). Errors name the line.
pub fn parse_journal(text: &str) -> Result<Vec<JournalLine>, String> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| format!("journal line {}: {e}", i + 1)))
        .collect()
}

/// The part of a whole daemon run's journal that belongs to the session recorded in `log`:
/// from the first trial command the log holds (by seq: hsc-trial's commands are numbered
/// across the run) to the last tick of a daemon output in the log. `None` when the log holds
/// no trial command of the journal.
pub fn slice_journal(
    lines: &[JournalLine],
    log: &Path,
) -> std::io::Result<Option<Vec<JournalLine>>> {
    use hsc_lcmtypes::channels::names;
    use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, trial_cmd_t, wheel_state_t};
    use lcm::Message;
    let mut cmd_seqs = std::collections::BTreeSet::new();
    let mut last_tick: Option<i64> = None;
    let mut reader = lcm::log::LogReader::open(log)?;
    while let Some(ev) = reader.next_event().map_err(std::io::Error::other)? {
        let tick = match ev.channel.as_str() {
            names::TRIAL_CMD => {
                if let Ok(m) = trial_cmd_t::decode(&ev.data) {
                    cmd_seqs.insert(m.seq);
                }
                None
            }
            names::WHEEL_STATE => wheel_state_t::decode(&ev.data).ok().map(|m| m.tick),
            names::AUTHORITY => authority_t::decode(&ev.data).ok().map(|m| m.tick),
            names::EVENT => event_t::decode(&ev.data).ok().map(|m| m.tick),
            names::STATUS => status_t::decode(&ev.data).ok().map(|m| m.tick),
            _ => None,
        };
        if let Some(t) = tick {
            last_tick = Some(last_tick.map_or(t, |l| l.max(t)));
        }
    }
    let first = lines
        .iter()
        .find(|l| l.channel == names::TRIAL_CMD && cmd_seqs.contains(&l.seq))
        .map(|l| l.tick);
    let (Some(first), Some(last)) = (first, last_tick) else {
        return Ok(None);
    };
    let last = u64::try_from(last).unwrap_or(0);
    Ok(Some(
        lines
            .iter()
            .filter(|l| l.tick >= first && l.tick <= last)
            .cloned()
            .collect(),
    ))
}

/// Journal lines as hscd writes them.
pub fn journal_text(lines: &[JournalLine]) -> String {
    let mut s = String::new();
    for l in lines {
        s += &serde_json::to_string(l).unwrap_or_default();
        s.push('\n');
    }
    s
}

/// `hsc-log record --bundle`: the folder of `log` made a bundle of kind `recording` — the
/// journal copied in as `journal.jsonl` (its part for the inputs the log holds), the daemon's
/// config as `hscd.toml` (effective: the recording's bus URL where the file names none, as hscd
/// resolves it), and `bundle.json`. The clock is the config's (`lockstep` for the manual clock:
/// a recording cannot tell `--lockstep-hold`). Returns the folder.
pub fn write_recording_bundle(
    log: &Path,
    config_file: &Path,
    journal: &Path,
    lcm_url: &str,
) -> anyhow::Result<PathBuf> {
    use anyhow::Context;
    let dir = log
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let log_name = log
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .context("the log has no file name")?;
    let cfg = hsc_daemon_config::Config::load(config_file)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .with_effective_lcm_url(Some(lcm_url))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let text = std::fs::read_to_string(journal)
        .with_context(|| format!("reading the journal {}", journal.display()))?;
    let lines = parse_journal(&text).map_err(anyhow::Error::msg)?;
    let lines = slice_journal(&lines, log)?.unwrap_or(lines);
    std::fs::write(dir.join("journal.jsonl"), journal_text(&lines))?;
    std::fs::write(dir.join("hscd.toml"), cfg.to_toml_string())?;
    let mut files = BTreeMap::new();
    files.insert("log".to_string(), file_entry(&dir, &log_name)?);
    files.insert("journal".to_string(), file_entry(&dir, "journal.jsonl")?);
    files.insert("config".to_string(), file_entry(&dir, "hscd.toml")?);
    let manual = cfg.loop_().clock == hsc_daemon_config::ClockKind::Manual;
    let b = Bundle {
        format: BUNDLE_FORMAT.to_string(),
        kind: "recording".to_string(),
        files,
        config_hash: format!("{:016x}", cfg.hash()),
        seed: cfg.drivers().sim.seed,
        driver_set: match cfg.drivers().set {
            hsc_daemon_config::DriverSet::Sim => "sim",
            hsc_daemon_config::DriverSet::Hardware => "hardware",
        }
        .to_string(),
        clock: if manual { "lockstep" } else { "realtime" }.to_string(),
        epoch_utime: None,
        condition: None,
        condition_name: None,
        trial_id: None,
        participant: None,
        participant_params: None,
        scenario: None,
        world_seed: None,
        software: vec![Program {
            name: "hsc-log".to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            commit: option_env!("HSC_GIT_COMMIT")
                .unwrap_or(UNKNOWN_COMMIT)
                .to_string(),
        }],
        counterfactual: None,
        carried: None,
    };
    write(&dir, &b)?;
    Ok(dir)
}

/// SHA-256 of a file, lower-case hex.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.hex())
}

/// SHA-256 of bytes, lower-case hex.
pub fn sha256_hex(data: &[u8]) -> String {
    let mut h = Sha256::new();
    h.update(data);
    h.hex()
}

/// FIPS 180-4 SHA-256, streaming. Kept here (about 60 lines, checked against the standard's
/// vectors and `sha256sum` in the tests) rather than a new dependency: only file identity is
/// at stake, not security.
#[derive(Debug, Clone)]
struct Sha256 {
    state: [u32; 8],
    block: [u8; 64],
    used: usize,
    bytes: u64,
}

const K: [u32; 64] = [
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
];

impl Sha256 {
    fn new() -> Self {
        Self {
            state: [
                0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab,
                0x5be0cd19,
            ],
            block: [0; 64],
            used: 0,
            bytes: 0,
        }
    }

    fn update(&mut self, mut data: &[u8]) {
        self.bytes += data.len() as u64;
        while !data.is_empty() {
            let take = (64 - self.used).min(data.len());
            self.block[self.used..self.used + take].copy_from_slice(&data[..take]);
            self.used += take;
            data = &data[take..];
            if self.used == 64 {
                let b = self.block;
                self.compress(&b);
                self.used = 0;
            }
        }
    }

    fn compress(&mut self, block: &[u8; 64]) {
        let mut w = [0u32; 64];
        for (i, c) in block.chunks_exact(4).enumerate() {
            w[i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16]
                .wrapping_add(s0)
                .wrapping_add(w[i - 7])
                .wrapping_add(s1);
        }
        let [mut a, mut b, mut c, mut d, mut e, mut f, mut g, mut h] = self.state;
        for i in 0..64 {
            let s1 = e.rotate_right(6) ^ e.rotate_right(11) ^ e.rotate_right(25);
            let ch = (e & f) ^ (!e & g);
            let t1 = h
                .wrapping_add(s1)
                .wrapping_add(ch)
                .wrapping_add(K[i])
                .wrapping_add(w[i]);
            let s0 = a.rotate_right(2) ^ a.rotate_right(13) ^ a.rotate_right(22);
            let maj = (a & b) ^ (a & c) ^ (b & c);
            let t2 = s0.wrapping_add(maj);
            h = g;
            g = f;
            f = e;
            e = d.wrapping_add(t1);
            d = c;
            c = b;
            b = a;
            a = t1.wrapping_add(t2);
        }
        for (s, v) in self.state.iter_mut().zip([a, b, c, d, e, f, g, h]) {
            *s = s.wrapping_add(v);
        }
    }

    fn hex(mut self) -> String {
        let bits = self.bytes.wrapping_mul(8);
        self.update(&[0x80]);
        while self.used != 56 {
            self.update(&[0]);
        }
        self.update(&bits.to_be_bytes());
        self.state.iter().map(|w| format!("{w:08x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_matches_the_standard_vectors() {
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sha256_hex(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
        let million_a = vec![b'a'; 1_000_000];
        assert_eq!(
            sha256_hex(&million_a),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"
        );
    }

    /// Against the system's `sha256sum` on a file that spans several read buffers.
    #[test]
    fn sha256_of_a_file_matches_sha256sum() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let p = dir.path().join("f.bin");
        let data: Vec<u8> = (0..200_003u32).map(|i| (i * 7 + i / 251) as u8).collect();
        std::fs::write(&p, &data).unwrap_or_else(|e| panic!("{e}"));
        let out = std::process::Command::new("sha256sum")
            .arg(&p)
            .output()
            .unwrap_or_else(|e| panic!("sha256sum: {e}"));
        let want = String::from_utf8_lossy(&out.stdout)
            .split_whitespace()
            .next()
            .unwrap_or_default()
            .to_string();
        assert_eq!(sha256_file(&p).unwrap_or_else(|e| panic!("{e}")), want);
    }

    fn bundle(dir: &Path) -> Bundle {
        let mut files = BTreeMap::new();
        for (role, name) in [
            ("log", "log.lcm"),
            ("journal", "journal.jsonl"),
            ("config", "hscd.toml"),
        ] {
            std::fs::write(dir.join(name), role).unwrap_or_else(|e| panic!("{e}"));
            files.insert(
                role.to_string(),
                file_entry(dir, name).unwrap_or_else(|e| panic!("{e}")),
            );
        }
        Bundle {
            format: BUNDLE_FORMAT.into(),
            kind: "trial".into(),
            files,
            config_hash: "0123456789abcdef".into(),
            seed: 1,
            driver_set: "sim".into(),
            clock: "lockstep".into(),
            epoch_utime: Some(5),
            condition: None,
            condition_name: None,
            trial_id: None,
            participant: None,
            participant_params: None,
            scenario: None,
            world_seed: None,
            software: vec![],
            counterfactual: None,
            carried: None,
        }
    }

    #[test]
    fn an_incomplete_or_changed_bundle_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let d = dir.path();
        assert!(matches!(check(d), Err(BundleError::NoManifest { .. })));
        let b = bundle(d);
        write(d, &b).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(check(d).as_ref().ok(), Some(&b));
        std::fs::remove_file(d.join("journal.jsonl")).unwrap_or_else(|e| panic!("{e}"));
        let e = check(d).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            e.contains("incomplete bundle: the journal is missing: journal.jsonl"),
            "{e}"
        );
        std::fs::write(d.join("journal.jsonl"), "other").unwrap_or_else(|e| panic!("{e}"));
        let e = check(d).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            e.contains("the journal (journal.jsonl) is not the file"),
            "{e}"
        );
        let mut no_config = b.clone();
        no_config.files.remove("config");
        write(d, &no_config).unwrap_or_else(|e| panic!("{e}"));
        let e = check(d).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("the config is missing"), "{e}");
    }
}
