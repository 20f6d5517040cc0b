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

use crate::linalg::Decomposition;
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
    /// vᵢᵀ(D x), i < r, under the covariance G Gᵀ (G from [`covariance_factor`]):
    /// ‖Gᵀc‖ with c from [`Self::singular_direction_coefficients`], all r at once in
    /// O(n·r·k). With one noise σ on every row (and J the Jacobian analysed) it is σ/σᵢ.
    pub fn singular_direction_std(&self, covariance_factor: &Matrix) -> Vec<f64> {
        let n = self.num_params;
        let c = Matrix::from_fn(n, self.rank, |j, i| {
            self.singular_vectors[i][j] * self.column_scales[j]
        });
        (covariance_factor.transpose() * c)
            .column_iter()
            .map(|x| x.norm())
            .collect()
    }
}

pub use crate::linalg::{column_scales, NEGLIGIBLE_COLUMN};

/// A basis B = D⁻¹[v₁ … vᵣ] (n×r, unscaled parameters) of the directions J can see
/// ([`Decomposition::identifiable_basis`]), the rank r decided on the column-scaled J
/// as in [`analyze`]. `None` if J is not finite or its SVD does not converge.
pub fn identifiable_basis(jacobian: &Matrix, rank_tolerance: f64) -> Option<Matrix> {
    Decomposition::of(jacobian, rank_tolerance).map(|d| d.identifiable_basis())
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
/// the unidentifiable directions, as defined in the module doc. A caller that needs
/// more from the same J (covariance, a selection) factors it once with
/// [`Decomposition::of`] and calls [`Identifiability::of`].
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
    match Decomposition::of(jacobian, rank_tolerance) {
        Some(d) => Identifiability::of(&d, names),
        None => Identifiability {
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
        },
    }
}

