//! Figure layouts: the paper's Fig 3–6 and generic figures for user runs and sweeps.
//!
//! Colours follow the paper: the human in red dashed, the automation in blue, the wheel black.

use hsc_control::{Sample, SimResult};

use super::model::{AUTOMATION, Figure, HUMAN, PALETTE, Panel, REFERENCE, Rgb, Series, WHEEL};

const ANGLE: &str = "angle [rad]";
const DAMPING: &str = "B [N·m·s/rad]";
const STIFFNESS: &str = "K [N·m/rad]";
const TORQUE: &str = "d [N·m]";

fn series(r: &SimResult, label: &str, color: Rgb, dashed: bool, f: fn(&Sample) -> f64) -> Series {
    Series {
        label: label.to_string(),
        color,
        dashed,
        points: r.samples.iter().map(|s| (s.t_s, f(s))).collect(),
    }
}

/// θ_H, θ_A and θ_S of one run.
pub fn angles_panel(title: &str, r: &SimResult) -> Panel {
    Panel::new(
        title,
        ANGLE,
        vec![
            series(r, "θ_H human intent", HUMAN, true, |s| s.theta_h_rad),
            series(r, "θ_A automation intent", AUTOMATION, false, |s| {
                s.theta_a_rad
            }),
            series(r, "θ_S wheel", WHEEL, false, |s| s.theta_s_rad),
        ],
    )
}

/// B_H (dashed) and B_A of one run, in N·m·s/rad.
pub fn damping_panel(title: &str, r: &SimResult) -> Panel {
    Panel::new(
        title,
        DAMPING,
        vec![
            series(r, "B_H human", HUMAN, true, |s| s.b_h),
            series(r, "B_A automation", AUTOMATION, false, |s| s.b_a),
        ],
    )
}

/// K_H (dashed) and K_A of one run, in N·m/rad.
pub fn stiffness_panel(title: &str, r: &SimResult) -> Panel {
    Panel::new(
        title,
        STIFFNESS,
        vec![
            series(r, "K_H human", HUMAN, true, |s| s.k_h),
            series(r, "K_A automation", AUTOMATION, false, |s| s.k_a),
        ],
    )
}

/// The differential torque d = |τ_H − τ_A| of one run, in N·m (the paper's conflict measure).
pub fn differential_panel(title: &str, r: &SimResult) -> Panel {
    Panel::new(
        title,
        TORQUE,
        vec![series(r, "d = |τ_H − τ_A|", WHEEL, false, |s| s.d_nm)],
    )
}

/// Fig 3: the cooperative run for each eps, one column per run; rows angles, B, K.
pub fn fig3(runs: &[(&str, &SimResult)]) -> Figure {
    let mut panels = Vec::new();
    let labels = ["(a) intents and wheel", "(b) damping", "(c) stiffness"];
    for (row, label) in labels.iter().enumerate() {
        for (name, r) in runs {
            let title = format!("{label}, {name}");
            panels.push(match row {
                0 => angles_panel(&title, r),
                1 => damping_panel(&title, r),
                _ => stiffness_panel(&title, r),
            });
        }
    }
    let cols = runs.len();
    let mut fig = Figure::grid(
        "Fig 3: cooperative (θ_A = θ_H), adaptive Z_A; K_H 1 → 0.05 (t = 8 s) → 0.75 (t = 20 s)",
        cols,
        panels,
    );
    for row in 0..labels.len() {
        fig.share_y(&(row * cols..(row + 1) * cols).collect::<Vec<_>>());
    }
    fig
}

/// Fig 4: the non-cooperative adaptive run; rows angles, B, K, d.
pub fn fig4(r: &SimResult) -> Figure {
    Figure::grid(
        "Fig 4: non-cooperative (θ_A = −θ_H), adaptive Z_A, eps = 0.1; K_H 1 → 0.05 (t = 3 s) → 0.75 (t = 20 s)",
        1,
        vec![
            angles_panel("(a) intents and wheel", r),
            damping_panel("(b) damping", r),
            stiffness_panel("(c) stiffness", r),
            differential_panel("(d) differential torque", r),
        ],
    )
}

/// One line per run of `f`, labelled by the run's label; the first run's θ_H as a grey
/// reference when `reference` is set.
fn overlay(
    title: &str,
    y_label: &str,
    runs: &[(&str, &SimResult)],
    f: fn(&Sample) -> f64,
    reference: bool,
) -> Panel {
    let mut lines: Vec<Series> = runs
        .iter()
        .enumerate()
        .map(|(i, (label, r))| series(r, label, PALETTE[i % PALETTE.len()], false, f))
        .collect();
    if let (true, Some((_, r))) = (reference, runs.first()) {
        lines.push(series(r, "θ_H human intent", REFERENCE, true, |s| {
            s.theta_h_rad
        }));
    }
    Panel::new(title, y_label, lines)
}

