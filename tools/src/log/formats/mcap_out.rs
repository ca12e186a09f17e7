//! `hsc-log export --format mcap`: the session as one MCAP file (chunked, indexed; chunks
//! uncompressed, or zstd with `--compression zstd` in a build with the `mcap-zstd` feature: the
//! `mcap` crate's zstd binds the C library, so it is opt-in). One MCAP channel per LCM
//! channel and type, message encoding `json` (the JSON-lines export's `value` object, from
//! [`Decoder::append_json`]) with the
//! type's JSON Schema ([`super::jsonschema`]); log and publish time are the event's log
//! timestamp; each part's manifest is a metadata record `hsc.manifest`. Where the driving world
//! is on the log, its Foxglove views are extra channels ([`super::foxglove`]).
//!
//! `--out FILE.mcap` names the file; any other `--out` is a directory that gets `LOGSTEM.mcap`.
//! A directory among the logs (a bundle or run folder of hsc-trial) gives one MCAP per folder
//! holding logs (one per trial), at the same relative path under `--out`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use ::mcap::WriteOptions;
use ::mcap::records::{MessageHeader, Metadata};
use anyhow::Context;

use super::docs::Docs;
use super::foxglove::WorldViews;
use super::jsonschema::schema_of;
use super::session::for_each;
use crate::log::args::{Compression, ExportArgs};
use crate::log::input::{MANIFEST_SUFFIX, channel_filter, log_files, registry, total_bytes};
use crate::schema::{Decoder, Registry};

/// One MCAP file to write and the logs (parts of one session) it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// The MCAP file.
    pub out: PathBuf,
    /// The log parts, in session order.
    pub logs: Vec<PathBuf>,
}

/// What `export --format mcap` writes: one file for the logs given, or one per folder of a
/// bundle/run folder given as a directory.
pub fn plan(logs: &[PathBuf], out: &Path) -> anyhow::Result<Vec<Job>> {
    let mut jobs = Vec::new();
    let files: Vec<PathBuf> = log_files(logs)
        .into_iter()
        .filter(|p| !p.is_dir())
        .collect();
    let to_file = out.extension().is_some_and(|e| e == "mcap");
    if !files.is_empty() {
        let out = if to_file {
            out.to_owned()
        } else {
            let stem = files[0]
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "session".into());
            let stem = stem.strip_suffix(".lcm").unwrap_or(&stem).to_owned();
            out.join(format!("{stem}.mcap"))
        };
        jobs.push(Job { out, logs: files });
    }
    for dir in logs.iter().filter(|p| p.is_dir()) {
        if to_file {
            anyhow::bail!(crate::cli::InvalidInput(format!(
                "{} is a folder: give --out a directory (one MCAP per trial), not a .mcap file",
                dir.display()
            )));
        }
        let mut found = BTreeMap::new();
        collect_logs(dir, &mut found)?;
        for (folder, mut parts) in found {
            parts.sort();
            let rel = folder.strip_prefix(dir).unwrap_or(&folder);
            let base = dir.file_name().map(PathBuf::from).unwrap_or_default();
            let rel = if rel.as_os_str().is_empty() {
                base
            } else {
                rel.to_owned()
            };
            let mut path = out.join(rel);
            path.set_extension("mcap");
            jobs.push(Job {
                out: path,
                logs: parts,
            });
        }
    }
    Ok(jobs)
}