impl Identifiability {
    /// The analysis of [`analyze`] from a decomposition of J.
    ///
    /// # Panics
    /// If `names.len()` is not the number of columns of J (a programming error).
    pub fn of(d: &Decomposition, names: &[String]) -> Identifiability {
        let (m, n, r) = (d.num_rows(), d.num_params(), d.rank());
        assert_eq!(
            names.len(),
            n,
            "Identifiability::of: {} names for {n} parameters",
            names.len()
        );
        let sigma = d.singular_values();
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
        let v = d.right_singular_vectors();
        let scales = d.column_scales();
        let echelon = reduced_row_echelon(v.columns(r, n - r).transpose());
        let unidentifiable = echelon
            .row_iter()
            .map(|y| {
                let x: Vec<f64> = y.iter().zip(scales).map(|(y, s)| y / s).collect();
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
            rank_tolerance: d.tolerance(),
            singular_values: sigma.to_vec(),
            condition_number,
            observability,
            unidentifiable,
            column_scales: scales.to_vec(),
            names: names.to_vec(),
            singular_vectors: v.column_iter().map(|c| c.iter().copied().collect()).collect(),
        }
    }
}

/// The orthogonal projector P = Q Qᵀ (n×n, unscaled parameters) onto the row space
/// of J ([`Decomposition::row_space_basis`]), the complement of its null space, with
/// the rank decided on the column-scaled J: for an estimate x, ‖P(x − x_true)‖ is the
/// part of the parameter error the data can see (the rest, in the null space, changes
/// no residual to first order). All NaN if J is not finite.
pub fn row_space_projector(jacobian: &Matrix, rank_tolerance: f64) -> Matrix {
    let n = jacobian.ncols();
    match Decomposition::of(jacobian, rank_tolerance) {
        Some(d) => {
            let q = d.row_space_basis();
            &q * q.transpose()
        }
        None => Matrix::from_element(n, n, f64::NAN),
    }
}

/// The Cramér–Rao covariance Cov = (Jᵀ diag(σₖ⁻²) J)⁺ of the parameters for residual
/// rows with independent Gaussian noise of standard deviations `row_sigma` (one per
/// row), the Moore–Penrose pseudo-inverse with the rank decided on the column-scaled
/// weighted Jacobian: G Gᵀ with G from [`covariance_factor`].
///
/// # Panics
/// If `row_sigma.len()` is not the number of rows of J (a programming error).
pub fn covariance(jacobian: &Matrix, row_sigma: &[f64], rank_tolerance: f64) -> Matrix {
    let n = jacobian.ncols();
    match covariance_factor(jacobian, row_sigma, rank_tolerance) {
        Some(g) => &g * g.transpose(),
        None => Matrix::from_element(n, n, f64::NAN),
    }
}

/// G (n×k) with G Gᵀ the Cramér–Rao covariance [`covariance`]: with W = diag(σₖ⁻²),
/// G is [`Decomposition::covariance_factor`] of W^½ J, whose G Gᵀ is
/// Q (QᵀJᵀWJQ)⁻¹ Qᵀ, Q an orthonormal basis of the row space. A variance cᵀ Cov c is
/// ‖Gᵀc‖², O(nk) without forming Cov.
///
/// A row with σₖ = 0 is exact: with a zero J row it carries nothing (a residual
/// weighted by 0) and is skipped; otherwise Cov is the limit σₖ → 0, the covariance
/// of the estimate constrained to satisfy the exact rows, N (Nᵀ JₛᵀWₛJₛ N)⁺ Nᵀ with N
/// an orthonormal basis of the exact rows' null space (all rows exact: Cov = 0, G n×0).
/// Negative or non-finite σ, or a non-finite J, give `None`.
///
/// # Panics
/// If `row_sigma.len()` is not the number of rows of J (a programming error).
pub fn covariance_factor(jacobian: &Matrix, row_sigma: &[f64], rank_tolerance: f64) -> Option<Matrix> {
    let (m, n) = jacobian.shape();
    assert_eq!(
        row_sigma.len(),
        m,
        "covariance: {} noise values for {m} rows",
        row_sigma.len()
    );
    if row_sigma.iter().any(|s| !s.is_finite() || *s < 0.0) {
        return None;
    }
    let zero_row = |k: usize| jacobian.row(k).iter().all(|v| *v == 0.0);
    let exact: Vec<usize> = (0..m).filter(|&k| row_sigma[k] == 0.0 && !zero_row(k)).collect();
    let noisy: Vec<usize> = (0..m).filter(|&k| row_sigma[k] > 0.0).collect();
    let weighted_rows = |rows: Matrix| {
        let mut w = rows;
        for (i, &k) in noisy.iter().enumerate() {
            w.row_mut(i).unscale_mut(row_sigma[k]);
        }
        w
    };
    if exact.is_empty() {
        if noisy.is_empty() {
            return Some(Matrix::zeros(n, 0));
        }
        let weighted = weighted_rows(jacobian.select_rows(&noisy));
        return Decomposition::of(&weighted, rank_tolerance).map(|d| d.covariance_factor());
    }
    let constraint = Decomposition::of(&jacobian.select_rows(&exact), rank_tolerance)?.null_space_basis();
    if constraint.ncols() == 0 || noisy.is_empty() {
        return Some(Matrix::zeros(n, 0));
    }
    let weighted = weighted_rows(jacobian.select_rows(&noisy) * &constraint);
    Decomposition::of(&weighted, rank_tolerance).map(|d| constraint * d.covariance_factor())
}

/// Why a parameter was left out of a [`Selection`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum DropReason {
    /// Its column of J is zero or negligible ([`NEGLIGIBLE_COLUMN`]): changing it
    /// changes no measured quantity.
    Invisible,
    /// Its column is (as far as the data tell) the combination Σ cᵢ·Jᵢ of the kept
    /// columns i given here — (kept column, cᵢ) in unscaled parameters, the terms of
    /// largest effect |cᵢ|·‖Jᵢ‖ first, at most [`REDUNDANCY_TERMS`] of them and none
    /// below [`REDUNDANCY_CUTOFF`] of the largest: a change δ of this parameter has the
    /// effect of the changes cᵢδ of those.
    RedundantWith(Vec<(usize, f64)>),
}

