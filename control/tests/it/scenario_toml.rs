//! TOML scenarios: a full file equals the built-in run; every error names file:line:col.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::scenario::{AutomationIntent, Intent};
use hsc_control::{Condition, Impedance, Scenario, ScenarioError, Solver, paper_run};

const FIG4: &str = r#"
name = "fig4"
ts_s = 0.1
steps = 300
np = 20
eps_nm = 0.1
lambda = 1e-6
solver = "clamp"
condition = "adaptive"
z_a0 = { b_nms_per_rad = 0.01, k_nm_per_rad = 1.0 }
human_intent = { kind = "sine", amplitude_rad = 0.3, period_s = 14.0 }
automation_intent = { kind = "scaled_human", c = -1.0 }
k_h = [
  { from_step = 0, value = 1.0 },
  { from_step = 30, value = 0.05 },
  { from_step = 200, value = 0.75 },
]
b_h = [{ from_step = 0, value = 0.01 }]
windows = [{ name = "Q2", start_s = 3.0, end_s = 20.0 }]

[wheel]
j_sw_kgm2 = 0.1
"#;

fn err(text: &str) -> (usize, usize, String) {
    match Scenario::from_toml_str(text, "s.toml") {
        Err(ScenarioError::At(e)) => {
            assert_eq!(e.file, "s.toml");
            let (line, col) = e.position.unwrap_or_else(|| panic!("no position: {e}"));
            (line, col, e.message)
        }
        other => panic!("expected a located error, got {other:?}"),
    }
}

#[test]
fn fig4_from_toml_equals_builtin() {
    let s = Scenario::from_toml_str(FIG4, "fig4.toml").unwrap();
    assert_eq!(s, paper_run("fig4").unwrap());
}

#[test]
fn minimal_file_takes_paper_defaults() {
    let s = Scenario::from_toml_str(
        "human_intent = { kind = \"lane_change\", start_s = 2.0, duration_s = 4.0, amplitude_rad = 0.1 }\n\
         automation_intent = { kind = \"ramp\", start_s = 1.0, end_s = 3.0, to_rad = 0.2 }\n\
         k_h = [{ from_s = 0.0, value = 1.0 }, { from_s = 8.0, value = 0.05 }]\n\
         condition = \"fixed\"\n",
        "min.toml",
    )
    .unwrap();
    assert_eq!(s.name, "min.toml");
    assert_eq!(s.steps, 300);
    assert_eq!(s.condition, Condition::Fixed);
    assert_eq!(s.controller.solver, Solver::Clamp);
    assert_eq!(s.z_h_at(80), Impedance::new(0.01, 0.05));
    assert!(matches!(
        s.automation_intent,
        AutomationIntent::Own {
            intent: Intent::Ramp { .. }
        }
    ));
    assert!((s.automation_intent_rad(2.0) - 0.1).abs() < 1e-12);
}

#[test]
fn all_intent_kinds_parse() {
    for (h, check_t, expect) in [
        (
            "{ kind = \"step\", time_s = 1.0, after_rad = 0.2 }",
            1.5,
            0.2,
        ),
        (
            "{ kind = \"table\", points = [[0.0, 0.0], [2.0, 0.4]] }",
            1.0,
            0.2,
        ),
        (
            "{ kind = \"sine\", amplitude_rad = 0.3, period_s = 4.0, offset_rad = 0.1 }",
            1.0,
            0.4,
        ),
    ] {
        let text = format!(
            "human_intent = {h}\nautomation_intent = {{ kind = \"scaled_human\", c = 1.0 }}\nk_h = [{{ from_step = 0, value = 1.0 }}]\n"
        );
        let s = Scenario::from_toml_str(&text, "k.toml").unwrap();
        assert!((s.human_intent_rad(check_t) - expect).abs() < 1e-12, "{h}");
    }
}

#[test]
fn unknown_key_is_located() {
    let text = FIG4.replace("lambda = 1e-6", "lambda = 1e-6\nlamda = 2");
    let (line, col, msg) = err(&text);
    assert_eq!((line, col), (8, 1), "{msg}");
    assert!(msg.contains("lamda"), "{msg}");
}

#[test]
fn type_error_is_located() {
    let (line, col, msg) = err(&FIG4.replace("np = 20", "np = \"twenty\""));
    assert_eq!((line, col), (5, 6), "{msg}");
}

