//! The fits behind `hsc-calibrate`, pure: the grip-force → K_H line (least squares, residuals,
//! refusals), and the quadratic through a short run of angles that gives the wheel's
//! acceleration under a torque step.

use hsc_drivers::GripCalibration;

/// Why a fit is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer points than needed, or fewer than 2 distinct forces.
    #[error("{got} points, at least {need} needed (with at least 2 distinct forces)")]
    TooFewPoints {
        /// Points given.
        got: usize,
        /// Points required (`--min-points`, at least 2).
        need: usize,
    },
    /// K_H falls as the force grows (beyond the tolerance), or the fitted line does: which
    /// points or what slope, as text.
    #[error("not monotone: {0}")]
    NotMonotone(String),
    /// A point with a non-finite or negative force or stiffness (1-based index).
    #[error("non-finite or negative value in point {0}")]
    BadPoint(usize),
    /// All x values (nearly) equal: no slope is defined.
    #[error("the points do not determine a fit (all at the same x?)")]
    Degenerate,
}

/// y = intercept + slope · x by least squares.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFit {
    /// y at x = 0 (for the grip line: k0, N·m/rad).
    pub intercept: f64,
    /// dy/dx (for the grip line: k1, N·m/rad per N).
    pub slope: f64,
    /// y − fit(x), per point, in the input order.
    pub residuals: Vec<f64>,
    /// Root mean square of `residuals`, in y's unit.
    pub rms_residual: f64,
}

