//! `hsc-replay counterfactual`: a bundle's recorded input (the participant's intents and Z_H,
//! the automation's intents, the experimenter's commands at their ticks) replayed on the
//! simulated set under another condition or controller setting ([`Variant`]); the result is a
//! bundle of the same shape (log, journal, config, `bundle.json` with `kind = counterfactual`)
//! and a table of the trial metrics, original beside counterfactual (`comparison.csv`).
//! A driving trial's world (vehicle, road torque, simulated participant, planner) is re-run in
//! process beside the loop ([`crate::world`]), so it answers the changed wheel; its driving
//! metrics join the table (a real-time driving trial runs as its lockstep rehearsal,
//! [`crate::rehearsal`]). [`run_all`] runs many bundles × variants in parallel over the cores.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};
use hsc_daemon::replay::{Output, applied_channel};
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::trial_cmd_t;
use hsc_tools::bundle::{
    self, BUNDLE_FORMAT, Bundle, CounterfactualInfo, JournalLine, Program, file_entry, journal_text,
};
use hsc_tools::trial::metrics::{TrialMetrics, from_log};
use lcm::Message;

use hsc_drive::metrics::DriveSummary;

use crate::exec::{CommandChanges, execute_in};
use crate::session::Session;
use crate::world::InProcessWorld;

/// A `--set` item or `--sweep` refused (each message names the item as given).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingError {
    /// No `=` in the item.
    #[error("{item:?}: expected NAME=VALUE")]
    NotNameValue {
        /// The item as given.
        item: String,
    },
    /// A number that does not parse or is not finite.
    #[error("{item:?}: {value:?} is not a finite number")]
    NotFinite {
        /// The item as given.
        item: String,
        /// The offending value.
        value: String,
    },
    /// `condition=` neither fixed nor adaptive.
    #[error("{item:?}: condition {value:?} is not fixed or adaptive")]
    Condition {
        /// The item as given.
        item: String,
        /// The offending value.
        value: String,
    },
    /// `solver=` neither clamp nor bounded.
    #[error("{item:?}: solver {value:?} is not clamp or bounded")]
    Solver {
        /// The item as given.
        item: String,
        /// The offending value.
        value: String,
    },
    /// `z_a=` without the `,` between B and K.
    #[error("{item:?}: z_a=B,K (N·m·s/rad, N·m/rad)")]
    ZA {
        /// The item as given.
        item: String,
    },
    /// `seed=` not a u64.
    #[error("{item:?}: the seed is a non-negative integer")]
    Seed {
        /// The item as given.
        item: String,
    },
    /// A name not among the settings.
    #[error("{item:?}: unknown setting {name:?} (condition, eps, solver, z_a, seed)")]
    Unknown {
        /// The item as given.
        item: String,
        /// The unknown name.
        name: String,
    },
    /// A `--sweep` without `=`.
    #[error("--sweep {sweep:?}: expected NAME=V1,V2,...")]
    SweepNotNameValues {
        /// The sweep as given.
        sweep: String,
    },
    /// A `--sweep` with no values.
    #[error("--sweep {sweep:?}: no values")]
    SweepEmpty {
        /// The sweep as given.
        sweep: String,
    },
}

/// One setting to replay under.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Variant {
    /// `NAME=VALUE` items as given (`condition=fixed`, `eps=0.2`): the folder name and the
    /// bundle's record of what changed.
    pub items: Vec<String>,
    /// The changes to the trial commands that `items` make.
    pub changes: CommandChanges,
    /// The simulated set's seed instead of the bundle's (`seed=N`).
    pub seed: Option<u64>,
}

impl Variant {
    /// Folder-safe label (`condition=fixed,eps=0.2`).
    pub fn label(&self) -> String {
        if self.items.is_empty() {
            return "as-recorded".to_string();
        }
        self.items
            .join(",")
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "=.,_-".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    }

