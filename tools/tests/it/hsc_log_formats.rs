//! `hsc-log export --format parquet|mcap` and `hsc-log plot`, checked by independent readers:
//! pyarrow reads every Parquet file (schema, row counts and every value equal the CSV export),
//! the official Python `mcap` reader reads every MCAP file (counts per channel equal
//! `hsc-log info`, every message validates against its channel's JSON Schema with `jsonschema`
//! and equals the official Python `lcm` decoding of the same event).
//!
//! Inputs: `hsc-log synth` (every `hsc` type, the driving world included) and a log the
//! official Python module writes with a user type holding what the `hsc` types lack (byte,
//! float, int16, nested structs, a 2-D array, a variable array). No bus: these tests read
//! files only. They need `HSC_LCM_PYTHON` / `HSC_LCM_BIN` (the venv of `scripts/test`, with
//! pyarrow, mcap and jsonschema) and fail if it is missing.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value as Json;

use crate::support::{check, serial};

const HSC_LOG: &str = env!("CARGO_BIN_EXE_hsc-log");

fn env_path(var: &str) -> PathBuf {
    match std::env::var_os(var) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => panic!(
            "{var} is not set: the Python venv of scripts/test (lcm, pyarrow, mcap, jsonschema) \
             is required"
        ),
    }
}

fn run_py(script: &str, args: &[&str], pythonpath: Option<&Path>) -> String {
    let mut cmd = Command::new(env_path("HSC_LCM_PYTHON"));
    cmd.arg("-c").arg(script).args(args);
    if let Some(p) = pythonpath {
        cmd.env("PYTHONPATH", p);
    }
    check(&cmd.output().expect("running python"), "python")
}

fn hsc_log(args: &[&str]) -> String {
    check(
        &Command::new(HSC_LOG)
            .args(args)
            .output()
            .expect("running hsc-log"),
        "hsc-log",
    )
}

/// A user type with what the `hsc` types lack.
const DEMO_LCM: &str = "package demo;
struct point_t { float x; float y; byte tag; }
// A sample of the demo sensor.
struct sample_t {
    // Wall-clock time, microseconds since the Unix epoch.
    int64_t utime;
    int16_t code;
    int8_t level;
    byte raw[3];
    // Gain, N*m/rad.
    float gain;
    boolean ok;
    string name;
    int32_t n;
    double vals[n];
    point_t pts[2];
    double m[2][3];
}
";

/// Writes `DEMO` events of `demo.sample_t` with the official module's own log writer.
const PY_WRITE_DEMO: &str = r#"
import math, sys, lcm
from demo import sample_t, point_t
log = lcm.EventLog(sys.argv[1], "w", overwrite=True)
for i in range(50):
    s = sample_t()
    s.utime, s.code, s.level = 1700000000000000 + i, -300 * i, (i % 200) - 100
    s.raw = bytes([i % 256, 255, 0])
    s.gain = 0.1 * i
    s.ok = i % 2 == 0
    s.name = ["plain", "comma, \"quote\"", "ü€ unicode", ""][i % 4]
    s.vals = [math.sin(i + k) for k in range(i % 4)]
    s.n = len(s.vals)
    s.pts = []
    for k in range(2):
        p = point_t(); p.x, p.y, p.tag = i + 0.25 * k, -i * 1e-3, (i + k) % 256
        s.pts.append(p)
    s.m = [[i * r + c * 0.5 for c in range(3)] for r in range(2)]
    log.write_event(1700000000000000 + 1000 * i, "DEMO", s.encode())
log.close()
"#;

struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
    synth: PathBuf,
    demo: PathBuf,
    types: PathBuf,
    pytypes: PathBuf,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().expect("tempdir");
    let root = dir.path().to_owned();
    let synth = root.join("synth.lcm");
    hsc_log(&[
        "synth",
        "--out",
        synth.to_str().expect("path"),
        "--size-mb",
        "1",
    ]);
    let types = root.join("types");
    std::fs::create_dir_all(&types).expect("types dir");
    std::fs::write(types.join("demo.lcm"), DEMO_LCM).expect("demo.lcm");
    let pytypes = root.join("py");
    let mut schemas: Vec<PathBuf> =
        std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../lcmtypes/hsc"))
            .expect("schemas")
            .map(|e| e.expect("entry").path())
            .collect();
    schemas.push(types.join("demo.lcm"));
    check(
        &Command::new(env_path("HSC_LCM_BIN").join("lcm-gen"))
            .arg("-p")
            .arg("--ppath")
            .arg(&pytypes)
            .args(&schemas)
            .output()
            .expect("lcm-gen"),
        "lcm-gen -p",
    );
    let demo = root.join("demo.lcm");
    run_py(
        PY_WRITE_DEMO,
        &[demo.to_str().expect("path")],
        Some(&pytypes),
    );
    Fixture {
        _dir: dir,
        root,
        synth,
        demo,
        types,
        pytypes,
    }
}

fn counts_of_info(log: &Path, types: &Path) -> Json {
    let info: Json = serde_json::from_str(&hsc_log(&[
        "info",
        "--json",
        "--types",
        types.to_str().expect("path"),
        log.to_str().expect("path"),
    ]))
    .expect("info JSON");
    let mut out = serde_json::Map::new();
    for (ch, c) in info["channels"].as_object().expect("channels") {
        out.insert(ch.clone(), c["count"].clone());
    }
    Json::Object(out)
}

/// pyarrow against the CSV export of the same log: same columns in the same order, same rows,
/// every value equal (floats as the same bits, empty cells as nulls); prints each file's
/// Arrow types.
const PY_PARQUET_VS_CSV: &str = r#"
import csv, json, math, os, sys
import numpy as np, pyarrow as pa, pyarrow.parquet as pq
d = sys.argv[1]
out = {}
for f in sorted(os.listdir(d)):
    if not f.endswith(".csv"):
        continue
    stem = f[:-4]
    t = pq.read_table(os.path.join(d, stem + ".parquet"))
    with open(os.path.join(d, f), newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert t.column_names == header, (f, t.column_names, header)
    assert t.num_rows == len(body), (f, t.num_rows, len(body))
    types = {}
    for j, name in enumerate(header):
        col = t.column(j)
        ty = col.type
        types[name] = str(ty)
        for i, v in enumerate(col.to_pylist()):
            cell = body[i][j]
            where = (f, name, i, cell, v)
            if cell == "" and pa.types.is_string(ty):
                # CSV writes an empty string and a missing element alike; Parquet tells them apart.
                assert v in ("", None), where
            elif cell == "":
                assert v is None, where
            elif pa.types.is_float32(ty):
                a, b = np.float32(cell), np.float32(v)
                assert a == b or (math.isnan(a) and math.isnan(b)), where
            elif pa.types.is_floating(ty):
                a = float(cell)
                assert a == v or (math.isnan(a) and math.isnan(v)), where
            elif pa.types.is_integer(ty):
                assert int(cell) == v, where
            elif pa.types.is_boolean(ty):
                assert cell == ("true" if v else "false"), where
            else:
                assert cell == v, where
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    out[stem] = {"rows": t.num_rows, "types": types, "channel": meta.get("hsc.channel"), "type": meta.get("hsc.type")}
print(json.dumps(out))
"#;

fn export(log: &Path, out: &Path, types: &Path, formats: &str) -> String {
    export_with(log, out, types, formats, &[])
}

fn export_with(log: &Path, out: &Path, types: &Path, formats: &str, extra: &[&str]) -> String {
    let mut args = vec![
        "export",
        log.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
        "--types",
        types.to_str().expect("path"),
        "--format",
        formats,
        "-q",
    ];
    args.extend_from_slice(extra);
    hsc_log(&args)
}

/// A drive scenario of the examples (road, lanes, both paths, obstacles).
const SCENARIO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../drive/examples/scenarios/obstacle-human.toml"
);

