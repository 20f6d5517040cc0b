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

use crate::linalg::{svd, Svd};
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
/// The SVD is one-sided Jacobi ([`crate::linalg::svd`], which says why not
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
    let Some(Svd {
        u,
        singular_values: sigma,
        v,
    }) = svd(j / scale)
    else {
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