    /// Adds one `NAME=VALUE`: `condition` (fixed|adaptive), `eps` (N·m), `solver`
    /// (clamp|bounded), `z_a` (B,K), `seed` (the simulated set's).
    pub fn set(&mut self, item: &str) -> Result<(), SettingError> {
        let it = || item.to_string();
        let (name, value) = item
            .split_once('=')
            .ok_or_else(|| SettingError::NotNameValue { item: it() })?;
        let num = |v: &str| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| SettingError::NotFinite {
                    item: it(),
                    value: v.to_string(),
                })
        };
        match name.trim() {
            "condition" => {
                self.changes.condition = Some(match value.trim() {
                    "fixed" => trial_cmd_t::CONDITION_FIXED,
                    "adaptive" => trial_cmd_t::CONDITION_ADAPTIVE,
                    v => {
                        return Err(SettingError::Condition {
                            item: it(),
                            value: v.to_string(),
                        });
                    }
                });
            }
            "eps" | "eps_nm" => self.changes.eps_nm = Some(num(value)?),
            "solver" => {
                self.changes.solver = Some(match value.trim() {
                    "clamp" => trial_cmd_t::SOLVER_CLAMP,
                    "bounded" => trial_cmd_t::SOLVER_BOUNDED,
                    v => {
                        return Err(SettingError::Solver {
                            item: it(),
                            value: v.to_string(),
                        });
                    }
                });
            }
            "z_a" => {
                let (b, k) = value
                    .split_once(',')
                    .ok_or_else(|| SettingError::ZA { item: it() })?;
                self.changes.z_a = Some((num(b)?, num(k)?));
            }
            "seed" => {
                self.seed = Some(
                    value
                        .trim()
                        .parse()
                        .map_err(|_| SettingError::Seed { item: it() })?,
                );
            }
            other => {
                return Err(SettingError::Unknown {
                    item: it(),
                    name: other.to_string(),
                });
            }
        }
        self.items.push(item.trim().to_string());
        Ok(())
    }
}

/// `--sweep NAME=V1,V2,…` (z_a values separated by `;`: `z_a=0.01,1;0.02,2`) → one item per
/// value.
pub fn sweep_items(sweep: &str) -> Result<Vec<String>, SettingError> {
    let (name, values) = sweep
        .split_once('=')
        .ok_or_else(|| SettingError::SweepNotNameValues {
            sweep: sweep.to_string(),
        })?;
    let sep = if name.trim() == "z_a" { ';' } else { ',' };
    let items: Vec<String> = values
        .split(sep)
        .filter(|v| !v.trim().is_empty())
        .map(|v| format!("{}={}", name.trim(), v.trim()))
        .collect();
    if items.is_empty() {
        return Err(SettingError::SweepEmpty {
            sweep: sweep.to_string(),
        });
    }
    Ok(items)
}

/// The variants of `--set` items and `--sweep`s (the cartesian product of the sweeps, each
/// with every `--set`).
pub fn variants(sets: &[String], sweeps: &[String]) -> Result<Vec<Variant>, SettingError> {
    let mut base = Variant::default();
    for s in sets {
        base.set(s)?;
    }
    let mut out = vec![base];
    for sw in sweeps {
        let items = sweep_items(sw)?;
        let mut next = Vec::new();
        for v in &out {
            for it in &items {
                let mut w = v.clone();
                w.set(it)?;
                next.push(w);
            }
        }
        out = next;
    }
    Ok(out)
}

/// One counterfactual made.
#[derive(Debug, Clone)]
pub struct Made {
    /// The bundle replayed.
    pub source: PathBuf,
    /// The counterfactual bundle written.
    pub dir: PathBuf,
    /// The setting it was replayed under.
    pub variant: Variant,
    /// The source's metrics, computed from its recorded outputs.
    pub original: TrialMetrics,
    /// The counterfactual's metrics, computed from its replayed outputs.
    pub counterfactual: TrialMetrics,
    /// The table's rows: (metric, original, counterfactual); a driving trial's driving metrics
    /// (`drive.*`) after the controller's.
    pub rows: Vec<(String, Option<f64>, Option<f64>)>,
    /// Ticks the replay ran ([`crate::exec::Execution::ticks`]).
    pub ticks: u64,
}

