//! The convex relaxation of the optimal choice of K of N candidates, as a cross-check
//! of the greedy + exchange design and a bound on what any K of the candidates can
//! reach: continuous weights wᵢ in place of "chosen or not", M(w) = Σ wᵢ JᵢᵀJᵢ,
//!
//! - D: maximise f(w) = log det M(w),
//! - A, I: minimise f(w) = trace(C M(w)⁻¹ Cᵀ) (A: C = I),
//!
//! subject to Σ wᵢ = K, 0 ≤ wᵢ ≤ 1: a convex problem whose optimum f* bounds every
//! K-subset's value (from above for D, from below for A and I).
//!
//! # Algorithm
//! The multiplicative algorithm for optimal approximate designs (Titterington 1976,
//! "Algorithms for computing D-optimal designs on a finite design space", Conference
//! on Information Sciences and Systems; Silvey, Titterington & Torsney 1978, "An
//! algorithm for optimal designs on a finite design space", Comm. Statist. A 7(14);
//! Yu 2010, "Monotonic convergence of a general algorithm for computing optimal
//! designs", Ann. Statist. 38(3)): wᵢ ← wᵢ gᵢ(w)^ρ/λ with the directional derivative
//! gᵢ of candidate i,
//!
//! - D: gᵢ = trace(Jᵢ M⁻¹ Jᵢᵀ) (the variance function; Σ wᵢ gᵢ = p), ρ = 1;
//! - A, I: gᵢ = trace(Jᵢ M⁻¹CᵀC M⁻¹ Jᵢᵀ) (Σ wᵢ gᵢ = f(w)), ρ = 1/2 (Yu 2010: monotone
//!   for the linear criteria).
//!
//! The bound wᵢ ≤ 1 is held by capping: wᵢ ← min(1, wᵢ gᵢ^ρ/λ) with λ chosen so that
//! the weights still sum to K — the bounded-design version of the update (Uciński
//! 2005, *Optimal Measurement Methods for Distributed Parameter System
//! Identification*, "clusterization-free" designs, whose optimality condition it
//! reaches: gᵢ ≥ c where wᵢ = 1, gᵢ ≤ c where wᵢ = 0, gᵢ = c between).
//!
//! # Certificate
//! f is concave (D) or convex (A, I) with gradient ±gᵢ, so for any feasible v the
//! tangent bounds f(v) by f(w) ± Σ (vᵢ − wᵢ) gᵢ; the extreme over the feasible set
//! puts vᵢ = 1 on the K largest gᵢ. With the gap G = (sum of the K largest gᵢ) − Σ wᵢgᵢ:
//!
//! D: f* ≤ f(w) + G,  A, I: f* ≥ f(w) − G,
//!
//! bounds that hold at every iterate, whatever the convergence. The iterations stop
//! when G is below [`GAP_TOLERANCE`] (D: in log det; A, I: relative to f) or after
//! [`MAX_ITERATIONS`]. The ridge εI of the selection is in M(w); it makes log det
//! larger and trace(C M⁻¹ Cᵀ) smaller, so the bounds hold for the ridge-free values.
//!
//! # Rounding
//! The K candidates of largest weight (ties to the lowest index), then the Fedorov
//! exchange from there ([`Candidates::exchange`]).

use super::{log_det, product, Candidates, Criterion};
use nalgebra::Cholesky;
use rayon::prelude::*;

/// The iterations stop when the duality gap G (module doc) is below this: in log det
/// for D (a factor e^G on the determinant, 1e-3 → 0.1 %), relative to f for A and I.
pub const GAP_TOLERANCE: f64 = 1e-3;

/// At most this many multiplicative updates.
pub const MAX_ITERATIONS: usize = 300;

/// The relaxation's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// The criterion relaxed (D, A or I).
    pub criterion: Criterion,
    /// The weights (Σ = K, each in [0, 1]).
    pub weights: Vec<f64>,
    /// f(w) at the weights (with the selection's ridge εI in M).
    pub value: f64,
    /// The certificate f(w) ± G: no K-subset has a larger log det (D), a smaller
    /// trace (A, I).
    pub bound: f64,
    /// Multiplicative updates made.
    pub iterations: usize,
    /// The K candidates of largest weight.
    pub rounded: Vec<usize>,
    /// The criterion's value of `rounded` (no ridge; `None`: singular).
    pub rounded_value: Option<f64>,
    /// `rounded` after the exchange passes.
    pub exchanged: Vec<usize>,
    /// The criterion's value of `exchanged`.
    pub exchanged_value: Option<f64>,
}

