//! Optimal experiment design: choose K of N candidate experiments whose information
//! matrix M = Σ Jᵢᵀ Jᵢ is best by a criterion (Fedorov 1972, *Theory of Optimal
//! Experiments*; Atkinson, Donev & Tobias 2007, ch. 10–12).
//!
//! A candidate i is a block Jᵢ (mᵢ × p) of a Jacobian whose rows are already divided
//! by their noise σ, so that M is the Fisher information and M⁻¹ the Cramér–Rao
//! covariance. The criteria, all "larger is better" internally:
//!
//! | criterion | value | maximised |
//! |---|---|---|
//! | D | log det M | log det M |
//! | A | trace M⁻¹ | −trace M⁻¹ |
//! | E | λ_min(M) | λ_min(M) |
//! | I | trace(C M⁻¹ Cᵀ) | −trace(C M⁻¹ Cᵀ) |
//!
//! I-optimality (Atkinson, Donev & Tobias 2007, §10.6: the integrated, or average,
//! prediction variance) takes the rows C of the predictions that matter — e.g. the
//! tip positions at validation postures, scaled by 1/√N — so that its value is the
//! predicted mean square error of those predictions ([`Candidates::with_weight`]).
//!
//! # Algorithm
//! - **Greedy forward selection**: start from M₀ = εI (a ridge, so that the first
//!   steps, with fewer rows than p, still compare candidates) and add the candidate
//!   whose block gains most. With the Cholesky factor B = LLᵀ and W = L⁻¹Jⱼᵀ (block
//!   update, matrix determinant lemma and Woodbury identity):
//!   - D: log det(B + JᵀJ) − log det B = log det(I + WᵀW);
//!   - A: trace B⁻¹ − trace (B + JᵀJ)⁻¹ = trace(S⁻¹ UᵀU), S = I + WᵀW, U = L⁻ᵀW = B⁻¹Jᵀ;
//!   - I: trace(S⁻¹ (CU)ᵀ(CU)), the same with the weight W = CᵀC (A is C = I);
//!   - E: λ_min(B + JᵀJ), by a symmetric eigen-decomposition (p³ per candidate).
//!
//!   Each is an mᵢ × mᵢ problem after O(mᵢ p²) triangular solves — batched: one
//!   blocked solve on all the candidates' rows — so a step over N candidates costs
//!   O(N m p²).
//! - **Fedorov exchange**: for each chosen s in turn, B = M − JₛᵀJₛ; if the best
//!   unchosen j gains more on B than s does, s is replaced by j. Passes repeat until a
//!   whole pass makes no swap (each swap strictly improves the criterion, so this
//!   ends); M is rebuilt from its blocks after each swap, so no drift accumulates.
//!   For D, once the set has p rows, the gains come from the leverages of M instead
//!   (`exchange_d`): O(N m² p) per slot.
//!
//! Ties go to the lowest candidate index: the result is deterministic, and the same
//! with any number of threads (the gains are computed independently, in parallel).

pub mod relaxation;

use crate::problem::Matrix;
use nalgebra::{Cholesky, Dyn, SymmetricEigen};
use rayon::prelude::*;

/// The ridge ε of M₀ = εI, relative to the mean diagonal entry of a candidate's
/// information JᵢᵀJᵢ: small enough not to change a full-rank comparison, large
/// enough for the Cholesky factor of a rank-deficient sum.
pub const RIDGE: f64 = 1e-8;

/// A swap must improve the gain by more than this fraction (of the larger gain's
/// magnitude) to count: rounding cannot make the exchange cycle.
pub const SWAP_TOLERANCE: f64 = 1e-9;

/// Most exchange passes (a safeguard; passes end when none swaps, in practice after few).
pub const MAX_PASSES: usize = 100;

/// The optimality criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Criterion {
    /// D-optimal: maximise log det M (the volume of the confidence ellipsoid shrinks).
    D,
    /// A-optimal: minimise trace M⁻¹ (the mean parameter variance).
    A,
    /// E-optimal: maximise λ_min(M) (the worst-determined direction).
    E,
    /// I-optimal: minimise trace(C M⁻¹ Cᵀ) for the weight rows C
    /// ([`Candidates::with_weight`]): the mean variance of the predictions C x.
    I,
}

