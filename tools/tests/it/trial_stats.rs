//! hsc-trial report's statistics against scipy (`HSC_LCM_PYTHON`, the test venv's Python, with
//! scipy pinned by scripts/test): the same data through `hsc_tools::trial::stats` and
//! `scipy.stats` (`ttest_rel` with its confidence interval, `wilcoxon`, `t.ppf`,
//! `friedmanchisquare`; the RM ANOVA from numpy with `f.sf`, its Greenhouse–Geisser epsilon
//! from the eigenvalues of orthonormal contrasts, a computation independent of ours), compared
//! to 1e-9; then `hsc-trial report` on a made-up study (records only, no bus), its stats.csv
//! against scipy run on its own tidy.csv. Without scipy the tests fail, they never skip.
//!
//! Run: `HSC_TEST_ONLY=1 scripts/test -p hsc-tools --test it trial_stats`.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use hsc_tools::trial::metrics::TrialMetrics;
use hsc_tools::trial::results::TrialRecord;
use hsc_tools::trial::stats::{WilcoxonMethod, friedman, paired_t, rm_anova, t_quantile, wilcoxon};
use serde_json::{Value as Json, json};

use crate::support::check;

fn python() -> PathBuf {
    match std::env::var_os("HSC_LCM_PYTHON") {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => panic!(
            "HSC_LCM_PYTHON is not set: these tests check the statistics against scipy in the \
             test venv (scripts/test sets it and installs scipy; by hand: \
             HSC_LCM_PYTHON=target/lcm-venv/bin/python)"
        ),
    }
}