/// Whether `s` is a driving trial (its world was hsc-drive, or another simulator on the bus).
pub fn is_driving(s: &Session) -> bool {
    s.world_in_log
        || s.bundle.files.contains_key("drive")
        || s.inputs
            .iter()
            .any(|i| crate::session::WORLD_CHANNELS.contains(&i.line.channel.as_str()))
}

/// Why a session has no counterfactual in this build, if it has none. A driving counterfactual
/// re-runs the world in process beside the loop ([`crate::world`]): the vehicle, the road
/// torque and the simulated participant answer the changed wheel, which needs the world's
/// scenario, participant, seed and trial length from the bundle. A lockstep rehearsal is
/// re-run as it ran; a real-time driving trial (whose world's messages depended on when they
/// arrived) as its lockstep rehearsal ([`crate::rehearsal`]), which needs a trial that ran to
/// its end.
pub fn refusal(s: &Session) -> Option<String> {
    if s.sim_scenario {
        return Some(format!(
            "{}: an hscd --sim-scenario session has no counterfactual: its condition and \
             settings come from the daemon's config and built-in scenario, not from trial \
             commands (replay it with another config: verify --config)",
            s.dir.display()
        ));
    }
    if !is_driving(s) {
        return None;
    }
    let why = if crate::rehearsal::applies(s) {
        crate::rehearsal::plan(s).err().map(|e| e.to_string())
    } else {
        crate::world::WorldSpec::of(s).err().map(|why| {
            format!("the driving world cannot be re-run: {why} (a bundle of hsc-trial's)")
        })
    };
    why.map(|w| format!("{}: {w}", s.dir.display()))
}

