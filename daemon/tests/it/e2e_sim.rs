//! hscd on the manual clock with the paper's scenarios, end to end over LCM: the Z_A sequence it
//! publishes equals `hsc_control::simulate` on the same scenario (1e-9), and the paper's two
//! behaviours show up in what it publishes. In process ([`InProcess`], `app::run` from the same
//! flags) on a named `memq://` bus: no sockets, no namespace.

use std::time::Duration;

use crate::common::{Bus, InProcess, config_file, memq};
use hsc_control::{SimOptions, paper_run, simulate};
use hsc_daemon::app::sim_scenario;
use hsc_daemon::config::Config;
use hsc_lcmtypes::hsc::authority_t;

/// Runs `hscd --clock manual --sim-scenario NAME` for 30 s of loop time and returns the
/// authority messages, ordered by step.
fn run_scenario(port: u16, name: &str, extra_toml: &str) -> Vec<authority_t> {
    // `port` names the test's own bus (it was the udpm port when these ran the binary).
    let u = memq(&format!("e2e-sim-{port}"));
    let toml = format!("[publish]\nwheel_state_decimation = 100\n{extra_toml}");
    let (_dir, cfg) = config_file(&toml);
    let mut bus = Bus::new(&u);
    let cfg_s = cfg.to_string_lossy().to_string();
    let d = InProcess::start(
        &u,
        &[
            "--clock",
            "manual",
            "--sim-scenario",
            name,
            "--duration",
            "30",
            "--config",
            &cfg_s,
        ],
    );
    bus.pump_until(Duration::from_secs(60), |s| s.authority.len() >= 300);
    let done = d.wait(Duration::from_secs(60));
    assert!(done.status.success(), "hscd failed: {}", done.stderr);
    bus.drain(Duration::from_millis(300));
    let mut a = bus.seen.authority.clone();
    a.sort_by_key(|m| m.step);
    assert_eq!(
        a.len(),
        300,
        "authority messages lost (summary {})",
        done.summary()
    );
    for (k, m) in a.iter().enumerate() {
        assert_eq!(m.step, k as i64);
        assert_eq!(
            m.tick,
            100 * k as i64,
            "step k runs at the first tick of its slot"
        );
    }
    a
}

fn assert_equivalent(port: u16, alias: &str, run: &str) {
    let cfg = Config::default();
    let sc = sim_scenario(alias, &cfg).unwrap_or_else(|| panic!("{alias}"));
    // The daemon runs the paper's run itself (intents, K_H profile, steps), with its config's
    // controller — which by default is the paper's.
    let paper = paper_run(run).unwrap_or_else(|| panic!("{run}"));
    assert_eq!(sc.human_intent, paper.human_intent);
    assert_eq!(sc.automation_intent, paper.automation_intent);
    assert_eq!(
        (&sc.k_h, &sc.b_h, sc.steps),
        (&paper.k_h, &paper.b_h, paper.steps)
    );
    assert_eq!(sc.controller.eps_nm, paper.controller.eps_nm);
    let sim = simulate(&sc, &SimOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let daemon = run_scenario(port, alias, "");
    let mut worst = 0.0f64;
    for (k, m) in daemon.iter().enumerate() {
        let next = &sim.samples[k + 1];
        let now = &sim.samples[k];
        worst = worst
            .max((m.k_a_nm_per_rad - next.k_a).abs())
            .max((m.b_a_nms_per_rad - next.b_a).abs());
        assert_eq!(
            (m.k_h_nm_per_rad, m.b_h_nms_per_rad),
            (now.k_h, now.b_h),
            "Z_H({k})"
        );
        assert!((m.tau_h_nm - now.tau_h_nm).abs() < 1e-12, "tau_H({k})");
        assert!((m.tau_a_nm - now.tau_a_nm).abs() < 1e-9, "tau_A({k})");
    }
    assert!(
        worst < 1e-9,
        "{alias}: Z_A differs from hsc-sim by {worst:e}"
    );
}

#[test]
fn cooperative_z_a_sequence_equals_hsc_sim() {
    let _bus = crate::common::bus_shared();
    assert_equivalent(17701, "paper-coop", "fig3_eps0.1");
}

#[test]
fn non_cooperative_z_a_sequence_equals_hsc_sim() {
    let _bus = crate::common::bus_shared();
    assert_equivalent(17702, "paper-noncoop", "fig4");
}

/// K_A(k) for k = 0..=300 from the published Z_A(k+1) and the configured Z_A(0).
fn k_a_series(a: &[authority_t]) -> Vec<f64> {
    let mut k = vec![Config::default().controller().z_a_initial.k_nm_per_rad];
    k.extend(a.iter().map(|m| m.k_a_nm_per_rad));
    k
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn cooperative_k_a_follows_k_h() {
    let _bus = crate::common::bus_shared();
    let a = run_scenario(17703, "paper-coop", "");
    let k = k_a_series(&a);
    // K_H: 1.0 for k < 80, 0.05 for 80 <= k < 200, 0.75 after (Fig 3).
    let (p1, p2, p3) = (mean(&k[0..80]), mean(&k[80..200]), mean(&k[200..=300]));
    assert!((p1 - 1.0).abs() < 0.05, "P1 mean K_A {p1}");
    assert!((p3 - 0.75).abs() < 0.05, "P3 mean K_A {p3}");
    assert!(
        p2 > 0.1 && p2 < 0.4,
        "P2 mean K_A {p2} (the safety floor keeps it above K_H)"
    );
    assert!(p1 > p3 && p3 > p2);
}

#[test]
fn non_cooperative_adaptive_halves_the_differential_torque_of_fixed() {
    let _bus = crate::common::bus_shared();
    let adaptive = run_scenario(17704, "paper-noncoop", "");
    let fixed = run_scenario(
        17705,
        "paper-noncoop",
        "[controller]\ncondition = \"fixed\"\n",
    );
    assert!(
        fixed
            .iter()
            .all(|m| m.condition == hsc_lcmtypes::hsc::trial_cmd_t::CONDITION_FIXED)
    );
    assert!(
        fixed
            .iter()
            .all(|m| (m.k_a_nm_per_rad, m.b_a_nms_per_rad) == (1.0, 0.01))
    );
    let d = |a: &[authority_t]| mean(&a.iter().map(|m| m.conflict_nm).collect::<Vec<_>>());
    let (da, df) = (d(&adaptive), d(&fixed));
    assert!(
        da < 0.5 * df,
        "mean |tau_H - tau_A|: adaptive {da}, fixed {df}"
    );
}