/// Runs `script` with `input` as JSON on stdin; its stdout parsed as JSON.
fn scipy(script: &str, input: &Json) -> Json {
    let mut child = Command::new(python())
        .arg("-c")
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting the test venv's python");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.to_string().as_bytes())
        .expect("writing to python");
    let out = child.wait_with_output().expect("python");
    assert!(
        out.status.success(),
        "python with scipy failed (scripts/test installs scipy into the venv):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("python printed JSON")
}

/// The scipy side: the version first (the conventions are 1.17's), then per data set.
const SCRIPT: &str = r#"
import json, sys
import numpy as np
import scipy
from scipy import stats
inp = json.load(sys.stdin)
out = {"version": scipy.__version__, "pairs": [], "quantiles": [], "rm": []}
for a, b in inp["pairs"]:
    a, b = np.array(a), np.array(b)
    r = {}
    if len(a) >= 2 and np.std(a - b) > 0:
        t = stats.ttest_rel(a, b)
        ci = t.confidence_interval(0.95)
        d = a - b
        r.update(t=float(t.statistic), p=float(t.pvalue), df=float(t.df), lo=float(ci.low),
                 hi=float(ci.high), dz=float(np.mean(d) / np.std(d, ddof=1)))
    if np.any(a - b != 0):
        w = stats.wilcoxon(a, b)
        r.update(w=float(w.statistic), pw=float(w.pvalue))
    out["pairs"].append(r)
for p, df in inp["quantiles"]:
    out["quantiles"].append(float(stats.t.ppf(p, df)))
for rows in inp["rm"]:
    x = np.array(rows)
    n, k = x.shape
    grand = x.mean()
    ss_cond = n * ((x.mean(axis=0) - grand) ** 2).sum()
    ss_subj = k * ((x.mean(axis=1) - grand) ** 2).sum()
    ss_err = ((x - grand) ** 2).sum() - ss_cond - ss_subj
    df1, df2 = k - 1, (n - 1) * (k - 1)
    f = (ss_cond / df1) / (ss_err / df2)
    # Greenhouse-Geisser from orthonormal (Helmert) contrasts: eigenvalues of C S C'.
    c = np.zeros((k - 1, k))
    for i in range(1, k):
        c[i - 1, :i] = 1.0
        c[i - 1, i] = -i
        c[i - 1] /= np.linalg.norm(c[i - 1])
    lam = np.linalg.eigvalsh(c @ np.cov(x, rowvar=False) @ c.T)
    eps = lam.sum() ** 2 / ((k - 1) * (lam ** 2).sum())
    fr = stats.friedmanchisquare(*x.T)
    out["rm"].append(dict(f=f, p=float(stats.f.sf(f, df1, df2)), eps=float(eps),
                          p_gg=float(stats.f.sf(f, eps * df1, eps * df2)),
                          chi2=float(fr.statistic), p_fr=float(fr.pvalue)))
print(json.dumps(out))
"#;

fn assert_close(what: &str, ours: f64, theirs: f64) {
    // 1e-9 relative (absolute below 1): p-values, statistics and quantiles alike.
    let tol = 1e-9 * theirs.abs().max(1.0);
    assert!(
        (ours - theirs).abs() <= tol,
        "{what}: ours {ours:e}, scipy {theirs:e} (diff {:e})",
        (ours - theirs).abs()
    );
}

/// Deterministic pseudo-random numbers in [0, 1) (a 64-bit LCG's top bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// n pairs, b = a + shift + noise; `decimals` rounds the noise so differences tie; `zeros`
/// of them made exactly equal.
fn pairs(
    seed: u64,
    n: usize,
    shift: f64,
    decimals: Option<i32>,
    zeros: usize,
) -> (Vec<f64>, Vec<f64>) {
    let mut g = Lcg(seed);
    let mut a = Vec::new();
    let mut b = Vec::new();
    for i in 0..n {
        let x = 1.0 + 2.0 * g.next();
        let mut e = g.next() - 0.5;
        if let Some(d) = decimals {
            let s = 10f64.powi(d);
            e = (e * s).round() / s;
        }
        a.push(x);
        b.push(if i < zeros { x } else { x + shift + e });
    }
    (a, b)
}

#[test]
fn statistics_match_scipy() {
    // CPU-heavy (scipy, many cases): not beside the timing-sensitive daemon tests.
    let _heavy = crate::support::serial();
    // (data, the Wilcoxon method scipy's 'auto' takes for it)
    let sets = vec![
        (pairs(1, 8, 0.3, None, 0), Some(WilcoxonMethod::Exact)),
        (pairs(2, 2, 0.3, None, 0), Some(WilcoxonMethod::Exact)),
        (pairs(3, 4, -0.2, None, 0), Some(WilcoxonMethod::Exact)),
        (pairs(4, 30, 0.1, None, 0), Some(WilcoxonMethod::Exact)),
        (pairs(5, 50, 0.05, None, 0), Some(WilcoxonMethod::Exact)),
        (pairs(6, 51, 0.05, None, 0), Some(WilcoxonMethod::Normal)),
        (pairs(7, 80, -0.02, None, 0), Some(WilcoxonMethod::Normal)),
        // Ties (shift 0, noise in tenths: equal |d|), small: the exact tie-aware distribution.
        (
            pairs(8, 9, 0.0, Some(1), 0),
            Some(WilcoxonMethod::ExactTies),
        ),
        (
            pairs(9, 13, 0.0, Some(1), 0),
            Some(WilcoxonMethod::ExactTies),
        ),
        // Zeros (and no ties): also the tie-aware one, as scipy's permutation test.
        (pairs(10, 10, 0.3, None, 2), Some(WilcoxonMethod::ExactTies)),
        // Ties and zeros past 13 pairs: the normal approximation with the tie correction.
        (pairs(11, 14, 0.0, Some(1), 1), Some(WilcoxonMethod::Normal)),
        (
            pairs(12, 40, 0.05, Some(1), 3),
            Some(WilcoxonMethod::Normal),
        ),
        // One difference, non-zero: Wilcoxon only.
        (pairs(13, 1, 0.3, None, 0), Some(WilcoxonMethod::Exact)),
    ];
    let quantiles: Vec<(f64, f64)> = [0.975, 0.995, 0.9, 0.025, 0.5001]
        .iter()
        .flat_map(|&p| {
            [1.0, 2.0, 3.0, 4.5, 5.0, 10.0, 29.0, 100.0, 1000.0]
                .iter()
                .map(move |&df| (p, df))
        })
        .collect();
    let mut g = Lcg(99);
    let mut rm_sets: Vec<Vec<Vec<f64>>> = Vec::new();
    for (n, k) in [(4, 3), (6, 3), (8, 4), (5, 5), (12, 3)] {
        rm_sets.push(
            (0..n)
                .map(|i| {
                    (0..k)
                        .map(|j| f64::from(i) * 0.3 + f64::from(j) * 0.2 + g.next())
                        .collect()
                })
                .collect(),
        );
    }
    // Friedman with tied ranks within a participant.
    rm_sets.push(vec![
        vec![1.0, 1.0, 2.0],
        vec![2.0, 3.0, 1.0],
        vec![1.0, 2.0, 3.0],
        vec![3.0, 3.0, 1.0],
        vec![0.5, 1.5, 1.5],
    ]);

    let input = json!({
        "pairs": sets.iter().map(|((a, b), _)| json!([a, b])).collect::<Vec<_>>(),
        "quantiles": quantiles.iter().map(|(p, df)| json!([p, df])).collect::<Vec<_>>(),
        "rm": rm_sets,
    });
    let s = scipy(SCRIPT, &input);
    let version = s["version"].as_str().unwrap_or("?");
    assert!(
        version.starts_with("1.17."),
        "scipy {version}: these conventions (wilcoxon method='auto') are scipy 1.17's; \
         scripts/test pins 1.17.1"
    );
    let f = |v: &Json, k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("scipy gave no {k}: {v}"))
    };

    for (i, (((a, b), method), r)) in sets
        .iter()
        .zip(s["pairs"].as_array().expect("pairs"))
        .enumerate()
    {
        let what = |x: &str| format!("set {i} (n {}): {x}", a.len());
        match paired_t(a, b) {
            Ok(t) => {
                assert_close(&what("t"), t.t, f(r, "t"));
                assert_close(&what("p_t"), t.p, f(r, "p"));
                assert_close(&what("df"), t.df, f(r, "df"));
                assert_close(&what("CI low"), t.ci95.0, f(r, "lo"));
                assert_close(&what("CI high"), t.ci95.1, f(r, "hi"));
                assert_close(&what("d_z"), t.d_z, f(r, "dz"));
            }
            Err(e) => assert!(r.get("t").is_none(), "{}: ours {e}, scipy {r}", what("t")),
        }
        let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        match wilcoxon(&d) {
            Ok(w) => {
                assert_eq!(Some(w.method), *method, "{}", what("Wilcoxon method"));
                assert_close(&what("W"), w.w, f(r, "w"));
                assert_close(&what("p_w"), w.p, f(r, "pw"));
            }
            Err(e) => assert!(r.get("w").is_none(), "{}: ours {e}, scipy {r}", what("W")),
        }
    }
    for ((p, df), q) in quantiles.iter().zip(s["quantiles"].as_array().expect("q")) {
        let ours = t_quantile(*p, *df).expect("quantile");
        assert_close(&format!("t.ppf({p}, {df})"), ours, q.as_f64().expect("q"));
    }
    for (i, (rows, r)) in rm_sets
        .iter()
        .zip(s["rm"].as_array().expect("rm"))
        .enumerate()
    {
        let what = |x: &str| format!("rm set {i}: {x}");
        let an = rm_anova(rows).expect("rm anova");
        assert_close(&what("F"), an.f, f(r, "f"));
        assert_close(&what("p"), an.p, f(r, "p"));
        assert_close(&what("GG epsilon"), an.gg_epsilon, f(r, "eps"));
        assert_close(&what("p_GG"), an.p_gg, f(r, "p_gg"));
        let fr = friedman(rows).expect("friedman");
        assert_close(&what("Friedman chi2"), fr.chi2, f(r, "chi2"));
        assert_close(&what("Friedman p"), fr.p, f(r, "p_fr"));
    }
}

