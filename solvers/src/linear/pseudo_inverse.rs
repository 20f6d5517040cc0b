//! Identification of Δg from ΔX = J Δg by the pseudo-inverse (thesis §4.3.1).
//!
//! The thesis writes two formulas: the minimum-norm solution of an under-determined
//! system, Δg = Jᵀ(JJᵀ)⁻¹ΔX (Eq. 4.26, J of full row rank), and the least-squares
//! solution of an over-determined one, Δg = (JᵀJ)⁻¹JᵀΔX (Eq. 4.27, J of full column
//! rank). Both are J⁺ΔX with J⁺ the Moore–Penrose pseudo-inverse. Computing J⁺ΔX
//! from the singular value decomposition J = U Σ Vᵀ covers both, never forms JJᵀ or
//! JᵀJ (whose condition number is the square of J's), and extends to the
//! rank-deficient case, where neither inverse exists, with the minimum-norm
//! least-squares solution.

use crate::problem::{Matrix, Vector};

/// Δg = J⁺ΔX and what the decomposition says about J.
#[derive(Debug, Clone, PartialEq)]
pub struct PseudoInverseSolution {
    /// The correction Δg = J⁺ΔX (`J.ncols()` entries). All NaN if J is not finite or
    /// the SVD failed to converge (possible only for pathological matrices), which a
    /// caller reports as a numerical error.
    pub delta: Vector,
    /// Numerical rank: the number of singular values kept, those ≥ `rank_tolerance·σ_max`
    /// and > 0.
    pub rank: usize,
    /// All min(m, n) singular values of J, in descending order.
    pub singular_values: Vec<f64>,
    /// Condition number of JᵀJ (the thesis's observability measure, §4.3.1.2):
    /// (σ_max/σ_min)² over all n singular values of the n×n matrix JᵀJ, so ∞ when the
    /// rank is below the number of columns n (always so for a wide J).
    pub condition_number_jtj: f64,
}

/// Solve ΔX = J Δg for Δg = J⁺ΔX by SVD with a relative rank tolerance
/// (Lin 2008, Eq. 4.26 and 4.27).
///
/// Singular values below `rank_tolerance · σ_max` are treated as zero, so that the
/// result is the minimum-norm least-squares solution of the truncated system: it
/// minimises ‖J Δg − ΔX‖ and, among the minimisers, ‖Δg‖ (it has no component in the
/// numerical null space of J). Where J has full column rank this is Eq. 4.27's
/// (JᵀJ)⁻¹JᵀΔX; where J has full row rank it is Eq. 4.26's Jᵀ(JJᵀ)⁻¹ΔX, with
/// J Δg = ΔX.
///
/// The SVD is one-sided Jacobi (see `jacobi_svd` in the source for why not
/// nalgebra's), on J scaled by a power of two near its largest entry (exact in
/// floating point) so that huge or tiny entries neither overflow nor underflow; the
/// singular values are reported for the unscaled J.
///
/// # Panics
/// If `dx.len() != j.nrows()` (a programming error of the caller; the linear
/// iteration checks the shapes of a model's linearisation before calling this).
///
/// # Example
/// ```
/// use mrrcal_solvers::linear::pseudo_inverse_solve;
/// use mrrcal_solvers::problem::{Matrix, Vector};
/// // Under-determined (Eq. 4.26): one equation g₁ + g₂ = 2, minimum-norm solution (1, 1).
/// let j = Matrix::from_row_slice(1, 2, &[1.0, 1.0]);
/// let s = pseudo_inverse_solve(&j, &Vector::from_vec(vec![2.0]), 1e-10);
/// assert!((s.delta - Vector::from_vec(vec![1.0, 1.0])).norm() < 1e-14);
/// assert_eq!(s.rank, 1);
/// assert!(s.condition_number_jtj.is_infinite());
/// ```
pub fn pseudo_inverse_solve(j: &Matrix, dx: &Vector, rank_tolerance: f64) -> PseudoInverseSolution {
    assert_eq!(
        j.nrows(),
        dx.len(),
        "pseudo_inverse_solve: J has {} rows but ΔX has {} entries",
        j.nrows(),
        dx.len()
    );
    let n = j.ncols();
    let largest = if j.is_empty() { 0.0 } else { j.amax() };
    if largest == 0.0 {
        return PseudoInverseSolution {
            delta: Vector::zeros(n),
            rank: 0,
            singular_values: vec![0.0; j.nrows().min(n)],
            condition_number_jtj: if n == 0 { 1.0 } else { f64::INFINITY },
        };
    }
    let scale = 2f64.powi(largest.log2().floor() as i32);
    let scaled = j / scale;
    // One-sided Jacobi works on the columns of a tall matrix: for a wide J decompose
    // Jᵀ = U Σ Vᵀ, so that J = V Σ Uᵀ.
    let decomposition = if j.nrows() >= n {
        jacobi_svd(scaled)
    } else {
        jacobi_svd(scaled.transpose()).map(|(u, sigma, v)| (v, sigma, u))
    };
    let Some((u, sigma, v)) = decomposition else {
        return PseudoInverseSolution {
            delta: Vector::from_element(n, f64::NAN),
            rank: 0,
            singular_values: Vec::new(),
            condition_number_jtj: f64::NAN,
        };
    };
    let sigma_max = sigma[0];
    let cutoff = rank_tolerance * sigma_max;
    let rank = sigma.iter().take_while(|&&s| s > 0.0 && s >= cutoff).count();
    // Δg = Σ_{i<rank} vᵢ (uᵢᵀΔX)/σᵢ, with the scaled σᵢ: J⁺ = (J/s)⁺/s.
    let mut delta = Vector::zeros(n);
    for (i, s) in sigma.iter().enumerate().take(rank) {
        delta += v.column(i) * (u.column(i).dot(dx) / s);
    }
    delta /= scale;
    let condition_number_jtj = if rank < n {
        f64::INFINITY
    } else {
        (sigma_max / sigma[n - 1]).powi(2)
    };
    PseudoInverseSolution {
        delta,
        rank,
        singular_values: sigma.iter().map(|s| s * scale).collect(),
        condition_number_jtj,
    }
}

