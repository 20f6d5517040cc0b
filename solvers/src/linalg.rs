//! Dense linear algebra that nalgebra does not do accurately enough for calibration
//! Jacobians, which are rank-deficient or nearly so (many of a modular robot's 6n
//! error parameters cannot be told apart from tip data).
//!
//! - [`svd`]: the singular value decomposition by one-sided Jacobi (Hestenes 1958),
//!   accurate where nalgebra's bidiagonal SVD is not (nalgebra issue #1172).
//! - [`pivoted_qr`]: Householder QR with column pivoting by the largest remaining
//!   column norm (Businger & Golub 1965), to pick a well-conditioned subset of
//!   columns. nalgebra's `ColPivQR` pivots on the largest *entry* of the remaining
//!   block instead, which does not order the columns by how much they add.

use crate::problem::Matrix;

/// A thin singular value decomposition A = U diag(σ) Vᵀ of an m×n matrix, k = min(m, n).
///
/// Where σᵢ is round-off, σᵢ ≤ ε‖A‖_F, its singular vector on the longer side (U's
/// column for a tall or square A, V's for a wide one) is zero: such a σᵢ says only
/// that it is that small, and its vector would be noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Svd {
    /// Left singular vectors, m×k, orthonormal columns.
    pub u: Matrix,
    /// The k singular values, in descending order.
    pub singular_values: Vec<f64>,
    /// Right singular vectors, n×k, orthonormal columns.
    pub v: Matrix,
}

/// Thin SVD of any A by one-sided Jacobi (Hestenes 1958; Demmel & Veselić 1992, who
/// show that it is accurate to high relative precision): plane rotations applied to
/// the columns of A make them mutually orthogonal; their norms are then the singular
/// values. A wide A (m < n) is decomposed as Aᵀ = U Σ Vᵀ, so that A = V Σ Uᵀ.
/// Returns `None` if A is not finite or the iteration has not converged in
/// [`MAX_SWEEPS`] sweeps (possible only for pathological matrices).
///
/// Used instead of nalgebra's bidiagonal SVD, which loses accuracy on matrices with a
/// small non-zero singular value (nalgebra issue #1172, PR #1590: on a 4×3 matrix with
/// σ_min ≈ 5e-14 its U Σ Vᵀ differed from the matrix by 9e-3) — the very case of a
/// nearly rank-deficient calibration Jacobian.
///
/// The columns' squared norms are formed as they are, so entries beyond about 1e±150
/// overflow or underflow: scale such a matrix first (by a power of two, which is exact,
/// as [`crate::linear::pseudo_inverse_solve`] does).
///
/// # Example
/// ```
/// use mrrcal_solvers::linalg::svd;
/// use mrrcal_solvers::problem::Matrix;
/// let a = Matrix::from_row_slice(3, 2, &[3.0, 0.0, 0.0, -2.0, 0.0, 0.0]);
/// let s = svd(a.clone()).unwrap();
/// assert_eq!(s.singular_values, vec![3.0, 2.0]);
/// let sigma = Matrix::from_diagonal(&s.singular_values.clone().into());
/// assert!((&s.u * sigma * s.v.transpose() - a).norm() < 1e-15);
/// ```
pub fn svd(a: Matrix) -> Option<Svd> {
    let (m, n) = a.shape();
    if n > 0 && m >= 2 * n {
        // Preconditioned Jacobi (Drmač & Veselić 2008): A = QR by Householder (backward
        // stable), one-sided Jacobi on the n×n factor R = U_R Σ Vᵀ, then U = Q U_R. The
        // sweeps then run on n rows instead of m: for a 300×18 calibration Jacobian
        // about three times faster, with the same accuracy.
        let qr = a.qr();
        let (q, r) = (qr.q(), qr.r());
        return jacobi(r).map(|(u_r, singular_values, v)| Svd {
            u: q * u_r,
            singular_values,
            v,
        });
    }
    if m >= n {
        jacobi(a).map(|(u, singular_values, v)| Svd {
            u,
            singular_values,
            v,
        })
    } else {
        jacobi(a.transpose()).map(|(u, singular_values, v)| Svd {
            u: v,
            singular_values,
            v: u,
        })
    }
}

/// The singular values and right singular vectors V of [`svd`], without U: cheaper
/// for a tall A, whose U needs the QR preconditioner's Q formed explicitly (for a
/// 300×18 Jacobian about a third of the time). For rank decisions and null spaces.
pub fn right_singular_vectors(a: Matrix) -> Option<(Vec<f64>, Matrix)> {
    let (m, n) = a.shape();
    if n > 0 && m >= 2 * n {
        return jacobi(a.qr().r()).map(|(_, singular_values, v)| (singular_values, v));
    }
    svd(a).map(|s| (s.singular_values, s.v))
}

/// Sweeps of [`svd`] before it gives up; it converges quadratically and needs well
/// under 20 in double precision.
pub const MAX_SWEEPS: usize = 100;

