//! hsc-sim end to end: the real binary, real files, real numbers.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_hsc-sim");
const HEADER: &str =
    "k,t,B_A,K_A,B_H,K_H,theta_H,theta_A,theta_S,omega_S,tau_H,tau_A,d,Gamma_B,Gamma_K";
const PAPER_RUNS: [&str; 12] = [
    "fig3_eps0.1",
    "fig3_eps0",
    "fig4",
    "fig5_eps0",
    "fig5_eps0.05",
    "fig5_eps0.1",
    "fig5_eps0.2",
    "fig5_eps0.5",
    "fig6_khconst_fixed",
    "fig6_khconst_adaptive",
    "fig6_khfig4_fixed",
    "fig6_khfig4_adaptive",
];

fn sim(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("hsc-sim runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

/// One `hsc-sim paper` run shared by the tests that read its output.
fn paper_dir() -> &'static Path {
    // (Under the target dir, removed by a later run: a TempDir in a static is never dropped.)
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = hsc_testkit::process_dir(env!("CARGO_TARGET_TMPDIR"), "paper");
        let out = sim(&["paper", "--out", dir.to_str().unwrap()]);
        ok(&out);
        dir
    })
}

fn paper_metrics() -> &'static Value {
    static M: OnceLock<Value> = OnceLock::new();
    M.get_or_init(|| {
        serde_json::from_str(&fs::read_to_string(paper_dir().join("metrics.json")).unwrap())
            .expect("metrics.json parses")
    })
}

fn stat(m: &Value, run: &str, window: &str, quantity: &str, s: &str) -> f64 {
    m["runs"][run]["windows"][window][quantity][s]
        .as_f64()
        .unwrap_or_else(|| panic!("{run}/{window}/{quantity}/{s} missing"))
}

fn csv_rows(path: &Path) -> Vec<Vec<f64>> {
    let body = fs::read_to_string(path).unwrap();
    let mut lines = body.lines();
    assert_eq!(lines.next(), Some(HEADER), "{}", path.display());
    lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(f.len(), 15, "{}: {l}", path.display());
            f
        })
        .collect()
}

#[test]
fn paper_writes_twelve_csvs_with_the_exact_header_and_301_rows() {
    for run in PAPER_RUNS {
        let rows = csv_rows(&paper_dir().join(format!("{run}.csv")));
        assert_eq!(rows.len(), 301, "{run}");
        for (k, r) in rows.iter().enumerate() {
            assert_eq!(r[0], k as f64, "{run}: k column");
            assert!((r[1] - k as f64 * 0.1).abs() < 1e-9, "{run}: t column");
            assert!(r.iter().all(|v| v.is_finite()), "{run} row {k}");
        }
        // Impedances never negative; d = |tau_H - tau_A| holds on every row.
        for r in &rows {
            assert!(r[2] >= 0.0 && r[3] >= 0.0, "{run}: negative Z_A");
            assert!(
                (r[12] - (r[10] - r[11]).abs()).abs() < 1e-12,
                "{run}: d column"
            );
        }
    }
    // The K_H switch of Fig 3 lands on k = 80 and k = 200 (column K_H).
    let f3 = csv_rows(&paper_dir().join("fig3_eps0.csv"));
    assert_eq!(
        (f3[79][5], f3[80][5], f3[199][5], f3[200][5]),
        (1.0, 0.05, 0.05, 0.75)
    );
    // Fixed runs keep Z_A at [0.01, 1] throughout.
    let fixed = csv_rows(&paper_dir().join("fig6_khconst_fixed.csv"));
    assert!(fixed.iter().all(|r| r[2] == 0.01 && r[3] == 1.0));
}

