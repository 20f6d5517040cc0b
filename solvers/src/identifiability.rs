//! Identifiability of the parameters of a least-squares problem from its Jacobian:
//! which combinations of parameters the data determine, how well, and which they
//! cannot see at all. Nothing here knows what the parameters mean: the input is a
//! Jacobian J (m×n), the parameters' names and, for the covariance, each row's noise.
//!
//! # Method
//! The columns of J are first scaled to unit norm, Js = J D⁻¹ with D = diag(‖Jⱼ‖)
//! (a zero column, or one that is round-off, [`NEGLIGIBLE_COLUMN`], is zero in Js and
//! keeps scale 1), so that the analysis does not depend on the
//! parameters' units (metres against radians) — the scaling of Hollerbach & Wampler
//! (1996, "The calibration index and taxonomy for robot kinematic calibration
//! methods", IJRR 15(6)). The singular value decomposition Js = U Σ Vᵀ is computed by
//! one-sided Jacobi ([`crate::linalg::svd`]); the numerical rank r counts the singular
//! values σᵢ > τ·σ₁ ([`DEFAULT_RANK_TOLERANCE`] for τ).
//!
//! - **Condition number** κ = σ₁/σᵣ over the r retained singular values. When r < n
//!   the condition number over all n is infinite, which the rank already says.
//! - **Observability indices** (Sun & Hollerbach 2008, "Observability index selection
//!   for robot calibration", ICRA, compare them), on the r retained singular values,
//!   with σ_min = σᵣ (over all n they are all 0 when r < n, which tells nothing):
//!   - O1 = (σ₁σ₂⋯σᵣ)^{1/r} / √m (Borm & Menq 1991, "Determination of optimal
//!     measurement configurations for robot calibration based on observability
//!     measure", IJRR 10(1)); m is taken as the number of rows of J (Borm & Menq
//!     divide by the square root of the number of measurement configurations; with a
//!     fixed number of rows per configuration the two differ by a constant factor);
//!   - O2 = σᵣ/σ₁, the inverse condition number (Driels & Pathre 1990, "Significance
//!     of observation strategy on the design of robot calibration experiments",
//!     J. Robotic Systems 7(2));
//!   - O3 = σᵣ, the minimum singular value (Nahvi, Hollerbach & Hayward 1994,
//!     "Calibration of a parallel robot using multiple kinematic closed loops", ICRA);
//!   - O4 = σᵣ²/σ₁, the noise amplification index (Nahvi & Hollerbach 1996, "The
//!     noise amplification index for optimal pose selection in robot calibration", ICRA).
//! - **Unidentifiable directions**: a basis of the null space of J, from the last
//!   n − r columns of V, made readable: brought to reduced row echelon form (each
//!   direction then has a 1 at a parameter no other direction involves, and few
//!   parameters besides), coefficients of the unscaled parameters, the largest in
//!   magnitude scaled to 1 (the first coefficient, the echelon pivot, positive) and
//!   those below [`COEFFICIENT_CUTOFF`] dropped. A direction x with
//!   J x = 0 changes no residual to first order: only x's component orthogonal to the
//!   null space can be identified ([`row_space_projector`]).
//! - **Covariance** (Cramér–Rao bound): for residual rows with independent Gaussian
//!   noise of standard deviation σₖ, the least-squares estimate weighted by
//!   W = diag(σₖ⁻²) has covariance Cov = (Jᵀ W J)⁺ to first order, and no unbiased
//!   estimator does better ([`covariance`]). Only combinations cᵀx the data can see
//!   (c in the row space of J) have a meaningful variance cᵀ Cov c; it is the same for
//!   every generalised inverse.

use crate::linalg::{pivoted_qr, right_singular_vectors, svd};
use crate::problem::Matrix;
use serde::Serialize;
use std::fmt;

/// Default rank tolerance τ, relative to σ₁ of the column-scaled Jacobian.
///
/// Round-off puts the computed singular values of an exactly rank-deficient Js at
/// about ε·√(mn)·σ₁ ≈ 1e-14·σ₁ for the Jacobians here (m ≤ a few thousand rows,
/// n ≤ a few dozen columns), so 1e-8 is a million times above that noise. Above it, a
/// direction with σᵢ = 1e-8·σ₁ needs measurements 1e8 times more precise than the
/// effect of the parameters it combines to be resolved at all (1e-11 m noise for
/// millimetre errors): in calibration such a direction is as good as unidentifiable,
/// and treating it as identifiable would amplify noise by 1e8.
pub const DEFAULT_RANK_TOLERANCE: f64 = 1e-8;