/// Most terms listed in a [`DropReason::RedundantWith`].
pub const REDUNDANCY_TERMS: usize = 4;

/// Terms of a [`DropReason::RedundantWith`] whose effect is below this fraction of the
/// largest term's are not listed.
pub const REDUNDANCY_CUTOFF: f64 = 1e-3;

/// A parameter left out of a [`Selection`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dropped {
    /// Its column of J.
    pub column: usize,
    /// Why.
    pub reason: DropReason,
    /// The part of its unit-scaled column that the kept columns do not explain, ‖·‖
    /// of the least-squares residual (0 for an exact redundancy; at most about the rank
    /// tolerance times σ₁ unless the kept set reached the rank first).
    pub unexplained: f64,
}

/// The parameters to keep free, and why each other one is fixed ([`select_identifiable`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Selection {
    /// Kept columns, ascending: a set of full rank.
    pub kept: Vec<usize>,
    /// The others, ascending by column.
    pub dropped: Vec<Dropped>,
}

/// The columns to keep free: a well-conditioned set of r = rank(J) columns of full rank
/// that the data identify, chosen by Householder QR with column pivoting (Businger &
/// Golub 1965; Golub, Klema & Stewart 1976) on the column-scaled J, in preference
/// order: `priority[j]` (lower kept first; `None`: all equal) ranks the columns, and
/// the pivots are taken class by class — within a class the column of largest norm
/// orthogonal to those kept so far, while that norm exceeds τ·σ₁ (the rank decision
/// of [`analyze`]) — until r are kept. So a redundant parameter of a preferred class
/// is kept and the one it duplicates in a later class dropped (Hollerbach & Wampler
/// 1996 fix such parameters at nominal). Ties (norms within a relative 1e-10, e.g.
/// unit columns) go to the lower column index. Each dropped column says whether it is
/// invisible or redundant with which kept ones ([`DropReason`]).
///
/// The QR runs on the factor R of [`Decomposition`] (k×n, k = min(m, n)), which has
/// the column geometry of Js, so the work is O(k n r) whatever m.
///
/// `None` if J is not finite.
///
/// # Panics
/// If `priority` does not have one entry per column (a programming error).
pub fn select_identifiable(
    jacobian: &Matrix,
    rank_tolerance: f64,
    priority: Option<&[usize]>,
) -> Option<Selection> {
    Decomposition::of(jacobian, rank_tolerance).map(|d| select(&d, priority))
}