#[test]
fn metrics_json_has_every_run_with_its_windows() {
    let m = paper_metrics();
    let runs = m["runs"].as_object().expect("runs is an object");
    assert_eq!(
        runs.keys().map(String::as_str).collect::<Vec<_>>(),
        PAPER_RUNS
    );
    for run in PAPER_RUNS {
        let windows: Vec<&str> = runs[run]["windows"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let expected: &[&str] = if run.starts_with("fig3") {
            &["all", "P1", "P2", "P3"]
        } else if run.starts_with("fig4") || run.starts_with("fig5") || run.contains("khfig4") {
            &["all", "Q2"]
        } else {
            &["all"]
        };
        assert_eq!(windows, expected, "{run}");
        assert_eq!(runs[run]["windows"]["all"]["samples"], 301, "{run}");
        assert_eq!(runs[run]["samples"], 301, "{run}");
        let adaptive = runs[run]["condition"] == "adaptive";
        assert_eq!(
            runs[run]["cost"].is_object(),
            adaptive,
            "{run}: cost only for adaptive"
        );
    }
    // Window sample counts follow the spec's edges: P1 = [0, 8) is 80 samples, P3 = [20, 30] 101.
    assert_eq!(m["runs"]["fig3_eps0"]["windows"]["P1"]["samples"], 80);
    assert_eq!(m["runs"]["fig3_eps0"]["windows"]["P2"]["samples"], 120);
    assert_eq!(m["runs"]["fig3_eps0"]["windows"]["P3"]["samples"], 101);
    assert_eq!(m["runs"]["fig4"]["windows"]["Q2"]["samples"], 170);
    assert_eq!(m["substep_s"], 0.001);
}

/// Fig 3: the automation matches the human's stiffness phase by phase. Tolerances: the spec
/// (§4, tie-break) makes K_A track K_H with a lag after each switch, which costs a few hundredths
/// in the phase means (hsc-control's README measures 1.000 / 0.063 / 0.730 for eps = 0); and the
/// §7 pitfall values 0.37 / 0.27 / 0.36 must be far outside.
#[test]
fn cooperative_k_a_tracks_k_h() {
    let m = paper_metrics();
    let k_a = |run: &str, w: &str| stat(m, run, w, "k_a", "mean");
    let k_h = |run: &str, w: &str| stat(m, run, w, "k_h", "mean");
    assert!((k_h("fig3_eps0", "P2") - 0.05).abs() < 1e-12);
    assert!(
        (k_a("fig3_eps0", "P1") - 1.0).abs() < 0.03,
        "{}",
        k_a("fig3_eps0", "P1")
    );
    assert!(
        (k_a("fig3_eps0", "P2") - 0.05).abs() < 0.025,
        "{}",
        k_a("fig3_eps0", "P2")
    );
    assert!(
        (k_a("fig3_eps0", "P3") - 0.75).abs() < 0.03,
        "{}",
        k_a("fig3_eps0", "P3")
    );
    // With eps = 0.1 the human alone (K_H θ_H ≤ 0.015 N·m in P2) is below the floor, so the
    // automation stays stiffer than the human there, but far below its P1 value.
    assert!((k_a("fig3_eps0.1", "P1") - 1.0).abs() < 0.03);
    let p2 = k_a("fig3_eps0.1", "P2");
    assert!(p2 > 0.1 && p2 < 0.5, "{p2}");
    assert!((k_a("fig3_eps0.1", "P3") - 0.75).abs() < 0.03);
}

#[test]
fn paper_claims_show_in_metrics_json() {
    let m = paper_metrics();
    // Fig 4: the automation gives up its stiffness in conflict.
    assert!(stat(m, "fig4", "Q2", "k_a", "mean") < 0.05);
    assert!(stat(m, "fig4", "Q2", "authority_share", "mean") < 0.1);
    // Fig 5: the fight grows with eps.
    let d: Vec<f64> = [
        "fig5_eps0",
        "fig5_eps0.05",
        "fig5_eps0.1",
        "fig5_eps0.2",
        "fig5_eps0.5",
    ]
    .iter()
    .map(|r| stat(m, r, "Q2", "differential_torque_nm", "mean"))
    .collect();
    assert!(d.windows(2).all(|w| w[0] < w[1]), "{d:?}");
    // Fig 6: fixed impedance cancels (θ_S ≈ 0), adaptive moves the wheel with less fight.
    assert!(stat(m, "fig6_khconst_fixed", "all", "theta_s_rad", "rms") < 1e-3);
    assert!(stat(m, "fig6_khconst_adaptive", "all", "theta_s_rad", "rms") > 0.1);
    let fixed = stat(
        m,
        "fig6_khfig4_fixed",
        "Q2",
        "differential_torque_nm",
        "mean",
    );
    let adaptive = stat(
        m,
        "fig6_khfig4_adaptive",
        "Q2",
        "differential_torque_nm",
        "mean",
    );
    assert!(adaptive < 0.5 * fixed, "{adaptive} vs {fixed}");
}

#[test]
fn paper_figures_exist_render_text_and_are_small() {
    for fig in ["fig3", "fig4", "fig5", "fig6"] {
        let png = paper_dir().join(format!("{fig}.png"));
        let bytes = fs::read(&png).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{fig}.png is a PNG"
        );
        assert!(
            bytes.len() > 20_000 && bytes.len() < 200_000,
            "{fig}.png: {} bytes",
            bytes.len()
        );
        let img = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert!(
            img.width() >= 800 && img.height() >= 500,
            "{fig}: {:?}",
            img.dimensions()
        );
        // The title is text in the top 40 px rows: with no usable font those rows stay white.
        let dark_title_pixels = (0..40)
            .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(
            dark_title_pixels > 500,
            "{fig}: title has {dark_title_pixels} dark pixels"
        );
        let svg = fs::read_to_string(paper_dir().join(format!("{fig}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 20_000, "{fig}.svg");
        assert!(svg.contains("t [s]"), "{fig}.svg has its axis label");
        assert!(svg.contains("<polyline"), "{fig}.svg has lines");
    }
    let fig5 = fs::read_to_string(paper_dir().join("fig5.svg")).unwrap();
    for eps in [
        "eps = 0",
        "eps = 0.05",
        "eps = 0.1",
        "eps = 0.2",
        "eps = 0.5",
    ] {
        assert!(
            fig5.lines().any(|l| l.trim() == eps),
            "fig5 legend lacks {eps}"
        );
    }
}

const SMALL: &str = r#"
name = "small"
steps = 40
human_intent = { kind = "sine", amplitude_rad = 0.3, period_s = 14.0 }
automation_intent = { kind = "scaled_human", c = -1.0 }
k_h = [{ from_step = 0, value = 1.0 }, { from_step = 20, value = 0.05 }]
windows = [{ name = "late", start_s = 2.0, end_s = 4.0, end_inclusive = true }]
"#;

fn write_scenario(dir: &Path, name: &str, body: &str) -> String {
    let p = dir.join(name);
    fs::write(&p, body).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn run_a_small_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    let stdout = ok(&sim(&["run", &sc, "--out", out.to_str().unwrap()]));
    assert!(stdout.contains("small"), "{stdout}");
    assert_eq!(csv_rows(&out.join("small.csv")).len(), 41);
    let m: Value =
        serde_json::from_str(&fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["runs"]["small"]["windows"]["late"]["samples"], 21);
    assert_eq!(m["runs"]["small"]["solver"], "clamp");
    assert!(out.join("small.png").exists() && out.join("small.svg").exists());
}

#[test]
fn run_with_bounded_solver_uses_z_max() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    ok(&sim(&[
        "run",
        &sc,
        "--out",
        o,
        "--solver",
        "bounded",
        "--z-max",
        "0.5,0.8",
        "--no-figures",
    ]));
    let m: Value =
        serde_json::from_str(&fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["runs"]["small"]["solver"], "bounded");
    assert_eq!(m["runs"]["small"]["z_max"]["k_nm_per_rad"], 0.8);
    // Z_A(0) is the scenario's initial value; every controller answer lies in the box.
    for r in &csv_rows(&out.join("small.csv"))[1..] {
        assert!(
            r[2] <= 0.5 + 1e-12 && r[3] <= 0.8 + 1e-12,
            "Z_A within z_max: {r:?}"
        );
    }
    assert!(!out.join("small.png").exists(), "--no-figures");
}

#[test]
fn a_bad_scenario_names_file_line_col_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(
        dir.path(),
        "bad.toml",
        &SMALL.replace("steps = 40", "steps = 40\nnp = \"x\""),
    );
    let out = sim(&["run", &sc, "--out", dir.path().join("o").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains(&format!("{sc}:4:6:")), "{err}");
    assert!(
        !dir.path().join("o").exists(),
        "nothing is written for a bad scenario"
    );

    let missing = sim(&["run", "/nonexistent/x.toml", "--out", "/tmp/unused"]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(text(&missing.stderr).contains("/nonexistent/x.toml"));
}

#[test]
fn sweep_writes_one_run_per_value() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    ok(&sim(&[
        "run",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "--sweep",
        "eps=0,0.1",
    ]));
    let m: Value =
        serde_json::from_str(&fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let runs = m["runs"].as_object().unwrap();
    assert_eq!(
        runs.keys().collect::<Vec<_>>(),
        ["small_eps=0", "small_eps=0.1"]
    );
    assert_eq!(runs["small_eps=0.1"]["eps_nm"], 0.1);
    assert_eq!(runs["small_eps=0.1"]["sweep"]["eps"], 0.1);
    for name in ["small_eps=0", "small_eps=0.1"] {
        assert_eq!(csv_rows(&out.join(format!("{name}.csv"))).len(), 41);
    }
    // eps matters: the two runs differ.
    assert_ne!(
        fs::read(out.join("small_eps=0.csv")).unwrap(),
        fs::read(out.join("small_eps=0.1.csv")).unwrap()
    );
    assert!(out.join("small_sweep.png").exists() && out.join("small_sweep.svg").exists());
}

#[test]
fn repeated_sweeps_span_a_grid() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    ok(&sim(&[
        "-q",
        "run",
        &sc,
        "--out",
        o,
        "--sweep",
        "eps=0,0.1",
        "--sweep",
        "np=5,10",
        "--no-figures",
    ]));
    let m: Value =
        serde_json::from_str(&fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let names: Vec<&String> = m["runs"].as_object().unwrap().keys().collect();
    assert_eq!(
        names,
        [
            "small_eps=0_np=5",
            "small_eps=0_np=10",
            "small_eps=0.1_np=5",
            "small_eps=0.1_np=10"
        ]
    );
    assert_eq!(m["runs"]["small_eps=0.1_np=5"]["np"], 5);
}

#[test]
fn bad_sweeps_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), "small.toml", SMALL);
    let o = dir.path().join("out");
    let o = o.to_str().unwrap();
    let unknown = sim(&["run", &sc, "--out", o, "--sweep", "epz=0,1"]);
    assert_eq!(unknown.status.code(), Some(2), "usage error");
    assert!(text(&unknown.stderr).contains("unknown parameter `epz`"));
    let negative = sim(&["run", &sc, "--out", o, "--sweep", "eps=0,-1"]);
    assert_eq!(
        negative.status.code(),
        Some(3),
        "{}",
        text(&negative.stderr)
    );
    assert!(
        text(&negative.stderr).contains("eps=-1"),
        "{}",
        text(&negative.stderr)
    );
}