/// The weights min(1, vᵢ/λ) with λ such that they sum to `k`, for vᵢ ≥ 0 of which more
/// than `k` are positive: with the t largest capped, λ = (Σ of the others)/(k − t),
/// the smallest t for which the largest uncapped vᵢ/λ is ≤ 1.
fn capped(v: &[f64], k: f64) -> Vec<f64> {
    let mut sorted = v.to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let mut tail: f64 = sorted.iter().sum();
    let mut lambda = tail / k;
    for (t, &vt) in sorted.iter().enumerate() {
        if (t as f64) >= k {
            break;
        }
        lambda = tail / (k - t as f64);
        if vt <= lambda {
            break;
        }
        tail -= vt;
    }
    v.iter().map(|x| (x / lambda).min(1.0)).collect()
}

impl Candidates {
    /// The directional derivatives gᵢ of every candidate (module doc) and f(w), for
    /// M = Σ wᵢ JᵢᵀJᵢ + εI; `None` when M cannot be factored, or for I without a weight.
    fn derivatives(&self, criterion: Criterion, weights: &[f64]) -> Option<(Vec<f64>, f64)> {
        let mut scaled = self.stacked.clone();
        for (i, w) in weights.iter().enumerate() {
            let (at, m) = (self.offsets[i], self.offsets[i + 1] - self.offsets[i]);
            scaled.rows_mut(at, m).scale_mut(w.sqrt());
        }
        let mut m = product(&scaled, true, &scaled);
        for k in 0..self.params {
            m[(k, k)] += self.ridge;
        }
        let chol = Cholesky::new(m)?;
        let inverse = chol.inverse();
        let (g, f) = match criterion {
            Criterion::D => (inverse, log_det(&chol)),
            Criterion::A | Criterion::I => {
                // C M⁻¹ with C the p × p factor of the weight (A: C = I);
                // f = trace(C M⁻¹ Cᵀ) = Σ (C M⁻¹) ∘ C.
                let (cm, f) = match (criterion, &self.weight) {
                    (Criterion::A, _) => {
                        let f = inverse.trace();
                        (inverse, f)
                    }
                    (_, Some(c)) => {
                        let cm = c * inverse;
                        let f = cm.component_mul(c).sum();
                        (cm, f)
                    }
                    (_, None) => return None,
                };
                (product(&cm, true, &cm), f)
            }
            Criterion::E => return None,
        };
        let y = product(&self.stacked, false, &g);
        let d = (0..self.len())
            .into_par_iter()
            .map(|i| {
                self.rows_of(&self.stacked, i)
                    .component_mul(&self.rows_of(&y, i))
                    .sum()
            })
            .collect();
        Some((d, f))
    }

