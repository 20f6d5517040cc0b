//! One Gauss–Newton step with box constraints, as a convex QP solved by Clarabel
//! (Goulart & Chen 2024, "Clarabel: an interior-point solver for conic programs with
//! quadratic objectives"):
//!
//! min ½‖J Δ + r‖² = ½ Δᵀ(JᵀJ)Δ + (Jᵀr)ᵀΔ + const   s.t.  lo ≤ Δ ≤ hi,
//!
//! with the bounds as `NonnegativeConeT` rows `[I; −I] w + s = [hi; −lo]`, s ≥ 0.
//!
//! Scaling. Clarabel's stopping tests are absolute for data below one (`max(1, ·)`),
//! while steps shrink towards zero as Gauss–Newton converges, and bounds may be far
//! wider than a step. The QP is therefore solved in w = DΔ/σ: D holds the Jacobian's
//! column norms (Jacobi scaling, MINPACK's `diag`) and σ = ‖D Δ_N‖∞ is the size of the
//! unconstrained (pseudo-inverse) step Δ_N, so that the solution is of order one. Box
//! faces beyond ±[`CAP`] are moved in to ±CAP; if the solution touches a moved face,
//! the cap is raised and the QP solved again, so the result is that of the original
//! box (a convex QP's KKT point is its minimiser). A Tikhonov term ½[`RIDGE`]·‖w‖²
//! makes the step unique when J is rank-deficient (unidentifiable directions do not
//! move, as with the pseudo-inverse). Constraints the interior-point solution holds
//! active (dual above slack) are set exactly to their bound. Parameters with lo = hi
//! are not QP variables.

use crate::problem::{Matrix, Vector};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use nalgebra::SVD;

/// Initial bound on |w|: ten times the unconstrained step.
const CAP: f64 = 10.0;
/// Tikhonov weight in the scaled QP, relative to the unit diagonal of D⁻¹JᵀJD⁻¹.
const RIDGE: f64 = 1e-10;
/// Singular values below this fraction of the largest count as zero in pseudo-inverses.
const PINV_CUTOFF: f64 = 1e-12;

/// Which face of the box a component of the QP solution is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Face {
    Inside,
    Lower,
    Upper,
}

/// The step Δ minimising the linearised cost in the box `[lo, hi]` (`lo ≤ 0 ≤ hi`),
/// or why it could not be computed (e.g. Clarabel's status when not solved).
pub(super) fn box_gauss_newton_step(
    jacobian: &Matrix,
    residuals: &Vector,
    lo: &Vector,
    hi: &Vector,
) -> Result<Vector, String> {
    // lo ≤ 0 ≤ hi, so components with lo = hi have Δ = 0.
    let free: Vec<usize> = (0..lo.len()).filter(|&i| hi[i] > lo[i]).collect();
    if free.is_empty() {
        return Ok(Vector::zeros(lo.len()));
    }
    let (js, d) = jacobi_scaled(jacobian, &free);
    // σ = ‖D Δ_N‖∞, Δ_N = −(J D⁻¹)⁺ r the unconstrained step.
    let sigma = pseudo_inverse_solve(&js, residuals)?.amax();
    if sigma == 0.0 || !sigma.is_finite() {
        // A stationary point of the linearised cost.
        return Ok(Vector::zeros(lo.len()));
    }
    let upper: Vec<f64> = free.iter().zip(&d).map(|(&i, d)| hi[i] * d / sigma).collect();
    let lower: Vec<f64> = free.iter().zip(&d).map(|(&i, d)| -lo[i] * d / sigma).collect();
    let (w, faces) = scaled_qp(&js, residuals, sigma, &upper, &lower)?;
    let mut step = Vector::zeros(lo.len());
    for (k, &i) in free.iter().enumerate() {
        step[i] = (sigma * w[k] / d[k]).clamp(lo[i], hi[i]);
    }
    Ok(polish(jacobian, residuals, lo, hi, &free, &faces).unwrap_or(step))
}

/// The columns `columns` of J, divided by their norms (1 for a zero column), and the norms.
fn jacobi_scaled(jacobian: &Matrix, columns: &[usize]) -> (Matrix, Vec<f64>) {
    let mut js = jacobian.select_columns(columns);
    let mut d = Vec::with_capacity(columns.len());
    for mut column in js.column_iter_mut() {
        let norm = column.norm();
        let norm = if norm > 0.0 { norm } else { 1.0 };
        column /= norm;
        d.push(norm);
    }
    (js, d)
}