#[test]
fn parquet_equals_the_csv_export_typed_as_the_schema() {
    let _guard = serial();
    let fx = fixture();
    for (log, stem) in [(&fx.synth, "synth"), (&fx.demo, "demo")] {
        let out = fx.root.join(format!("{stem}-out"));
        // Parquet alone and CSV alone: two separate runs of the exporter.
        export(log, &out, &fx.types, "parquet");
        export(log, &out, &fx.types, "csv");
        let got: Json = serde_json::from_str(&run_py(
            PY_PARQUET_VS_CSV,
            &[out.to_str().expect("path")],
            None,
        ))
        .expect("pyarrow JSON");
        let counts = counts_of_info(log, &fx.types);
        let files = got.as_object().expect("files");
        assert_eq!(
            files.len(),
            counts.as_object().expect("counts").len(),
            "one file per channel: {got}"
        );
        for (file, f) in files {
            let ch = f["channel"].as_str().expect("hsc.channel metadata");
            assert_eq!(f["rows"], counts[ch], "{file}: rows vs hsc-log info");
            assert_eq!(f["types"]["log_timestamp_us"], "int64");
        }
        if stem == "synth" {
            let w = &got["HSC_WHEEL_STATE"]["types"];
            assert_eq!(w["tick"], "int64");
            assert_eq!(w["angle_rad"], "double");
            assert_eq!(w["state"], "int8");
            assert_eq!(w["fault_flags"], "int32");
            let s = &got["HSC_STATUS"]["types"];
            assert_eq!(s["human_preview_held"], "bool");
            assert_eq!(s["version"], "string");
            let h = &got["HSC_HUMAN_INTENT"];
            assert_eq!(h["type"], "hsc.human_intent_t");
            assert_eq!(h["types"]["preview_angle_rad[0]"], "double");
        } else {
            let d = &got["DEMO"]["types"];
            assert_eq!(d["code"], "int16");
            assert_eq!(d["level"], "int8");
            assert_eq!(d["raw[2]"], "uint8");
            assert_eq!(d["gain"], "float");
            assert_eq!(d["ok"], "bool");
            assert_eq!(d["name"], "string");
            assert_eq!(d["pts[1].x"], "float");
            assert_eq!(d["pts[1].tag"], "uint8");
            assert_eq!(d["m[1][2]"], "double");
            // The longest variable array seen had 3 elements: 3 nullable columns.
            assert_eq!(d["vals[2]"], "double");
            assert!(d.get("vals[3]").is_none(), "{d}");
        }
    }
}

/// The official Python readers against an MCAP export: the `mcap` reader (with its chunk
/// indexes), `jsonschema` for every message, `lcm` + lcm-gen types for the expected values.
const PY_MCAP_CHECK: &str = r#"
import importlib, json, sys, lcm
from mcap.reader import make_reader
from jsonschema import Draft202012Validator
mcap_path, log_path, types = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
def load(full):
    pkg, name = full.split(".")
    return getattr(importlib.import_module(pkg), name)
def plain(x):
    if hasattr(x, "__slots__"):
        return {k: plain(getattr(x, k)) for k in x.__slots__}
    if isinstance(x, (list, tuple)):
        return [plain(i) for i in x]
    if isinstance(x, bytes):
        return list(x)
    return x
expected = {}
for e in lcm.EventLog(log_path, "r"):
    expected.setdefault(e.channel, []).append((e.timestamp, plain(load(types[e.channel]).decode(e.data))))