    /// The relaxation of the choice of `k` candidates by `criterion` (module doc),
    /// rounded and exchanged; `k` is clamped to [1, N]. `None` for E (not relaxed
    /// here), for I without a weight, and when the uniform weights' M is singular.
    pub fn relaxation(&self, criterion: Criterion, k: usize) -> Option<Relaxation> {
        let n = self.len();
        let k = k.clamp(1, n);
        let kf = k as f64;
        let (sign, rho) = match criterion {
            Criterion::D => (1.0, 1.0),
            Criterion::A | Criterion::I => (-1.0, 0.5),
            Criterion::E => return None,
        };
        let mut weights = vec![kf / n as f64; n];
        let (mut value, mut bound, mut iterations) = (f64::NAN, f64::NAN, 0);
        while let Some((g, f)) = self.derivatives(criterion, &weights) {
            let mut top = g.clone();
            top.sort_by(|a, b| b.total_cmp(a));
            let along: f64 = weights.iter().zip(&g).map(|(w, g)| w * g).sum();
            let gap = (top[..k].iter().sum::<f64>() - along).max(0.0);
            (value, bound) = (f, f + sign * gap);
            let scale = if criterion == Criterion::D { 1.0 } else { f.abs() };
            if gap <= GAP_TOLERANCE * scale || iterations == MAX_ITERATIONS || k == n {
                break;
            }
            let v: Vec<f64> = weights
                .iter()
                .zip(&g)
                .map(|(w, g)| w * g.max(0.0).powf(rho))
                .collect();
            weights = capped(&v, kf);
            iterations += 1;
        }
        if value.is_nan() {
            return None;
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| weights[b].total_cmp(&weights[a]).then(a.cmp(&b)));
        let rounded: Vec<usize> = order[..k].to_vec();
        let (exchanged, _) = self.exchange(criterion, &rounded);
        Some(Relaxation {
            criterion,
            rounded_value: self.value(criterion, &rounded),
            exchanged_value: self.value(criterion, &exchanged),
            weights,
            value,
            bound,
            iterations,
            rounded,
            exchanged,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Matrix;

    #[test]
    fn capped_weights_sum_to_k_within_the_box() {
        // Hand-computed: v = (8, 1, 1, 0), k = 2: capping 8 leaves λ = 2/1 = 2 ≥ 1,
        // so w = (1, 0.5, 0.5, 0).
        assert_eq!(capped(&[8.0, 1.0, 1.0, 0.0], 2.0), vec![1.0, 0.5, 0.5, 0.0]);
        // Nothing to cap: plain rescaling.
        assert_eq!(capped(&[1.0, 1.0, 2.0], 2.0), vec![0.5, 0.5, 1.0]);
    }

    /// For D, A and I: the certificate bounds the exhaustive optimum, the relaxed
    /// optimum is at least as good as every subset, the relaxation reaches its
    /// tolerance, and rounding + exchange comes close to the optimum.
    #[test]
    fn the_bound_holds_and_the_rounding_is_near_the_optimum() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let c = Candidates::new(
            (0..14)
                .map(|_| Matrix::from_fn(2, 4, |_, _| rng.random_range(-1.0..1.0)))
                .collect(),
        )
        .unwrap()
        .with_weight(&Matrix::from_fn(3, 4, |_, _| rng.random_range(-1.0..1.0)))
        .unwrap();
        for criterion in [Criterion::D, Criterion::A, Criterion::I] {
            let r = c.relaxation(criterion, 4).unwrap();
            // The value is the criterion of M(w) + εI, computed directly.
            let mut m = Matrix::identity(4, 4) * c.ridge;
            for (i, w) in r.weights.iter().enumerate() {
                m += c.block(i).transpose() * c.block(i) * *w;
            }
            let direct = criterion.value(&m, c.weight.as_ref()).unwrap();
            assert!(
                (r.value - direct).abs() <= 1e-9 * direct.abs(),
                "{criterion:?}: {} vs {direct}",
                r.value
            );
            assert!((r.weights.iter().sum::<f64>() - 4.0).abs() < 1e-9);
            assert!(r.weights.iter().all(|w| (0.0..=1.0).contains(w)));
            let scale = if criterion == Criterion::D { 1.0 } else { r.value };
            assert!((r.bound - r.value).abs() <= GAP_TOLERANCE * scale, "{r:?}");
            let mut best = None::<f64>;
            for a in 0..14 {
                for b in a + 1..14 {
                    for e in b + 1..14 {
                        for f in e + 1..14 {
                            let v = c.value(criterion, &[a, b, e, f]).unwrap();
                            if best.is_none_or(|x| criterion.better(v, x)) {
                                best = Some(v);
                            }
                        }
                    }
                }
            }
            let best = best.unwrap();
            // The relaxed value (with the ridge) and the bound are at least as good as
            // the best subset: for D larger, for A and I smaller.
            let at_least = |bound: f64| !criterion.better(best, bound + 1e-9 * bound.abs().max(1.0));
            assert!(
                at_least(r.bound),
                "{criterion:?}: optimum {best}, bound {}",
                r.bound
            );
            assert!(
                at_least(r.value),
                "{criterion:?}: a subset beats the relaxed optimum"
            );
            let x = r.exchanged_value.unwrap();
            assert!(!criterion.better(r.rounded_value.unwrap(), x), "{criterion:?}");
            // Near the optimum: within 0.5 in log det, within 30 % in trace.
            let near = if criterion == Criterion::D {
                x >= best - 0.5
            } else {
                x <= 1.3 * best
            };
            assert!(near, "{criterion:?}: {x} vs {best}");
        }
    }

    /// Two directions, each seen by three identical candidates, K = 2: the optimum
    /// puts a total weight 1 on each direction (log det = 0), the weights within a
    /// direction alike.
    #[test]
    fn symmetric_case_by_hand() {
        let e = |j: usize| Matrix::from_fn(1, 2, |_, c| if c == j { 1.0 } else { 0.0 });
        let c = Candidates::new(vec![e(0), e(0), e(0), e(1), e(1), e(1)]).unwrap();
        let r = c.relaxation(Criterion::D, 2).unwrap();
        for w in &r.weights {
            assert!((w - 1.0 / 3.0).abs() < 1e-9, "{:?}", r.weights);
        }
        assert!(r.value.abs() < 1e-6 && r.bound >= -1e-12);
        assert_eq!(r.exchanged_value.map(|v| v.abs() < 1e-12), Some(true));
    }
}
