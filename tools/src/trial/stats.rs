//! Statistics for within-participant comparisons (pure, no I/O): descriptive mean and SD, the
//! paired t-test with its confidence interval and Cohen's d_z, the Wilcoxon signed-rank test,
//! and for more than two conditions a one-way repeated-measures ANOVA (with the
//! Greenhouse–Geisser epsilon) and the Friedman test.
//!
//! The conventions are scipy 1.17's (`scipy.stats.ttest_rel`, `wilcoxon`, `t.ppf`,
//! `friedmanchisquare`), which `tests/it/trial_stats.rs` checks to 1e-9:
//!
//! - paired t: d = a − b, t = mean(d) / (sd(d)/√n), df = n − 1, two-sided p; the CI of the
//!   mean difference uses the t quantile; d_z = mean(d)/sd(d) (sample SD, n − 1).
//! - Wilcoxon (`zero_method='wilcox'`, `correction=False`, `method='auto'`, two-sided): zero
//!   differences are dropped before ranking, |d| ranked with average ranks for ties;
//!   W = min(R+, R−). The p-value: exact (the null distribution of R+) when there are at most
//!   50 pairs and no ties or zeros; with ties or zeros and at most 13 pairs, the exact
//!   sign-flip distribution of R+ with the tied ranks (what scipy's exhaustive permutation
//!   test gives); otherwise the normal approximation with the tie correction, no continuity
//!   correction. Pairs are counted with their zeros for the 50 and 13, as scipy does.
//!   Two-sided exact p = min(1, 2·min(P(R+ ≤ r), P(R+ ≥ r))).
//!
//! The distributions (t, normal, F, χ²) are statrs's.

use statrs::distribution::{
    ChiSquared, Continuous, ContinuousCDF, FisherSnedecor, Normal, StudentsT,
};
use thiserror::Error;

/// Why a statistic cannot be computed from the data given.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StatsError {
    /// Fewer values, pairs, conditions or participants than the statistic needs.
    #[error("needs at least {need} {what}, has {have}")]
    TooFew {
        /// The minimum.
        need: usize,
        /// What there is.
        have: usize,
        /// What is counted (`pairs`, `conditions`, …).
        what: &'static str,
    },
    /// The data do not determine the statistic (zero variance, ragged rows, …): why.
    #[error("{0}")]
    Degenerate(&'static str),
    /// A paired test's two samples differ in length (a's, b's).
    #[error("the two samples differ in length ({0} and {1})")]
    LengthMismatch(usize, usize),
    /// A NaN or infinite value in the data.
    #[error("a value is not finite")]
    NonFinite,
}

/// Mean and sample standard deviation (n − 1); SD is NaN for fewer than two values, mean NaN
/// for none.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, f64::NAN);
    }
    let ss = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
    (mean, (ss / (n - 1.0)).sqrt())
}

fn check_finite(v: &[f64]) -> Result<(), StatsError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(StatsError::NonFinite)
    }
}

/// The `p` quantile of Student's t with `df` degrees of freedom (scipy's `t.ppf`).
///
/// statrs inverts the regularized incomplete beta function to about 1e-10; two Newton steps
/// on its (accurate) CDF bring it to rounding error, which the check against scipy needs.
pub fn t_quantile(p: f64, df: f64) -> Result<f64, StatsError> {
    if !(p > 0.0 && p < 1.0) {
        return Err(StatsError::Degenerate("a quantile needs 0 < p < 1"));
    }
    let dist = StudentsT::new(0.0, 1.0, df)
        .map_err(|_| StatsError::Degenerate("degrees of freedom must be positive"))?;
    let mut x = dist.inverse_cdf(p);
    for _ in 0..3 {
        // The tail's own function keeps the step accurate where the CDF is near 1.
        let err = if x > 0.0 {
            (1.0 - p) - dist.sf(x)
        } else {
            dist.cdf(x) - p
        };
        let step = if x > 0.0 { -err } else { err } / dist.pdf(x);
        if !step.is_finite() {
            break;
        }
        x -= step;
    }
    Ok(x)
}

/// Two-sided p of a t statistic with `df` degrees of freedom.
pub fn t_two_sided_p(t: f64, df: f64) -> Result<f64, StatsError> {
    let dist = StudentsT::new(0.0, 1.0, df)
        .map_err(|_| StatsError::Degenerate("degrees of freedom must be positive"))?;
    Ok((2.0 * dist.sf(t.abs())).min(1.0))
}