/// Replays `s` under `v` and writes the counterfactual bundle into `out` (created).
pub fn make(s: &Session, v: &Variant, out: &Path) -> anyhow::Result<Made> {
    if let Some(why) = refusal(s) {
        bail!(why);
    }
    // A real-time driving trial runs as its lockstep rehearsal (the original column stays the
    // recorded trial's: `s.dir` is the same folder).
    let planned;
    let s = if crate::rehearsal::applies(s) {
        planned = crate::rehearsal::plan(s)?;
        &planned
    } else {
        s
    };
    let seed = v.seed.unwrap_or(s.bundle.seed);
    let cfg = s.config(seed)?;
    let mut world = if is_driving(s) {
        Some(InProcessWorld::new(s, &cfg)?)
    } else {
        None
    };
    let ex = execute_in(s, &cfg, &v.changes, world.as_mut())?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;

    // The log: the inputs as fed and every output, stamped with each message's own utime and
    // in (stamp, channel) order, as a rehearsal's log is.
    let mut events: Vec<(i64, String, Vec<u8>)> = Vec::new();
    for i in ex
        .fed
        .iter()
        .filter(|i| i.line.channel != crate::session::ESTOP_FLAG)
    {
        // (A CMD_ESTOP's flag line has no payload: the command itself is in the log.)
        let t = hsc_tools::trial::recorder::message_utime(&i.data).unwrap_or(i.line.recv_utime);
        events.push((t, i.line.channel.clone(), i.data.clone()));
    }
    if let Some(w) = &world {
        for (t, data) in &w.vehicle {
            events.push((*t, names::VEHICLE_STATE.to_string(), data.clone()));
        }
    }
    let mut journal = Vec::new();
    for o in &ex.outputs {
        if let Some(line) = journal_line(o) {
            journal.push(line);
        } else if let Some(data) = o.encode() {
            let t = hsc_tools::trial::recorder::message_utime(&data).unwrap_or(0);
            events.push((t, o.channel().to_string(), data));
        }
    }
    events.sort_by(|a, b| (a.0, &a.1).cmp(&(b.0, &b.1)));
    let log_path = out.join("log.lcm");
    let mut w = lcm::log::LogWriter::create(&log_path)
        .with_context(|| format!("creating {}", log_path.display()))?;
    for (t, ch, data) in &events {
        w.write_event(*t, ch, data)
            .with_context(|| format!("writing {}", log_path.display()))?;
    }
    w.flush()?;
    drop(w);
    std::fs::write(out.join("journal.jsonl"), journal_text(&journal))?;
    std::fs::write(out.join("hscd.toml"), cfg.to_toml_string())?;

    let mut files = std::collections::BTreeMap::new();
    files.insert("log".to_string(), file_entry(out, "log.lcm")?);
    files.insert("journal".to_string(), file_entry(out, "journal.jsonl")?);
    files.insert("config".to_string(), file_entry(out, "hscd.toml")?);
    for role in ["scenario", "participant"] {
        if let Some(f) = s.bundle.files.get(role) {
            std::fs::copy(s.dir.join(&f.path), out.join(&f.path))
                .with_context(|| format!("copying the {role} file"))?;
            files.insert(role.to_string(), file_entry(out, &f.path)?);
        }
    }
    // The world's metrics: the re-run world's (the recorded ones were another wheel's).
    let drive = match &world {
        Some(w) => {
            let done = w.done.as_ref().with_context(|| {
                format!(
                    "{}: the re-run world did not finish its trial (no trial end replayed)",
                    s.dir.display()
                )
            })?;
            let name = "drive.jsonl";
            std::fs::write(
                out.join(name),
                format!("{}\n", serde_json::to_string(done)?),
            )?;
            files.insert("drive".to_string(), file_entry(out, name)?);
            // Read back like the original's: serde_json's float parsing is not always exact to
            // the last bit, and both sides of the table should have gone through the same.
            Some(crate::world::summary_file(&out.join(name)).unwrap_or(done.metrics))
        }
        None => None,
    };
    let condition = match v.changes.condition {
        Some(trial_cmd_t::CONDITION_FIXED) => Some("fixed".to_string()),
        Some(trial_cmd_t::CONDITION_ADAPTIVE) => Some("adaptive".to_string()),
        _ => s.bundle.condition.clone(),
    };
    let mut software = vec![this_program()];
    software.extend(s.bundle.software.iter().cloned());
    let b = Bundle {
        format: BUNDLE_FORMAT.to_string(),
        kind: "counterfactual".to_string(),
        files,
        config_hash: format!("{:016x}", cfg.hash()),
        seed,
        driver_set: s.bundle.driver_set.clone(),
        clock: s.bundle.clock.clone(),
        epoch_utime: Some(s.epoch_utime),
        condition,
        condition_name: None,
        trial_id: s.bundle.trial_id,
        participant: s.bundle.participant.clone(),
        participant_params: s.bundle.participant_params.clone(),
        scenario: s.bundle.scenario.clone(),
        world_seed: s.bundle.world_seed,
        software,
        counterfactual: Some(CounterfactualInfo {
            source: s.dir.display().to_string(),
            source_log_sha256: s
                .bundle
                .files
                .get("log")
                .map(|f| f.sha256.clone())
                .unwrap_or_default(),
            changes: v.items.clone(),
        }),
        carried: s.bundle.carried,
    };
    bundle::write(out, &b)?;

    let ts_s = cfg.controller().ts_s;
    let trial_id = s.bundle.trial_id.or_else(|| trial_of(s)).unwrap_or(0);
    let original = from_log(&s.dir.join(&s.bundle.files["log"].path), trial_id, ts_s)?;
    let counterfactual = from_log(&log_path, trial_id, ts_s)?;
    let mut rows = metric_pairs(&original, &counterfactual);
    if let Some(cf) = &drive {
        let orig = crate::world::recorded_summary(&s.dir, s);
        rows.extend(drive_pairs(orig.as_ref(), cf));
    }
    std::fs::write(out.join("comparison.csv"), comparison_csv(&rows))?;
    Ok(Made {
        source: s.dir.clone(),
        dir: out.to_path_buf(),
        variant: v.clone(),
        original,
        counterfactual,
        rows,
        ticks: ex.ticks,
    })
}