#[test]
fn compare_prints_a_row_per_paper_run() {
    let out = sim(&["compare", "--solver", "clamp", "--solver", "bounded"]);
    let stdout = ok(&out);
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        lines[0].contains("J clamp") && lines[0].contains("J bounded"),
        "{stdout}"
    );
    for run in PAPER_RUNS {
        let row = lines
            .iter()
            .find(|l| l.split_whitespace().next() == Some(run))
            .unwrap_or_else(|| panic!("no row for {run}:\n{stdout}"));
        let cols: Vec<&str> = row.split_whitespace().collect();
        if run.contains("fixed") {
            assert_eq!(&cols[1..5], ["-", "-", "-", "-"], "{row}");
        } else {
            let ratio: f64 = cols[3].parse().unwrap_or_else(|_| panic!("{row}"));
            let same_state: f64 = cols[4].parse().unwrap_or_else(|_| panic!("{row}"));
            // On identical step inputs the bounded solver is the exact optimum of the same
            // objective in a box that holds every clamp answer of these runs: never worse.
            assert!((0.0..=1.0 + 1e-9).contains(&same_state), "{row}");
            // Over each solver's own run the inputs differ only through the 1e-6 tie-break.
            assert!((ratio - same_state).abs() < 0.01, "{row}");
        }
    }
    let one = sim(&["compare", "--solver", "clamp"]);
    assert_eq!(one.status.code(), Some(2));
}