got, validators, metadata = {}, {}, {}
with open(mcap_path, "rb") as f:
    r = make_reader(f)
    summary = r.get_summary()
    assert summary is not None and summary.chunk_indexes, "no chunk index"
    for m in r.iter_metadata():
        metadata[m.name] = dict(m.metadata)
    for schema, channel, message in r.iter_messages(log_time_order=False):
        assert channel.message_encoding == "json", channel
        assert schema.encoding == "jsonschema", schema
        if schema.id not in validators:
            validators[schema.id] = Draft202012Validator(json.loads(schema.data))
        obj = json.loads(message.data)
        validators[schema.id].validate(obj)
        got.setdefault(channel.topic, []).append((message.log_time, schema.name, obj))
for ch, evs in expected.items():
    g = got.get(ch, [])
    assert len(g) == len(evs), (ch, len(g), len(evs))
    for (t, want), (lt, sname, obj) in zip(evs, g):
        assert lt == t * 1000, (ch, lt, t)
        assert sname == types[ch], (ch, sname)
        assert obj == want, (ch, want, obj)
views = {}
if "HSC_VEHICLE_STATE" in expected:
    import math
    vs = [v for (_, v) in expected["HSC_VEHICLE_STATE"]]
    for topic in ("/hsc/vehicle/pose", "/tf", "/hsc/vehicle/scene"):
        views[topic] = [s for (_, s, _) in got[topic]][:1] + [len(got[topic])]
    for v, (_, _, p), (_, _, tf) in zip(vs, got["/hsc/vehicle/pose"], got["/tf"]):
        pos = p["pose"]["position"]
        assert (pos["x"], pos["y"]) == (v["x_m"], v["y_m"]), (p, v)
        q = tf["rotation"]
        assert abs(2 * math.atan2(q["z"], q["w"]) - math.atan2(math.sin(v["heading_rad"]), math.cos(v["heading_rad"]))) < 1e-9 or abs(abs(2 * math.atan2(q["z"], q["w"]) - math.atan2(math.sin(v["heading_rad"]), math.cos(v["heading_rad"]))) - 2 * math.pi) < 1e-9, (q, v)
        assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "vehicle")
print(json.dumps({"counts": {k: len(v) for k, v in got.items()}, "metadata": metadata, "views": views}))
"#;

fn channel_types(log: &Path, types: &Path) -> Json {
    let info: Json = serde_json::from_str(&hsc_log(&[
        "info",
        "--json",
        "--types",
        types.to_str().expect("path"),
        log.to_str().expect("path"),
    ]))
    .expect("info JSON");
    let mut out = serde_json::Map::new();
    for (ch, c) in info["channels"].as_object().expect("channels") {
        let ty = c["types"]
            .as_object()
            .and_then(|t| t.values().next())
            .and_then(|t| t["name"].as_str())
            .expect("a known type");
        out.insert(ch.clone(), Json::from(ty));
    }
    Json::Object(out)
}

