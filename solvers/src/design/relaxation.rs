//! The convex relaxation of the D-optimal choice of K of N candidates, as a
//! cross-check of the greedy + exchange design: continuous weights wᵢ in place of
//! "chosen or not",
//!
//! maximise f(w) = log det(Σ wᵢ JᵢᵀJᵢ) subject to Σ wᵢ = K, 0 ≤ wᵢ ≤ 1,
//!
//! a concave problem whose optimum f* bounds every K-subset's log det from above.
//!
//! # Algorithm
//! The multiplicative algorithm for D-optimal approximate designs (Titterington 1976,
//! "Algorithms for computing D-optimal designs on a finite design space", Conference
//! on Information Sciences and Systems; Silvey, Titterington & Torsney 1978, "An
//! algorithm for optimal designs on a finite design space", Comm. Statist. A 7(14)):
//! wᵢ ← wᵢ dᵢ(w)/λ with dᵢ = trace(Jᵢ M(w)⁻¹ Jᵢᵀ), the variance function of
//! candidate i (Σ wᵢ dᵢ = p, so λ = p/K keeps Σ wᵢ = K). The bound wᵢ ≤ 1 is held by
//! capping: wᵢ ← min(1, wᵢ dᵢ/λ) with λ chosen so that the weights still sum to K —
//! the bounded-design version of the update (Uciński 2005, *Optimal Measurement
//! Methods for Distributed Parameter System Identification*, "clusterization-free"
//! designs, whose optimality condition it reaches: dᵢ ≥ c where wᵢ = 1, dᵢ ≤ c
//! where wᵢ = 0, dᵢ = c between).
//!
//! # Certificate
//! f is concave with gradient dᵢ, so for any feasible v, f(v) ≤ f(w) + Σ (vᵢ − wᵢ) dᵢ;
//! the largest right-hand side over the feasible set puts vᵢ = 1 on the K largest dᵢ:
//!
//! f* ≤ f(w) + (sum of the K largest dᵢ) − p,
//!
//! a bound that holds at every iterate, whatever the convergence. The iterations stop
//! when this gap is below [`GAP_TOLERANCE`] or after [`MAX_ITERATIONS`].
//!
//! # Rounding
//! The K candidates of largest weight (ties to the lowest index), then the Fedorov
//! exchange from there ([`Candidates::exchange`]).

use super::{log_det, product, Candidates, Criterion};
use nalgebra::Cholesky;
use rayon::prelude::*;

/// The iterations stop when the duality gap (module doc) is below this (in log det:
/// a factor e^gap on the determinant, 1e-3 → 0.1 %).
pub const GAP_TOLERANCE: f64 = 1e-3;

/// At most this many multiplicative updates.
pub const MAX_ITERATIONS: usize = 300;