/// The trial id of the session's START_TRIAL, if any.
fn trial_of(s: &Session) -> Option<i32> {
    s.inputs.iter().find_map(|i| {
        trial_cmd_t::decode(&i.data)
            .ok()
            .filter(|m| m.command == trial_cmd_t::CMD_START_TRIAL)
            .map(|m| m.trial_id)
    })
}

/// hsc-replay's identity (version, the commit its build script found).
pub fn this_program() -> Program {
    Program {
        name: "hsc-replay".to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        commit: env!("HSC_GIT_COMMIT").to_string(),
    }
}

/// A serialisable value's numeric fields as (name, value) in declared order (`null` → None).
fn numeric_fields<T: serde::Serialize>(m: &T) -> Vec<(String, Option<f64>)> {
    match serde_json::to_value(m) {
        Ok(serde_json::Value::Object(map)) => map
            .into_iter()
            .filter(|(_, v)| v.is_number() || v.is_null())
            .map(|(k, v)| (k, v.as_f64()))
            .collect(),
        _ => Vec::new(),
    }
}

/// The controller's trial metrics side by side.
fn metric_pairs(a: &TrialMetrics, b: &TrialMetrics) -> Vec<(String, Option<f64>, Option<f64>)> {
    numeric_fields(a)
        .into_iter()
        .zip(numeric_fields(b))
        .map(|((name, x), (_, y))| (name, x, y))
        .collect()
}

/// The driving metrics side by side (`drive.` prefixed; the original's None when the bundle
/// has no drive.jsonl).
fn drive_pairs(
    a: Option<&DriveSummary>,
    b: &DriveSummary,
) -> Vec<(String, Option<f64>, Option<f64>)> {
    let orig: std::collections::BTreeMap<String, Option<f64>> = a
        .map(numeric_fields)
        .unwrap_or_default()
        .into_iter()
        .collect();
    numeric_fields(b)
        .into_iter()
        .map(|(name, y)| {
            let x = orig.get(&name).copied().flatten();
            (format!("drive.{name}"), x, y)
        })
        .collect()
}

/// `metric,original,counterfactual,difference` (an empty cell where a value is none).
pub fn comparison_csv(rows: &[(String, Option<f64>, Option<f64>)]) -> String {
    let cell = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    let mut s = String::from("metric,original,counterfactual,difference\n");
    for (name, x, y) in rows {
        let d = x.zip(*y).map(|(x, y)| y - x);
        s += &format!("{name},{},{},{}\n", cell(*x), cell(*y), cell(d));
    }
    s
}

/// The side-by-side table of one counterfactual.
pub fn table(m: &Made) -> String {
    let mut s = format!(
        "{} [{}] -> {}\n  {:<36} {:>14} {:>14} {:>14}\n",
        m.source.display(),
        m.variant.label(),
        m.dir.display(),
        "metric",
        "original",
        "counterfactual",
        "difference"
    );
    let cell = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.6}"));
    for (name, x, y) in &m.rows {
        let d = x.zip(*y).map(|(x, y)| y - x);
        s += &format!(
            "  {name:<36} {:>14} {:>14} {:>14}\n",
            cell(*x),
            cell(*y),
            cell(d)
        );
    }
    s
}