#[test]
fn mcap_is_read_by_the_official_reader_and_equals_python_lcm_decoding() {
    let _guard = serial();
    let fx = fixture();
    // A manifest beside the synthetic log: it becomes MCAP metadata.
    std::fs::write(
        fx.root.join("synth.lcm.manifest.json"),
        r#"{"format": "hsc-log manifest 1", "participant": "P07", "trial": "3", "events": 1}"#,
    )
    .expect("manifest");
    for (log, stem) in [(&fx.synth, "synth"), (&fx.demo, "demo")] {
        let mcap = fx.root.join(format!("{stem}.mcap"));
        let extra: &[&str] = if stem == "synth" {
            &["--scenario", SCENARIO]
        } else {
            &[]
        };
        export_with(log, &mcap, &fx.types, "mcap", extra);
        let types = channel_types(log, &fx.types);
        let got: Json = serde_json::from_str(&run_py(
            PY_MCAP_CHECK,
            &[
                mcap.to_str().expect("path"),
                log.to_str().expect("path"),
                &types.to_string(),
            ],
            Some(&fx.pytypes),
        ))
        .expect("python JSON");
        let counts = counts_of_info(log, &fx.types);
        for (ch, n) in counts.as_object().expect("counts") {
            assert_eq!(&got["counts"][ch], n, "{ch}: MCAP messages vs hsc-log info");
        }
        if stem == "synth" {
            let m = &got["metadata"]["hsc.manifest"];
            assert_eq!(m["participant"], "P07", "{got}");
            assert_eq!(m["events"], "1");
            // The scenario's scene, once, validated against foxglove.SceneUpdate like the rest.
            assert_eq!(got["counts"]["/hsc/track"], 1, "{got}");
            let vehicle = &counts["HSC_VEHICLE_STATE"];
            assert!(vehicle.as_u64().expect("count") > 0);
            assert_eq!(
                got["views"]["/tf"],
                serde_json::json!(["foxglove.FrameTransform", vehicle])
            );
            assert_eq!(
                got["views"]["/hsc/vehicle/pose"],
                serde_json::json!(["foxglove.PoseInFrame", vehicle])
            );
            assert_eq!(
                got["views"]["/hsc/vehicle/scene"],
                serde_json::json!(["foxglove.SceneUpdate", vehicle])
            );
        }
    }
}