#[test]
fn bad_values_point_at_their_key() {
    let (line, col, msg) = err(&FIG4.replace("eps_nm = 0.1", "eps_nm = -0.1"));
    assert_eq!((line, col), (6, 10), "{msg}");
    assert!(msg.contains("eps"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace("solver = \"clamp\"", "solver = \"bounded\""));
    assert_eq!(line, 8, "{msg}");
    assert!(msg.contains("z_max"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace(
        "{ from_step = 30, value = 0.05 }",
        "{ from_step = 30, value = -1 }",
    ));
    assert_eq!(line, 15, "{msg}");
    let (line, _, msg) = err(&FIG4.replace("{ from_step = 200,", "{ from_step = 20,"));
    assert_eq!(line, 16, "{msg}");
    assert!(msg.contains("increase"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace(
        "{ from_step = 0, value = 1.0 }",
        "{ from_step = 1, value = 1.0 }",
    ));
    assert_eq!(line, 14, "{msg}");
}

#[test]
fn intent_errors_are_located() {
    let (line, _, msg) = err(&FIG4.replace("kind = \"sine\"", "kind = \"sin\""));
    assert_eq!(line, 11);
    assert!(msg.contains("unknown intent kind"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace(", period_s = 14.0", ""));
    assert_eq!(line, 11);
    assert!(msg.contains("period_s"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace("period_s = 14.0", "period_s = 14.0, c = 2.0"));
    assert_eq!(line, 11);
    assert!(msg.contains("does not apply"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace("period_s = 14.0", "period_s = 0.0"));
    assert_eq!(line, 11);
    assert!(msg.contains("period_s"), "{msg}");
    let (line, _, msg) = err(&FIG4.replace(
        "kind = \"scaled_human\", c = -1.0",
        "kind = \"scaled_human\"",
    ));
    assert_eq!(line, 12);
    assert!(msg.contains("`c`"), "{msg}");
}

#[test]
fn wheel_errors_are_located() {
    let (line, _, msg) = err(&FIG4.replace("j_sw_kgm2 = 0.1", "j_sw_kgm2 = 0.1\nbogus = 1"));
    assert_eq!(line, 23, "{msg}");
    let (line, _, msg) = err(&FIG4.replace("j_sw_kgm2 = 0.1", "j_sw_kgm2 = -5.0"));
    assert_eq!(line, 21, "{msg}"); // the [wheel] table holding the bad value
}

#[test]
fn display_reads_file_line_col() {
    let e = Scenario::from_toml_str(&FIG4.replace("np = 20", "np = 0"), "dir/s.toml").unwrap_err();
    let text = e.to_string();
    assert!(text.starts_with("dir/s.toml:5:6: "), "{text}");
}

#[test]
fn set_param_sweeps_and_rejects() {
    let mut s = paper_run("fig4").unwrap();
    s.set_param("eps", 0.2).unwrap();
    assert_eq!(s.controller.eps_nm, 0.2);
    s.set_param("np", 10.0).unwrap();
    assert_eq!(s.controller.np, 10);
    s.set_param("c", 1.0).unwrap();
    assert!((s.automation_intent_rad(1.0) - s.human_intent_rad(1.0)).abs() < 1e-15);
    s.set_param("ts", 0.05).unwrap();
    s.set_param("lambda", 1e-4).unwrap();
    s.set_param("k_a0", 0.5).unwrap();
    assert_eq!(s.z_a0.k_nm_per_rad, 0.5);
    let before = s.clone();
    assert!(matches!(
        s.set_param("eps", -1.0),
        Err(ScenarioError::BadParam { .. })
    ));
    assert!(matches!(
        s.set_param("np", 2.5),
        Err(ScenarioError::BadParam { .. })
    ));
    assert!(matches!(
        s.set_param("nope", 1.0),
        Err(ScenarioError::UnknownParam(_))
    ));
    assert_eq!(
        s, before,
        "a rejected value must leave the scenario unchanged"
    );
}

/// Every example under `control/scenarios/` parses, validates and simulates to finite values.
#[test]
fn shipped_examples_parse_and_run() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let sc = Scenario::from_toml_str(&text, &path.display().to_string())
            .unwrap_or_else(|e| panic!("{e}"));
        let r = hsc_control::simulate(&sc, &hsc_control::SimOptions::default()).unwrap();
        assert_eq!(r.samples.len(), sc.steps + 1);
        assert!(
            r.samples
                .iter()
                .all(|s| s.theta_s_rad.is_finite() && s.k_a >= 0.0)
        );
        let m = hsc_control::metrics(&r, &sc.windows);
        assert_eq!(m.windows.len(), sc.windows.len() + 1);
        n += 1;
    }
    assert!(n >= 3, "expected the shipped examples in {}", dir.display());
    let fig4 = std::fs::read_to_string(dir.join("fig4.toml")).unwrap();
    assert_eq!(
        Scenario::from_toml_str(&fig4, "fig4.toml").unwrap(),
        paper_run("fig4").unwrap()
    );
}