/// Coefficients of an unidentifiable direction smaller than this (relative to its
/// largest, which is 1) are dropped as round-off.
pub const COEFFICIENT_CUTOFF: f64 = 1e-9;

/// The observability indices O1–O4 of the column-scaled Jacobian (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Observability {
    /// O1 = (σ₁⋯σᵣ)^{1/r}/√m (Borm & Menq 1991).
    pub o1: f64,
    /// O2 = σᵣ/σ₁, the inverse condition number (Driels & Pathre 1990).
    pub o2: f64,
    /// O3 = σᵣ, the minimum retained singular value (Nahvi et al. 1994).
    pub o3: f64,
    /// O4 = σᵣ²/σ₁, the noise amplification index (Nahvi & Hollerbach 1996).
    pub o4: f64,
}

/// A linear combination of named parameters, Σ cⱼ·xⱼ, e.g. `m1.dz + m2.dz`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Combination {
    /// (parameter name, coefficient), in parameter order; no zero coefficients.
    pub terms: Vec<(String, f64)>,
}

impl fmt::Display for Combination {
    /// `m1.dz + m2.dz`, `0.5·m1.dy − m1.ds`: coefficients to three significant
    /// digits, a coefficient of ±1 shown as the sign alone; `0` for no terms.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.terms.is_empty() {
            return f.write_str("0");
        }
        for (i, (name, c)) in self.terms.iter().enumerate() {
            let sign = match (i, *c < 0.0) {
                (0, false) => "",
                (0, true) => "−",
                (_, false) => " + ",
                (_, true) => " − ",
            };
            let magnitude = coefficient_text(c.abs());
            if magnitude == "1" {
                write!(f, "{sign}{name}")?;
            } else {
                write!(f, "{sign}{magnitude}·{name}")?;
            }
        }
        Ok(())
    }
}