/// Two MCAP files read by the official reader: the first with uncompressed chunks, the second
/// with zstd ones (`zstandard` decompresses them), both with chunk indexes; every message
/// (topic, schema, times, sequence, bytes) and every metadata record equal.
const PY_MCAP_SAME: &str = r#"
import json, sys
from mcap.reader import make_reader
def read(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        s = r.get_summary()
        assert s is not None and s.chunk_indexes, "no chunk index"
        comp = sorted({c.compression for c in s.chunk_indexes})
        msgs = [(c.topic, sc.name, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                for sc, c, m in r.iter_messages(log_time_order=False)]
        meta = [(m.name, dict(m.metadata)) for m in r.iter_metadata()]
        return comp, msgs, meta, s.statistics.message_count
plain, packed = read(sys.argv[1]), read(sys.argv[2])
assert plain[0] == [""], plain[0]
assert packed[0] == ["zstd"], packed[0]
assert len(plain[1]) == len(packed[1]) == plain[3] == packed[3], (len(plain[1]), len(packed[1]))
for a, b in zip(plain[1], packed[1]):
    assert a == b, (a[:5], b[:5])
assert plain[2] == packed[2], (plain[2], packed[2])
print(json.dumps({"messages": len(plain[1]), "topics": sorted({m[0] for m in plain[1]})}))
"#;

/// `--compression zstd` (scripts/test builds with hsc-tools' opt-in `mcap-zstd` feature): the
/// official reader gets exactly the messages of the uncompressed export (itself checked against
/// Python `lcm` above) from a smaller file. A build without the feature refuses the flag: the
/// unit test `log::formats::export::tests`.
#[test]
fn mcap_with_zstd_chunks_equals_the_uncompressed_export() {
    let _guard = serial();
    let fx = fixture();
    let plain = fx.root.join("plain.mcap");
    let packed = fx.root.join("zstd.mcap");
    export_with(&fx.synth, &plain, &fx.types, "mcap", &[]);
    let out = Command::new(HSC_LOG)
        .args(["export", "--format", "mcap", "--compression", "zstd", "-q"])
        .arg(&fx.synth)
        .arg("--types")
        .arg(&fx.types)
        .arg("--out")
        .arg(&packed)
        .output()
        .expect("running hsc-log");
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("without the `mcap-zstd` feature"),
        "hsc-log was built without the mcap-zstd feature: run the tests as scripts/test does \
         (--features hsc-tools/mcap-zstd)"
    );
    check(&out, "hsc-log export --compression zstd");
    let got: Json = serde_json::from_str(&run_py(
        PY_MCAP_SAME,
        &[
            plain.to_str().expect("path"),
            packed.to_str().expect("path"),
        ],
        None,
    ))
    .expect("python JSON");
    assert!(got["messages"].as_u64().expect("count") > 1000, "{got}");
    let topics = got["topics"].as_array().expect("topics");
    assert!(topics.contains(&Json::from("HSC_WHEEL_STATE")), "{got}");
    let size = |p: &Path| std::fs::metadata(p).expect("size").len();
    assert!(
        size(&packed) * 2 < size(&plain),
        "zstd {} vs {} bytes",
        size(&packed),
        size(&plain)
    );
}

#[test]
fn mcap_from_a_run_folder_gives_one_file_per_trial() {
    let _guard = serial();
    let fx = fixture();
    let run = fx.root.join("run");
    for (i, t) in ["trial-000-a", "trial-001-b"].iter().enumerate() {
        let d = run.join("P01").join(t);
        std::fs::create_dir_all(&d).expect("trial dir");
        let src = if i == 0 { &fx.synth } else { &fx.demo };
        std::fs::copy(src, d.join("log.lcm")).expect("copy");
        std::fs::write(d.join("trial.json"), "{}").expect("trial.json");
        if i == 0 {
            // hsc-trial's copy of the drive scenario: the trial's MCAP draws that road.
            std::fs::copy(SCENARIO, d.join("scenario.toml")).expect("scenario copy");
        }
    }
    let out = fx.root.join("mcaps");
    let text = export(&run, &out, &fx.types, "mcap");
    for (t, log, scenes) in [
        ("trial-000-a", &fx.synth, Some(1)),
        ("trial-001-b", &fx.demo, None),
    ] {
        let mcap = out.join("P01").join(format!("{t}.mcap"));
        assert!(
            mcap.exists(),
            "{} missing; hsc-log said {text}",
            mcap.display()
        );
        let types = channel_types(log, &fx.types);
        let got: Json = serde_json::from_str(&run_py(
            PY_MCAP_CHECK,
            &[
                mcap.to_str().expect("path"),
                log.to_str().expect("path"),
                &types.to_string(),
            ],
            Some(&fx.pytypes),
        ))
        .expect("python JSON");
        assert_eq!(got["counts"]["/hsc/track"].as_u64(), scenes, "{t}: {got}");
    }
}

#[test]
fn plot_draws_named_fields_with_units_and_rejects_unknown_ones() {
    let fx = fixture();
    let svg = fx.root.join("plot.svg");
    let png = fx.root.join("plot.png");
    for out in [&svg, &png] {
        hsc_log(&[
            "plot",
            fx.synth.to_str().expect("path"),
            "-f",
            "HSC_WHEEL_STATE.angle_rad",
            "-f",
            "HSC_AUTHORITY.k_*",
            "-f",
            "HSC_HUMAN_INTENT.preview_angle_rad[0]",
            "--from",
            "1",
            "--to",
            "5",
            "-o",
            out.to_str().expect("path"),
        ]);
    }
    let text = std::fs::read_to_string(&svg).expect("svg");
    for label in [
        "HSC_WHEEL_STATE",
        "angle_rad",
        "[rad]",
        "HSC_AUTHORITY",
        "k_a_nm_per_rad",
        "k_h_nm_per_rad",
        "[N*m/rad]",
        "preview_angle_rad[0]",
    ] {
        assert!(text.contains(label), "{label} not in the SVG");
    }
    let bytes = std::fs::read(&png).expect("png");
    assert_eq!(&bytes[1..4], b"PNG");
    // Only the file asked for is left beside it.
    let names: Vec<String> = std::fs::read_dir(&fx.root)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("plot") || n.starts_with(".tmp"))
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    let bad = Command::new(HSC_LOG)
        .args([
            "plot",
            fx.synth.to_str().expect("path"),
            "-f",
            "HSC_WHEEL_STATE.no_such_field",
            "-o",
            svg.to_str().expect("path"),
        ])
        .output()
        .expect("hsc-log plot");
    assert_eq!(bad.status.code(), Some(3), "unknown field is invalid input");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("no_such_field"), "{err}");
}

