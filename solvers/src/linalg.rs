//! Dense linear algebra for calibration Jacobians: tall (m ≫ n), rank-deficient or
//! nearly so (many of a modular robot's 6n error parameters cannot be told apart from
//! tip data).
//!
//! - [`Decomposition`]: the one factorisation of a Jacobian that every consumer shares
//!   (column scaling, Householder QR by faer, SVD of the n×n factor R): rank, singular
//!   values, identifiable subspace, covariance, least-squares solutions.
//! - [`svd`]: the singular value decomposition by one-sided Jacobi (Hestenes 1958),
//!   accurate where nalgebra's bidiagonal SVD is not (nalgebra issue #1172); the
//!   linear method's pseudo-inverse uses it.
//!
//! Why faer, with numbers: docs/performance.md.

use crate::problem::{Matrix, Vector};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::{householder, qr};
use faer::{Conj, Par};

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

/// Columns whose norm is at most this times the largest column norm are taken as
/// exactly zero. Such a column is the round-off of a parameter without effect (e.g. a
/// rotation about an axis through the only point measured: cross products of nearly
/// parallel vectors, ~1e-16 of the others); scaled to unit norm it would turn
/// round-off into a spurious identifiable direction. A real effect would need units
/// twelve orders of magnitude apart to be mistaken for one.
pub const NEGLIGIBLE_COLUMN: f64 = 1e-12;

/// Column scales D = ‖Jⱼ‖; 1 for a zero or negligible column ([`NEGLIGIBLE_COLUMN`]).
pub fn column_scales(jacobian: &Matrix) -> Vec<f64> {
    let negligible = negligible_columns(jacobian);
    jacobian
        .column_iter()
        .zip(negligible)
        .map(|(c, zero)| if zero { 1.0 } else { c.norm() })
        .collect()
}