/// A positive coefficient to three significant digits, without trailing zeros.
fn coefficient_text(x: f64) -> String {
    if !(1e-3..1e4).contains(&x) {
        return format!("{x:.2e}");
    }
    let decimals = (2 - x.log10().floor() as i32).max(0) as usize;
    let text = format!("{x:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// What the Jacobian says about the identifiability of the parameters (see the
/// module doc for the definitions).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identifiability {
    /// Number of parameters n (columns of J).
    pub num_params: usize,
    /// Number of residual rows m.
    pub num_rows: usize,
    /// Numerical rank r of the column-scaled J.
    pub rank: usize,
    /// The rank tolerance τ used (relative to σ₁).
    pub rank_tolerance: f64,
    /// The n singular values of the column-scaled J, descending (for m < n the last
    /// n − m are 0). All NaN if J is not finite.
    pub singular_values: Vec<f64>,
    /// κ = σ₁/σᵣ over the r retained singular values (∞ if r = 0).
    pub condition_number: f64,
    /// O1–O4 on the r retained singular values.
    pub observability: Observability,
    /// A readable basis of the null space (n − r directions), in unscaled parameters.
    pub unidentifiable: Vec<Combination>,
    /// The column scales D = ‖Jⱼ‖ (1 for a zero column).
    pub column_scales: Vec<f64>,
    /// The parameters' names.
    pub names: Vec<String>,
    /// The n right singular vectors vᵢ of the column-scaled J (column i of V, in the
    /// order of `singular_values`), in scaled coordinates y = D x: singular direction
    /// i is the combination vᵢᵀ(D x) = Σⱼ vᵢⱼ Dⱼ xⱼ.
    pub singular_vectors: Vec<Vec<f64>>,
}

impl Identifiability {
    /// Whether every parameter is identifiable (r = n).
    pub fn full_rank(&self) -> bool {
        self.rank == self.num_params
    }

    /// The coefficients c of singular direction i on the unscaled parameters:
    /// vᵢᵀ(D x) = cᵀx, cⱼ = vᵢⱼ Dⱼ.
    pub fn singular_direction_coefficients(&self, i: usize) -> Vec<f64> {
        self.singular_vectors[i]
            .iter()
            .zip(&self.column_scales)
            .map(|(v, d)| v * d)
            .collect()
    }

    /// The parameters that dominate singular direction i: those with |vᵢⱼ| ≥
    /// `share`·maxⱼ|vᵢⱼ| in scaled coordinates, with their scaled coefficients vᵢⱼ
    /// (largest first), for reports.
    pub fn dominant_parameters(&self, i: usize, share: f64) -> Vec<(String, f64)> {
        let v = &self.singular_vectors[i];
        let largest = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mut terms: Vec<(String, f64)> = self
            .names
            .iter()
            .zip(v)
            .filter(|(_, x)| x.abs() >= share * largest && **x != 0.0)
            .map(|(name, x)| (name.clone(), *x))
            .collect();
        terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        terms
    }

    /// The Cramér–Rao standard deviation of each identifiable singular direction
    /// vᵢᵀ(D x), i < r, under `covariance` (from [`covariance`]): √(cᵀ Cov c) with c
    /// from [`Self::singular_direction_coefficients`]. With one noise σ on every row
    /// (and J the Jacobian analysed) it is σ/σᵢ.
    pub fn singular_direction_std(&self, covariance: &Matrix) -> Vec<f64> {
        (0..self.rank)
            .map(|i| {
                let c = nalgebra::DVector::from_vec(self.singular_direction_coefficients(i));
                (c.dot(&(covariance * &c))).max(0.0).sqrt()
            })
            .collect()
    }
}

/// Columns whose norm is at most this times the largest column norm are taken as
/// exactly zero. Such a column is the round-off of a parameter without effect (e.g. a
/// rotation about an axis through the only point measured: cross products of nearly
/// parallel vectors, ~1e-16 of the others); scaled to unit norm it would turn
/// round-off into a spurious identifiable direction. A real effect would need units
/// twelve orders of magnitude apart to be mistaken for one.
pub const NEGLIGIBLE_COLUMN: f64 = 1e-12;

/// Column scales D = ‖Jⱼ‖; 1 for a zero or negligible column ([`NEGLIGIBLE_COLUMN`]).
pub fn column_scales(jacobian: &Matrix) -> Vec<f64> {
    let norms: Vec<f64> = jacobian.column_iter().map(|c| c.norm()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    norms
        .into_iter()
        .map(|d| {
            if d > NEGLIGIBLE_COLUMN * largest && d > 0.0 {
                d
            } else {
                1.0
            }
        })
        .collect()
}

/// The column-scaled J (zero rows appended up to n rows, so that its SVD has a
/// complete V), negligible columns set to zero, and the scales D.
fn scaled(jacobian: &Matrix) -> (Matrix, Vec<f64>) {
    let (m, n) = jacobian.shape();
    let norms: Vec<f64> = jacobian.column_iter().map(|c| c.norm()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    let scales = column_scales(jacobian);
    let mut out = Matrix::zeros(m.max(n), n);
    for j in 0..n {
        if norms[j] > NEGLIGIBLE_COLUMN * largest && norms[j] > 0.0 {
            out.view_mut((0, j), (m, 1))
                .copy_from(&(jacobian.column(j) / scales[j]));
        }
    }
    (out, scales)
}

/// The SVD of the column-scaled J ([`scaled`]): n singular values, V n×n.
struct Decomposition {
    scales: Vec<f64>,
    singular_values: Vec<f64>,
    v: Matrix,
    rank: usize,
}

fn decompose(jacobian: &Matrix, rank_tolerance: f64) -> Option<Decomposition> {
    if jacobian.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (scaled, scales) = scaled(jacobian);
    let (mut sigma, v) = right_singular_vectors(scaled)?;
    // A J of m < n rows has at most m non-zero singular values; the computed rest
    // (of the zero rows `scaled` appends) are round-off.
    for s in sigma.iter_mut().skip(jacobian.nrows()) {
        *s = 0.0;
    }
    let cutoff = rank_tolerance * sigma.first().copied().unwrap_or(0.0);
    let rank = sigma.iter().take_while(|&&s| s > 0.0 && s > cutoff).count();
    Some(Decomposition {
        scales,
        singular_values: sigma,
        v,
        rank,
    })
}

/// A basis B = D⁻¹[v₁ … vᵣ] (n×r, unscaled parameters) of the directions J can see,
/// the rank r decided on the column-scaled J as in [`analyze`]. Steps x = x₀ + B z
/// span the complement of the null space of J that is orthogonal to it in the scaled
/// coordinates y = D x, so a step B z is the one of least scaled norm among those with
/// its first-order effect J B z; and J B = [σ₁u₁ … σᵣuᵣ] has orthogonal columns.
/// `None` if J is not finite or its SVD does not converge.
pub fn identifiable_basis(jacobian: &Matrix, rank_tolerance: f64) -> Option<Matrix> {
    let d = decompose(jacobian, rank_tolerance)?;
    let mut basis = d.v.columns(0, d.rank).into_owned();
    for (j, s) in d.scales.iter().enumerate() {
        basis.row_mut(j).unscale_mut(*s);
    }
    Some(basis)
}

/// Orthonormal basis of the columns of a tall `x` of full column rank (n×k, k ≤ n).
fn orthonormal(x: Matrix) -> Option<Matrix> {
    if x.ncols() == 0 {
        return Some(x);
    }
    svd(x).map(|s| s.u)
}

/// Orthonormal bases, in unscaled parameters, of the row space of J (n×r) and of its
/// null space (n×(n − r)), with the rank decided on the column-scaled J. The row space
/// is D·span(v₁…vᵣ) and the null space D⁻¹·span(vᵣ₊₁…vₙ): they are orthogonal.
struct Subspaces {
    row: Matrix,
    null: Matrix,
}

fn subspaces(jacobian: &Matrix, rank_tolerance: f64) -> Option<Subspaces> {
    let d = decompose(jacobian, rank_tolerance)?;
    let n = jacobian.ncols();
    let mut row = d.v.columns(0, d.rank).into_owned();
    let mut null = d.v.columns(d.rank, n - d.rank).into_owned();
    for (j, s) in d.scales.iter().enumerate() {
        row.row_mut(j).scale_mut(*s);
        null.row_mut(j).unscale_mut(*s);
    }
    Some(Subspaces {
        row: orthonormal(row)?,
        null: orthonormal(null)?,
    })
}

/// The rows (k×n) brought to reduced row echelon form with partial pivoting, pivots
/// scanned column by column; a column whose remaining entries are all ≤ 1e-9 (the
/// rows are orthonormal, so entries are at most 1) is taken as zero.
fn reduced_row_echelon(mut b: Matrix) -> Matrix {
    let (k, n) = b.shape();
    let mut row = 0;
    for col in 0..n {
        if row == k {
            break;
        }
        let (pivot_row, largest) = (row..k)
            .map(|i| (i, b[(i, col)].abs()))
            .fold((row, -1.0), |best, x| if x.1 > best.1 { x } else { best });
        if largest <= 1e-9 {
            continue;
        }
        b.swap_rows(row, pivot_row);
        let pivot = b[(row, col)];
        b.row_mut(row).unscale_mut(pivot);
        for i in (0..k).filter(|&i| i != row) {
            let f = b[(i, col)];
            if f != 0.0 {
                for j in 0..n {
                    b[(i, j)] -= f * b[(row, j)];
                }
                b[(i, col)] = 0.0;
            }
        }
        row += 1;
    }
    b
}

/// Analyse the identifiability of the parameters from the Jacobian J (m×n) with
/// relative rank tolerance `rank_tolerance` ([`DEFAULT_RANK_TOLERANCE`] unless there
/// is a reason): rank, singular values, condition number, observability indices and
/// the unidentifiable directions, as defined in the module doc.
///
/// A J with non-finite entries gives rank 0 and NaN singular values and indices.
///
/// # Panics
/// If `names.len()` is not the number of columns of J (a programming error).
///
/// # Example
/// ```
/// use mrrcal_solvers::identifiability::{analyze, DEFAULT_RANK_TOLERANCE};
/// use mrrcal_solvers::problem::Matrix;
/// // Only the sum a + b is seen.
/// let j = Matrix::from_row_slice(2, 2, &[1.0, 1.0, 2.0, 2.0]);
/// let names = vec!["a".to_string(), "b".to_string()];
/// let id = analyze(&j, &names, DEFAULT_RANK_TOLERANCE);
/// assert_eq!(id.rank, 1);
/// assert_eq!(id.unidentifiable[0].to_string(), "a − b");
/// ```
pub fn analyze(jacobian: &Matrix, names: &[String], rank_tolerance: f64) -> Identifiability {
    let (m, n) = jacobian.shape();
    assert_eq!(
        names.len(),
        n,
        "analyze: {} names for {n} parameters",
        names.len()
    );
    let Some(d) = decompose(jacobian, rank_tolerance) else {
        return Identifiability {
            num_params: n,
            num_rows: m,
            rank: 0,
            rank_tolerance,
            singular_values: vec![f64::NAN; n],
            condition_number: f64::NAN,
            observability: Observability {
                o1: f64::NAN,
                o2: f64::NAN,
                o3: f64::NAN,
                o4: f64::NAN,
            },
            unidentifiable: Vec::new(),
            column_scales: column_scales(jacobian),
            names: names.to_vec(),
            singular_vectors: Vec::new(),
        };
    };
    let r = d.rank;
    let sigma = &d.singular_values;
    let (observability, condition_number) = if r == 0 {
        (
            Observability {
                o1: 0.0,
                o2: 0.0,
                o3: 0.0,
                o4: 0.0,
            },
            f64::INFINITY,
        )
    } else {
        let (largest, smallest) = (sigma[0], sigma[r - 1]);
        let geometric_mean = (sigma[..r].iter().map(|s| s.ln()).sum::<f64>() / r as f64).exp();
        (
            Observability {
                o1: geometric_mean / (m as f64).sqrt(),
                o2: smallest / largest,
                o3: smallest,
                o4: smallest * smallest / largest,
            },
            largest / smallest,
        )
    };
    let null_rows = d.v.columns(r, n - r).transpose();
    let echelon = reduced_row_echelon(null_rows);
    let unidentifiable = echelon
        .row_iter()
        .map(|y| {
            let x: Vec<f64> = y.iter().zip(&d.scales).map(|(y, s)| y / s).collect();
            let largest = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            Combination {
                terms: names
                    .iter()
                    .zip(&x)
                    .map(|(name, v)| (name.clone(), v / largest))
                    .filter(|(_, c)| c.abs() >= COEFFICIENT_CUTOFF)
                    .collect(),
            }
        })
        .collect();
    Identifiability {
        num_params: n,
        num_rows: m,
        rank: r,
        rank_tolerance,
        singular_values: sigma.clone(),
        condition_number,
        observability,
        unidentifiable,
        column_scales: d.scales,
        names: names.to_vec(),
        singular_vectors: d.v.column_iter().map(|c| c.iter().copied().collect()).collect(),
    }
}

/// The orthogonal projector P = V_r V_rᵀ (n×n, unscaled parameters) onto the row space
/// of J, the complement of its null space, with the rank decided on the column-scaled
/// J: for an estimate x, ‖P(x − x_true)‖ is the part of the parameter error the data
/// can see (the rest, in the null space, changes no residual to first order).
/// All NaN if J is not finite.
pub fn row_space_projector(jacobian: &Matrix, rank_tolerance: f64) -> Matrix {
    let n = jacobian.ncols();
    match subspaces(jacobian, rank_tolerance) {
        Some(s) => &s.row * s.row.transpose(),
        None => Matrix::from_element(n, n, f64::NAN),
    }
}

/// The Cramér–Rao covariance Cov = (Jᵀ diag(σₖ⁻²) J)⁺ of the parameters for residual
/// rows with independent Gaussian noise of standard deviations `row_sigma` (one per
/// row), the Moore–Penrose pseudo-inverse with the rank decided on the column-scaled
/// weighted Jacobian (Cov = Q (QᵀJᵀWJQ)⁻¹ Qᵀ, Q an orthonormal basis of the row space).
///
/// A row with σₖ = 0 is exact: with a zero J row it carries nothing (a residual
/// weighted by 0) and is skipped; otherwise Cov is the limit σₖ → 0, the covariance
/// of the estimate constrained to satisfy the exact rows, N (Nᵀ JₛᵀWₛJₛ N)⁺ Nᵀ with N
/// an orthonormal basis of the exact rows' null space (all rows exact: Cov = 0).
/// Negative or non-finite σ, or a non-finite J, give an all-NaN matrix.
///
/// # Panics
/// If `row_sigma.len()` is not the number of rows of J (a programming error).
pub fn covariance(jacobian: &Matrix, row_sigma: &[f64], rank_tolerance: f64) -> Matrix {
    let (m, n) = jacobian.shape();
    assert_eq!(
        row_sigma.len(),
        m,
        "covariance: {} noise values for {m} rows",
        row_sigma.len()
    );
    let nan = Matrix::from_element(n, n, f64::NAN);
    if row_sigma.iter().any(|s| !s.is_finite() || *s < 0.0) {
        return nan;
    }
    let zero_row = |k: usize| jacobian.row(k).iter().all(|v| *v == 0.0);
    let exact: Vec<usize> = (0..m).filter(|&k| row_sigma[k] == 0.0 && !zero_row(k)).collect();
    let noisy: Vec<usize> = (0..m).filter(|&k| row_sigma[k] > 0.0).collect();
    let constraint = if exact.is_empty() {
        Matrix::identity(n, n)
    } else {
        match subspaces(&jacobian.select_rows(&exact), rank_tolerance) {
            Some(s) => s.null,
            None => return nan,
        }
    };
    if constraint.ncols() == 0 || noisy.is_empty() {
        return Matrix::zeros(n, n);
    }
    let mut weighted = jacobian.select_rows(&noisy) * &constraint;
    for (i, &k) in noisy.iter().enumerate() {
        weighted.row_mut(i).unscale_mut(row_sigma[k]);
    }
    let Some(row_space) = subspaces(&weighted, rank_tolerance).map(|s| s.row) else {
        return nan;
    };
    if row_space.ncols() == 0 {
        return Matrix::zeros(n, n);
    }
    let Some(reduced) = svd(&weighted * &row_space) else {
        return nan;
    };
    // (BᵀB)⁺ = Q V Σ⁻² Vᵀ Qᵀ = G Gᵀ with B Q = U Σ Vᵀ, G = Q V Σ⁻¹.
    let mut g = &constraint * &row_space * &reduced.v;
    for (i, s) in reduced.singular_values.iter().enumerate() {
        g.column_mut(i).unscale_mut(*s);
    }
    &g * g.transpose()
}

/// Columns kept by QR with column pivoting ([`crate::linalg::pivoted_qr`]) on the
/// column-scaled J: the first r pivots, r the numerical rank, in ascending order. They
/// are a well-conditioned set of parameters of full rank that the data identify; the
/// others can be fixed (at their nominal values) without losing any fit, since each is
/// a combination of the kept ones as far as the data can tell (Golub, Klema & Stewart
/// 1976; Hollerbach & Wampler 1996). Ties go to the earlier parameter. Empty if J is
/// not finite.
pub fn select_identifiable(jacobian: &Matrix, rank_tolerance: f64) -> Vec<usize> {
    let Some(d) = decompose(jacobian, rank_tolerance) else {
        return Vec::new();
    };
    let mut kept = pivoted_qr(scaled(jacobian).0).permutation;
    kept.truncate(d.rank);
    kept.sort_unstable();
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("x{i}")).collect()
    }

    fn random(m: usize, n: usize, seed: u64) -> Matrix {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Matrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0))
    }

    /// 40×6 with c₄ = c₀ + c₁ and c₅ = 2c₂: null space span{(1, 1, 0, 0, −1, 0), (0, 0, 2, 0, 0, −1)}.
    fn dependent() -> Matrix {
        let mut j = random(40, 6, 7);
        let c4 = j.column(0) + j.column(1);
        let c5 = j.column(2) * 2.0;
        j.set_column(4, &c4);
        j.set_column(5, &c5);
        j
    }

    fn as_vector(c: &Combination, names: &[String]) -> nalgebra::DVector<f64> {
        let mut x = nalgebra::DVector::zeros(names.len());
        for (name, v) in &c.terms {
            x[names.iter().position(|n| n == name).expect("a known name")] = *v;
        }
        x
    }

    #[test]
    fn known_null_space_is_found_sparse_and_named() {
        let j = dependent();
        let id = analyze(&j, &names(6), DEFAULT_RANK_TOLERANCE);
        assert_eq!((id.rank, id.num_params, id.num_rows), (4, 6, 40));
        assert_eq!(id.unidentifiable.len(), 2);
        assert_eq!(id.unidentifiable[0].to_string(), "x0 + x1 − x4");
        assert_eq!(id.unidentifiable[1].to_string(), "x2 − 0.5·x5");
        for c in &id.unidentifiable {
            let x = as_vector(c, &id.names);
            assert!(
                (&j * &x).norm() < 1e-12 * x.norm() * j.norm(),
                "J·v = {}",
                (&j * &x).norm()
            );
        }
        assert!(id.singular_values[4] < 1e-14 && id.singular_values[3] > 1e-2);
        assert!((id.condition_number - id.singular_values[0] / id.singular_values[3]).abs() < 1e-12);
    }

    #[test]
    fn column_units_do_not_matter() {
        let j = dependent();
        let mut scaled = j.clone();
        scaled.column_mut(2).scale_mut(1e6);
        let (a, b) = (analyze(&j, &names(6), 1e-8), analyze(&scaled, &names(6), 1e-8));
        assert_eq!(a.rank, b.rank);
        for (x, y) in a.singular_values.iter().zip(&b.singular_values).take(4) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        // x₂ is now in units a million times larger: its coefficient shrinks by 1e6.
        let c = &b.unidentifiable[1];
        assert_eq!(c.terms[0].0, "x2");
        assert!((c.terms[1].1 / c.terms[0].1 + 0.5e6).abs() < 1e-3, "{c}");
        assert_eq!(
            select_identifiable(&j, 1e-8).len(),
            select_identifiable(&scaled, 1e-8).len()
        );
    }

    #[test]
    fn observability_indices_of_two_unit_columns_at_60_degrees() {
        // Unit columns at angle θ: σ² = 1 ± cos θ.
        let t = 60f64.to_radians();
        let j = Matrix::from_row_slice(2, 2, &[1.0, t.cos(), 0.0, t.sin()]);
        let id = analyze(&j, &names(2), DEFAULT_RANK_TOLERANCE);
        let (s1, s2) = ((1.0 + t.cos()).sqrt(), (1.0 - t.cos()).sqrt());
        let o = id.observability;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-14;
        assert!(close(id.singular_values[0], s1) && close(id.singular_values[1], s2));
        assert!(close(o.o1, (s1 * s2).sqrt() / 2f64.sqrt()), "{}", o.o1);
        assert!(close(o.o2, s2 / s1) && close(o.o3, s2) && close(o.o4, s2 * s2 / s1));
        assert!(close(id.condition_number, s1 / s2));
    }

    #[test]
    fn covariance_is_the_inverse_normal_matrix_when_full_rank() {
        let j = random(30, 5, 11);
        let sigma = 3e-3;
        let cov = covariance(&j, &vec![sigma; 30], DEFAULT_RANK_TOLERANCE);
        let reference = (j.transpose() * &j).try_inverse().expect("invertible") * (sigma * sigma);
        assert!(
            (&cov - &reference).amax() < 1e-12 * reference.amax(),
            "{}",
            (&cov - &reference).amax()
        );
        // Per-row noise: (Jᵀ W J)⁻¹ with W = diag(σ⁻²).
        let row_sigma: Vec<f64> = (0..30).map(|k| if k % 3 == 0 { 1e-2 } else { 1e-4 }).collect();
        let w = Matrix::from_diagonal(&nalgebra::DVector::from_iterator(
            30,
            row_sigma.iter().map(|s| s.powi(-2)),
        ));
        let reference = (j.transpose() * w * &j).try_inverse().expect("invertible");
        let cov = covariance(&j, &row_sigma, DEFAULT_RANK_TOLERANCE);
        assert!((&cov - &reference).amax() < 1e-10 * reference.amax());
        // One σ for all rows: the std of singular direction i is σ/σᵢ.
        let id = analyze(&j, &names(5), DEFAULT_RANK_TOLERANCE);
        let cov = covariance(&j, &vec![sigma; 30], DEFAULT_RANK_TOLERANCE);
        for (std, s) in id.singular_direction_std(&cov).iter().zip(&id.singular_values) {
            assert!((std / (sigma / s) - 1.0).abs() < 1e-10);
        }
    }

    #[test]
    fn covariance_of_a_rank_deficient_jacobian_is_the_moore_penrose_inverse() {
        let j = dependent();
        let sigma: Vec<f64> = (0..40).map(|k| 1e-3 * (1.0 + (k % 4) as f64)).collect();
        let w = Matrix::from_diagonal(&nalgebra::DVector::from_iterator(
            40,
            sigma.iter().map(|s| s.powi(-2)),
        ));
        let m = j.transpose() * w * &j;
        let c = covariance(&j, &sigma, DEFAULT_RANK_TOLERANCE);
        // The four Penrose conditions for a symmetric M.
        let scale = c.amax();
        assert!((&c * &m * &c - &c).amax() < 1e-9 * scale);
        assert!((&m * &c * &m - &m).amax() < 1e-9 * m.amax());
        assert!((&m * &c - (&m * &c).transpose()).amax() < 1e-9);
        assert!((&c - c.transpose()).amax() < 1e-12 * scale);
    }

    #[test]
    fn exact_rows_are_the_limit_of_vanishing_noise() {
        let j = random(20, 4, 5);
        let mut sigma = vec![1e-3; 20];
        let mut tiny = sigma.clone();
        for k in [0, 7, 13] {
            sigma[k] = 0.0;
            tiny[k] = 1e-11;
        }
        let exact = covariance(&j, &sigma, DEFAULT_RANK_TOLERANCE);
        let limit = covariance(&j, &tiny, DEFAULT_RANK_TOLERANCE);
        assert!(
            (&exact - &limit).amax() < 1e-6 * limit.amax(),
            "{}",
            (&exact - &limit).amax()
        );
        assert_eq!(
            covariance(&j, &[0.0; 20], DEFAULT_RANK_TOLERANCE),
            Matrix::zeros(4, 4)
        );
        // A zero row weighted by 0 carries nothing and changes nothing.
        let mut with_zero_row = j.clone().insert_row(3, 0.0);
        with_zero_row[(3, 0)] = 0.0;
        let mut sigma_zero = vec![1e-3; 21];
        sigma_zero[3] = 0.0;
        let plain = covariance(&j, &[1e-3; 20], DEFAULT_RANK_TOLERANCE);
        assert!(
            (covariance(&with_zero_row, &sigma_zero, DEFAULT_RANK_TOLERANCE) - &plain).amax()
                < 1e-12 * plain.amax()
        );
        assert!(covariance(&j, &[-1.0; 20], DEFAULT_RANK_TOLERANCE)[(0, 0)].is_nan());
    }

    #[test]
    fn projector_is_the_orthogonal_projector_on_the_row_space() {
        let j = dependent();
        let p = row_space_projector(&j, DEFAULT_RANK_TOLERANCE);
        assert!((&p * &p - &p).amax() < 1e-13 && (&p - p.transpose()).amax() < 1e-13);
        assert!((p.trace() - 4.0).abs() < 1e-12);
        let id = analyze(&j, &names(6), DEFAULT_RANK_TOLERANCE);
        for c in &id.unidentifiable {
            assert!((&p * as_vector(c, &id.names)).norm() < 1e-12);
        }
        // Every row of J is seen in full.
        for row in j.row_iter() {
            let r = row.transpose();
            assert!((&p * &r - &r).norm() < 1e-12 * r.norm());
        }
    }

    #[test]
    fn selected_columns_have_full_rank() {
        let j = dependent();
        let kept = select_identifiable(&j, DEFAULT_RANK_TOLERANCE);
        assert_eq!(kept.len(), 4);
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
        let sub = j.select_columns(&kept);
        assert_eq!(analyze(&sub, &names(4), DEFAULT_RANK_TOLERANCE).rank, 4);
        // c₅ = 2c₂ cannot both be kept, nor all of c₀, c₁, c₄.
        assert!(!(kept.contains(&2) && kept.contains(&5)));
        assert!(![0, 1, 4].iter().all(|c| kept.contains(c)));
    }

    #[test]
    fn wide_zero_and_non_finite_jacobians() {
        let wide = random(2, 4, 3);
        let id = analyze(&wide, &names(4), DEFAULT_RANK_TOLERANCE);
        assert_eq!(
            (id.rank, id.singular_values.len(), id.unidentifiable.len()),
            (2, 4, 2)
        );
        assert_eq!(id.singular_values[2..], [0.0, 0.0]);
        let zero = analyze(&Matrix::zeros(3, 2), &names(2), DEFAULT_RANK_TOLERANCE);
        assert_eq!(zero.rank, 0);
        assert_eq!(
            zero.unidentifiable
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>(),
            ["x0", "x1"]
        );
        let mut bad = random(3, 2, 1);
        bad[(0, 0)] = f64::INFINITY;
        let id = analyze(&bad, &names(2), DEFAULT_RANK_TOLERANCE);
        assert!(id.rank == 0 && id.singular_values[0].is_nan());
        assert!(row_space_projector(&bad, DEFAULT_RANK_TOLERANCE)[(0, 0)].is_nan());
        assert!(select_identifiable(&bad, DEFAULT_RANK_TOLERANCE).is_empty());
    }

    #[test]
    fn a_round_off_column_is_not_an_identifiable_parameter() {
        let mut j = random(20, 3, 9);
        let noise = random(20, 1, 10) * 1e-17;
        j.set_column(2, &noise.column(0));
        let id = analyze(&j, &names(3), DEFAULT_RANK_TOLERANCE);
        assert_eq!(id.rank, 2);
        assert_eq!(id.unidentifiable[0].to_string(), "x2");
    }

    #[test]
    fn coefficients_print_to_three_significant_digits() {
        let c = Combination {
            terms: vec![
                ("a".into(), 0.6180339),
                ("b".into(), -1.0),
                ("c".into(), 12.3456),
                ("d".into(), 2e-5),
            ],
        };
        assert_eq!(c.to_string(), "0.618·a − b + 12.3·c + 2.00e-5·d");
        let negative_first = Combination {
            terms: vec![("m1.dy".into(), -0.5), ("m1.ds".into(), 1.0)],
        };
        assert_eq!(negative_first.to_string(), "−0.5·m1.dy + m1.ds");
        assert_eq!(Combination { terms: vec![] }.to_string(), "0");
    }

    #[test]
    fn echelon_form_of_an_orthonormal_basis_is_sparse() {
        // span{(1, 1, 0, 0), (0, 0, 1, 1)} given by a rotated orthonormal basis.
        let (a, b) = (0.6, 0.8);
        let h = 0.5f64.sqrt();
        let rows = Matrix::from_row_slice(2, 4, &[a * h, a * h, b * h, b * h, -b * h, -b * h, a * h, a * h]);
        let e = reduced_row_echelon(rows);
        let want = Matrix::from_row_slice(2, 4, &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
        assert!((e - want).amax() < 1e-15);
    }
}