/// A Foxglove WebSocket client: connects with the subprotocol (or without, to see the refusal).
fn ws_connect(
    addr: &str,
    subprotocol: bool,
) -> Result<tungstenite::WebSocket<std::net::TcpStream>, String> {
    use tungstenite::client::IntoClientRequest;
    let mut req = format!("ws://{addr}")
        .into_client_request()
        .expect("request");
    if subprotocol {
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            tungstenite::http::HeaderValue::from_static("foxglove.websocket.v1"),
        );
    }
    let stream = std::net::TcpStream::connect(addr).expect("connect");
    stream
        .set_read_timeout(Some(std::time::Duration::from_secs(20)))
        .expect("timeout");
    tungstenite::client(req, stream)
        .map(|(ws, resp)| {
            assert_eq!(
                resp.headers()
                    .get("Sec-WebSocket-Protocol")
                    .and_then(|v| v.to_str().ok()),
                Some("foxglove.websocket.v1")
            );
            ws
        })
        .map_err(|e| e.to_string())
}

#[test]
fn live_relays_the_bus_to_a_foxglove_websocket_client() {
    use std::collections::{BTreeMap, BTreeSet};
    use std::io::BufRead;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};
    use tungstenite::Message;

    crate::support::require_netns();
    let _guard = serial();
    let fx = fixture();
    let url = crate::support::bus_url(17791);
    // What the relay must send: our own decoding of the same messages (the JSON-lines export).
    let jsonl = fx.root.join("jsonl");
    export(&fx.synth, &jsonl, &fx.types, "jsonl");
    let mut expected: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for ch in ["HSC_WHEEL_STATE", "HSC_VEHICLE_STATE"] {
        let text = std::fs::read_to_string(jsonl.join(format!("{ch}.jsonl"))).expect("jsonl");
        for line in text.lines() {
            let v: Json = serde_json::from_str(line).expect("line");
            expected
                .entry(ch.to_owned())
                .or_default()
                .insert(v["value"].to_string());
        }
    }

    let mut live = crate::support::default_signals(&mut Command::new(HSC_LOG))
        .args([
            "live",
            "--lcm-url",
            &url,
            "--listen",
            "127.0.0.1:0",
            "--duration",
            "60",
            "--scenario",
            SCENARIO,
            "-q",
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("hsc-log live");
    let mut first = String::new();
    std::io::BufReader::new(live.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("address line");
    let addr = first
        .trim()
        .strip_prefix("ws://")
        .expect("ws:// address")
        .to_owned();

    // The published messages: the synthetic session's wheel and vehicle states, over and over.
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let stop = Arc::clone(&stop);
        let url = url.clone();
        let synth = fx.synth.clone();
        std::thread::spawn(move || {
            let lcm = lcm::Lcm::new(&url).expect("lcm");
            let mut reader = lcm::log::LogReader::open(&synth).expect("log");
            let mut events = Vec::new();
            while let Some(e) = reader.next_event().expect("event") {
                if e.channel == "HSC_WHEEL_STATE" || e.channel == "HSC_VEHICLE_STATE" {
                    events.push(e);
                }
            }
            while !stop.load(Ordering::Acquire) {
                for e in events.iter().take(400) {
                    lcm.publish(&e.channel, &e.data).expect("publish");
                    std::thread::sleep(Duration::from_micros(500));
                }
            }
        })
    };

    // Without the subprotocol the server refuses.
    assert!(
        ws_connect(&addr, false).is_err(),
        "accepted a plain WebSocket"
    );
    let mut ws = ws_connect(&addr, true).expect("foxglove client");
    let mut channels: BTreeMap<String, (u64, Json)> = BTreeMap::new();
    let mut server_info = false;
    let mut subscribed = false;
    let mut got: BTreeMap<u32, usize> = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(40);
    while got.values().filter(|&&n| n >= 20).count() < 3 || !got.contains_key(&103) {
        assert!(
            Instant::now() < deadline,
            "timed out: info {server_info}, channels {:?}, got {got:?}",
            channels.keys().collect::<Vec<_>>()
        );
        match ws.read().expect("read") {
            Message::Text(t) => {
                let m: Json = serde_json::from_str(&t).expect("JSON");
                match m["op"].as_str() {
                    Some("serverInfo") => server_info = true,
                    Some("advertise") => {
                        assert!(server_info, "serverInfo comes first");
                        for c in m["channels"].as_array().expect("channels") {
                            assert_eq!(c["encoding"], "json");
                            assert_eq!(c["schemaEncoding"], "jsonschema");
                            let schema: Json =
                                serde_json::from_str(c["schema"].as_str().expect("schema"))
                                    .expect("schema JSON");
                            channels.insert(
                                c["topic"].as_str().expect("topic").to_owned(),
                                (c["id"].as_u64().expect("id"), schema),
                            );
                        }
                    }
                    _ => {}
                }
                let want = ["HSC_WHEEL_STATE", "HSC_VEHICLE_STATE", "/tf", "/hsc/track"];
                if !subscribed && want.iter().all(|t| channels.contains_key(*t)) {
                    let subs: Vec<Json> = want
                        .iter()
                        .enumerate()
                        .map(|(i, t)| serde_json::json!({ "id": 100 + i, "channelId": channels[*t].0 }))
                        .collect();
                    ws.send(Message::text(
                        serde_json::json!({ "op": "subscribe", "subscriptions": subs }).to_string(),
                    ))
                    .expect("subscribe");
                    subscribed = true;
                }
            }
            Message::Binary(b) => {
                assert!(subscribed, "data before any subscription");
                assert_eq!(b[0], 1, "opcode message data");
                let sub = u32::from_le_bytes(b[1..5].try_into().expect("sub id"));
                let t_ns = u64::from_le_bytes(b[5..13].try_into().expect("time"));
                assert!(
                    t_ns > 1_600_000_000_000_000_000,
                    "receive time in ns: {t_ns}"
                );
                let msg: Json = serde_json::from_slice(&b[13..]).expect("payload JSON");
                match sub {
                    100 => assert!(expected["HSC_WHEEL_STATE"].contains(&msg.to_string())),
                    101 => assert!(expected["HSC_VEHICLE_STATE"].contains(&msg.to_string())),
                    102 => {
                        assert_eq!(msg["parent_frame_id"], "world");
                        assert_eq!(msg["child_frame_id"], "vehicle");
                    }
                    103 => {
                        // The scenario's static scene, sent once on subscribing.
                        assert!(!got.contains_key(&103), "the scene twice");
                        let e = &msg["entities"][0];
                        assert_eq!(e["frame_id"], "world");
                        assert!(!e["lines"].as_array().expect("lines").is_empty());
                    }
                    other => panic!("subscription {other} was never made"),
                }
                *got.entry(sub).or_default() += 1;
            }
            _ => {}
        }
    }
    let wheel_schema = &channels["HSC_WHEEL_STATE"].1;
    assert_eq!(wheel_schema["title"], "hsc.wheel_state_t");
    assert_eq!(
        wheel_schema["properties"]["angle_rad"]["x-unit"], "rad",
        "{wheel_schema}"
    );
    stop.store(true, Ordering::Release);
    publisher.join().expect("publisher");
    let _ = ws.close(None);
    // SIGTERM ends it cleanly.
    sigterm(&live);
    let status = live.wait().expect("wait");
    assert!(status.success(), "hsc-log live exit: {status:?}");
}

fn sigterm(child: &std::process::Child) {
    check(
        &Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .output()
            .expect("kill"),
        "kill",
    );
}