/// Thin SVD A = U diag(σ) Vᵀ of a tall A (m ≥ n) by one-sided Jacobi (Hestenes 1958;
/// Demmel & Veselić 1992, who show it is accurate to high relative precision): plane
/// rotations applied to the columns of A make them mutually orthogonal; their norms
/// are then the singular values. Returns (U m×n, σ descending, V n×n), or `None` if
/// it has not converged in [`MAX_SWEEPS`] sweeps or A is not finite.
///
/// Used instead of nalgebra's bidiagonal SVD, which loses accuracy on matrices with a
/// small non-zero singular value (nalgebra issue #1172, PR #1590: on a 4×3 matrix
/// with σ_min ≈ 5e-14 its U Σ Vᵀ differed from the matrix by 9e-3) — the very case
/// of a nearly rank-deficient calibration Jacobian.
fn jacobi_svd(mut a: Matrix) -> Option<(Matrix, Vec<f64>, Matrix)> {
    if a.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let n = a.ncols();
    let mut v = Matrix::identity(n, n);
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let alpha = a.column(p).norm_squared();
                let beta = a.column(q).norm_squared();
                let gamma = a.column(p).dot(&a.column(q));
                if gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                // The rotation that zeroes the (p, q) entry of AᵀA (Golub & Van Loan §8.5).
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + zeta.hypot(1.0));
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                rotate_columns(&mut a, p, q, c, s);
                rotate_columns(&mut v, p, q, c, s);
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
        if norms[from] > 0.0 {
            u.set_column(to, &(a.column(from) / norms[from]));
        }
        v_sorted.set_column(to, &v.column(from));
    }
    Some((u, order.iter().map(|&i| norms[i]).collect(), v_sorted))
}

/// Sweeps of [`jacobi_svd`] before it gives up; it converges quadratically and needs
/// well under 20 in double precision.
const MAX_SWEEPS: usize = 100;

/// Columns (p, q) ← (c·p − s·q, s·p + c·q).
fn rotate_columns(m: &mut Matrix, p: usize, q: usize, c: f64, s: f64) {
    for i in 0..m.nrows() {
        let (x, y) = (m[(i, p)], m[(i, q)]);
        m[(i, p)] = c * x - s * y;
        m[(i, q)] = s * x + c * y;
    }
}