/// A⁺b, singular values below [`PINV_CUTOFF`] of the largest dropped.
fn pseudo_inverse_solve(a: &Matrix, b: &Vector) -> Result<Vector, String> {
    let svd = SVD::try_new(a.clone(), true, true, f64::EPSILON, 10_000)
        .ok_or("the SVD of the scaled Jacobian did not converge")?;
    let cutoff = PINV_CUTOFF * svd.singular_values.max();
    Ok(svd.solve(b, cutoff)?)
}

/// min ½wᵀ(AᵀA + RIDGE·I)w + (Aᵀr/σ)ᵀw  s.t.  −lower ≤ w ≤ upper, by Clarabel, with the
/// faces beyond ±cap moved in and the cap raised until the solution does not touch them.
fn scaled_qp(
    a: &Matrix,
    residuals: &Vector,
    sigma: f64,
    upper: &[f64],
    lower: &[f64],
) -> Result<(Vec<f64>, Vec<Face>), String> {
    let nf = a.ncols();
    let mut p = a.tr_mul(a);
    for k in 0..nf {
        p[(k, k)] += RIDGE;
    }
    let p = upper_triangle(&p);
    let q: Vec<f64> = a.tr_mul(residuals).iter().map(|g| g / sigma).collect();
    let faces: Vec<f64> = upper.iter().chain(lower).copied().collect();
    let rows = box_rows(nf);
    let cones = [NonnegativeConeT(2 * nf)];
    let mut cap = CAP;
    loop {
        let b: Vec<f64> = faces.iter().map(|f| f.min(cap)).collect();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .build()
            .map_err(|e| format!("settings: {e}"))?;
        let mut solver =
            DefaultSolver::new(&p, &q, &rows, &b, &cones, settings).map_err(|e| e.to_string())?;
        solver.solve();
        let solution = &solver.solution;
        if !matches!(solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(format!("clarabel status {:?}", solution.status));
        }
        // A row is active when its multiplier exceeds its slack (complementarity).
        let active: Vec<bool> = solution.z.iter().zip(&solution.s).map(|(z, s)| z > s).collect();
        if (0..2 * nf).any(|k| faces[k] > cap && active[k]) {
            cap *= 100.0;
            continue;
        }
        let sides = (0..nf)
            .map(|k| match (active[k], active[nf + k]) {
                (true, _) => Face::Upper,
                (false, true) => Face::Lower,
                (false, false) => Face::Inside,
            })
            .collect();
        return Ok((solution.x.clone(), sides));
    }
}

/// The exact solution on the active set the QP found: active components at their
/// bound, the others the least-squares step for them (pseudo-inverse, Jacobi scaled).
/// `None` unless it is a KKT point of the box problem (inside the box, multipliers
/// of the right sign); the interior-point solution is then used as it is.
fn polish(
    jacobian: &Matrix,
    residuals: &Vector,
    lo: &Vector,
    hi: &Vector,
    free: &[usize],
    faces: &[Face],
) -> Option<Vector> {
    let mut step = Vector::zeros(lo.len());
    let mut inside = Vec::new();
    for (&i, face) in free.iter().zip(faces) {
        match face {
            Face::Upper => step[i] = hi[i],
            Face::Lower => step[i] = lo[i],
            Face::Inside => inside.push(i),
        }
    }
    if !inside.is_empty() {
        let rhs = jacobian * &step + residuals;
        let (js, d) = jacobi_scaled(jacobian, &inside);
        let u = pseudo_inverse_solve(&js, &rhs).ok()?;
        for ((&i, u), d) in inside.iter().zip(u.iter()).zip(&d) {
            step[i] = -u / d;
            if !(lo[i] <= step[i] && step[i] <= hi[i]) {
                return None;
            }
        }
    }
    let gradient = jacobian.tr_mul(&(jacobian * &step + residuals));
    let signs_right = free.iter().zip(faces).all(|(&i, face)| match face {
        Face::Upper => gradient[i] <= 0.0,
        Face::Lower => gradient[i] >= 0.0,
        Face::Inside => true,
    });
    signs_right.then_some(step)
}

/// The upper triangle of a dense symmetric matrix, in compressed sparse columns.
fn upper_triangle(p: &Matrix) -> CscMatrix<f64> {
    let n = p.ncols();
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..n {
        for r in 0..=c {
            rowval.push(r);
            nzval.push(p[(r, c)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// `[I; −I]`, 2n × n: the rows of w ≤ hi and −w ≤ −lo.
fn box_rows(n: usize) -> CscMatrix<f64> {
    CscMatrix::new(
        2 * n,
        n,
        (0..=n).map(|c| 2 * c).collect(),
        (0..n).flat_map(|c| [c, n + c]).collect(),
        (0..n).flat_map(|_| [1.0, -1.0]).collect(),
    )
}