impl Criterion {
    /// Parse `d`, `a` or `e` (either case).
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "d" => Some(Criterion::D),
            "a" => Some(Criterion::A),
            "e" => Some(Criterion::E),
            "i" => Some(Criterion::I),
            _ => None,
        }
    }

    /// The name: `d`, `a` or `e`.
    pub fn as_str(self) -> &'static str {
        match self {
            Criterion::D => "d",
            Criterion::A => "a",
            Criterion::E => "e",
            Criterion::I => "i",
        }
    }

    /// The criterion's value of an information matrix, as the table in the module doc
    /// states it (log det M, trace M⁻¹, λ_min M, trace(C M⁻¹ Cᵀ)); `None` for D, A and I
    /// when M is not positive definite (singular: nothing to compare), and for I
    /// without a `weight` C.
    pub fn value(self, information: &Matrix, weight: Option<&Matrix>) -> Option<f64> {
        match self {
            Criterion::I => {
                let l = Cholesky::new(information.clone())?.unpack();
                Some(l.solve_lower_triangular(&weight?.transpose())?.norm_squared())
            }
            Criterion::D => Cholesky::new(information.clone())
                .map(|c| 2.0 * c.l_dirty().diagonal().iter().map(|d| d.ln()).sum::<f64>()),
            Criterion::A => Cholesky::new(information.clone()).map(|c| c.inverse().trace()),
            Criterion::E => Some(smallest_eigenvalue(information)),
        }
    }

    /// Whether value `a` is better than value `b` (larger for D and E, smaller for A).
    pub fn better(self, a: f64, b: f64) -> bool {
        match self {
            Criterion::A | Criterion::I => a < b,
            Criterion::D | Criterion::E => a > b,
        }
    }
}