/// The paired t-test of a − b.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedT {
    /// Pairs.
    pub n: usize,
    /// Mean of a − b.
    pub mean_diff: f64,
    /// Sample SD (n − 1) of a − b.
    pub sd_diff: f64,
    /// The t statistic, mean / (SD / √n).
    pub t: f64,
    /// Degrees of freedom, n − 1.
    pub df: f64,
    /// Two-sided.
    pub p: f64,
    /// The 95 % confidence interval of the mean difference.
    pub ci95: (f64, f64),
    /// Cohen's d_z: mean(d)/sd(d).
    pub d_z: f64,
}

/// Paired t-test of `a` − `b` (same participant at the same index); needs n ≥ 2 and a non-zero
/// SD of the differences.
pub fn paired_t(a: &[f64], b: &[f64]) -> Result<PairedT, StatsError> {
    if a.len() != b.len() {
        return Err(StatsError::LengthMismatch(a.len(), b.len()));
    }
    check_finite(a)?;
    check_finite(b)?;
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len();
    if n < 2 {
        return Err(StatsError::TooFew {
            need: 2,
            have: n,
            what: "pairs",
        });
    }
    let (mean, sd) = mean_sd(&d);
    if sd == 0.0 {
        return Err(StatsError::Degenerate(
            "every difference is the same: SD of the differences is 0",
        ));
    }
    let df = (n - 1) as f64;
    let se = sd / (n as f64).sqrt();
    let t = mean / se;
    let q = t_quantile(0.975, df)?;
    Ok(PairedT {
        n,
        mean_diff: mean,
        sd_diff: sd,
        t,
        df,
        p: t_two_sided_p(t, df)?,
        ci95: (mean - q * se, mean + q * se),
        d_z: mean / sd,
    })
}

/// Average ranks (1-based) of `v`, and the sizes of the groups of equal values (ties ≥ 2 only).
pub fn average_ranks(v: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut ranks = vec![0.0; v.len()];
    let mut ties = Vec::new();
    let mut start = 0;
    while start < idx.len() {
        let mut end = start + 1;
        while end < idx.len() && v[idx[end]] == v[idx[start]] {
            end += 1;
        }
        // Ranks start+1 ..= end share their mean.
        let r = (start + 1 + end) as f64 / 2.0;
        for &i in &idx[start..end] {
            ranks[i] = r;
        }
        if end - start > 1 {
            ties.push(end - start);
        }
        start = end;
    }
    (ranks, ties)
}

/// How the Wilcoxon p-value was obtained (scipy's `method='auto'` choice).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WilcoxonMethod {
    /// The exact null distribution of R+ (no ties, no zeros, n ≤ 50).
    Exact,
    /// The exact sign-flip distribution with the tied ranks (ties or zeros, n ≤ 13).
    ExactTies,
    /// The normal approximation with the tie correction.
    Normal,
}

impl WilcoxonMethod {
    /// The name the report and results.json use.
    pub fn name(self) -> &'static str {
        match self {
            WilcoxonMethod::Exact => "exact",
            WilcoxonMethod::ExactTies => "exact-ties",
            WilcoxonMethod::Normal => "normal",
        }
    }
}

/// The Wilcoxon signed-rank test of the differences d.
#[derive(Debug, Clone, PartialEq)]
pub struct Wilcoxon {
    /// Pairs, zeros included.
    pub n: usize,
    /// Non-zero differences (the ones ranked).
    pub n_nonzero: usize,
    /// Sum of the ranks of the positive differences.
    pub r_plus: f64,
    /// Sum of the ranks of the negative differences.
    pub r_minus: f64,
    /// min(R+, R−), scipy's two-sided statistic.
    pub w: f64,
    /// Two-sided.
    pub p: f64,
    /// How `p` was computed.
    pub method: WilcoxonMethod,
    /// The smallest two-sided p any data of this many non-zero differences could give under
    /// the exact distribution, 2^(1 − n_nonzero): above 0.05 for fewer than 6.
    pub min_p: f64,
}

/// Largest n for the exact tie-aware distribution, as scipy (2^13 sign flips).
const EXACT_TIES_MAX_N: usize = 13;
/// Largest n for the exact distribution without ties, as scipy.
const EXACT_MAX_N: usize = 50;