/// Whether each column of J is zero or negligible ([`NEGLIGIBLE_COLUMN`]).
fn negligible_columns(jacobian: &Matrix) -> Vec<bool> {
    let norms: Vec<f64> = jacobian.column_iter().map(|c| c.norm()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    norms
        .iter()
        .map(|&d| !(d > NEGLIGIBLE_COLUMN * largest && d > 0.0))
        .collect()
}

/// faer runs single-threaded here. With rayon's threads its blocked QR and SVD split
/// the work by the number of threads, and the last bits of the results change with it
/// (measured: singular values differing by 1e-15 between 1 and 2 threads), so a run
/// would not be reproducible from one machine to another. The parallelism is where it
/// is bitwise safe: in the Jacobian's independent row blocks.
const PAR: Par = Par::Seq;

/// One factorisation of a Jacobian J (m×n) that every consumer shares: rank decisions,
/// the identifiable subspace, singular values, the Cramér–Rao covariance and
/// least-squares solutions.
///
/// The columns are scaled to unit norm, Js = J D⁻¹ with D = diag(‖Jⱼ‖) ([`column_scales`];
/// a negligible column is zero in Js), as in Hollerbach & Wampler (1996), so that
/// nothing depends on the parameters' units. Then Js = Q R by Householder QR (faer's
/// blocked QR, backward stable; Golub & Van Loan §5.2), Q kept as its Householder
/// vectors (the m×min(m, n) storage of J itself: no m×m or m×n orthogonal matrix is
/// formed), and the SVD of the small factor, R = U Σ Vᵀ (R is n×n for a tall J,
/// m×n for a wide one, never padded), so that Js = (Q U) Σ Vᵀ with a complete n×n V.
/// This is the R-bidiagonalisation of Chan (1982, "An improved algorithm for computing
/// the singular value decomposition", ACM TOMS 8(1)): O(mn² + n³) work, of which the
/// QR is most when m ≫ n. The numerical rank r counts the σᵢ > τ·σ₁.
#[derive(Debug, Clone)]
pub struct Decomposition {
    tolerance: f64,
    scales: Vec<f64>,
    negligible: Vec<bool>,
    /// Householder vectors of Q (m×k, unit lower trapezoidal) and faer's block coefficients.
    householder: faer::Mat<f64>,
    householder_coefficients: faer::Mat<f64>,
    /// R, k×n upper trapezoidal, k = min(m, n).
    r: Matrix,
    /// n singular values of Js, descending; those beyond k are 0.
    singular_values: Vec<f64>,
    /// Left singular vectors of R, k×k.
    u: Matrix,
    /// Right singular vectors of Js, n×n.
    v: Matrix,
    rank: usize,
}

impl Decomposition {
    /// Factor J with relative rank tolerance τ = `tolerance` (relative to σ₁ of Js).
    /// `None` if J is not finite or the SVD of R does not converge.
    pub fn of(jacobian: &Matrix, tolerance: f64) -> Option<Decomposition> {
        if jacobian.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let (m, n) = jacobian.shape();
        let k = m.min(n);
        let negligible = negligible_columns(jacobian);
        let scales = column_scales(jacobian);
        let mut factored = faer::Mat::<f64>::from_fn(m, n, |i, j| {
            if negligible[j] {
                0.0
            } else {
                jacobian[(i, j)] / scales[j]
            }
        });
        let coefficients = qr_in_place(&mut factored);
        let r = Matrix::from_fn(k, n, |i, j| if i <= j { factored[(i, j)] } else { 0.0 });
        let householder = faer::Mat::<f64>::from_fn(m, k, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Less => 0.0,
            std::cmp::Ordering::Equal => 1.0,
            std::cmp::Ordering::Greater => factored[(i, j)],
        });
        drop(factored);
        let (sigma, u, v) = if k == 0 {
            (Vec::new(), Matrix::zeros(0, 0), Matrix::identity(n, n))
        } else {
            full_svd(&r, PAR)?
        };
        let mut singular_values = sigma;
        singular_values.resize(n, 0.0);
        let cutoff = tolerance * singular_values.first().copied().unwrap_or(0.0);
        let rank = singular_values
            .iter()
            .take_while(|&&s| s > 0.0 && s > cutoff)
            .count();
        Some(Decomposition {
            tolerance,
            scales,
            negligible,
            householder,
            householder_coefficients: coefficients,
            r,
            singular_values,
            u,
            v,
            rank,
        })
    }

    /// Numerical rank r of Js.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The rank tolerance τ.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Rows m of J.
    pub fn num_rows(&self) -> usize {
        self.householder.nrows()
    }

    /// Columns n of J.
    pub fn num_params(&self) -> usize {
        self.scales.len()
    }

    /// The n singular values of Js, descending (for m < n the last n − m are 0).
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// The column scales D ([`column_scales`]).
    pub fn column_scales(&self) -> &[f64] {
        &self.scales
    }

    /// Whether column j of J is zero or negligible ([`NEGLIGIBLE_COLUMN`]): changing
    /// parameter j changes no residual.
    pub fn is_negligible(&self, j: usize) -> bool {
        self.negligible[j]
    }

    /// R (k×n, upper trapezoidal, k = min(m, n)): Js = Q R, so any subset of columns of
    /// Js has the lengths, angles and linear dependencies of the same columns of R.
    pub fn r_factor(&self) -> &Matrix {
        &self.r
    }

    /// The complete right singular vectors V (n×n) of Js, in the order of
    /// [`Self::singular_values`], in scaled coordinates y = D x.
    pub fn right_singular_vectors(&self) -> &Matrix {
        &self.v
    }

    /// A basis B = D⁻¹[v₁ … vᵣ] (n×r, unscaled parameters) of the directions J can see.
    /// Steps x = x₀ + B z span the complement of the null space of J that is orthogonal
    /// to it in the scaled coordinates y = D x, so a step B z is the one of least scaled
    /// norm among those with its first-order effect J B z; and J B = Q U Σᵣ has
    /// orthogonal columns.
    pub fn identifiable_basis(&self) -> Matrix {
        let mut basis = self.v.columns(0, self.rank).into_owned();
        for (j, s) in self.scales.iter().enumerate() {
            basis.row_mut(j).unscale_mut(*s);
        }
        basis
    }

    /// An orthonormal basis (n×r, unscaled parameters) of the row space of J, the
    /// complement of its null space: D·span(v₁…vᵣ).
    pub fn row_space_basis(&self) -> Matrix {
        let mut row = self.v.columns(0, self.rank).into_owned();
        for (j, s) in self.scales.iter().enumerate() {
            row.row_mut(j).scale_mut(*s);
        }
        orthonormal(row)
    }

    /// An orthonormal basis (n×(n − r), unscaled parameters) of the numerical null
    /// space of J: D⁻¹·span(vᵣ₊₁…vₙ), orthogonal to [`Self::row_space_basis`].
    pub fn null_space_basis(&self) -> Matrix {
        let n = self.num_params();
        let mut null = self.v.columns(self.rank, n - self.rank).into_owned();
        for (j, s) in self.scales.iter().enumerate() {
            null.row_mut(j).unscale_mut(*s);
        }
        orthonormal(null)
    }

    /// The share of the linear function cᵀx that the data cannot see: the norm of the
    /// component of D⁻¹c (c in column-scaled coordinates) in the null space of Js,
    /// relative to ‖D⁻¹c‖ (0 for c = 0). cᵀx is identifiable when this is ~0.
    pub fn null_space_share(&self, c: &[f64]) -> f64 {
        let scaled = Vector::from_iterator(c.len(), c.iter().zip(&self.scales).map(|(c, d)| c / d));
        let norm = scaled.norm();
        if norm == 0.0 {
            return 0.0;
        }
        let n = self.num_params();
        (self.v.columns(self.rank, n - self.rank).transpose() * scaled).norm() / norm
    }

    /// G (n×r) with G Gᵀ = (JᵀJ)⁺, the Moore–Penrose pseudo-inverse of JᵀJ truncated to
    /// the identifiable subspace: with D V_r = Q_v T (thin QR, T r×r upper triangular),
    /// G = Q_v T⁻ᵀ Σᵣ⁻¹. For J the weighted Jacobian diag(σₖ⁻¹)·J of rows with Gaussian
    /// noise σₖ this is the Cramér–Rao covariance of the parameters (see
    /// [`crate::identifiability::covariance`]). O(n r²), nothing of size m.
    pub fn covariance_factor(&self) -> Matrix {
        let n = self.num_params();
        let r = self.rank;
        if r == 0 {
            return Matrix::zeros(n, 0);
        }
        let mut dv = self.v.columns(0, r).into_owned();
        for (j, s) in self.scales.iter().enumerate() {
            dv.row_mut(j).scale_mut(*s);
        }
        let qr = dv.qr();
        let (q, t) = (qr.q(), qr.r());
        let mut x = Matrix::from_diagonal(&Vector::from_iterator(
            r,
            self.singular_values[..r].iter().map(|s| 1.0 / s),
        ));
        // T is invertible: D V_r has full column rank (D > 0, V orthonormal).
        t.tr_solve_upper_triangular_mut(&mut x);
        q * x
    }

    /// (JᵀJ)⁺ on the identifiable subspace, G Gᵀ with G from [`Self::covariance_factor`].
    pub fn covariance(&self) -> Matrix {
        let g = self.covariance_factor();
        &g * g.transpose()
    }

    /// The components c = [u₁ … uᵣ]ᵀ Qᵀ b (r entries) of a residual b (m entries) along
    /// the directions J sees (the left singular vectors Q U of Js): ½‖c‖² is the
    /// reduction of ½‖b‖² that the Gauss–Newton step on the identifiable subspace
    /// predicts. Qᵀb from the Householder vectors, O(mk).
    ///
    /// # Panics
    /// If b does not have m entries (a programming error).
    pub fn visible_components(&self, residual: &Vector) -> Vector {
        let (m, k) = self.householder.shape();
        assert_eq!(
            residual.len(),
            m,
            "visible_components: {} entries for {m} rows",
            residual.len()
        );
        let mut b = faer::Mat::<f64>::from_fn(m, 1, |i, _| residual[i]);
        if k > 0 {
            let par = PAR;
            let scratch =
                householder::apply_block_householder_sequence_transpose_on_the_left_in_place_scratch::<f64>(
                    m,
                    self.householder_coefficients.nrows(),
                    1,
                );
            householder::apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj(
                self.householder.as_ref(),
                self.householder_coefficients.as_ref(),
                Conj::No,
                b.as_mut(),
                par,
                MemStack::new(&mut MemBuffer::new(scratch)),
            );
        }
        let qtb = Vector::from_fn(k, |i, _| b[(i, 0)]);
        self.u.columns(0, self.rank).transpose() * qtb
    }

    /// The least-squares solution x of J x ≈ b on the identifiable subspace, of least
    /// scaled norm ‖D x‖ among the minimisers of ‖J x − b‖ there:
    /// x = D⁻¹ Vᵣ Σᵣ⁻¹ Uᵣᵀ Qᵀ b, the truncated-SVD solution of the column-scaled
    /// system (Hansen 1987, "The truncated SVD as a method for regularization", BIT 27).
    pub fn solve_least_squares(&self, residual: &Vector) -> Vector {
        let c = self.visible_components(residual);
        let y = Vector::from_iterator(self.rank, c.iter().zip(&self.singular_values).map(|(c, s)| c / s));
        let mut x = self.v.columns(0, self.rank) * y;
        for (xj, d) in x.iter_mut().zip(&self.scales) {
            *xj /= d;
        }
        x
    }
}