fn record(id: u32, p: &str, c: &str, s: &str, rep: u32, g: &mut Lcg) -> TrialRecord {
    // Adaptive lowers the conflict for most participants; the fixed/stiff pair differs less.
    let base = match c {
        "adaptive" => 0.3,
        "fixed" => 0.5,
        _ => 0.55,
    };
    TrialRecord {
        format: "hsc-trial-record/1".into(),
        trial_id: id,
        participant: p.into(),
        condition: c.into(),
        condition_kind: "fixed".into(),
        scenario: s.into(),
        repetition: rep,
        position: id % 6,
        outcome: "done".into(),
        reason: String::new(),
        start_utime: 0,
        end_utime: 0,
        planned_s: 1.0,
        folder: format!("{p}/trial-{id:03}"),
        log: "log.lcm".into(),
        ts_s: 0.1,
        events: 0,
        dropped: 0,
        daemon_config_hash: String::new(),
        rehearsal: true,
        metrics: TrialMetrics {
            steps: 10,
            ticks: 10,
            mean_abs_differential_torque_nm: base + 0.2 * g.next(),
            rms_differential_torque_nm: base + 0.3 * g.next(),
            mean_authority_share: 0.4 + 0.2 * g.next(),
            rms_theta_s_minus_theta_h_rad: 0.05 * g.next(),
            // Whole seconds: ties and zeros among the differences.
            time_total_torque_below_eps_s: (3.0 * g.next()).floor(),
            fault_flags: 0,
        },
        drive: None,
    }
}