/// Fig 5 and any sweep: wheel angle and differential torque, one line per run.
pub fn sweep_figure(title: &str, runs: &[(&str, &SimResult)]) -> Figure {
    Figure::grid(
        title,
        1,
        vec![
            overlay(
                "(a) steering wheel angle θ_S",
                ANGLE,
                runs,
                |s| s.theta_s_rad,
                true,
            ),
            overlay(
                "(b) differential torque d = |τ_H − τ_A|",
                TORQUE,
                runs,
                |s| s.d_nm,
                false,
            ),
        ],
    )
}

/// Fig 5: the eps sweep of the non-cooperative adaptive run (the Fig 4 K_H profile), one
/// overlaid line per eps value (`runs`: label and result).
pub fn fig5(runs: &[(&str, &SimResult)]) -> Figure {
    sweep_figure(
        "Fig 5: effect of eps, non-cooperative adaptive run (Fig 4 K_H profile)",
        runs,
    )
}

/// Fig 6: fixed (left) versus adaptive (right), for K_H constant and the Fig 4 profile; rows
/// are angles and d per profile, each row on one y range.
pub fn fig6(khconst: (&SimResult, &SimResult), khfig4: (&SimResult, &SimResult)) -> Figure {
    let mut panels = Vec::new();
    for (profile, (fixed, adaptive)) in [("K_H = 1", khconst), ("K_H as Fig 4", khfig4)] {
        panels.push(angles_panel(&format!("fixed Z_A, {profile}"), fixed));
        panels.push(angles_panel(&format!("adaptive Z_A, {profile}"), adaptive));
        panels.push(differential_panel(&format!("fixed Z_A, {profile}"), fixed));
        panels.push(differential_panel(
            &format!("adaptive Z_A, {profile}"),
            adaptive,
        ));
    }
    let mut fig = Figure::grid(
        "Fig 6: fixed Z_A = [0.01, 1] (left) vs adaptive (right), non-cooperative, eps = 0.1",
        2,
        panels,
    );
    for row in 0..4 {
        fig.share_y(&[2 * row, 2 * row + 1]);
    }
    fig
}

/// A user run: angles, B, K, d.
pub fn run_figure(name: &str, r: &SimResult) -> Figure {
    Figure::grid(
        name,
        1,
        vec![
            angles_panel("(a) intents and wheel", r),
            damping_panel("(b) damping", r),
            stiffness_panel("(c) stiffness", r),
            differential_panel("(d) differential torque", r),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_control::{SimOptions, paper_run, simulate};

    fn sim(name: &str) -> SimResult {
        simulate(&paper_run(name).unwrap(), &SimOptions::default()).unwrap()
    }

    #[test]
    fn fig3_has_two_columns_of_angles_damping_stiffness() {
        let (a, b) = (sim("fig3_eps0.1"), sim("fig3_eps0"));
        let f = fig3(&[("eps = 0.1", &a), ("eps = 0", &b)]);
        assert_eq!((f.cols, f.rows()), (2, 3));
        assert_eq!(f.panels[2].y_label, DAMPING);
        assert_eq!(f.panels[5].y_label, STIFFNESS);
        // K_A in the bottom-left panel is the eps = 0.1 run's.
        let k_a = &f.panels[4].series[1];
        assert_eq!(k_a.points.len(), 301);
        assert_eq!(k_a.points[150].1, a.samples[150].k_a);
        assert_eq!(f.panels[4].y_range, f.panels[5].y_range);
    }

    #[test]
    fn fig6_rows_share_y_and_put_fixed_left() {
        let r: Vec<SimResult> = [
            "fig6_khconst_fixed",
            "fig6_khconst_adaptive",
            "fig6_khfig4_fixed",
            "fig6_khfig4_adaptive",
        ]
        .iter()
        .map(|n| sim(n))
        .collect();
        let f = fig6((&r[0], &r[1]), (&r[2], &r[3]));
        assert_eq!((f.cols, f.rows()), (2, 4));
        assert!(f.panels[0].title.starts_with("fixed"));
        assert!(f.panels[1].title.starts_with("adaptive"));
        for row in 0..4 {
            assert_eq!(f.panels[2 * row].y_range, f.panels[2 * row + 1].y_range);
        }
        assert_eq!(f.panels[2].series[0].points[100].1, r[0].samples[100].d_nm);
    }
}