/// The binary exponent that [`qr_in_place`] gives the largest entry while it factors.
/// faer's Householder norms accumulate x·2⁻⁵¹¹ squared beside x² (the overflow-safe
/// scheme of LAPACK's dnrm2), and for |x| < 1 that square is subnormal: on x86 every
/// such multiply-add takes a microcode assist, and a 30 000 × 19 QR of a Jacobian
/// (entries 1e-6 to 1) took 10 ms instead of 4 (measured). At 2¹⁰⁰ the entries down
/// to 2⁻¹⁰⁰ of the largest stay clear of it, and the squares and products of the
/// factorisation (≤ 2²⁰⁰·m) stay far from overflow.
const QR_WORKING_EXPONENT: i32 = 100;

/// Householder QR of `a` in place (faer's blocked QR, [`PAR`]): R in its upper
/// trapezoid, the Householder vectors below; returns faer's block coefficients.
///
/// The matrix is factored scaled by a power of two s (largest entry 2^[`QR_WORKING_EXPONENT`])
/// and R divided by s afterwards. A power of two scales every rounded operation of
/// the factorisation exactly, so the result is that of the unscaled QR (Householder
/// vectors and block coefficients are scale-free), computed without subnormals.
fn qr_in_place(a: &mut faer::Mat<f64>) -> faer::Mat<f64> {
    let (m, n) = a.shape();
    let largest = a.norm_max();
    let scale = if largest > 0.0 && largest.is_finite() {
        let exponent = largest.log2().floor() as i32;
        2f64.powi((QR_WORKING_EXPONENT - exponent).clamp(-1000, 1000))
    } else {
        1.0
    };
    if scale != 1.0 {
        for j in 0..n {
            for v in a.col_mut(j).iter_mut() {
                *v *= scale;
            }
        }
    }
    let coefficients = faer_qr_in_place(a);
    if scale != 1.0 {
        for j in 0..n {
            for i in 0..m.min(j + 1) {
                a[(i, j)] /= scale;
            }
        }
    }
    coefficients
}