/// One-sided Jacobi on a tall A (m ≥ n): (U m×n, σ descending, V n×n).
fn jacobi(mut a: Matrix) -> Option<(Matrix, Vec<f64>, Matrix)> {
    if a.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let n = a.ncols();
    let mut v = Matrix::identity(n, n);
    // Squared column norms, recomputed (from the column, exactly as for every pair
    // before this cache) only for the two columns a rotation changed.
    let mut norms2: Vec<f64> = a.column_iter().map(|c| c.norm_squared()).collect();
    // A column of squared norm ≤ (ε‖A‖_F)² is round-off (its singular value is below
    // what a backward-stable input resolves, e.g. the null space of a rank-deficient
    // Jacobian after QR): rotating it against the others only shrinks it towards
    // underflow, sweep after sweep (half the sweeps on MRR-1's rank-12 Jacobian).
    let round_off = f64::EPSILON * f64::EPSILON * norms2.iter().sum::<f64>();
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let (alpha, beta) = (norms2[p], norms2[q]);
                if alpha <= round_off || beta <= round_off {
                    continue;
                }
                let gamma = a.column(p).dot(&a.column(q));
                if gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                    continue;
                }
                // The rotation that zeroes the (p, q) entry of AᵀA (Golub & Van Loan §8.5).
                let zeta = (beta - alpha) / (2.0 * gamma);
                // √(1 + ζ²) without libm's slower hypot; beyond 1e150 it is |ζ| (ζ² would
                // overflow), and t = 1/(2ζ) to working precision.
                let root = if zeta.abs() < 1e150 {
                    (1.0 + zeta * zeta).sqrt()
                } else {
                    zeta.abs()
                };
                let t = zeta.signum() / (zeta.abs() + root);
                if t == 0.0 {
                    // ζ overflowed: a column of round-off, so small (norm below ~1e-154)
                    // that its squared norm underflows, faces a normal one. The rotation
                    // is the identity; counting it would never let the sweeps end (the
                    // columns of a rank-deficient square matrix shrink to that size).
                    continue;
                }
                rotated = true;
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                rotate_columns(&mut a, p, q, c, s);
                rotate_columns(&mut v, p, q, c, s);
                norms2[p] = a.column(p).norm_squared();
                norms2[q] = a.column(q).norm_squared();
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let norms: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &k| norms[k].total_cmp(&norms[i]));
    let mut u = Matrix::zeros(a.nrows(), n);
    let mut v_sorted = Matrix::zeros(n, n);
    for (to, &from) in order.iter().enumerate() {
        if norms[from] * norms[from] > round_off {
            u.set_column(to, &(a.column(from) / norms[from]));
        }
        v_sorted.set_column(to, &v.column(from));
    }
    Some((u, order.iter().map(|&i| norms[i]).collect(), v_sorted))
}

/// Columns p < q of `m` as two slices (column-major storage: column j is
/// `data[j·rows .. (j + 1)·rows]`).
fn column_pair(m: &mut Matrix, p: usize, q: usize) -> (&mut [f64], &mut [f64]) {
    let rows = m.nrows();
    let (head, tail) = m.as_mut_slice().split_at_mut(q * rows);
    (&mut head[p * rows..(p + 1) * rows], &mut tail[..rows])
}

/// Columns (p, q) ← (c·p − s·q, s·p + c·q), p < q.
fn rotate_columns(m: &mut Matrix, p: usize, q: usize, c: f64, s: f64) {
    let (column_p, column_q) = column_pair(m, p, q);
    for (x, y) in column_p.iter_mut().zip(column_q.iter_mut()) {
        let (xp, yq) = (*x, *y);
        *x = c * xp - s * yq;
        *y = s * xp + c * yq;
    }
}

/// A QR factorisation with column pivoting, A P = Q R (Q is not kept).
#[derive(Debug, Clone, PartialEq)]
pub struct PivotedQr {
    /// The columns of A in pivot order: `permutation[k]` is the column of A that is
    /// column k of A P.
    pub permutation: Vec<usize>,
    /// |R_kk|, k < min(m, n): the norm of column `permutation[k]` of A after removing
    /// its components along the columns chosen before it. Non-increasing.
    pub diagonal: Vec<f64>,
}

