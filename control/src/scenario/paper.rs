//! The paper's 12 runs (spec §5): Fig 3 (eps 0.1 and 0), Fig 4, Fig 5's eps sweep, Fig 6.

use super::{AutomationIntent, Intent, Profile, Scenario};
use crate::metrics::Window;
use crate::plant::WheelParams;
use crate::{Condition, ControllerConfig, Impedance};

/// The names of the paper's runs, in the order [`paper_runs`] returns them.
pub const PAPER_RUN_NAMES: [&str; 12] = [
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

fn fig3_profile() -> Profile {
    Profile::by_step(&[(0, 1.0), (80, 0.05), (200, 0.75)])
}

fn fig4_profile() -> Profile {
    Profile::by_step(&[(0, 1.0), (30, 0.05), (200, 0.75)])
}

fn fig3_windows() -> Vec<Window> {
    vec![
        Window::half_open("P1", 0.0, 8.0),
        Window::half_open("P2", 8.0, 20.0),
        Window::closed("P3", 20.0, 30.0),
    ]
}

fn q2() -> Vec<Window> {
    vec![Window::half_open("Q2", 3.0, 20.0)]
}

fn base(name: &str, c: f64, eps_nm: f64, k_h: Profile, condition: Condition) -> Scenario {
    Scenario {
        name: name.to_string(),
        controller: ControllerConfig {
            eps_nm,
            ..ControllerConfig::default()
        },
        steps: 300,
        wheel: WheelParams::default(),
        human_intent: Intent::paper_human(),
        automation_intent: AutomationIntent::ScaledHuman { c },
        k_h,
        b_h: Profile::constant(0.01),
        condition,
        z_a0: Impedance::new(0.01, 1.0),
        windows: Vec::new(),
    }
}

/// Names for the paper's two showcase runs, accepted wherever a run name is (`hscd
/// --sim-scenario`, `hsc-intent`, `hsc-bridge-emu --scenario`): the cooperative Fig 3 run and
/// the non-cooperative Fig 4 run.
pub const PAPER_SCENARIO_ALIASES: [(&str, &str); 2] =
    [("paper-coop", "fig3_eps0.1"), ("paper-noncoop", "fig4")];

/// The run name `name` stands for: an alias of [`PAPER_SCENARIO_ALIASES`] resolved, any other
/// name unchanged.
pub fn resolve_paper_alias(name: &str) -> &str {
    PAPER_SCENARIO_ALIASES
        .iter()
        .find(|(alias, _)| *alias == name)
        .map_or(name, |(_, run)| run)
}

/// A paper run by its name or an alias ([`PAPER_SCENARIO_ALIASES`]). The scenario keeps the
/// run's own name.
pub fn paper_run_or_alias(name: &str) -> Option<Scenario> {
    paper_run(resolve_paper_alias(name))
}

/// One of the paper's runs by name (see [`PAPER_RUN_NAMES`]).
pub fn paper_run(name: &str) -> Option<Scenario> {
    use Condition::{Adaptive, Fixed};
    let fig5 = |eps| {
        let mut s = base(name, -1.0, eps, fig4_profile(), Adaptive);
        s.windows = q2();
        s
    };
    let s = match name {
        "fig3_eps0.1" | "fig3_eps0" => {
            let eps = if name == "fig3_eps0" { 0.0 } else { 0.1 };
            let mut s = base(name, 1.0, eps, fig3_profile(), Adaptive);
            s.windows = fig3_windows();
            s
        }
        "fig4" => fig5(0.1),
        "fig5_eps0" => fig5(0.0),
        "fig5_eps0.05" => fig5(0.05),
        "fig5_eps0.1" => fig5(0.1),
        "fig5_eps0.2" => fig5(0.2),
        "fig5_eps0.5" => fig5(0.5),
        "fig6_khconst_fixed" => base(name, -1.0, 0.1, Profile::constant(1.0), Fixed),
        "fig6_khconst_adaptive" => base(name, -1.0, 0.1, Profile::constant(1.0), Adaptive),
        "fig6_khfig4_fixed" | "fig6_khfig4_adaptive" => {
            let cond = if name.ends_with("fixed") {
                Fixed
            } else {
                Adaptive
            };
            let mut s = base(name, -1.0, 0.1, fig4_profile(), cond);
            s.windows = q2();
            s
        }
        _ => return None,
    };
    Some(s)
}

/// All 12 runs, in [`PAPER_RUN_NAMES`] order.
pub fn paper_runs() -> Vec<Scenario> {
    PAPER_RUN_NAMES
        .iter()
        .filter_map(|n| paper_run(n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_name_paper_runs() {
        for (alias, run) in PAPER_SCENARIO_ALIASES {
            assert_eq!(resolve_paper_alias(alias), run);
            assert_eq!(
                paper_run_or_alias(alias).map(|s| s.name),
                Some(run.to_owned())
            );
        }
        assert_eq!(resolve_paper_alias("fig4"), "fig4");
        assert!(paper_run_or_alias("paper-other").is_none());
    }

    #[test]
    fn twelve_valid_runs_with_the_spec_parameters() {
        let runs = paper_runs();
        assert_eq!(runs.len(), 12);
        for (r, n) in runs.iter().zip(PAPER_RUN_NAMES) {
            assert_eq!(r.name, n);
            r.validate().unwrap();
            assert_eq!(
                (r.steps, r.controller.np, r.controller.ts_s),
                (300, 20, 0.1)
            );
            assert_eq!(r.z_a0, Impedance::new(0.01, 1.0));
            assert_eq!(r.z_h_at(0), Impedance::new(0.01, 1.0));
        }
        let f3 = paper_run("fig3_eps0").unwrap();
        assert_eq!(f3.controller.eps_nm, 0.0);
        assert_eq!(
            (f3.z_h_at(79).k_nm_per_rad, f3.z_h_at(80).k_nm_per_rad),
            (1.0, 0.05)
        );
        assert_eq!(f3.z_h_at(200).k_nm_per_rad, 0.75);
        assert!((f3.automation_intent_rad(2.0) - f3.human_intent_rad(2.0)).abs() < 1e-15);
        let f4 = paper_run("fig4").unwrap();
        assert_eq!(
            (f4.z_h_at(29).k_nm_per_rad, f4.z_h_at(30).k_nm_per_rad),
            (1.0, 0.05)
        );
        assert!((f4.automation_intent_rad(2.0) + f4.human_intent_rad(2.0)).abs() < 1e-15);
        assert_eq!(paper_run("fig5_eps0.5").unwrap().controller.eps_nm, 0.5);
        assert_eq!(
            paper_run("fig6_khconst_fixed").unwrap().condition,
            Condition::Fixed
        );
        assert!(paper_run("nope").is_none());
    }
}