/// `hsc-trial report` on a study of records alone (7 participants, 3 conditions, 2
/// scenarios, 2 repetitions): stats.csv, rm_anova.csv against scipy from its tidy.csv.
#[test]
fn report_stats_match_scipy_on_its_own_tidy_table() {
    let _heavy = crate::support::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let mut g = Lcg(7);
    let mut id = 0;
    for p in ["P01", "P02", "P03", "P04", "P05", "P06", "P07"] {
        for s in ["coop", "noncoop"] {
            for c in ["adaptive", "fixed", "stiff"] {
                for rep in 0..2 {
                    let r = record(id, p, c, s, rep, &mut g);
                    let folder = dir.path().join(&r.folder);
                    std::fs::create_dir_all(&folder).expect("folder");
                    // An empty log: the conditions plot draws no line for it.
                    std::fs::write(folder.join("log.lcm"), b"").expect("log");
                    r.save(&folder).expect("record");
                    id += 1;
                }
            }
        }
    }
    let out = Command::new(env!("CARGO_BIN_EXE_hsc-trial"))
        .arg("report")
        .arg(dir.path())
        .output()
        .expect("hsc-trial report");
    let text = check(&out, "hsc-trial report");
    assert!(text.contains("paired comparisons per scenario"), "{text}");
    assert!(
        text.contains("repeated measures over 3 conditions"),
        "{text}"
    );
    assert!(text.contains("mean over their repetitions"), "{text}");
    let report = dir.path().join("report");
    for f in [
        "stats.csv",
        "tidy.csv",
        "rm_anova.csv",
        "paired.png",
        "paired.svg",
    ] {
        assert!(report.join(f).is_file(), "report/{f} missing:\n{text}");
    }
    let script = r#"
import csv, json, sys
import numpy as np
from scipy import stats
d = json.load(sys.stdin)
rows = list(csv.DictReader(open(d["tidy"])))
cell = {}
for r in rows:
    cell.setdefault((r["scenario"], r["metric"], r["condition"], r["participant"]), []).append(float(r["value"]))
mean = {k: sum(v) / len(v) for k, v in cell.items()}
out = []
for r in csv.DictReader(open(d["stats"])):
    parts = sorted({k[3] for k in mean if k[0] == r["scenario"] and k[1] == r["metric"]})
    a = np.array([mean[(r["scenario"], r["metric"], r["condition_a"], p)] for p in parts])
    b = np.array([mean[(r["scenario"], r["metric"], r["condition_b"], p)] for p in parts])
    res = dict(row=r, n=len(parts), mean_a=float(a.mean()), sd_a=float(a.std(ddof=1)))
    if np.std(a - b) > 0:
        t = stats.ttest_rel(a, b)
        ci = t.confidence_interval(0.95)
        res.update(t=float(t.statistic), p_t=float(t.pvalue), lo=float(ci.low), hi=float(ci.high))
    if np.any(a - b != 0):
        w = stats.wilcoxon(a, b)
        res.update(w=float(w.statistic), p_w=float(w.pvalue), nz=int(np.count_nonzero(a - b)))
    out.append(res)
rm = []
for r in csv.DictReader(open(d["rm"])):
    conds = r["conditions"].split(";")
    parts = sorted({k[3] for k in mean if k[0] == r["scenario"] and k[1] == r["metric"]})
    x = np.array([[mean[(r["scenario"], r["metric"], c, p)] for c in conds] for p in parts])
    res = dict(row=r)
    with np.errstate(all="ignore"):
        fr = stats.friedmanchisquare(*x.T)
    if np.isfinite(fr.statistic):
        res.update(chi2=float(fr.statistic), p_fr=float(fr.pvalue))
    rm.append(res)
print(json.dumps({"stats": out, "rm": rm}))
"#;
    let s = scipy(
        script,
        &json!({
            "tidy": report.join("tidy.csv"),
            "stats": report.join("stats.csv"),
            "rm": report.join("rm_anova.csv"),
        }),
    );
    let stats = s["stats"].as_array().expect("stats");
    // 2 scenarios × 5 controller metrics × 3 pairs of conditions.
    assert_eq!(stats.len(), 30);
    let num =
        |r: &Json, k: &str| -> Option<f64> { r["row"][k].as_str().and_then(|v| v.parse().ok()) };
    let mut wilcoxon_checked = 0;
    let mut t_checked = 0;
    for r in stats {
        let what = format!(
            "{} {} {}−{}",
            r["row"]["scenario"],
            r["row"]["metric"],
            r["row"]["condition_a"],
            r["row"]["condition_b"]
        );
        assert_eq!(num(r, "n"), Some(7.0), "{what}");
        assert_eq!(num(r, "max_trials_per_cell"), Some(2.0), "{what}");
        assert_close(
            &format!("{what} mean_a"),
            num(r, "mean_a").expect("mean_a"),
            r["mean_a"].as_f64().expect("m"),
        );
        assert_close(
            &format!("{what} sd_a"),
            num(r, "sd_a").expect("sd_a"),
            r["sd_a"].as_f64().expect("s"),
        );
        for (ours, theirs) in [
            ("t", "t"),
            ("p_t", "p_t"),
            ("ci95_low", "lo"),
            ("ci95_high", "hi"),
        ] {
            match r[theirs].as_f64() {
                Some(v) => {
                    assert_close(&format!("{what} {ours}"), num(r, ours).expect(ours), v);
                    t_checked += 1;
                }
                None => assert_eq!(num(r, ours), None, "{what} {ours}"),
            }
        }
        match (r["p_w"].as_f64(), r["nz"].as_u64()) {
            (Some(p), Some(nz)) if nz >= 6 => {
                assert_close(&format!("{what} p_w"), num(r, "p_w").expect("p_w"), p);
                assert_close(
                    &format!("{what} w"),
                    num(r, "w").expect("w"),
                    r["w"].as_f64().expect("w"),
                );
                wilcoxon_checked += 1;
            }
            (Some(_), Some(_)) => {
                // Fewer than 6 non-zero differences: the report says why instead of a p.
                assert_eq!(num(r, "p_w"), None, "{what}");
                let note = r["row"]["note"].as_str().unwrap_or("");
                assert!(note.contains("p not reported"), "{what}: {note}");
            }
            _ => assert_eq!(num(r, "p_w"), None, "{what}"),
        }
    }
    assert!(
        t_checked >= 100 && wilcoxon_checked >= 20,
        "t {t_checked}, w {wilcoxon_checked}"
    );
    let rm = s["rm"].as_array().expect("rm");
    assert_eq!(rm.len(), 10);
    let mut friedman_checked = 0;
    for r in rm {
        let what = format!("{} {}", r["row"]["scenario"], r["row"]["metric"]);
        assert_eq!(num(r, "n"), Some(7.0), "{what}");
        assert!(
            num(r, "f").is_some() && num(r, "p_gg").is_some(),
            "{what}: {}",
            r["row"]
        );
        if let Some(chi2) = r["chi2"].as_f64() {
            assert_close(
                &format!("{what} chi2"),
                num(r, "friedman_chi2").expect("chi2"),
                chi2,
            );
            assert_close(
                &format!("{what} p"),
                num(r, "p_friedman").expect("p"),
                r["p_fr"].as_f64().expect("p"),
            );
            friedman_checked += 1;
        }
    }
    assert!(friedman_checked >= 8, "{friedman_checked}");
}