#[test]
fn help_shows_examples_and_exit_codes_and_quiet_is_quiet() {
    let help = ok(&sim(&["--help"]));
    assert!(
        help.contains("Examples:") && help.contains("--sweep eps=0,0.05,0.1"),
        "{help}"
    );
    assert!(help.contains("Exit codes"), "{help}");
    let run_help = ok(&sim(&["run", "--help"]));
    assert!(run_help.contains("Sweepable parameters"), "{run_help}");

    let dir = tempfile::tempdir().unwrap();
    let sc = write_scenario(dir.path(), "small.toml", SMALL);
    let out = sim(&[
        "-q",
        "run",
        &sc,
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(ok(&out), "");
    assert_eq!(
        text(&out.stderr),
        "",
        "no progress bar or log off a terminal with -q"
    );
}

#[test]
fn a_closed_stdout_ends_quietly() {
    use std::process::Stdio;
    let mut child = Command::new(BIN)
        .args(["compare"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader leaves, like `hsc-sim compare | head -0`
    let out = child.wait_with_output().unwrap();
    let err = text(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "exit {:?}: {err}", out.status.code());
}

#[test]
fn committed_readme_figures_match_the_current_layout() {
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/figures");
    for fig in ["fig3", "fig4", "fig5", "fig6"] {
        let committed = fs::read(docs.join(format!("{fig}.png")))
            .unwrap_or_else(|e| panic!("docs/figures/{fig}.png: {e}"));
        assert!(
            committed.len() < 200_000,
            "{fig}.png is {} bytes",
            committed.len()
        );
        let fresh = fs::read(paper_dir().join(format!("{fig}.png"))).unwrap();
        let dims = |b: &[u8]| image::load_from_memory(b).unwrap().to_rgb8().dimensions();
        assert_eq!(
            dims(&committed),
            dims(&fresh),
            "docs/figures/{fig}.png is stale: regenerate with `hsc-sim paper --out DIR` and copy"
        );
    }
}

#[test]
fn two_scenarios_with_one_name_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = write_scenario(dir.path(), "a.toml", SMALL);
    let b = write_scenario(dir.path(), "b.toml", SMALL);
    let out = dir.path().join("out");
    let r = sim(&["run", &a, &b, "--out", out.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(3), "{}", text(&r.stderr));
    assert!(
        text(&r.stderr).contains("`small.csv`"),
        "{}",
        text(&r.stderr)
    );
    // Distinct names run together into one metrics.json.
    let b = write_scenario(
        dir.path(),
        "b.toml",
        &SMALL.replace("\"small\"", "\"other\""),
    );
    ok(&sim(&[
        "-q",
        "run",
        &a,
        &b,
        "--out",
        out.to_str().unwrap(),
        "--no-figures",
    ]));
    let m: Value =
        serde_json::from_str(&fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["runs"].as_object().unwrap().len(), 2);
}
