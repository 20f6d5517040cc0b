//! Tests between solvers on the same trials: the Wilcoxon signed-rank test of paired
//! differences (Wilcoxon 1945) and Holm's step-down correction for many pairs
//! (Holm 1979).

/// The result of a two-sided Wilcoxon signed-rank test of paired samples a, b.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedRank {
    /// Pairs with a non-zero difference (zeros are dropped, Wilcoxon's rule).
    pub n: usize,
    /// Sum of the ranks of |aᵢ − bᵢ| where aᵢ > bᵢ (tied ranks averaged).
    pub w_plus: f64,
    /// Sum of the ranks where aᵢ < bᵢ.
    pub w_minus: f64,
    /// Two-sided p-value, normal approximation with tie and continuity corrections:
    /// z = (min(W⁺, W⁻) − n(n+1)/4 + ½) / √(n(n+1)(2n+1)/24 − Σ(t³ − t)/48), t the
    /// sizes of the tie groups. 1 when n = 0.
    pub p: f64,
}

/// The complementary error function, Numerical Recipes' Chebyshev fit `erfcc`
/// (Press et al., *Numerical Recipes*, 2nd ed., §6.2): relative error below 1.2e-7.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Two-sided p-value of a standard normal statistic z.
fn two_sided(z: f64) -> f64 {
    erfc(z.abs() / std::f64::consts::SQRT_2).min(1.0)
}

/// Wilcoxon signed-rank test of the pairs (aᵢ, bᵢ); pairs with a non-finite member are
/// left out (the caller decides what a failed run is worth).
pub fn signed_rank(a: &[f64], b: &[f64]) -> SignedRank {
    let mut d: Vec<f64> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| x - y)
        .filter(|d| *d != 0.0)
        .collect();
    d.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
    let n = d.len();
    let (mut w_plus, mut w_minus, mut ties) = (0.0, 0.0, 0.0);
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && d[j + 1].abs() == d[i].abs() {
            j += 1;
        }
        // Ranks i+1 … j+1 share their mean.
        let rank = (i + j + 2) as f64 / 2.0;
        let t = (j - i + 1) as f64;
        ties += t * t * t - t;
        for v in &d[i..=j] {
            if *v > 0.0 {
                w_plus += rank;
            } else {
                w_minus += rank;
            }
        }
        i = j + 1;
    }
    let p = if n == 0 {
        1.0
    } else {
        let nf = n as f64;
        let mean = nf * (nf + 1.0) / 4.0;
        let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - ties / 48.0;
        if var <= 0.0 {
            1.0
        } else {
            let t = f64::min(w_plus, w_minus);
            two_sided(((t - mean + 0.5).min(0.0)) / var.sqrt())
        }
    };
    SignedRank {
        n,
        w_plus,
        w_minus,
        p,
    }
}

/// Holm's step-down adjustment of the p-values `p` (in their order): with p₍₁₎ ≤ … ≤
/// p₍ₘ₎, p̃₍ᵢ₎ = max over j ≤ i of min(1, (m − j + 1) p₍ⱼ₎). Rejecting p̃ < α controls the
/// family-wise error rate at α.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut out = vec![1.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The worked example of the Wilcoxon signed-rank test on Wikipedia (ten pairs,
    /// one zero difference dropped, one tie): W⁺ = 27, W⁻ = 18 by hand; the normal
    /// approximation gives z = (18 − 22.5 + 0.5)/√(71.25 − 6/48) = −0.4743, p = 0.6353.
    #[test]
    fn wilcoxon_matches_the_textbook_example() {
        let a = [
            125.0, 115.0, 130.0, 140.0, 140.0, 115.0, 140.0, 125.0, 140.0, 135.0,
        ];
        let b = [
            110.0, 122.0, 125.0, 120.0, 140.0, 124.0, 123.0, 137.0, 135.0, 145.0,
        ];
        let r = signed_rank(&a, &b);
        assert_eq!(r.n, 9);
        assert_eq!((r.w_plus, r.w_minus), (27.0, 18.0));
        assert!((r.p - 0.6353).abs() < 5e-4, "{}", r.p);
        // Symmetric in the order of the samples.
        assert_eq!(signed_rank(&b, &a).p, r.p);
        // All ten differences of one sign: W⁻ = 0, z = (0 − 27.5 + 0.5)/√96.25 = −2.7521, p = 0.005922.
        let c: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        let r = signed_rank(&c, &[0.0; 10]);
        assert!((r.p - 0.005922).abs() < 1e-5, "{}", r.p);
        assert_eq!(signed_rank(&[1.0], &[1.0]).p, 1.0);
    }

    #[test]
    fn erfc_and_holm_match_hand_values() {
        // erfc(1) = 0.157299207…, erfc(0) = 1.
        assert!((erfc(1.0) - 0.157_299_207).abs() < 1e-7);
        assert!((erfc(0.0) - 1.0).abs() < 1e-7);
        assert!((erfc(-1.0) - 1.842_700_793).abs() < 1e-7);
        // Sorted 0.005, 0.01, 0.03, 0.04 → 4·0.005, 3·0.01, 2·0.03, max(0.06, 0.04).
        let adjusted = holm(&[0.01, 0.04, 0.03, 0.005]);
        for (got, want) in adjusted.iter().zip([0.03, 0.06, 0.06, 0.02]) {
            assert!((got - want).abs() < 1e-12, "{adjusted:?}");
        }
    }
}