/// Wilcoxon signed-rank test of `d` (two-sided, zeros dropped); needs one non-zero difference.
pub fn wilcoxon(d: &[f64]) -> Result<Wilcoxon, StatsError> {
    check_finite(d)?;
    let nz: Vec<f64> = d.iter().copied().filter(|x| *x != 0.0).collect();
    let m = nz.len();
    if m == 0 {
        return Err(StatsError::TooFew {
            need: 1,
            have: 0,
            what: "non-zero differences",
        });
    }
    let abs: Vec<f64> = nz.iter().map(|x| x.abs()).collect();
    let (ranks, ties) = average_ranks(&abs);
    let r_plus: f64 = nz
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x > 0.0)
        .map(|(_, r)| r)
        .sum();
    let r_minus: f64 = nz
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x < 0.0)
        .map(|(_, r)| r)
        .sum();
    let zeros = d.len() - m;
    let method = if ties.is_empty() && zeros == 0 {
        if d.len() <= EXACT_MAX_N {
            WilcoxonMethod::Exact
        } else {
            WilcoxonMethod::Normal
        }
    } else if d.len() <= EXACT_TIES_MAX_N {
        WilcoxonMethod::ExactTies
    } else {
        WilcoxonMethod::Normal
    };
    let p = match method {
        WilcoxonMethod::Exact | WilcoxonMethod::ExactTies => exact_signed_rank_p(&ranks, r_plus),
        WilcoxonMethod::Normal => {
            let mf = m as f64;
            let mean = mf * (mf + 1.0) / 4.0;
            let tie: f64 = ties.iter().map(|&t| (t as f64).powi(3) - t as f64).sum();
            let se = ((mf * (mf + 1.0) * (2.0 * mf + 1.0) - tie / 2.0) / 24.0).sqrt();
            let z = (r_plus - mean) / se;
            let normal = Normal::new(0.0, 1.0).map_err(|_| StatsError::Degenerate("normal"))?;
            (2.0 * normal.cdf(-z.abs())).min(1.0)
        }
    };
    Ok(Wilcoxon {
        n: d.len(),
        n_nonzero: m,
        r_plus,
        r_minus,
        // + 0.0: an empty sum is −0.0, and W = −0 would print so.
        w: r_plus.min(r_minus) + 0.0,
        p,
        method,
        min_p: (2.0f64).powi(1 - m as i32).min(1.0),
    })
}

/// Two-sided p of R+ = `r_plus` under random signs of the ranks `ranks` (average ranks are
/// multiples of 1/2, so the sums are counted on doubled ranks, exactly in integers).
fn exact_signed_rank_p(ranks: &[f64], r_plus: f64) -> f64 {
    let doubled: Vec<usize> = ranks.iter().map(|r| (2.0 * r).round() as usize).collect();
    let total: usize = doubled.iter().sum();
    // counts[s]: sign assignments whose doubled R+ is s. At most 2^50 per entry (n ≤ 50).
    let mut counts = vec![0u64; total + 1];
    counts[0] = 1;
    let mut reach = 0;
    for &r in &doubled {
        for s in (0..=reach).rev() {
            let c = counts[s];
            if c != 0 {
                counts[s + r] += c;
            }
        }
        reach += r;
    }
    let obs = (2.0 * r_plus).round() as usize;
    let all = 2f64.powi(ranks.len() as i32);
    let le: u64 = counts[..=obs.min(total)].iter().sum();
    let ge: u64 = counts[obs.min(total)..].iter().sum();
    (2.0 * (le.min(ge) as f64) / all).min(1.0)
}

/// One-way repeated-measures ANOVA of `rows` (one row per participant, one column per
/// condition, complete cases only).
#[derive(Debug, Clone, PartialEq)]
pub struct RmAnova {
    /// Participants (rows).
    pub n: usize,
    /// Conditions (columns).
    pub k: usize,
    /// F = MS_conditions / MS_error.
    pub f: f64,
    /// Numerator degrees of freedom, k − 1.
    pub df1: f64,
    /// Denominator degrees of freedom, (n − 1)(k − 1).
    pub df2: f64,
    /// Uncorrected p from F(df1, df2).
    pub p: f64,
    /// Greenhouse–Geisser epsilon, in [1/(k − 1), 1].
    pub gg_epsilon: f64,
    /// p with both df scaled by the epsilon.
    pub p_gg: f64,
}

