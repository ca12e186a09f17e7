//! Allocation-free banded Cholesky on preallocated nalgebra storage.
//!
//! The controller's normal equations are block-tridiagonal (the tie-break couples neighbouring
//! horizon blocks only), so a Cholesky that skips entries outside a known bandwidth costs O(n·bw²)
//! instead of O(n³) and touches no allocator. Only the lower triangle is read and written.

use nalgebra::{DMatrix, DVector};

/// The matrix was not numerically positive definite at the given pivot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositiveDefinite {
    pub pivot: usize,
}

/// Factor the leading `n`×`n` block of `a` in place as L Lᵀ (L in the lower triangle).
///
/// `bw` is the lower bandwidth: a[i][j] = 0 whenever i - j > bw. The factor then has the same
/// bandwidth, which is what makes skipping the zeros exact.
pub fn cholesky_banded_in_place(
    a: &mut DMatrix<f64>,
    n: usize,
    bw: usize,
) -> Result<(), NotPositiveDefinite> {
    for j in 0..n {
        let lo = j.saturating_sub(bw);
        let mut d = a[(j, j)];
        for k in lo..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d.is_nan() || d <= 0.0 || d.is_infinite() {
            return Err(NotPositiveDefinite { pivot: j });
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        let hi = (j + bw + 1).min(n);
        for i in (j + 1)..hi {
            let lo_i = i.saturating_sub(bw).max(lo);
            let mut s = a[(i, j)];
            for k in lo_i..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    Ok(())
}

/// Solve L Lᵀ x = b in place (b becomes x), with L from [`cholesky_banded_in_place`].
pub fn cholesky_banded_solve_in_place(l: &DMatrix<f64>, n: usize, bw: usize, b: &mut DVector<f64>) {
    // Forward: L y = b.
    for i in 0..n {
        let mut s = b[i];
        for k in i.saturating_sub(bw)..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    // Backward: Lᵀ x = y.
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..(i + bw + 1).min(n) {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn banded_spd(n: usize, bw: usize) -> DMatrix<f64> {
        // B Bᵀ + I with B lower-banded of bandwidth bw/2 gives an SPD matrix of bandwidth <= bw.
        let half = bw / 2;
        let b = DMatrix::from_fn(n, n, |i, j| {
            if i >= j && i - j <= half {
                ((i * 7 + j * 3) % 11) as f64 / 5.0 - 1.0
            } else {
                0.0
            }
        });
        &b * b.transpose() + DMatrix::identity(n, n)
    }

    #[test]
    fn matches_nalgebra_cholesky_dense_and_banded() {
        for &(n, bw) in &[(12usize, 11usize), (40, 3), (60, 5), (1, 0)] {
            let a = banded_spd(n, bw);
            let rhs = DVector::from_fn(n, |i, _| (i as f64).sin());
            let expect = a.clone().cholesky().unwrap().solve(&rhs);
            let mut f = a.clone();
            cholesky_banded_in_place(&mut f, n, bw).unwrap();
            let mut x = rhs.clone();
            cholesky_banded_solve_in_place(&f, n, bw, &mut x);
            assert!((x - expect).amax() < 1e-12, "n={n} bw={bw}");
        }
    }

    #[test]
    fn rejects_indefinite_and_nan() {
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(
            cholesky_banded_in_place(&mut a, 2, 1),
            Err(NotPositiveDefinite { pivot: 1 })
        );
        let mut a = DMatrix::from_element(1, 1, f64::NAN);
        assert!(cholesky_banded_in_place(&mut a, 1, 0).is_err());
    }
}