/// faer's blocked Householder QR of `a` in place, as it is ([`PAR`]); returns its
/// block coefficients. [`qr_in_place`] calls it on the scaled matrix.
fn faer_qr_in_place(a: &mut faer::Mat<f64>) -> faer::Mat<f64> {
    let (m, n) = a.shape();
    let k = m.min(n);
    let block_size = qr::no_pivoting::factor::recommended_block_size::<f64>(m, n).max(1);
    let mut coefficients = faer::Mat::<f64>::zeros(block_size, k);
    if k > 0 {
        let scratch =
            qr::no_pivoting::factor::qr_in_place_scratch::<f64>(m, n, block_size, PAR, Default::default());
        qr::no_pivoting::factor::qr_in_place(
            a.as_mut(),
            coefficients.as_mut(),
            PAR,
            MemStack::new(&mut MemBuffer::new(scratch)),
            Default::default(),
        );
    }
    coefficients
}

/// The least-squares problem ‖A x − b‖ (A m×n, b m entries) compressed to n + 1 rows
/// with the same normal equations and residual norms: the Householder QR of the
/// augmented matrix [A b] = Q R̂ (Golub & Van Loan §5.3.3; Lawson & Hanson 1974,
/// ch. 11) gives R̂ = [[R, c], [0, ρ]] with A = Q₁R, c = Q₁ᵀb and |ρ| = ‖b − Q₁Q₁ᵀb‖,
/// so that ‖A x − b‖² = ‖R x − c‖² + ρ² for every x. Returns the (n + 1)×n matrix
/// [R; 0] and the vector (c, ρ): O(mn²) work, no m-row matrix besides the copy of
/// [A b] that is factored. `None` unless m > n + 1 (nothing to compress) and every
/// entry is finite.
pub fn compress_least_squares(a: &Matrix, b: &Vector) -> Option<(Matrix, Vector)> {
    let (m, n) = a.shape();
    if m <= n + 1 || b.len() != m || a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    let mut augmented = faer::Mat::<f64>::from_fn(m, n + 1, |i, j| if j < n { a[(i, j)] } else { b[i] });
    qr_in_place(&mut augmented);
    let r = Matrix::from_fn(n + 1, n, |i, j| if i <= j { augmented[(i, j)] } else { 0.0 });
    let c = Vector::from_fn(n + 1, |i, _| augmented[(i, n)]);
    Some((r, c))
}