/// [`select_identifiable`] on a decomposition.
///
/// # Panics
/// If `priority` does not have one entry per column (a programming error).
pub fn select(d: &Decomposition, priority: Option<&[usize]>) -> Selection {
    let n = d.num_params();
    let equal = vec![0; n];
    let priority = priority.unwrap_or(&equal);
    assert_eq!(
        priority.len(),
        n,
        "select: {} priorities for {n} columns",
        priority.len()
    );
    let mut w = d.r_factor().clone();
    let k = w.nrows();
    let target = d.rank().min(k);
    let threshold = d.tolerance() * d.singular_values().first().copied().unwrap_or(0.0);
    // order[t]: the column of J at position t of W; the first `kept` are the pivots.
    let mut order: Vec<usize> = (0..n).collect();
    let mut kept = 0;
    let mut classes: Vec<usize> = priority.to_vec();
    classes.sort_unstable();
    classes.dedup();
    'classes: for class in classes {
        while kept < target {
            let norms: Vec<(usize, f64)> = (kept..n)
                .filter(|&t| priority[order[t]] == class)
                .map(|t| (t, w.column(t).rows(kept, k - kept).norm()))
                .collect();
            let largest = norms.iter().map(|x| x.1).fold(0.0, f64::max);
            if largest <= threshold {
                continue 'classes;
            }
            let pick = norms
                .iter()
                .filter(|x| x.1 >= largest * (1.0 - 1e-10))
                .min_by_key(|x| order[x.0])
                .map(|x| x.0)
                .expect("the largest is a candidate");
            w.swap_columns(kept, pick);
            order.swap(kept, pick);
            reflect(&mut w, kept);
            kept += 1;
        }
        break;
    }
    // Kept columns in pivot order: T (kept×kept, upper triangular); a dropped column's
    // first `kept` entries b give its least-squares combination T⁻¹b of them.
    let t = w.view((0, 0), (kept, kept)).into_owned();
    let mut combinations = w.view((0, kept), (kept, n - kept)).into_owned();
    t.solve_upper_triangular_mut(&mut combinations);
    let scales = d.column_scales();
    let mut dropped: Vec<Dropped> = (kept..n)
        .map(|t_pos| {
            let column = order[t_pos];
            let unexplained = w.column(t_pos).rows(kept, k - kept).norm();
            let reason = if d.is_negligible(column) {
                DropReason::Invisible
            } else {
                let c = combinations.column(t_pos - kept);
                let mut terms: Vec<(usize, f64)> = (0..kept).map(|i| (i, c[i])).collect();
                terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
                let largest = terms.first().map_or(0.0, |x| x.1.abs());
                DropReason::RedundantWith(
                    terms
                        .into_iter()
                        .take(REDUNDANCY_TERMS)
                        .filter(|x| x.1.abs() > REDUNDANCY_CUTOFF * largest && x.1 != 0.0)
                        // Js_j = Σ cᵢ Js_i, Js = J D⁻¹: J_j = Σ cᵢ (d_j / d_i) J_i.
                        .map(|(i, ci)| (order[i], ci * scales[column] / scales[order[i]]))
                        .collect(),
                )
            };
            Dropped {
                column,
                reason,
                unexplained,
            }
        })
        .collect();
    dropped.sort_by_key(|x| x.column);
    let mut kept: Vec<usize> = order[..kept].to_vec();
    kept.sort_unstable();
    Selection { kept, dropped }
}