/// Log files (`*.lcm`, rotated `*.lcm.NN`) under `dir`, by folder.
fn collect_logs(dir: &Path, out: &mut BTreeMap<PathBuf, Vec<PathBuf>>) -> anyhow::Result<()> {
    let rd = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    for entry in rd {
        let path = entry?.path();
        if path.is_dir() {
            collect_logs(&path, out)?;
            continue;
        }
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.ends_with(MANIFEST_SUFFIX) {
            continue;
        }
        let rotated = name
            .rsplit_once(".lcm.")
            .is_some_and(|(_, n)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
        if name.ends_with(".lcm") || rotated {
            out.entry(dir.to_owned()).or_default().push(path);
        }
    }
    Ok(())
}

/// `export --format mcap`: one MCAP per job (a file, or one per trial of a folder).
pub fn export(args: &ExportArgs, scenario: Option<&Path>, quiet: bool) -> anyhow::Result<()> {
    let reg = registry(args.types.types.as_deref())?;
    let docs = Docs::load(args.types.types.as_deref());
    let filter = channel_filter(args.channel.as_deref())?;
    let scenario = scenario.map(super::scene::load).transpose()?;
    for job in plan(&args.logs, &args.out)? {
        if let Some(parent) = job.out.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        let bar = super::export::progress(quiet, total_bytes(&job.logs));
        bar.set_message("mcap");
        // Without --scenario, a trial folder's own copy of its drive scenario draws the scene:
        // each trial of a run folder gets the road it was driven on.
        let own = match &scenario {
            Some(_) => None,
            None => trial_scenario(&job),
        };
        let scene = scenario.as_ref().or(own.as_ref());
        let counts = write_one(
            &reg,
            &docs,
            filter.as_ref(),
            scene,
            &job,
            args.compression,
            |n| bar.inc(n),
        )?;
        bar.finish_and_clear();
        println!(
            "{} ({} messages on {} channels)",
            job.out.display(),
            counts.messages,
            counts.channels
        );
        for (ch, n) in &counts.undecodable {
            tracing::warn!(
                "{ch}: {n} messages of unknown type or undecodable (not in the MCAP; pass --types DIR)"
            );
        }
    }
    Ok(())
}

/// The drive scenario hsc-trial copied into the folder of the job's logs (`scenario.toml`), if
/// there is one. A copy that no longer loads is reported and the MCAP is written without the
/// scene: the messages are the export's point, the scene is a view.
fn trial_scenario(job: &Job) -> Option<hsc_drive::Scenario> {
    let dir = job.logs.first()?.parent()?;
    let path = dir.join(crate::trial::drive::SCENARIO_FILE);
    if !path.is_file() {
        return None;
    }
    match super::scene::load(&path) {
        Ok(sc) => Some(sc),
        Err(e) => {
            tracing::warn!(path = %path.display(), "no drive scene in the MCAP: {e:#}");
            None
        }
    }
}

/// The `mcap` crate's chunk compression for `--compression`.
fn compression(c: Compression) -> anyhow::Result<Option<::mcap::Compression>> {
    match c {
        Compression::None => Ok(None),
        #[cfg(feature = "mcap-zstd")]
        Compression::Zstd => Ok(Some(::mcap::Compression::Zstd)),
        // `export` refuses it before any file is written; kept as an error, not a silent none.
        #[cfg(not(feature = "mcap-zstd"))]
        Compression::Zstd => Err(crate::cli::UsageError(
            "--compression zstd needs the `mcap-zstd` feature".into(),
        )
        .into()),
    }
}

/// What one MCAP got.
#[derive(Debug, Default)]
pub struct Counts {
    /// Messages written.
    pub messages: u64,
    /// MCAP channels written.
    pub channels: usize,
    /// Per LCM channel: messages no known type decodes (not written).
    pub undecodable: BTreeMap<String, u64>,
}

/// The MCAP channel of an LCM (channel, fingerprint), or `None` when the type is unknown.
struct Route {
    id: Option<u16>,
    seq: u32,
}

fn write_one(
    reg: &Registry,
    docs: &Docs,
    filter: Option<&regex::Regex>,
    scenario: Option<&hsc_drive::Scenario>,
    job: &Job,
    compress: Compression,
    progress: impl FnMut(u64),
) -> anyhow::Result<Counts> {
    let file = File::create(&job.out).with_context(|| format!("creating {}", job.out.display()))?;
    let opts = WriteOptions::new()
        .compression(compression(compress)?)
        .profile("")
        .library(format!("hsc-log {}", env!("CARGO_PKG_VERSION")));
    // One compression thread: the same bytes on any machine (zstd's multi-threaded mode
    // splits differently), and 1 MiB chunks leave its workers little to share.
    #[cfg(feature = "mcap-zstd")]
    let opts = opts.compression_threads(0);
    let mut w = opts.create(BufWriter::new(file))?;
    for (i, log) in job.logs.iter().enumerate() {
        if let Some(meta) = manifest_metadata(log) {
            w.write_metadata(&Metadata {
                name: if job.logs.len() > 1 {
                    format!("hsc.manifest.{i}")
                } else {
                    "hsc.manifest".into()
                },
                metadata: meta,
            })?;
        }
    }
    let mut schemas: HashMap<String, u16> = HashMap::new();
    let mut routes: HashMap<(String, u64), Route> = HashMap::new();
    let mut counts = Counts::default();
    let mut body = Vec::with_capacity(4096);
    let mut world = WorldViews::new();
    let mut dec = Decoder::new(reg);
    let vehicle = reg.index_of(super::foxglove::VEHICLE_TYPE);
    let mut scene_pending = scenario;
    for_each(&job.logs, filter, progress, |ch, ev| {
        if let Some(sc) = scene_pending.take() {
            let t = u64::try_from(ev.timestamp_us)
                .unwrap_or(0)
                .saturating_mul(1000);
            write_scene(&mut w, sc, t)?;
        }
        let fp = ev
            .data
            .get(..8)
            .and_then(|h| h.try_into().ok())
            .map_or(0, u64::from_be_bytes);
        let key = (ch.to_owned(), fp);
        if !routes.contains_key(&key) {
            let id = match reg.by_fingerprint(fp) {
                Some(t) => {
                    let name = t.name.to_string();
                    let sid = match schemas.get(&name) {
                        Some(&s) => s,
                        None => {
                            let js = schema_of(reg, docs, &name).unwrap_or_default();
                            let s = w.add_schema(&name, "jsonschema", &serde_json::to_vec(&js)?)?;
                            schemas.insert(name.clone(), s);
                            s
                        }
                    };
                    let meta = BTreeMap::from([
                        ("lcm.type".to_owned(), name),
                        ("lcm.fingerprint".to_owned(), format!("{fp:016x}")),
                    ]);
                    counts.channels += 1;
                    Some(w.add_channel(sid, ch, "json", &meta)?)
                }
                None => None,
            };
            routes.insert(key.clone(), Route { id, seq: 0 });
        }
        let Some(route) = routes.get_mut(&key) else {
            return Ok(());
        };
        body.clear();
        let decoded = match route.id {
            Some(id) => dec.append_json(ev.data, &mut body).ok().map(|ty| (id, ty)),
            None => None,
        };
        let Some((id, ty)) = decoded else {
            *counts.undecodable.entry(ch.to_owned()).or_default() += 1;
            return Ok(());
        };
        let t = u64::try_from(ev.timestamp_us)
            .unwrap_or(0)
            .saturating_mul(1000);
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: id,
                sequence: route.seq,
                log_time: t,
                publish_time: t,
            },
            &body,
        )?;
        route.seq = route.seq.wrapping_add(1);
        counts.messages += 1;
        // The driving world's views need the vehicle state's values: only those messages are
        // decoded a second time, into the value tree.
        if vehicle == Some(ty) {
            if let Ok((_, v)) = reg.decode(ev.data) {
                world.on_message(&mut w, ch, &v, t)?;
            }
        }
        Ok(())
    })?;
    w.finish()?;
    Ok(counts)
}