fn smallest_eigenvalue(m: &Matrix) -> f64 {
    SymmetricEigen::new(m.clone())
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// The candidate experiments: one noise-weighted Jacobian block per candidate.
#[derive(Debug, Clone)]
pub struct Candidates {
    blocks: Vec<Matrix>,
    /// The blocks stacked (Σ mᵢ × p), candidate i's rows from `offsets[i]`: the whole
    /// set's products are then one blocked matrix product ([`product`]).
    stacked: Matrix,
    offsets: Vec<usize>,
    params: usize,
    ridge: f64,
    /// The weight rows C of criterion I, reduced to p × p (R of C = QR).
    weight: Option<Matrix>,
}

impl Candidates {
    /// Candidates from their blocks Jᵢ (rows already divided by their σ). Fails when
    /// there are none, when the blocks' column counts differ or are 0, or when an entry
    /// is not finite.
    pub fn new(blocks: Vec<Matrix>) -> Result<Self, String> {
        let params = blocks.first().map(|b| b.ncols()).ok_or("no candidates")?;
        if params == 0 {
            return Err("the candidates' blocks have no columns (no parameters)".into());
        }
        for (i, b) in blocks.iter().enumerate() {
            if b.ncols() != params {
                return Err(format!(
                    "candidate {i}: {} columns, candidate 0 has {params}",
                    b.ncols()
                ));
            }
            if b.iter().any(|v| !v.is_finite()) {
                return Err(format!("candidate {i}: an entry of its block is not finite"));
            }
        }
        let mean_diagonal =
            blocks.iter().map(|b| b.norm_squared()).sum::<f64>() / (blocks.len() * params) as f64;
        let ridge = RIDGE * if mean_diagonal > 0.0 { mean_diagonal } else { 1.0 };
        let mut offsets = vec![0];
        for b in &blocks {
            offsets.push(offsets.last().copied().unwrap_or(0) + b.nrows());
        }
        let mut stacked = Matrix::zeros(offsets[blocks.len()], params);
        for (b, &at) in blocks.iter().zip(&offsets) {
            stacked.rows_mut(at, b.nrows()).copy_from(b);
        }
        Ok(Candidates {
            blocks,
            stacked,
            offsets,
            params,
            ridge,
            weight: None,
        })
    }

    /// The weight rows C (any number × p) of criterion I. Only CᵀC matters, so C is
    /// kept as the p × p factor R of its QR decomposition (RᵀR = CᵀC).
    pub fn with_weight(mut self, c: &Matrix) -> Result<Self, String> {
        if c.ncols() != self.params || c.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "the weight rows must be finite with {} columns (given {})",
                self.params,
                c.ncols()
            ));
        }
        let rows = c.nrows().max(self.params);
        let mut padded = Matrix::zeros(rows, self.params);
        padded.view_mut((0, 0), (c.nrows(), self.params)).copy_from(c);
        self.weight = Some(padded.qr().r());
        Ok(self)
    }

    /// The value of `criterion` for the chosen candidates (no ridge).
    pub fn value(&self, criterion: Criterion, chosen: &[usize]) -> Option<f64> {
        criterion.value(&self.information(chosen), self.weight.as_ref())
    }

    /// Number of candidates N.
    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    /// Whether there are none (never: [`Candidates::new`] refuses that).
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// Number of parameters p (columns of every block).
    pub fn params(&self) -> usize {
        self.params
    }

    /// The block of candidate `i`.
    pub fn block(&self, i: usize) -> &Matrix {
        &self.blocks[i]
    }

    /// The information M = Σ JᵢᵀJᵢ of the chosen candidates (no ridge).
    pub fn information(&self, chosen: &[usize]) -> Matrix {
        let mut m = Matrix::zeros(self.params, self.params);
        for &i in chosen {
            let b = &self.blocks[i];
            m.gemm_tr(1.0, b, b, 1.0);
        }
        m
    }

    /// M + εI, the matrix the selection compares on.
    fn regularised(&self, chosen: &[usize]) -> Matrix {
        let mut m = self.information(chosen);
        for k in 0..self.params {
            m[(k, k)] += self.ridge;
        }
        m
    }

    /// The gain of each candidate in `among` when added to `base` (positive definite),
    /// by the formulas of the module doc; −∞ when `base` cannot be factored.
    fn gains(&self, criterion: Criterion, base: &Matrix, among: &[usize]) -> Vec<f64> {
        let Some(chol) = Cholesky::new(base.clone()) else {
            return vec![f64::NEG_INFINITY; among.len()];
        };
        if criterion == Criterion::E {
            return among
                .par_iter()
                .map(|&j| {
                    let mut m = base.clone();
                    m.gemm_tr(1.0, &self.blocks[j], &self.blocks[j], 1.0);
                    smallest_eigenvalue(&m)
                })
                .collect();
        }
        // W = L⁻¹ Jⱼᵀ and U = L⁻ᵀ W of every candidate of `among` at once: two blocked
        // triangular solves on their stacked blocks (p × Σ mⱼ) instead of small ones.
        let l = chol.l();
        let l_view = faer::MatRef::from_column_major_slice(l.as_slice(), self.params, self.params);
        let mut at = Vec::with_capacity(among.len());
        let mut rows = 0;
        for &j in among {
            at.push(rows);
            rows += self.offsets[j + 1] - self.offsets[j];
        }
        let mut w_all = Matrix::zeros(self.params, rows);
        for (&j, &a) in among.iter().zip(&at) {
            w_all
                .columns_mut(a, self.blocks[j].nrows())
                .tr_copy_from(&self.blocks[j]);
        }
        let (p, r) = w_all.shape();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l_view,
            faer::MatMut::from_column_major_slice_mut(w_all.as_mut_slice(), p, r),
            faer::Par::Seq,
        );
        let u_all = (criterion != Criterion::D).then(|| {
            let mut u = w_all.clone();
            faer::linalg::triangular_solve::solve_upper_triangular_in_place(
                l_view.transpose(),
                faer::MatMut::from_column_major_slice_mut(u.as_mut_slice(), p, r),
                faer::Par::Seq,
            );
            u
        });
        among
            .par_iter()
            .zip(&at)
            .map(|(&j, &at)| {
                let m = self.blocks[j].nrows();
                let w = w_all.columns(at, m);
                let mut s = w.tr_mul(&w);
                for k in 0..m {
                    s[(k, k)] += 1.0;
                }
                let Some(sc) = Cholesky::<f64, Dyn>::new(s) else {
                    return f64::NEG_INFINITY;
                };
                let Some(u_all) = &u_all else {
                    return log_det(&sc);
                };
                let u = u_all.columns(at, m);
                let cu = match (criterion, &self.weight) {
                    (Criterion::I, Some(c)) => c * u,
                    (Criterion::I, None) => return f64::NEG_INFINITY,
                    _ => u.into_owned(),
                };
                (sc.inverse() * cu.tr_mul(&cu)).trace()
            })
            .collect()
    }

    /// Greedy forward selection of `k` candidates (module doc), in the order chosen.
    pub fn greedy(&self, criterion: Criterion, k: usize) -> Vec<usize> {
        let k = k.min(self.len());
        let mut chosen = Vec::with_capacity(k);
        let mut free: Vec<usize> = (0..self.len()).collect();
        let mut m = self.regularised(&[]);
        for _ in 0..k {
            let gains = self.gains(criterion, &m, &free);
            let best = argmax(&gains);
            let j = free.remove(best);
            m.gemm_tr(1.0, &self.blocks[j], &self.blocks[j], 1.0);
            chosen.push(j);
        }
        chosen
    }

    /// Fedorov exchange passes on `chosen` until none swaps (module doc). Returns the
    /// improved set (the chosen candidates in their slots) and the number of swaps.
    /// D (once the set has p rows) takes the faster route by leverages, with the same
    /// decisions (module doc).
    pub fn exchange(&self, criterion: Criterion, chosen: &[usize]) -> (Vec<usize>, usize) {
        match criterion {
            // Fewer rows than parameters: M is the ridge in some directions, and its
            // explicit inverse (of the leverages) too ill-conditioned to decide on.
            Criterion::D if self.rows(chosen) >= self.params => self.exchange_d(chosen),
            _ => self.exchange_by_gains(criterion, chosen),
        }
    }

    /// The exchange of [`Self::exchange`] by the gains on B = M − JₛᵀJₛ of every
    /// candidate, each from B's Cholesky factor (O(N m p²) per slot).
    fn exchange_by_gains(&self, criterion: Criterion, chosen: &[usize]) -> (Vec<usize>, usize) {
        let mut chosen = chosen.to_vec();
        let mut in_set = vec![false; self.len()];
        for &i in &chosen {
            in_set[i] = true;
        }
        let mut swaps = 0;
        for _ in 0..MAX_PASSES {
            let mut swapped = false;
            for slot in 0..chosen.len() {
                let s = chosen[slot];
                let mut base = self.regularised(&chosen);
                base.gemm_tr(-1.0, &self.blocks[s], &self.blocks[s], 1.0);
                let free: Vec<usize> = (0..self.len()).filter(|&j| !in_set[j]).collect();
                if free.is_empty() {
                    return (chosen, swaps);
                }
                let own = self.gains(criterion, &base, &[s])[0];
                let gains = self.gains(criterion, &base, &free);
                if let Some(j) = better_swap(own, &gains, &free) {
                    in_set[s] = false;
                    in_set[j] = true;
                    chosen[slot] = j;
                    swaps += 1;
                    swapped = true;
                }
            }
            if !swapped {
                break;
            }
        }
        (chosen, swaps)
    }

    /// The number of rows of the candidates `chosen`.
    fn rows(&self, chosen: &[usize]) -> usize {
        chosen
            .iter()
            .map(|&i| self.offsets[i + 1] - self.offsets[i])
            .sum()
    }

    /// The rows of candidate `i` in [`Self::stacked`]-shaped `matrix`.
    fn rows_of<'a>(&self, matrix: &'a Matrix, i: usize) -> nalgebra::DMatrixView<'a, f64> {
        matrix.rows(self.offsets[i], self.offsets[i + 1] - self.offsets[i])
    }

    /// Y = J_all M⁻¹ (Σ mᵢ × p) and every candidate's leverage block Sᵢ = Jᵢ M⁻¹ Jᵢᵀ
    /// for the positive definite M; `None` when M cannot be factored.
    fn leverages(&self, m: &Matrix) -> Option<(Matrix, Vec<Matrix>)> {
        let inverse = Cholesky::new(m.clone())?.inverse();
        let y = product(&self.stacked, false, &inverse);
        let s = (0..self.len())
            .into_par_iter()
            .map(|i| self.rows_of(&self.stacked, i) * self.rows_of(&y, i).transpose())
            .collect();
        Some((y, s))
    }

    /// For the leverages `current` of M ([`Self::leverages`]) and the chosen `s`: the D
    /// gain on B = M − JₛᵀJₛ of s itself and of each of `free` (see
    /// [`Self::exchange_d`]); `None` when I − Sₛ is not positive definite.
    fn swap_gains(
        &self,
        (y, leverage): &(Matrix, Vec<Matrix>),
        s: usize,
        free: &[usize],
    ) -> Option<(f64, Vec<f64>)> {
        let mut complement = -&leverage[s];
        for k in 0..complement.nrows() {
            complement[(k, k)] += 1.0;
        }
        let complement = Cholesky::new(complement)?;
        let q = complement.inverse();
        let x = product(&self.stacked, false, &self.rows_of(y, s).transpose());
        let gains = free
            .par_iter()
            .map(|&j| {
                let xj = self.rows_of(&x, j);
                let mut g = &leverage[j] + xj * &q * xj.transpose();
                for k in 0..g.nrows() {
                    g[(k, k)] += 1.0;
                }
                Cholesky::new(g).map_or(f64::NEG_INFINITY, |c| log_det(&c))
            })
            .collect();
        Some((-log_det(&complement), gains))
    }

    /// Fedorov exchange for D by leverages (Fedorov 1972, §3.2; Atkinson, Donev & Tobias
    /// 2007, §12.4). With Sⱼ = Jⱼ M⁻¹ Jⱼᵀ for the current M and Xⱼ = Jⱼ M⁻¹ Jₛᵀ, the
    /// Woodbury identity gives Jⱼ B⁻¹ Jⱼᵀ = Sⱼ + Xⱼ (I − Sₛ)⁻¹ Xⱼᵀ for B = M − JₛᵀJₛ,
    /// so the gain of j on B is log det(I + Sⱼ + Xⱼ (I − Sₛ)⁻¹ Xⱼᵀ) and that of s
    /// itself −log det(I − Sₛ): per slot one product J_all (M⁻¹Jₛᵀ), O(N m² p), and
    /// an m × m determinant per candidate, where the gains of [`Self::gains`] cost
    /// O(N m p²). The leverages are computed afresh from M after each swap and at each
    /// pass (no drift); the decisions are those of the gains, to rounding.
    fn exchange_d(&self, chosen: &[usize]) -> (Vec<usize>, usize) {
        let mut chosen = chosen.to_vec();
        let mut in_set = vec![false; self.len()];
        for &i in &chosen {
            in_set[i] = true;
        }
        let mut swaps = 0;
        for _ in 0..MAX_PASSES {
            let mut swapped = false;
            let Some(mut current) = self.leverages(&self.regularised(&chosen)) else {
                return self.exchange_by_gains(Criterion::D, &chosen);
            };
            for slot in 0..chosen.len() {
                let s = chosen[slot];
                let free: Vec<usize> = (0..self.len()).filter(|&j| !in_set[j]).collect();
                if free.is_empty() {
                    return (chosen, swaps);
                }
                let Some((own, gains)) = self.swap_gains(&current, s, &free) else {
                    continue;
                };
                if let Some(j) = better_swap(own, &gains, &free) {
                    in_set[s] = false;
                    in_set[j] = true;
                    chosen[slot] = j;
                    swaps += 1;
                    swapped = true;
                    match self.leverages(&self.regularised(&chosen)) {
                        Some(fresh) => current = fresh,
                        None => return (chosen, swaps),
                    }
                }
            }
            if !swapped {
                break;
            }
        }
        (chosen, swaps)
    }

    /// Greedy selection of `k` candidates, then exchange passes: the [`Design`].
    pub fn design(&self, criterion: Criterion, k: usize) -> Design {
        let greedy = self.greedy(criterion, k);
        let (chosen, swaps) = self.exchange(criterion, &greedy);
        Design {
            greedy_value: self.value(criterion, &greedy),
            value: self.value(criterion, &chosen),
            greedy,
            chosen,
            swaps,
        }
    }
}