fn check_rows(rows: &[Vec<f64>], need_k: usize) -> Result<(usize, usize), StatsError> {
    let n = rows.len();
    let k = rows.first().map_or(0, Vec::len);
    if k < need_k {
        return Err(StatsError::TooFew {
            need: need_k,
            have: k,
            what: "conditions",
        });
    }
    if rows.iter().any(|r| r.len() != k) {
        return Err(StatsError::Degenerate(
            "every participant needs every condition",
        ));
    }
    for r in rows {
        check_finite(r)?;
    }
    if n < 2 {
        return Err(StatsError::TooFew {
            need: 2,
            have: n,
            what: "participants with every condition",
        });
    }
    Ok((n, k))
}

/// [`RmAnova`] of `rows`: at least 2 conditions and 2 participants, every row complete and
/// finite.
pub fn rm_anova(rows: &[Vec<f64>]) -> Result<RmAnova, StatsError> {
    let (n, k) = check_rows(rows, 2)?;
    let (nf, kf) = (n as f64, k as f64);
    let grand = rows.iter().flatten().sum::<f64>() / (nf * kf);
    let col_mean: Vec<f64> = (0..k)
        .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / nf)
        .collect();
    let row_mean: Vec<f64> = rows.iter().map(|r| r.iter().sum::<f64>() / kf).collect();
    let ss_cond = nf * col_mean.iter().map(|m| (m - grand).powi(2)).sum::<f64>();
    // The residual after removing the condition and participant means: the
    // condition × participant interaction, the error term of the within-subject F.
    let ss_err: f64 = rows
        .iter()
        .zip(&row_mean)
        .flat_map(|(r, rm)| {
            r.iter()
                .zip(&col_mean)
                .map(move |(x, cm)| (x - rm - cm + grand).powi(2))
        })
        .sum();
    if ss_err <= 0.0 {
        return Err(StatsError::Degenerate(
            "no residual variance (every participant's differences are the same)",
        ));
    }
    let df1 = kf - 1.0;
    let df2 = (nf - 1.0) * (kf - 1.0);
    let f = (ss_cond / df1) / (ss_err / df2);
    let eps = gg_epsilon(rows, &col_mean);
    Ok(RmAnova {
        n,
        k,
        f,
        df1,
        df2,
        p: f_sf(f, df1, df2)?,
        gg_epsilon: eps,
        p_gg: f_sf(f, eps * df1, eps * df2)?,
    })
}

fn f_sf(f: f64, df1: f64, df2: f64) -> Result<f64, StatsError> {
    let dist = FisherSnedecor::new(df1, df2)
        .map_err(|_| StatsError::Degenerate("F degrees of freedom must be positive"))?;
    Ok(dist.sf(f))
}

/// Greenhouse–Geisser epsilon: with S the conditions' sample covariance and D its double-
/// centred form, ε = tr(D)² / ((k − 1) · Σ D_ij²) (Σ D_ij² = tr(D²), D symmetric).
fn gg_epsilon(rows: &[Vec<f64>], col_mean: &[f64]) -> f64 {
    let k = col_mean.len();
    let n = rows.len() as f64;
    let mut s = vec![vec![0.0; k]; k];
    for (i, si) in s.iter_mut().enumerate() {
        for (j, sij) in si.iter_mut().enumerate() {
            *sij = rows
                .iter()
                .map(|r| (r[i] - col_mean[i]) * (r[j] - col_mean[j]))
                .sum::<f64>()
                / (n - 1.0);
        }
    }
    let row: Vec<f64> = s.iter().map(|r| r.iter().sum::<f64>() / k as f64).collect();
    let all = row.iter().sum::<f64>() / k as f64;
    let mut tr = 0.0;
    let mut sq = 0.0;
    for i in 0..k {
        for j in 0..k {
            // S is symmetric: its column means are its row means.
            let d = s[i][j] - row[i] - row[j] + all;
            sq += d * d;
            if i == j {
                tr += d;
            }
        }
    }
    if sq <= 0.0 {
        // No variance in any difference between conditions: sphericity holds trivially.
        return 1.0;
    }
    (tr * tr / ((k as f64 - 1.0) * sq)).clamp(1.0 / (k as f64 - 1.0), 1.0)
}

/// The Friedman test of `rows` (one row per participant, one column per condition).
#[derive(Debug, Clone, PartialEq)]
pub struct Friedman {
    /// Participants (rows).
    pub n: usize,
    /// Conditions (columns).
    pub k: usize,
    /// χ² with the tie correction, as scipy's `friedmanchisquare`.
    pub chi2: f64,
    /// Degrees of freedom, k − 1.
    pub df: f64,
    /// From the χ² distribution (asymptotic).
    pub p: f64,
}

