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
//!   Each is an mᵢ × mᵢ problem after O(mᵢ p²) triangular solves, so a step over N
//!   candidates costs O(N m p²).
//! - **Fedorov exchange**: for each chosen s in turn, B = M − JₛᵀJₛ; if the best
//!   unchosen j gains more on B than s does, s is replaced by j. Passes repeat until a
//!   whole pass makes no swap (each swap strictly improves the criterion, so this
//!   ends); M is rebuilt from its blocks after each swap, so no drift accumulates.
//!
//! Ties go to the lowest candidate index: the result is deterministic, and the same
//! with any number of threads (the gains are computed independently, in parallel).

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
        Ok(Candidates {
            blocks,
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
        let l = chol.l();
        among
            .par_iter()
            .map(|&j| {
                let jt = self.blocks[j].transpose();
                match criterion {
                    Criterion::E => {
                        let mut m = base.clone();
                        m.gemm(1.0, &jt, &self.blocks[j], 1.0);
                        smallest_eigenvalue(&m)
                    }
                    Criterion::D | Criterion::A | Criterion::I => {
                        let Some(w) = l.solve_lower_triangular(&jt) else {
                            return f64::NEG_INFINITY;
                        };
                        let mut s = w.tr_mul(&w);
                        for k in 0..s.nrows() {
                            s[(k, k)] += 1.0;
                        }
                        let Some(sc) = Cholesky::<f64, Dyn>::new(s) else {
                            return f64::NEG_INFINITY;
                        };
                        if criterion == Criterion::D {
                            2.0 * sc.l_dirty().diagonal().iter().map(|d| d.ln()).sum::<f64>()
                        } else {
                            let Some(mut u) = l.tr_solve_lower_triangular(&w) else {
                                return f64::NEG_INFINITY;
                            };
                            if criterion == Criterion::I {
                                match &self.weight {
                                    Some(c) => u = c * u,
                                    None => return f64::NEG_INFINITY,
                                }
                            }
                            (sc.inverse() * u.tr_mul(&u)).trace()
                        }
                    }
                }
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
    pub fn exchange(&self, criterion: Criterion, chosen: &[usize]) -> (Vec<usize>, usize) {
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
                let best = argmax(&gains);
                let tolerance = SWAP_TOLERANCE * gains[best].abs().max(own.abs());
                if gains[best] > own + tolerance {
                    let j = free[best];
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

/// The index of the largest value (the first of equals; NaN never wins).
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