/// log det A from the Cholesky factor of A.
fn log_det(c: &Cholesky<f64, Dyn>) -> f64 {
    2.0 * c.l_dirty().diagonal().iter().map(|d| d.ln()).sum::<f64>()
}

/// op(A)·B, op(A) = Aᵀ when `transpose_a`, by faer's blocked product (single-threaded,
/// so that the result does not depend on the threads).
fn product(a: &Matrix, transpose_a: bool, b: &Matrix) -> Matrix {
    let a_view = faer::MatRef::from_column_major_slice(a.as_slice(), a.nrows(), a.ncols());
    let a_view = if transpose_a { a_view.transpose() } else { a_view };
    let mut c = Matrix::zeros(a_view.nrows(), b.ncols());
    let (rows, cols) = c.shape();
    faer::linalg::matmul::matmul(
        faer::MatMut::from_column_major_slice_mut(c.as_mut_slice(), rows, cols),
        faer::Accum::Replace,
        a_view,
        faer::MatRef::from_column_major_slice(b.as_slice(), b.nrows(), b.ncols()),
        1.0,
        faer::Par::Seq,
    );
    c
}

/// The index of the largest value (the first of equals; NaN never wins).
/// The free candidate (of `free`, with `gains`) that replaces a chosen one of gain
/// `own`: the best, when it beats `own` by more than [`SWAP_TOLERANCE`] relative —
/// Fedorov's exchange rule, shared by both exchange passes.
fn better_swap(own: f64, gains: &[f64], free: &[usize]) -> Option<usize> {
    let best = argmax(gains);
    let tolerance = SWAP_TOLERANCE * gains[best].abs().max(own.abs());
    (gains[best] > own + tolerance).then(|| free[best])
}