/// Every bundle under every variant, `jobs` at a time (threads), each into
/// `out/<bundle folder>/<variant label>` (or `out` itself for one bundle and one variant);
/// `progress` is called after each one with (done, total).
pub fn run_all(
    sessions: &[Session],
    variants: &[Variant],
    out: &Path,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> anyhow::Result<Vec<Made>> {
    let single = sessions.len() == 1 && variants.len() == 1;
    let mut work = Vec::new();
    for (si, s) in sessions.iter().enumerate() {
        for (vi, v) in variants.iter().enumerate() {
            let dir = if single {
                out.to_path_buf()
            } else {
                let name = s.dir.file_name().map_or_else(
                    || format!("bundle{si}"),
                    |n| n.to_string_lossy().into_owned(),
                );
                let name = if sessions.len() > 1 {
                    format!("{si:03}-{name}")
                } else {
                    name
                };
                out.join(name).join(v.label())
            };
            work.push((si, vi, dir));
        }
    }
    let total = work.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<Made>>>> =
        Mutex::new((0..total).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, total.max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some((si, vi, dir)) = work.get(i) else {
                        break;
                    };
                    let r = make(&sessions[*si], &variants[*vi], dir);
                    if let Ok(mut g) = results.lock() {
                        g[i] = Some(r);
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a counterfactual worker panicked"))?;
    let mut made = Vec::with_capacity(total);
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok(m)) => made.push(m),
            Some(Err(e)) => {
                return Err(e.context(format!("counterfactual into {}", work[i].2.display())));
            }
            None => bail!("counterfactual {i} did not run"),
        }
    }
    Ok(made)
}

/// The journal line hscd writes for an output that records an applied input (None: a
/// published message).
pub fn journal_line(o: &Output) -> Option<JournalLine> {
    match o {
        Output::Applied(a) => Some(JournalLine {
            tick: a.tick,
            channel: applied_channel(a).to_string(),
            seq: a.seq,
            recv_utime: a.recv_utime,
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal(sets: &[&str], sweeps: &[&str]) -> String {
        let own = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        match variants(&own(sets), &own(sweeps)) {
            Ok(v) => panic!("{sets:?} {sweeps:?} accepted: {v:?}"),
            Err(e) => e.to_string(),
        }
    }

    /// The messages name the item as given (the CLI prints them with exit 3).
    #[test]
    fn refused_settings_say_which_and_why() {
        for (set, want) in [
            ("eps", r#""eps": expected NAME=VALUE"#),
            ("eps=inf", r#""eps=inf": "inf" is not a finite number"#),
            (
                "condition=x",
                r#""condition=x": condition "x" is not fixed or adaptive"#,
            ),
            (
                "solver=x",
                r#""solver=x": solver "x" is not clamp or bounded"#,
            ),
            ("z_a=1", r#""z_a=1": z_a=B,K (N·m·s/rad, N·m/rad)"#),
            (
                "seed=-1",
                r#""seed=-1": the seed is a non-negative integer"#,
            ),
            (
                "k=1",
                r#""k=1": unknown setting "k" (condition, eps, solver, z_a, seed)"#,
            ),
        ] {
            assert_eq!(refusal(&[set], &[]), want);
        }
        assert_eq!(
            refusal(&[], &["eps"]),
            r#"--sweep "eps": expected NAME=V1,V2,..."#
        );
        assert_eq!(refusal(&[], &["eps=,"]), r#"--sweep "eps=,": no values"#);
    }

    #[test]
    fn a_sweep_crosses_every_set() {
        let v = variants(
            &["solver=bounded".to_string()],
            &["eps=0.1,0.2".to_string(), "z_a=0.01,1;0.02,2".to_string()],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(v.len(), 4);
        assert!(
            v.iter()
                .all(|w| w.changes.solver == Some(trial_cmd_t::SOLVER_BOUNDED))
        );
        assert_eq!(v[3].changes.z_a, Some((0.02, 2.0)));
        assert_eq!(v[3].changes.eps_nm, Some(0.2));
    }
}