/// The relaxation's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// The weights (Σ = K, each in [0, 1]).
    pub weights: Vec<f64>,
    /// f(w) = log det(Σ wᵢ JᵢᵀJᵢ + εI) at the weights (ε the selection's ridge).
    pub log_det: f64,
    /// The certificate f(w) + gap: no K-subset has a larger log det.
    pub upper_bound: f64,
    /// Multiplicative updates made.
    pub iterations: usize,
    /// The K candidates of largest weight.
    pub rounded: Vec<usize>,
    /// The log det of `rounded` (no ridge; `None`: singular).
    pub rounded_value: Option<f64>,
    /// `rounded` after the exchange passes.
    pub exchanged: Vec<usize>,
    /// The log det of `exchanged`.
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
    /// The variance functions dᵢ = trace(Jᵢ M⁻¹ Jᵢᵀ) of every candidate and log det M
    /// for M = Σ wᵢ JᵢᵀJᵢ + εI; `None` when M cannot be factored.
    fn variance_functions(&self, weights: &[f64]) -> Option<(Vec<f64>, f64)> {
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
        let y = product(&self.stacked, false, &chol.inverse());
        let d = (0..self.len())
            .into_par_iter()
            .map(|i| {
                self.rows_of(&self.stacked, i)
                    .component_mul(&self.rows_of(&y, i))
                    .sum()
            })
            .collect();
        Some((d, log_det(&chol)))
    }

    /// The relaxation of the D-optimal choice of `k` candidates (module doc), rounded
    /// and exchanged. `k` is clamped to [1, N].
    pub fn relaxation(&self, k: usize) -> Relaxation {
        let n = self.len();
        let k = k.clamp(1, n);
        let kf = k as f64;
        let mut weights = vec![kf / n as f64; n];
        let (mut log_det, mut upper_bound, mut iterations) = (f64::NEG_INFINITY, f64::INFINITY, 0);
        while let Some((d, f)) = self.variance_functions(&weights) {
            let mut top = d.clone();
            top.sort_by(|a, b| b.total_cmp(a));
            let p: f64 = weights.iter().zip(&d).map(|(w, d)| w * d).sum();
            (log_det, upper_bound) = (f, f + top[..k].iter().sum::<f64>() - p);
            if upper_bound - log_det <= GAP_TOLERANCE || iterations == MAX_ITERATIONS || k == n {
                break;
            }
            let v: Vec<f64> = weights.iter().zip(&d).map(|(w, d)| w * d).collect();
            weights = capped(&v, kf);
            iterations += 1;
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| weights[b].total_cmp(&weights[a]).then(a.cmp(&b)));
        let rounded: Vec<usize> = order[..k].to_vec();
        let (exchanged, _) = self.exchange(Criterion::D, &rounded);
        Relaxation {
            rounded_value: self.value(Criterion::D, &rounded),
            exchanged_value: self.value(Criterion::D, &exchanged),
            weights,
            log_det,
            upper_bound,
            iterations,
            rounded,
            exchanged,
        }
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

    /// The certificate bounds the exhaustive optimum, the relaxation reaches its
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
        .unwrap();
        let r = c.relaxation(4);
        assert!((r.weights.iter().sum::<f64>() - 4.0).abs() < 1e-9);
        assert!(r.weights.iter().all(|w| (0.0..=1.0).contains(w)));
        assert!(r.upper_bound - r.log_det <= GAP_TOLERANCE, "{r:?}");
        let mut best = f64::NEG_INFINITY;
        for a in 0..14 {
            for b in a + 1..14 {
                for e in b + 1..14 {
                    for f in e + 1..14 {
                        best = best.max(c.value(Criterion::D, &[a, b, e, f]).unwrap());
                    }
                }
            }
        }
        assert!(
            best <= r.upper_bound,
            "optimum {best} above the bound {}",
            r.upper_bound
        );
        assert!(best <= r.log_det + 1e-6, "a subset beats the relaxed optimum");
        let x = r.exchanged_value.unwrap();
        assert!(
            x >= r.rounded_value.unwrap() - 1e-12 && x >= best - 0.5,
            "{x} vs {best}"
        );
    }

    /// Two directions, each seen by three identical candidates, K = 2: the optimum
    /// puts a total weight 1 on each direction (log det = 0), the weights within a
    /// direction alike.
    #[test]
    fn symmetric_case_by_hand() {
        let e = |j: usize| Matrix::from_fn(1, 2, |_, c| if c == j { 1.0 } else { 0.0 });
        let c = Candidates::new(vec![e(0), e(0), e(0), e(1), e(1), e(1)]).unwrap();
        let r = c.relaxation(2);
        for w in &r.weights {
            assert!((w - 1.0 / 3.0).abs() < 1e-9, "{:?}", r.weights);
        }
        assert!(r.log_det.abs() < 1e-6 && r.upper_bound >= -1e-12);
        assert_eq!(r.exchanged_value.map(|v| v.abs() < 1e-12), Some(true));
    }
}