/// Least-squares line through `points` (x, y); needs at least 2 points with distinct x.
pub fn fit_line(points: &[(f64, f64)]) -> Result<LineFit, FitError> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return Err(FitError::TooFewPoints {
            got: points.len(),
            need: 2,
        });
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= f64::EPSILON * n {
        return Err(FitError::Degenerate);
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let residuals: Vec<f64> = points
        .iter()
        .map(|p| p.1 - (intercept + slope * p.0))
        .collect();
    let rms_residual = (residuals.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
    Ok(LineFit {
        intercept,
        slope,
        residuals,
        rms_residual,
    })
}

/// The grip line K_H = k0 + k1 F from recorded (force N, stiffness N·m/rad) pairs. Refused
/// with fewer than `min_points` points, when the stiffness ever falls by more than
/// `tolerance_nm_per_rad` as the force grows (sorted by force), when the fitted slope is not
/// positive, or when the line gives a negative K_H at a recorded force.
pub fn fit_grip(
    pairs: &[(f64, f64)],
    min_points: usize,
    tolerance_nm_per_rad: f64,
) -> Result<(GripCalibration, LineFit), FitError> {
    for (i, &(f, k)) in pairs.iter().enumerate() {
        if !(f.is_finite() && k.is_finite() && f >= 0.0 && k >= 0.0) {
            return Err(FitError::BadPoint(i + 1));
        }
    }
    let distinct = {
        let mut f: Vec<f64> = pairs.iter().map(|p| p.0).collect();
        f.sort_by(f64::total_cmp);
        f.dedup();
        f.len()
    };
    if pairs.len() < min_points.max(2) || distinct < 2 {
        return Err(FitError::TooFewPoints {
            got: pairs.len(),
            need: min_points.max(2),
        });
    }
    let mut sorted = pairs.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The largest stiffness seen at lower forces; a later point may not fall far below it.
    let mut best = sorted[0];
    for &p in &sorted[1..] {
        if p.1 < best.1 - tolerance_nm_per_rad {
            return Err(FitError::NotMonotone(format!(
                "K_H {} at {} N is below K_H {} at {} N (tolerance {})",
                p.1, p.0, best.1, best.0, tolerance_nm_per_rad
            )));
        }
        if p.1 > best.1 {
            best = p;
        }
    }
    let fit = fit_line(pairs)?;
    if fit.slope <= 0.0 {
        return Err(FitError::NotMonotone(format!(
            "fitted slope {} N·m/rad per N is not positive",
            fit.slope
        )));
    }
    if fit.intercept + fit.slope * sorted[0].0 < 0.0 {
        return Err(FitError::NotMonotone(format!(
            "the line gives a negative K_H at {} N",
            sorted[0].0
        )));
    }
    Ok((
        GripCalibration {
            k0_nm_per_rad: fit.intercept,
            k1_nm_per_rad_per_n: fit.slope,
        },
        fit,
    ))
}

/// y = c0 + c1 t + c2 t² by least squares (normal equations, t centred for conditioning).
/// Returns (c0, c1, c2) in the original t.
pub fn fit_quadratic(points: &[(f64, f64)]) -> Result<(f64, f64, f64), FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints {
            got: points.len(),
            need: 3,
        });
    }
    let n = points.len() as f64;
    let tm = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mut s = [0.0f64; 5];
    let mut b = [0.0f64; 3];
    for &(t, y) in points {
        let u = t - tm;
        let mut p = 1.0;
        for (i, si) in s.iter_mut().enumerate() {
            *si += p;
            if i < 3 {
                b[i] += p * y;
            }
            p *= u;
        }
    }
    let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-300 || !d.is_finite() {
        return Err(FitError::Degenerate);
    }
    // Cramer's rule: three unknowns.
    let solve = |col: usize| {
        let mut mm = m;
        for (r, row) in mm.iter_mut().enumerate() {
            row[col] = b[r];
        }
        det(&mm) / d
    };
    let (a0, a1, a2) = (solve(0), solve(1), solve(2));
    // Back from u = t − tm.
    Ok((a0 - a1 * tm + a2 * tm * tm, a1 - 2.0 * a2 * tm, a2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_through_exact_points() {
        let f = fit_line(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]).unwrap_or_else(|e| panic!("{e}"));
        assert!((f.intercept - 1.0).abs() < 1e-12 && (f.slope - 2.0).abs() < 1e-12);
        assert!(f.rms_residual < 1e-12);
        assert_eq!(
            fit_line(&[(1.0, 1.0), (1.0, 2.0)]),
            Err(FitError::Degenerate)
        );
    }

    #[test]
    fn quadratic_recovers_an_acceleration() {
        let pts: Vec<(f64, f64)> = (0..100)
            .map(|i| {
                let t = 0.02 + i as f64 * 1e-3;
                (t, 0.1 + 0.5 * t + 0.5 * 4.0 * t * t)
            })
            .collect();
        let (c0, c1, c2) = fit_quadratic(&pts).unwrap_or_else(|e| panic!("{e}"));
        assert!((c0 - 0.1).abs() < 1e-9 && (c1 - 0.5).abs() < 1e-9 && (c2 - 2.0).abs() < 1e-9);
    }

    #[test]
    fn grip_fit_refusals() {
        let good = [
            (0.0, 0.05),
            (10.0, 0.26),
            (20.0, 0.44),
            (30.0, 0.66),
            (40.0, 0.85),
        ];
        let (c, f) = fit_grip(&good, 5, 0.05).unwrap_or_else(|e| panic!("{e}"));
        assert!((c.k1_nm_per_rad_per_n - 0.02).abs() < 0.001, "{c:?}");
        assert_eq!(f.residuals.len(), 5);
        assert!(matches!(
            fit_grip(&good[..4], 5, 0.05),
            Err(FitError::TooFewPoints { got: 4, need: 5 })
        ));
        let same_force = [(5.0, 0.1), (5.0, 0.2), (5.0, 0.3), (5.0, 0.4), (5.0, 0.5)];
        assert!(matches!(
            fit_grip(&same_force, 5, 0.05),
            Err(FitError::TooFewPoints { .. })
        ));
        let dip = [
            (0.0, 0.05),
            (10.0, 0.5),
            (20.0, 0.2),
            (30.0, 0.66),
            (40.0, 0.85),
        ];
        assert!(matches!(
            fit_grip(&dip, 5, 0.05),
            Err(FitError::NotMonotone(_))
        ));
        let falling = [
            (0.0, 0.85),
            (10.0, 0.66),
            (20.0, 0.44),
            (30.0, 0.26),
            (40.0, 0.05),
        ];
        assert!(matches!(
            fit_grip(&falling, 5, 10.0),
            Err(FitError::NotMonotone(_))
        ));
        let neg = [
            (0.0, 0.05),
            (10.0, -0.2),
            (20.0, 0.44),
            (30.0, 0.66),
            (40.0, 0.85),
        ];
        assert_eq!(fit_grip(&neg, 5, 0.05).err(), Some(FitError::BadPoint(2)));
    }
}