/// [`Friedman`] of `rows`: at least 3 conditions and 2 participants, every row complete and
/// finite.
pub fn friedman(rows: &[Vec<f64>]) -> Result<Friedman, StatsError> {
    let (n, k) = check_rows(rows, 3)?;
    let (nf, kf) = (n as f64, k as f64);
    let mut rank_sums = vec![0.0; k];
    let mut tie = 0.0;
    for r in rows {
        let (ranks, ties) = average_ranks(r);
        for (s, x) in rank_sums.iter_mut().zip(&ranks) {
            *s += x;
        }
        tie += ties
            .iter()
            .map(|&t| (t as f64).powi(3) - t as f64)
            .sum::<f64>();
    }
    let c = 1.0 - tie / (kf * (kf * kf - 1.0) * nf);
    if c <= 0.0 {
        return Err(StatsError::Degenerate(
            "every participant's conditions are tied",
        ));
    }
    let ssbn: f64 = rank_sums.iter().map(|s| s * s).sum();
    let chi2 = (12.0 / (kf * nf * (kf + 1.0)) * ssbn - 3.0 * nf * (kf + 1.0)) / c;
    let df = kf - 1.0;
    let dist = ChiSquared::new(df).map_err(|_| StatsError::Degenerate("χ² df"))?;
    Ok(Friedman {
        n,
        k,
        chi2,
        df,
        p: dist.sf(chi2),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1.0)
    }

    #[test]
    fn t_quantiles_match_tables() {
        // Textbook values of t_{0.975, df}.
        for (df, q) in [
            (1.0, 12.706_204_736_174_694),
            (3.0, 3.182_446_305_283_708),
            (10.0, 2.228_138_851_986_274),
        ] {
            let x = t_quantile(0.975, df).unwrap();
            assert!(close(x, q, 1e-12), "df {df}: {x} vs {q}");
            assert!(close(t_quantile(0.025, df).unwrap(), -q, 1e-12));
        }
        assert!(t_quantile(1.0, 3.0).is_err());
    }

    #[test]
    fn paired_t_by_hand() {
        // d = 1, 2, 3: mean 2, sd 1, t = 2/(1/√3) = 2√3.
        let r = paired_t(&[2.0, 4.0, 6.0], &[1.0, 2.0, 3.0]).unwrap();
        assert!(close(r.t, 2.0 * 3f64.sqrt(), 1e-14));
        assert_eq!((r.n, r.df, r.d_z), (3, 2.0, 2.0));
        let half = 4.302_652_729_749_462 / 3f64.sqrt();
        assert!(close(r.ci95.0, 2.0 - half, 1e-12) && close(r.ci95.1, 2.0 + half, 1e-12));
        assert!(r.p > 0.0 && r.p < 0.1);
        assert!(matches!(
            paired_t(&[1.0], &[0.0]),
            Err(StatsError::TooFew { .. })
        ));
        assert!(matches!(
            paired_t(&[1.0, 2.0], &[0.0, 1.0]),
            Err(StatsError::Degenerate(_))
        ));
        assert!(matches!(
            paired_t(&[1.0, 2.0], &[0.0]),
            Err(StatsError::LengthMismatch(2, 1))
        ));
        assert!(matches!(
            paired_t(&[f64::NAN, 2.0], &[0.0, 1.0]),
            Err(StatsError::NonFinite)
        ));
    }

    #[test]
    fn ranks_average_ties() {
        let (r, t) = average_ranks(&[3.0, 1.0, 3.0, 2.0, 3.0]);
        assert_eq!(r, vec![4.0, 1.0, 4.0, 2.0, 4.0]);
        assert_eq!(t, vec![3]);
    }

    #[test]
    fn wilcoxon_exact_small() {
        // All five differences positive: R+ = 15, P(R+ ≥ 15) = 1/32, two-sided 1/16.
        let w = wilcoxon(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(
            (w.method, w.w, w.r_plus, w.n_nonzero),
            (WilcoxonMethod::Exact, 0.0, 15.0, 5)
        );
        assert!(close(w.p, 0.0625, 1e-15));
        assert_eq!(w.min_p, 0.0625);
        // Six: the smallest attainable p drops below 0.05.
        assert!(wilcoxon(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap().p < 0.05);
        // A zero is dropped but switches to the tie-aware distribution (scipy's rule).
        let z = wilcoxon(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(
            (z.method, z.n, z.n_nonzero),
            (WilcoxonMethod::ExactTies, 6, 5)
        );
        assert!(close(z.p, 0.0625, 1e-15));
        // Symmetric data: p = 1.
        assert_eq!(wilcoxon(&[-1.0, 1.0]).unwrap().p, 1.0);
        assert!(matches!(
            wilcoxon(&[0.0, 0.0]),
            Err(StatsError::TooFew { .. })
        ));
    }

    #[test]
    fn wilcoxon_ties_exact_distribution() {
        // |d| = 1, 1, 2: ranks 1.5, 1.5, 3; R+ = 3 (the +2). Sign flips: R+ ∈ {0, 1.5, 1.5,
        // 3, 3, 4.5, 4.5, 6}; P(R+ ≤ 3) = 5/8, P(R+ ≥ 3) = 5/8 → p = 1.
        let w = wilcoxon(&[-1.0, -1.0, 2.0]).unwrap();
        assert_eq!(
            (w.method, w.r_plus, w.r_minus),
            (WilcoxonMethod::ExactTies, 3.0, 3.0)
        );
        assert_eq!(w.p, 1.0);
        // R+ = 0 of those ranks: P(R+ ≤ 0) = 1/8 → 1/4.
        assert_eq!(wilcoxon(&[-1.0, -1.0, -2.0]).unwrap().p, 0.25);
    }

    #[test]
    fn wilcoxon_normal_for_large_n() {
        let d: Vec<f64> = (1..=60)
            .map(|i| f64::from(i) * if i % 3 == 0 { -1.0 } else { 1.0 })
            .collect();
        let w = wilcoxon(&d).unwrap();
        assert_eq!(w.method, WilcoxonMethod::Normal);
        assert!(w.p > 0.0 && w.p < 1.0);
    }

    #[test]
    fn rm_anova_two_conditions_is_the_paired_t() {
        // With k = 2, F = t² and the p-values agree; epsilon is 1.
        let a = [3.0, 5.0, 4.0, 7.0, 6.0];
        let b = [2.0, 4.5, 4.2, 5.0, 4.0];
        let rows: Vec<Vec<f64>> = a.iter().zip(&b).map(|(x, y)| vec![*x, *y]).collect();
        let an = rm_anova(&rows).unwrap();
        let t = paired_t(&a, &b).unwrap();
        assert!(close(an.f, t.t * t.t, 1e-12));
        assert!(close(an.p, t.p, 1e-10));
        assert!(close(an.gg_epsilon, 1.0, 1e-12));
        assert_eq!((an.df1, an.df2), (1.0, 4.0));
    }

    #[test]
    fn rm_anova_epsilon_in_bounds_and_errors() {
        let rows = vec![
            vec![1.0, 2.0, 4.0],
            vec![2.0, 2.5, 3.0],
            vec![0.5, 3.0, 6.0],
            vec![1.5, 1.0, 2.0],
        ];
        let an = rm_anova(&rows).unwrap();
        assert!(an.gg_epsilon >= 0.5 && an.gg_epsilon <= 1.0);
        assert!(an.p_gg >= an.p);
        assert!(rm_anova(&rows[..1]).is_err());
        assert!(rm_anova(&[vec![1.0, 2.0], vec![1.0]]).is_err());
        // Every participant shifted by a constant: no residual.
        assert!(rm_anova(&[vec![1.0, 2.0, 3.0], vec![2.0, 3.0, 4.0]]).is_err());
    }

    #[test]
    fn friedman_by_hand() {
        // Every participant orders the conditions the same way: rank sums n, 2n, 3n;
        // χ² = 12/(n·3·4)·n²(1 + 4 + 9) − 3n·4 = 2n.
        let rows = vec![vec![1.0, 2.0, 3.0]; 4];
        let f = friedman(&rows).unwrap();
        assert!(close(f.chi2, 8.0, 1e-12));
        assert!(close(f.p, (-4.0f64).exp(), 1e-12)); // χ²₂ sf(x) = e^{−x/2}
        assert!(friedman(&[vec![1.0, 2.0], vec![2.0, 1.0]]).is_err());
        assert!(friedman(&[vec![1.0, 1.0, 1.0], vec![2.0, 2.0, 2.0]]).is_err());
    }

    #[test]
    fn mean_sd_edges() {
        assert!(mean_sd(&[]).0.is_nan());
        let (m, s) = mean_sd(&[2.0]);
        assert_eq!(m, 2.0);
        assert!(s.is_nan());
        assert_eq!(mean_sd(&[1.0, 3.0]), (2.0, 2f64.sqrt()));
    }
}