/// The scenario's static scene on [`super::scene::TRACK_TOPIC`].
fn write_scene<W: std::io::Write + std::io::Seek>(
    w: &mut ::mcap::Writer<W>,
    sc: &hsc_drive::Scenario,
    time_ns: u64,
) -> anyhow::Result<()> {
    let schema = super::foxglove::schemas()
        .into_iter()
        .find(|(n, _)| *n == "foxglove.SceneUpdate")
        .map(|(_, s)| s)
        .unwrap_or_default();
    let sid = w.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        &serde_json::to_vec(&schema)?,
    )?;
    let cid = w.add_channel(sid, super::scene::TRACK_TOPIC, "json", &BTreeMap::new())?;
    let body = serde_json::to_vec(&super::scene::track_scene(sc, time_ns))?;
    w.write_to_known_channel(
        &MessageHeader {
            channel_id: cid,
            sequence: 0,
            log_time: time_ns,
            publish_time: time_ns,
        },
        &body,
    )?;
    Ok(())
}

/// The manifest beside `log` as MCAP metadata: each top-level field, strings as they are and
/// anything else as its JSON text.
fn manifest_metadata(log: &Path) -> Option<BTreeMap<String, String>> {
    let path = PathBuf::from(format!("{}{MANIFEST_SUFFIX}", log.display()));
    let text = std::fs::read_to_string(path).ok()?;
    let serde_json::Value::Object(m) = serde_json::from_str(&text).ok()? else {
        return None;
    };
    Some(
        m.into_iter()
            .map(|(k, v)| {
                let s = match v {
                    serde_json::Value::String(s) => s,
                    other => other.to_string(),
                };
                (k, s)
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_names_one_file_or_one_per_trial_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        let root = dir.path();
        for t in ["P01/trial-000-a", "P01/trial-001-b", "P02/trial-000-a"] {
            std::fs::create_dir_all(root.join("run").join(t)).expect("dir");
            std::fs::write(root.join("run").join(t).join("log.lcm"), b"").expect("log");
            std::fs::write(
                root.join("run").join(t).join("log.lcm.manifest.json"),
                b"{}",
            )
            .expect("manifest");
        }
        // Rotated parts of one trial go into one file, in order.
        std::fs::write(root.join("run/P02/trial-000-a/log.lcm.01"), b"").expect("part");
        let jobs = plan(&[root.join("run")], &root.join("out")).expect("plan");
        let outs: Vec<_> = jobs
            .iter()
            .map(|j| j.out.strip_prefix(root).expect("under root").to_owned())
            .collect();
        assert_eq!(
            outs,
            [
                "out/P01/trial-000-a.mcap",
                "out/P01/trial-001-b.mcap",
                "out/P02/trial-000-a.mcap"
            ]
            .map(PathBuf::from)
        );
        assert_eq!(jobs[2].logs.len(), 2, "{:?}", jobs[2].logs);
        assert!(jobs[2].logs[0].ends_with("log.lcm"));

        let s = root.join("s.lcm");
        let one = plan(std::slice::from_ref(&s), &root.join("x.mcap")).expect("plan");
        assert_eq!(
            one,
            [Job {
                out: root.join("x.mcap"),
                logs: vec![s.clone()]
            }]
        );
        let in_dir = plan(std::slice::from_ref(&s), &root.join("d")).expect("plan");
        assert_eq!(in_dir[0].out, root.join("d/s.mcap"));
        assert!(plan(&[root.join("run")], &root.join("x.mcap")).is_err());
    }
}