/// Householder QR with column pivoting (Businger & Golub 1965; Golub & Van Loan
/// Alg. 5.4.1): at step k the remaining column of largest norm (orthogonal to the
/// columns chosen so far) is moved to position k. The first r pivots are then a
/// well-conditioned choice of r columns: the rank-revealing subset selection of
/// Golub, Klema & Stewart (1976).
///
/// Ties (columns whose norms agree to a relative 1e-10, e.g. after scaling every
/// column to unit norm) go to the lowest column index, so that the choice does not
/// hang on rounding. The remaining norms are recomputed at every step rather than
/// downdated (n is small here; recomputing cannot lose accuracy).
pub fn pivoted_qr(mut a: Matrix) -> PivotedQr {
    let (m, n) = a.shape();
    let mut permutation: Vec<usize> = (0..n).collect();
    let mut diagonal = Vec::with_capacity(m.min(n));
    for k in 0..m.min(n) {
        let norms: Vec<f64> = (k..n).map(|j| a.column(j).rows(k, m - k).norm()).collect();
        let largest = norms.iter().copied().fold(0.0, f64::max);
        let pick = k + norms
            .iter()
            .position(|&x| x >= largest * (1.0 - 1e-10))
            .unwrap_or(0);
        a.swap_columns(k, pick);
        permutation.swap(k, pick);
        diagonal.push(largest);
        if largest == 0.0 {
            continue;
        }
        // Householder reflection H = I − 2wwᵀ/(wᵀw) taking a[k.., k] to ∓‖·‖e₁.
        let mut w = a.column(k).rows(k, m - k).into_owned();
        let alpha = if w[0] >= 0.0 { -largest } else { largest };
        w[0] -= alpha;
        let ww = w.norm_squared();
        for j in k..n {
            let mut column = a.column_mut(j);
            let mut below = column.rows_mut(k, m - k);
            let f = 2.0 * w.dot(&below) / ww;
            below.axpy(-f, &w, 1.0);
        }
    }
    PivotedQr {
        permutation,
        diagonal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A matrix with known singular values: U diag(σ) Vᵀ from Householder-orthogonal U, V.
    fn with_singular_values(m: usize, n: usize, sigma: &[f64]) -> Matrix {
        let reflector = |size: usize, seed: f64| {
            let w = Matrix::from_fn(size, 1, |i, _| (seed * (i as f64 + 1.0)).sin());
            Matrix::identity(size, size) - &w * w.transpose() * (2.0 / w.norm_squared())
        };
        let mut s = Matrix::zeros(m, n);
        for (i, v) in sigma.iter().enumerate() {
            s[(i, i)] = *v;
        }
        reflector(m, 0.7) * s * reflector(n, 1.3)
    }

    #[test]
    fn svd_recovers_known_singular_values_tall_and_wide() {
        let sigma = [5.0, 2.0, 1e-9, 0.0];
        for (m, n) in [(7, 4), (4, 4), (4, 7)] {
            let a = with_singular_values(m, n, &sigma);
            let s = svd(a.clone()).expect("converges");
            assert_eq!(s.singular_values.len(), m.min(n));
            for (got, want) in s.singular_values.iter().zip(sigma) {
                assert!((got - want).abs() < 1e-14 * 5.0, "{got} vs {want}");
            }
            // 1e-9 to high relative accuracy (Demmel & Veselić).
            assert!((s.singular_values[2] / 1e-9 - 1.0).abs() < 1e-6);
            let reconstructed =
                &s.u * Matrix::from_diagonal(&s.singular_values.clone().into()) * s.v.transpose();
            assert!((reconstructed - &a).norm() < 1e-14);
            // σ₄ = 0 is round-off: its vector on the longer side is zero.
            let k = m.min(n);
            let (long, short) = if m >= n { (&s.u, &s.v) } else { (&s.v, &s.u) };
            assert!((short.transpose() * short - Matrix::identity(k, k)).norm() < 1e-14);
            let kept = long.columns(0, 3);
            assert!((kept.transpose() * kept - Matrix::identity(3, 3)).norm() < 1e-14);
            assert_eq!(long.column(3).norm(), 0.0);
        }
    }

    #[test]
    fn svd_refuses_non_finite_matrices() {
        let mut a = Matrix::identity(3, 2);
        a[(1, 1)] = f64::NAN;
        assert!(svd(a).is_none());
    }

    #[test]
    fn pivoted_qr_orders_columns_by_what_they_add() {
        // Column 1 is twice column 0; column 2 is the largest; column 3 is independent.
        let a = Matrix::from_columns(&[
            nalgebra::DVector::from_vec(vec![1.0, 0.0, 0.0, 0.0]),
            nalgebra::DVector::from_vec(vec![2.0, 0.0, 0.0, 0.0]),
            nalgebra::DVector::from_vec(vec![0.0, 3.0, 0.0, 0.0]),
            nalgebra::DVector::from_vec(vec![0.5, 0.5, 1.0, 0.0]),
        ]);
        let qr = pivoted_qr(a);
        assert_eq!(qr.permutation, vec![2, 1, 3, 0]);
        assert!((qr.diagonal[0] - 3.0).abs() < 1e-15 && (qr.diagonal[1] - 2.0).abs() < 1e-15);
        assert!((qr.diagonal[2] - 1.0).abs() < 1e-15 && qr.diagonal[3].abs() < 1e-15);
    }

    #[test]
    fn pivoted_qr_breaks_ties_towards_the_first_column() {
        let qr = pivoted_qr(Matrix::identity(3, 3));
        assert_eq!(qr.permutation, vec![0, 1, 2]);
    }
}