/// Orthonormal basis of the columns of x (n×k, full column rank, k ≤ n): the thin Q
/// of its Householder QR.
fn orthonormal(x: Matrix) -> Matrix {
    if x.ncols() == 0 {
        return x;
    }
    x.qr().q()
}

/// Full SVD of a (k×n, k ≤ n) by faer: σ (k, descending), U (k×k), V (n×n).
fn full_svd(a: &Matrix, par: Par) -> Option<(Vec<f64>, Matrix, Matrix)> {
    let (k, n) = a.shape();
    let view = faer::MatRef::from_column_major_slice(a.as_slice(), k, n);
    let mut s = faer::diag::Diag::<f64>::zeros(k);
    let mut u = faer::Mat::<f64>::zeros(k, k);
    let mut v = faer::Mat::<f64>::zeros(n, n);
    let scratch = faer::linalg::svd::svd_scratch::<f64>(
        k,
        n,
        faer::linalg::svd::ComputeSvdVectors::Full,
        faer::linalg::svd::ComputeSvdVectors::Full,
        par,
        Default::default(),
    );
    faer::linalg::svd::svd(
        view,
        s.as_mut(),
        Some(u.as_mut()),
        Some(v.as_mut()),
        par,
        MemStack::new(&mut MemBuffer::new(scratch)),
        Default::default(),
    )
    .ok()?;
    let sigma: Vec<f64> = (0..k).map(|i| s[i]).collect();
    Some((
        sigma,
        Matrix::from_fn(k, k, |i, j| u[(i, j)]),
        Matrix::from_fn(n, n, |i, j| v[(i, j)]),
    ))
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

    /// A random m×n matrix of rank `rank` (product of random m×rank and rank×n).
    fn random_of_rank(m: usize, n: usize, rank: usize, seed: u64) -> Matrix {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let a = Matrix::from_fn(m, rank, |_, _| rng.random_range(-1.0..1.0));
        let b = Matrix::from_fn(rank, n, |_, _| rng.random_range(-1.0..1.0));
        a * b
    }

    /// J D⁻¹ with unit columns, the matrix a [`Decomposition`] factors.
    fn unit_columns(j: &Matrix) -> Matrix {
        let mut s = j.clone();
        for mut c in s.column_iter_mut() {
            let norm = c.norm();
            c /= norm;
        }
        s
    }

    #[test]
    fn decomposition_agrees_with_nalgebra_svd_tall_wide_and_rank_deficient() {
        for (m, n, rank, seed) in [
            (60, 8, 8, 1),
            (60, 8, 5, 2),
            (5, 9, 5, 3),
            (6, 9, 3, 4),
            (9, 9, 9, 5),
        ] {
            let mut j = random_of_rank(m, n, rank, seed);
            // Units far apart must not matter.
            j.column_mut(1).scale_mut(1e4);
            let d = Decomposition::of(&j, 1e-8).expect("finite");
            assert_eq!(d.rank(), rank, "{m}×{n}");
            let reference = unit_columns(&j).svd(true, true);
            let mut want: Vec<f64> = reference.singular_values.iter().copied().collect();
            want.sort_by(|a, b| b.total_cmp(a));
            want.resize(n, 0.0);
            for (got, want) in d.singular_values().iter().zip(&want) {
                assert!((got - want).abs() < 1e-13, "{m}×{n}: {got} vs {want}");
            }
            // V is orthogonal, and Js V = U Σ: columns beyond the rank are the null space.
            let v = d.right_singular_vectors();
            assert!((v.transpose() * v - Matrix::identity(n, n)).amax() < 1e-13);
            let js_v = unit_columns(&j) * v;
            for (i, s) in d.singular_values().iter().enumerate() {
                assert!((js_v.column(i).norm() - s).abs() < 1e-13);
            }
            // The null space basis is orthonormal and annihilated by J.
            let null = d.null_space_basis();
            assert_eq!(null.ncols(), n - rank);
            assert!((&j * &null).amax() < 1e-10 * j.amax());
            let row = d.row_space_basis();
            assert!((row.transpose() * &null).amax() < 1e-12);
        }
    }

    #[test]
    fn least_squares_solution_is_the_truncated_svd_solution() {
        // Full column rank: the normal-equation solution.
        let j = random_of_rank(40, 6, 6, 7);
        let b = random_of_rank(40, 1, 1, 8).column(0).into_owned();
        let d = Decomposition::of(&j, 1e-10).expect("finite");
        let x = d.solve_least_squares(&b);
        let want = (j.transpose() * &j).try_inverse().expect("invertible") * j.transpose() * &b;
        assert!((&x - &want).amax() < 1e-10 * want.amax());
        // ½‖c‖² is the Gauss–Newton reduction ½(‖b‖² − ‖J x − b‖²).
        let c = d.visible_components(&b);
        let reduction = 0.5 * (b.norm_squared() - (&j * &x - &b).norm_squared());
        assert!((0.5 * c.norm_squared() - reduction).abs() < 1e-12 * b.norm_squared());
        // Rank-deficient and wide: the minimum-norm solution in scaled coordinates,
        // which nalgebra's pseudo-inverse of Js gives.
        for (m, n, rank) in [(30, 7, 4), (4, 9, 4)] {
            let j = random_of_rank(m, n, rank, 9);
            let b = random_of_rank(m, 1, 1, 10).column(0).into_owned();
            let d = Decomposition::of(&j, 1e-10).expect("finite");
            let x = d.solve_least_squares(&b);
            let y = unit_columns(&j).pseudo_inverse(1e-10).expect("pseudo-inverse") * &b;
            let scaled = Vector::from_iterator(n, x.iter().zip(d.column_scales()).map(|(x, s)| x * s));
            assert!((&scaled - &y).amax() < 1e-9 * y.amax(), "{m}×{n}");
        }
    }

    #[test]
    fn covariance_is_the_moore_penrose_inverse_of_the_normal_matrix() {
        let j = random_of_rank(50, 7, 5, 11);
        let d = Decomposition::of(&j, 1e-8).expect("finite");
        let c = d.covariance();
        let m = j.transpose() * &j;
        let scale = c.amax();
        assert!((&c * &m * &c - &c).amax() < 1e-9 * scale);
        assert!((&m * &c * &m - &m).amax() < 1e-9 * m.amax());
        assert!((&m * &c - (&m * &c).transpose()).amax() < 1e-9);
        // Full rank: the inverse.
        let j = random_of_rank(50, 7, 7, 12);
        let c = Decomposition::of(&j, 1e-8).expect("finite").covariance();
        let want = (j.transpose() * &j).try_inverse().expect("invertible");
        assert!((&c - &want).amax() < 1e-10 * want.amax());
    }

    #[test]
    fn the_thread_pool_does_not_change_the_factorisation() {
        let j = random_of_rank(600, 120, 100, 13);
        let parallel = Decomposition::of(&j, 1e-8).expect("finite");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("a pool");
        let single = pool.install(|| Decomposition::of(&j, 1e-8).expect("finite"));
        assert_eq!(parallel.singular_values(), single.singular_values());
        assert_eq!(parallel.right_singular_vectors(), single.right_singular_vectors());
    }

    #[test]
    fn negligible_columns_and_non_finite_jacobians() {
        let mut j = random_of_rank(10, 3, 3, 14);
        j.set_column(2, &(random_of_rank(10, 1, 1, 15).column(0) * 1e-17));
        let d = Decomposition::of(&j, 1e-8).expect("finite");
        assert_eq!(d.rank(), 2);
        assert!(d.is_negligible(2) && !d.is_negligible(0));
        assert_eq!(d.column_scales()[2], 1.0);
        j[(0, 0)] = f64::NAN;
        assert!(Decomposition::of(&j, 1e-8).is_none());
        let empty = Decomposition::of(&Matrix::zeros(0, 3), 1e-8).expect("finite");
        assert_eq!((empty.rank(), empty.null_space_basis().ncols()), (0, 3));
    }

    /// `qr_in_place` factors a power-of-two multiple of the matrix: its result is faer's
    /// QR of the matrix itself (to round-off: the norms may take another of faer's three
    /// accumulators), and scaling the input by 2ᵏ scales R by exactly 2ᵏ and leaves the
    /// Householder vectors bitwise the same, down to entries near the subnormal range.
    #[test]
    fn qr_in_place_is_faer_qr_and_exactly_equivariant_under_powers_of_two() {
        let a = random_of_rank(300, 7, 7, 11) * 1e-3;
        let to_faer = |m: &Matrix| faer::Mat::<f64>::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)]);
        let mut ours = to_faer(&a);
        qr_in_place(&mut ours);
        let mut direct = to_faer(&a);
        faer_qr_in_place(&mut direct);
        let largest_r = (0..7).map(|j| direct[(0, j)].abs()).fold(0.0, f64::max);
        for j in 0..7 {
            for i in 0..300 {
                let tolerance = if i <= j { 1e-14 * largest_r } else { 1e-13 };
                assert!(
                    (ours[(i, j)] - direct[(i, j)]).abs() <= tolerance,
                    "({i}, {j}): {} vs {}",
                    ours[(i, j)],
                    direct[(i, j)]
                );
            }
        }
        for k in [-1000, -60, 40, 600] {
            let factor = 2f64.powi(k);
            let mut scaled = to_faer(&(&a * factor));
            qr_in_place(&mut scaled);
            for j in 0..7 {
                for i in 0..300 {
                    let expected = if i <= j {
                        ours[(i, j)] * factor
                    } else {
                        ours[(i, j)]
                    };
                    assert_eq!(scaled[(i, j)], expected, "2^{k}: ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn compressed_least_squares_keeps_every_residual_norm_and_the_normal_matrix() {
        for (m, n, rank, seed) in [(40, 6, 6, 3), (300, 18, 12, 4), (9, 7, 7, 5)] {
            let a = random_of_rank(m, n, rank, seed);
            let b = Vector::from_fn(m, |i, _| ((i * 7) as f64).cos());
            let (r, c) = compress_least_squares(&a, &b).expect("tall and finite");
            assert_eq!((r.shape(), c.len()), ((n + 1, n), n + 1));
            assert!(
                (0..n).all(|j| (j + 1..=n).all(|i| r[(i, j)] == 0.0)),
                "[R; 0] upper triangular"
            );
            let normal = a.transpose() * &a;
            assert!((r.transpose() * &r - &normal).norm() <= 1e-12 * normal.norm());
            for k in 0..3 {
                let x = Vector::from_fn(n, |j, _| ((j + k * n) as f64).sin());
                let (full, small) = ((&a * &x - &b).norm(), (&r * &x - &c).norm());
                assert!((full - small).abs() <= 1e-13 * full, "{m}x{n}: {full} vs {small}");
            }
        }
        // Nothing to compress, or not finite.
        assert!(compress_least_squares(&Matrix::identity(4, 3), &Vector::zeros(4)).is_none());
        let mut a = Matrix::identity(6, 2);
        a[(3, 1)] = f64::INFINITY;
        assert!(compress_least_squares(&a, &Vector::zeros(6)).is_none());
    }
}