fn argmax(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] || values[best].is_nan() {
            best = i;
        }
    }
    best
}

/// A design: the greedy set, the set after exchange, and their criterion values.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The candidates after the exchange passes.
    pub chosen: Vec<usize>,
    /// The greedy selection, in the order chosen.
    pub greedy: Vec<usize>,
    /// The criterion value of `chosen` (`None`: its information is singular).
    pub value: Option<f64>,
    /// The criterion value of `greedy`.
    pub greedy_value: Option<f64>,
    /// Swaps the exchange made.
    pub swaps: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_candidates(n: usize, m: usize, p: usize, seed: u64) -> Candidates {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Candidates::new(
            (0..n)
                .map(|_| Matrix::from_fn(m, p, |_, _| rng.random_range(-1.0..1.0)))
                .collect(),
        )
        .unwrap()
    }

    /// Each gain formula equals the criterion's change computed directly.
    #[test]
    fn gains_match_direct_evaluation() {
        let weight = Matrix::from_fn(7, 5, |i, j| ((i * 5 + j) as f64 * 0.37).sin());
        let c = random_candidates(12, 3, 5, 1).with_weight(&weight).unwrap();
        let base = c.regularised(&[0, 1, 2]);
        let among: Vec<usize> = (3..12).collect();
        for criterion in [Criterion::D, Criterion::A, Criterion::E, Criterion::I] {
            let gains = c.gains(criterion, &base, &among);
            let before = criterion.value(&base, Some(&weight)).unwrap();
            for (g, &j) in gains.iter().zip(&among) {
                let mut m = base.clone();
                m.gemm_tr(1.0, c.block(j), c.block(j), 1.0);
                let after = criterion.value(&m, Some(&weight)).unwrap();
                let direct = match criterion {
                    Criterion::D => after - before,
                    Criterion::A | Criterion::I => before - after,
                    Criterion::E => after,
                };
                assert!(
                    (g - direct).abs() <= 1e-9 * direct.abs().max(1.0),
                    "{criterion:?}: {g} vs {direct}"
                );
            }
        }
    }

    /// On a small case the exchange reaches the exhaustive optimum or close to it,
    /// never below greedy, and greedy beats the median random set.
    #[test]
    fn exchange_improves_on_greedy_and_greedy_on_random() {
        let c = random_candidates(14, 2, 4, 7);
        let k = 4;
        let d = c.design(Criterion::D, k);
        let (g, x) = (d.greedy_value.unwrap(), d.value.unwrap());
        assert!(x >= g - 1e-12);
        // Exhaustive optimum over all C(14, 4) = 1001 subsets.
        let mut best = f64::NEG_INFINITY;
        let mut all = Vec::new();
        for a in 0..14 {
            for b in a + 1..14 {
                for e in b + 1..14 {
                    for f in e + 1..14 {
                        let v = c.value(Criterion::D, &[a, b, e, f]).unwrap();
                        best = best.max(v);
                        all.push(v);
                    }
                }
            }
        }
        all.sort_by(f64::total_cmp);
        assert!(x <= best + 1e-12);
        assert!(g > all[all.len() / 2]);
        assert!(x >= best - 0.5, "exchange {x} far from the optimum {best}");
        // No single swap improves the exchanged set.
        for slot in 0..k {
            for j in (0..14).filter(|j| !d.chosen.contains(j)) {
                let mut s = d.chosen.clone();
                s[slot] = j;
                let v = c.value(Criterion::D, &s).unwrap();
                assert!(v <= x + 1e-9 * x.abs().max(1.0));
            }
        }
    }

    /// A and E designs are at least as good as greedy by their own criterion, and the
    /// result is deterministic.
    #[test]
    fn a_and_e_designs() {
        let weight = Matrix::from_fn(4, 6, |i, j| 1.0 + (i + 2 * j) as f64);
        let c = random_candidates(30, 3, 6, 3).with_weight(&weight).unwrap();
        for criterion in [Criterion::A, Criterion::E, Criterion::I] {
            let d = c.design(criterion, 6);
            let (g, x) = (d.greedy_value.unwrap(), d.value.unwrap());
            assert!(
                !criterion.better(g, x),
                "{criterion:?}: exchange {x} worse than greedy {g}"
            );
            assert_eq!(d, c.design(criterion, 6));
        }
    }

    /// The gains by leverages are the gains on B = M − JₛᵀJₛ computed from B.
    #[test]
    fn leverage_gains_are_the_gains() {
        let c = random_candidates(40, 3, 8, 11);
        let chosen = [3, 7, 9, 20, 33];
        let current = c.leverages(&c.regularised(&chosen)).unwrap();
        let free: Vec<usize> = (0..40).filter(|j| !chosen.contains(j)).collect();
        for s in chosen {
            let (own, gains) = c.swap_gains(&current, s, &free).unwrap();
            let mut base = c.regularised(&chosen);
            base.gemm_tr(-1.0, c.block(s), c.block(s), 1.0);
            let direct = c.gains(Criterion::D, &base, &free);
            let own_direct = c.gains(Criterion::D, &base, &[s])[0];
            assert!(
                (own - own_direct).abs() <= 1e-8 * own_direct.abs().max(1.0),
                "{own} vs {own_direct}"
            );
            for (a, b) in gains.iter().zip(&direct) {
                assert!((a - b).abs() <= 1e-8 * b.abs().max(1.0), "{a} vs {b}");
            }
        }
    }

    /// The fast D exchange by leverages makes the decisions of the exchange by gains.
    #[test]
    fn leverage_exchange_is_the_gain_exchange() {
        for (seed, m) in [(11, 3), (12, 2), (13, 6)] {
            let c = random_candidates(60, m, 8, seed);
            let greedy = c.greedy(Criterion::D, 5);
            assert!(c.rows(&greedy) >= 8);
            let fast = c.exchange_d(&greedy);
            assert_eq!(fast, c.exchange_by_gains(Criterion::D, &greedy));
            // Started from a poor set, so that it has to swap.
            let (chosen, swaps) = c.exchange_d(&[0, 1, 2, 3, 4]);
            assert!(swaps > 0);
            assert_eq!(
                (chosen, swaps),
                c.exchange_by_gains(Criterion::D, &[0, 1, 2, 3, 4])
            );
        }
    }

    #[test]
    fn bad_blocks_are_refused() {
        assert!(Candidates::new(vec![]).is_err());
        assert!(Candidates::new(vec![Matrix::zeros(2, 3), Matrix::zeros(2, 4)]).is_err());
        assert!(Candidates::new(vec![Matrix::from_element(1, 2, f64::NAN)]).is_err());
        assert_eq!(Criterion::parse("D"), Some(Criterion::D));
        assert_eq!(Criterion::parse("x"), None);
        let c = random_candidates(3, 2, 2, 1);
        assert!(c.clone().with_weight(&Matrix::zeros(1, 3)).is_err());
        assert_eq!(c.value(Criterion::I, &[0, 1]), None, "I without a weight");
    }
}