/// The Householder reflection H = I − 2wwᵀ/(wᵀw) (Golub & Van Loan Alg. 5.1.1) taking
/// w[k.., k] to ∓‖·‖e₁, applied to columns k.. of w.
fn reflect(w: &mut Matrix, k: usize) {
    let (m, n) = w.shape();
    let mut v = w.column(k).rows(k, m - k).into_owned();
    let norm = v.norm();
    if norm == 0.0 {
        return;
    }
    let alpha = if v[0] >= 0.0 { -norm } else { norm };
    v[0] -= alpha;
    let vv = v.norm_squared();
    for j in k..n {
        let mut column = w.column_mut(j);
        let mut below = column.rows_mut(k, m - k);
        let f = 2.0 * v.dot(&below) / vv;
        below.axpy(-f, &v, 1.0);
    }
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
            select_identifiable(&j, 1e-8, None).map(|s| s.kept),
            select_identifiable(&scaled, 1e-8, None).map(|s| s.kept)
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
        let g = covariance_factor(&j, &vec![sigma; 30], DEFAULT_RANK_TOLERANCE).expect("finite");
        for (std, s) in id.singular_direction_std(&g).iter().zip(&id.singular_values) {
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
        let kept = select_identifiable(&j, DEFAULT_RANK_TOLERANCE, None)
            .expect("finite")
            .kept;
        assert_eq!(kept.len(), 4);
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
        let sub = j.select_columns(&kept);
        assert_eq!(analyze(&sub, &names(4), DEFAULT_RANK_TOLERANCE).rank, 4);
        // c₅ = 2c₂ cannot both be kept, nor all of c₀, c₁, c₄.
        assert!(!(kept.contains(&2) && kept.contains(&5)));
        assert!(![0, 1, 4].iter().all(|c| kept.contains(c)));
    }

    /// Columns a, b, c = 2a − b, d = a (a duplicate), z = 0 and e independent.
    fn redundant() -> Matrix {
        let mut j = random(30, 6, 21);
        let (a, b) = (j.column(0).into_owned(), j.column(1).into_owned());
        j.set_column(2, &(&a * 2.0 - &b));
        j.set_column(3, &a);
        j.set_column(4, &nalgebra::DVector::zeros(30));
        j
    }

    #[test]
    fn preference_order_decides_which_redundant_parameters_survive() {
        let j = redundant();
        let rank = analyze(&j, &names(6), DEFAULT_RANK_TOLERANCE).rank;
        assert_eq!(rank, 3);
        // No preference: the lowest columns of each equal-norm tie survive.
        let plain = select_identifiable(&j, DEFAULT_RANK_TOLERANCE, None).expect("finite");
        assert_eq!(plain.kept.len(), 3);
        // Prefer c, then d, then the rest: c and d (= a) survive, a and b are dropped.
        let priority = [2, 2, 0, 1, 2, 2];
        let s = select_identifiable(&j, DEFAULT_RANK_TOLERANCE, Some(&priority)).expect("finite");
        assert_eq!(s.kept, vec![2, 3, 5]);
        assert_eq!(
            s.dropped.iter().map(|d| d.column).collect::<Vec<_>>(),
            vec![0, 1, 4]
        );
        let reason = |column: usize| {
            &s.dropped
                .iter()
                .find(|d| d.column == column)
                .expect("dropped")
                .reason
        };
        // a is d itself; b = 2a − c = 2d − c.
        let close = |terms: &[(usize, f64)], want: &[(usize, f64)]| {
            terms.len() == want.len()
                && terms
                    .iter()
                    .zip(want)
                    .all(|(t, w)| t.0 == w.0 && (t.1 - w.1).abs() < 1e-10)
        };
        match reason(0) {
            DropReason::RedundantWith(terms) => assert!(close(terms, &[(3, 1.0)]), "{terms:?}"),
            other => panic!("a: {other:?}"),
        }
        match reason(1) {
            DropReason::RedundantWith(terms) => {
                let mut sorted = terms.clone();
                sorted.sort_by_key(|t| t.0);
                assert!(close(&sorted, &[(2, -1.0), (3, 2.0)]), "{terms:?}");
            }
            other => panic!("b: {other:?}"),
        }
        assert_eq!(reason(4), &DropReason::Invisible);
        assert!(s.dropped.iter().all(|d| d.unexplained < 1e-12));
        // The kept set has full rank, and units do not change the choice.
        assert_eq!(
            analyze(&j.select_columns(&s.kept), &names(3), DEFAULT_RANK_TOLERANCE).rank,
            3
        );
        let mut units = j.clone();
        units.column_mut(1).scale_mut(1e3);
        let t = select_identifiable(&units, DEFAULT_RANK_TOLERANCE, Some(&priority)).expect("finite");
        assert_eq!(t.kept, s.kept);
        // With b in mm its coefficient in b's own units is 1e3 times smaller on c… and the
        // same combination of columns.
        let b = t.dropped.iter().find(|d| d.column == 1).expect("dropped");
        if let DropReason::RedundantWith(terms) = &b.reason {
            let rebuilt = terms.iter().fold(nalgebra::DVector::zeros(30), |acc, (i, c)| {
                acc + units.column(*i) * *c
            });
            assert!((rebuilt - units.column(1)).norm() < 1e-9 * units.column(1).norm());
        } else {
            panic!("b is redundant");
        }
        // Preferring b over everything keeps b.
        let b_first =
            select_identifiable(&j, DEFAULT_RANK_TOLERANCE, Some(&[1, 0, 1, 1, 1, 1])).expect("finite");
        assert!(b_first.kept.contains(&1));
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
        assert!(select_identifiable(&bad, DEFAULT_RANK_TOLERANCE, None).is_none());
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
