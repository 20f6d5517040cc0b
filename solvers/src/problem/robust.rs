//! Robust losses on residual blocks, as a wrapper problem every back end sees through
//! the same traits.
//!
//! A loss ρ acts on the squared norm s = ‖rᵢ‖² of each residual block (the Ceres and
//! scipy `least_squares` conventions, with ρ(s) ≈ s for small s):
//!
//! | loss | ρ(s) |
//! |---|---|
//! | linear | s |
//! | huber | s for s ≤ 1, 2√s − 1 otherwise |
//! | soft-l1 | 2(√(1+s) − 1) |
//! | cauchy | ln(1+s) |
//!
//! With scale S the loss is ρ_S(s) = S² ρ(s/S²), so blocks much smaller than S are
//! unchanged. The robust cost is ½ Σᵢ ρ_S(‖rᵢ‖²).
//!
//! [`Robust`] hands every back end the robustified residual r̃ᵢ = √(ρ(sᵢ)/sᵢ) rᵢ, so
//! that ½‖r̃‖² is the robust cost (what the scalar back ends minimise and the
//! Levenberg–Marquardt acceptance test measures), and the Jacobian in Triggs'
//! corrected form (Triggs et al. 2000, "Bundle adjustment — a modern synthesis",
//! §4.3; Ceres `internal/ceres/corrector.cc`): J̃ᵢ = √ρ′ (I − α r̂ᵢ r̂ᵢᵀ) Jᵢ with
//! r̂ᵢ = rᵢ/‖rᵢ‖. Ceres pairs it with the residual √ρ′ r and clamps α to 0 where
//! ρ″ ≤ 0 (every loss here). Here the residual is √(ρ/s) r, and α = 1 − √(ρ′s/ρ)
//! makes J̃ᵀr̃ = Σ ρ′ Jᵢᵀrᵢ, the exact gradient of the robust cost; the Gauss–Newton
//! matrix is then J̃ᵀJ̃ = Σ ρ′ (JᵢᵀJᵢ − (1 − ρ′s/ρ) Jᵢᵀr̂ᵢr̂ᵢᵀJᵢ), positive
//! semi-definite, with a rank-one curvature term of the sign of ρ″ (0 ≤ 1 − ρ′s/ρ < 1
//! for a concave ρ with ρ(0) = 0).

use super::{
    linear_model::Linearization, Blocks, Jacobian, JacobianModel, LinearConfig, LinearModel,
    LinearModelSource, Matrix, Merit, ParameterInfo, ProblemError, Residuals, Vector,
};
use std::fmt;
use std::str::FromStr;

/// The shape of a robust loss ρ(s) on a block's squared norm s (unit scale).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// ρ(s) = s: ordinary least squares.
    Linear,
    /// ρ(s) = s for s ≤ 1, 2√s − 1 otherwise.
    Huber,
    /// ρ(s) = 2(√(1+s) − 1).
    SoftL1,
    /// ρ(s) = ln(1+s).
    Cauchy,
}

impl Loss {
    /// Every loss, in the order the documentation lists them.
    pub const ALL: [Loss; 4] = [Loss::Linear, Loss::Huber, Loss::SoftL1, Loss::Cauchy];

    /// The name on the command line (`linear`, `huber`, `soft-l1`, `cauchy`).
    pub fn as_str(self) -> &'static str {
        match self {
            Loss::Linear => "linear",
            Loss::Huber => "huber",
            Loss::SoftL1 => "soft-l1",
            Loss::Cauchy => "cauchy",
        }
    }

    /// [ρ(s), ρ′(s), ρ″(s)] at unit scale, s ≥ 0 (Ceres' `LossFunction::Evaluate`).
    pub fn evaluate(self, s: f64) -> [f64; 3] {
        match self {
            Loss::Linear => [s, 1.0, 0.0],
            Loss::Huber if s <= 1.0 => [s, 1.0, 0.0],
            Loss::Huber => {
                let r = s.sqrt();
                [2.0 * r - 1.0, 1.0 / r, -0.5 / (s * r)]
            }
            Loss::SoftL1 => {
                // 2(t − 1) written as 2s/(t + 1), exact for small s.
                let t = (1.0 + s).sqrt();
                [2.0 * s / (t + 1.0), 1.0 / t, -0.5 / ((1.0 + s) * t)]
            }
            Loss::Cauchy => [s.ln_1p(), 1.0 / (1.0 + s), -1.0 / ((1.0 + s) * (1.0 + s))],
        }
    }
}

impl fmt::Display for Loss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Loss {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Loss::ALL
            .into_iter()
            .find(|l| l.as_str() == s)
            .ok_or_else(|| format!("unknown loss {s:?}; the losses are linear, huber, soft-l1, cauchy"))
    }
}

/// A loss with its scale S: ρ_S(s) = S² ρ(s/S²).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ScaledLoss {
    /// The loss.
    pub loss: Loss,
    /// The scale S (> 0, finite), in the residual's units.
    pub scale: f64,
}

impl ScaledLoss {
    /// The loss at scale `scale`; fails unless the scale is finite and positive.
    pub fn new(loss: Loss, scale: f64) -> Result<Self, String> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!("loss scale {scale} must be a finite number > 0"));
        }
        Ok(ScaledLoss { loss, scale })
    }

    /// [ρ_S(s), ρ_S′(s), ρ_S″(s)] = [S²ρ(s/S²), ρ′(s/S²), ρ″(s/S²)/S²].
    pub fn evaluate(&self, s: f64) -> [f64; 3] {
        let c = self.scale * self.scale;
        let [r0, r1, r2] = self.loss.evaluate(s / c);
        [c * r0, r1, r2 / c]
    }

    /// The robust cost ½ Σᵢ ρ_S(‖rᵢ‖²) of a residual vector in blocks of `rows`.
    pub fn cost(&self, r: &Vector, rows: usize) -> f64 {
        r.as_slice()
            .chunks(rows)
            .map(|b| self.evaluate(b.iter().map(|v| v * v).sum())[0])
            .sum::<f64>()
            * 0.5
    }

    /// Per block: the residual factor g = √(ρ/s) (r̃ = g r) and the Jacobian's
    /// factors (√ρ′, α/s) of J̃ = √ρ′ (J − (α/s) r (rᵀJ)) ([module docs](self)).
    fn factors(&self, s: f64) -> (f64, f64, f64) {
        let [rho, rho1, _] = self.evaluate(s);
        if s == 0.0 || rho == 0.0 {
            // ρ(s)/s → ρ′(0) = 1 as s → 0.
            return (rho1.sqrt(), rho1.sqrt(), 0.0);
        }
        let g = (rho / s).sqrt();
        let sqrt_rho1 = rho1.sqrt();
        let alpha = 1.0 - sqrt_rho1 / g;
        (g, sqrt_rho1, alpha / s)
    }
}

/// The median of `v` (the mean of the two middle values for an even count); None when
/// `v` is empty or holds a non-finite value.
fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() || v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// A robust scale from residuals: 1.4826 · MAD of the block norms ‖rᵢ‖/√k (k rows a
/// block), MAD = median |xᵢ − median x| (the normal-consistent median absolute
/// deviation, Rousseeuw & Croux 1993). None when it is zero or not finite.
pub fn mad_scale(r: &Vector, rows: usize) -> Option<f64> {
    let k = (rows as f64).sqrt();
    let norms: Vec<f64> = r
        .as_slice()
        .chunks(rows)
        .map(|b| b.iter().map(|v| v * v).sum::<f64>().sqrt() / k)
        .collect();
    let m = median(norms.clone())?;
    let mad = median(norms.into_iter().map(|x| (x - m).abs()).collect())?;
    let s = 1.4826 * mad;
    (s.is_finite() && s > 0.0).then_some(s)
}

/// The χ² quantiles the robust scale uses.
#[derive(Debug, Clone, Copy)]
enum ChiSquareQuantile {
    /// The median, p = 0.5.
    Median,
    /// The inlier bound of [`inlier_scale`], p = 0.99.
    Inlier,
}

impl ChiSquareQuantile {
    /// The standard normal quantiles z_p and z_(1+p)/2 of this p.
    fn normal_quantiles(self) -> (f64, f64) {
        match self {
            ChiSquareQuantile::Median => (0.0, 0.674_489_750_196_081_7),
            ChiSquareQuantile::Inlier => (2.326_347_874_040_841, 2.575_829_303_548_901),
        }
    }

    /// The quantile of χ²ₖ: exact at k = 1 (χ²₁,ₚ = z²_(1+p)/2), else the Wilson–Hilferty
    /// cube-root approximation χ²ₖ,ₚ ≈ k (1 − 2/(9k) + z_p √(2/(9k)))³ (Wilson & Hilferty
    /// 1931; for these p within 1.5 % of the exact quantiles from k = 2 on, closer as k grows).
    fn of(self, k: usize) -> f64 {
        let (z, z_two_sided) = self.normal_quantiles();
        if k == 1 {
            return z_two_sided * z_two_sided;
        }
        let c = 2.0 / (9.0 * k as f64);
        k as f64 * (1.0 - c + z * c.sqrt()).powi(3)
    }
}

/// A robust σ from residual blocks of `rows` rows each: σ̂² = median ‖rᵢ‖² / median χ²ₖ.
/// For Gaussian rows of standard deviation σ, ‖rᵢ‖²/σ² ~ χ²ₖ, so σ̂ is consistent for
/// σ, and like the median it ignores up to half of the blocks however far off they are
/// (at k = 1 it is the classic median |rᵢ| / 0.6745). None when it is zero or not finite.
pub fn robust_sigma(r: &Vector, rows: usize) -> Option<f64> {
    let squares: Vec<f64> = r
        .as_slice()
        .chunks(rows)
        .map(|b| b.iter().map(|v| v * v).sum::<f64>())
        .collect();
    let s = (median(squares)? / ChiSquareQuantile::Median.of(rows)).sqrt();
    (s.is_finite() && s > 0.0).then_some(s)
}

/// The loss scale that keeps 99 % of inlier blocks in the loss's quadratic region: with
/// noise σ per row, an inlier's ‖rᵢ‖² is σ²χ²ₖ, and S = σ √χ²ₖ,₀.₉₉ (2.6σ for k = 1,
/// 3.4σ for k = 3, 4.1σ for k = 6) puts s = ‖rᵢ‖²/S² ≤ 1 for 99 % of them.
pub fn inlier_scale(sigma: f64, rows: usize) -> f64 {
    sigma * ChiSquareQuantile::Inlier.of(rows).sqrt()
}

/// Problem `P` under a robust loss on its blocks of `rows` consecutive residuals
/// ([module docs](self)).
#[derive(Debug, Clone)]
pub struct Robust<P> {
    inner: P,
    loss: ScaledLoss,
    rows: usize,
}

impl<P: Residuals> Robust<P> {
    /// `inner` under `loss`, its residuals in blocks of `rows` (e.g. one measurement);
    /// fails unless `rows` > 0 divides the number of residuals.
    pub fn new(inner: P, loss: ScaledLoss, rows: usize) -> Result<Self, ProblemError> {
        if rows == 0 || !inner.num_residuals().is_multiple_of(rows) {
            return Err(ProblemError::Evaluation(format!(
                "robust loss: {} residuals are not blocks of {rows} rows",
                inner.num_residuals()
            )));
        }
        Ok(Robust { inner, loss, rows })
    }

    /// The problem without the loss.
    pub fn inner(&self) -> &P {
        &self.inner
    }

    /// The loss and its scale.
    pub fn loss(&self) -> ScaledLoss {
        self.loss
    }
}

impl<P: Residuals> Residuals for Robust<P> {
    fn num_params(&self) -> usize {
        self.inner.num_params()
    }
    fn num_residuals(&self) -> usize {
        self.inner.num_residuals()
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        let mut r = self.inner.residuals(x)?;
        for b in r.as_mut_slice().chunks_mut(self.rows) {
            let (g, _, _) = self.loss.factors(b.iter().map(|v| v * v).sum());
            b.iter_mut().for_each(|v| *v *= g);
        }
        Ok(r)
    }
    fn parameters(&self) -> Vec<ParameterInfo> {
        self.inner.parameters()
    }
}

impl<P: Jacobian> Jacobian for Robust<P> {
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        let r = self.inner.residuals(x)?;
        let mut j = self.inner.jacobian(x)?;
        for (i, b) in r.as_slice().chunks(self.rows).enumerate() {
            let (_, sqrt_rho1, alpha_over_s) = self.loss.factors(b.iter().map(|v| v * v).sum());
            let mut rows = j.rows_mut(i * self.rows, self.rows);
            if alpha_over_s != 0.0 {
                let rb = Vector::from_column_slice(b);
                let rt_j = rb.transpose() * &rows;
                rows -= alpha_over_s * &rb * rt_j;
            }
            rows *= sqrt_rho1;
        }
        Ok(j)
    }
}

/// The inner problem's own merit (e.g. the thesis's GA fitness, Eq. 5.3–5.4), unchanged:
/// the loss acts on the residual cost ½‖r̃‖².
impl<P: Merit> Merit for Robust<P> {
    fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.inner.merit(x)
    }
}

impl<P: Blocks> Blocks for Robust<P> {
    fn num_blocks(&self) -> usize {
        self.inner.num_blocks()
    }
    fn restrict(&self, blocks: &[usize]) -> Self {
        Robust {
            inner: self.inner.restrict(blocks),
            loss: self.loss,
            rows: self.rows,
        }
    }
}

/// The linearised method under the loss as iteratively reweighted least squares: each
/// linearisation weights block i by ρ′(sᵢ) at the current state, ΔX = −√ρ′ rᵢ and
/// J = √ρ′ Jᵢ (Ceres' corrector with α = 0, its choice where ρ″ ≤ 0), so that the
/// undamped step solves the weighted least-squares problem of the current weights
/// (Holland & Welsch 1977). The thesis's variants do not apply and are ignored.
pub struct IrlsModel<'a, P> {
    robust: &'a Robust<P>,
    plain: JacobianModel<'a, P>,
}

impl<P: Jacobian> LinearModel for IrlsModel<'_, P> {
    fn num_params(&self) -> usize {
        self.plain.num_params()
    }
    fn linearize(&mut self) -> Result<Linearization, ProblemError> {
        let mut l = self.plain.linearize()?;
        let rows = self.robust.rows;
        for i in 0..l.error.len() / rows {
            let s = l.error.rows(i * rows, rows).norm_squared();
            let w = self.robust.loss.evaluate(s)[1].sqrt();
            l.error.rows_mut(i * rows, rows).scale_mut(w);
            l.jacobian.rows_mut(i * rows, rows).scale_mut(w);
        }
        Ok(l)
    }
    fn compensate(&mut self, delta: &Vector) -> Result<(), ProblemError> {
        self.plain.compensate(delta)
    }
    fn parameters(&self) -> Vector {
        self.plain.parameters()
    }
    fn diagnostics(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

impl<P: Jacobian> LinearModelSource for Robust<P> {
    type Model<'a>
        = IrlsModel<'a, P>
    where
        Self: 'a;
    fn linear_model<'a>(
        &'a self,
        x0: &Vector,
        _config: LinearConfig,
    ) -> Result<Self::Model<'a>, ProblemError> {
        Ok(IrlsModel {
            robust: self,
            plain: JacobianModel::new(&self.inner, x0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::finite_difference_jacobian;

    /// The χ² quantiles against exact values (k = 2: −2 ln(1 − p); the others from
    /// Abramowitz & Stegun Table 26.8), and σ̂ of Gaussian blocks, clean and with a third
    /// of them far off.
    #[test]
    fn robust_sigma_is_consistent_and_ignores_far_blocks() {
        for (k, median, q99) in [
            (1, 0.454_936, 6.634_897),
            (2, 1.386_294, 9.210_340),
            (3, 2.365_974, 11.344_867),
            (6, 5.348_121, 16.811_894),
            (9, 8.342_833, 21.665_994),
        ] {
            let m = ChiSquareQuantile::Median.of(k);
            let q = ChiSquareQuantile::Inlier.of(k);
            let tolerance = if k == 1 { 1e-6 } else { 1.5e-2 };
            assert!(
                (m / median - 1.0).abs() < tolerance,
                "median χ²_{k}: {m} against {median}"
            );
            assert!(
                (q / q99 - 1.0).abs() < tolerance,
                "χ²_{k},0.99: {q} against {q99}"
            );
        }
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for rows in [1, 3, 6] {
            let blocks = 10_000;
            let sigma = 2e-5;
            let r = Vector::from_iterator(
                rows * blocks,
                (0..rows * blocks).map(|i| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    // Every third block 1000 σ off.
                    sigma * z + if (i / rows) % 3 == 0 { 1000.0 * sigma } else { 0.0 }
                }),
            );
            let clean = Vector::from_iterator(
                rows * blocks,
                r.iter().enumerate().map(|(i, v)| {
                    if (i / rows) % 3 == 0 {
                        v - 1000.0 * sigma
                    } else {
                        *v
                    }
                }),
            );
            let of_clean = robust_sigma(&clean, rows).unwrap();
            assert!(
                (of_clean / sigma - 1.0).abs() < 0.05,
                "k = {rows}: clean σ̂ {of_clean:e}"
            );
            // A third of the blocks far off moves the median to the 3/4 quantile of the
            // inliers: σ̂ grows, but stays of the noise's size, not of the 1000 σ.
            let of_corrupted = robust_sigma(&r, rows).unwrap();
            assert!(
                of_corrupted < 2.0 * sigma,
                "k = {rows}: corrupted σ̂ {of_corrupted:e}"
            );
        }
        assert_eq!(robust_sigma(&Vector::zeros(6), 3), None);
        assert!((inlier_scale(1.0, 1) - 6.635f64.sqrt()).abs() < 0.02);
    }

    /// ρ′ and ρ″ of every loss against central differences of ρ, ρ(s) ≈ s near 0,
    /// and huber continuous at s = 1.
    #[test]
    fn loss_derivatives_match_finite_differences() {
        for loss in Loss::ALL {
            for s in [0.01, 0.3, 0.7, 1.5, 4.0, 30.0] {
                let h = 1e-6 * s;
                let [_, d1, d2] = loss.evaluate(s);
                let [p, p1, _] = loss.evaluate(s + h);
                let [m, m1, _] = loss.evaluate(s - h);
                assert!((d1 - (p - m) / (2.0 * h)).abs() < 1e-6, "{loss} ρ′({s})");
                assert!((d2 - (p1 - m1) / (2.0 * h)).abs() < 1e-5, "{loss} ρ″({s})");
            }
            let [r0, r1, _] = loss.evaluate(1e-9);
            assert!(
                (r0 / 1e-9 - 1.0).abs() < 1e-8 && (r1 - 1.0).abs() < 1e-8,
                "{loss} near 0"
            );
        }
        let below = Loss::Huber.evaluate(1.0);
        let above = Loss::Huber.evaluate(1.0 + 1e-12);
        assert!((below[0] - above[0]).abs() < 1e-11 && (below[1] - above[1]).abs() < 1e-11);
        // Hand values: soft-l1 at s = 3 is 2(2 − 1) = 2, cauchy at e − 1 is 1.
        assert!((Loss::SoftL1.evaluate(3.0)[0] - 2.0).abs() < 1e-15);
        assert!((Loss::Cauchy.evaluate(std::f64::consts::E - 1.0)[0] - 1.0).abs() < 1e-15);
        let scaled = ScaledLoss::new(Loss::Huber, 2.0).unwrap();
        // S²ρ(s/S²) at s = 16, S = 2: 4 (2·2 − 1) = 12.
        assert_eq!(scaled.evaluate(16.0)[0], 12.0);
        assert!(ScaledLoss::new(Loss::Huber, 0.0).is_err());
        assert_eq!("soft-l1".parse::<Loss>(), Ok(Loss::SoftL1));
        assert!("l1".parse::<Loss>().is_err());
    }

    /// A nonlinear problem in blocks of 3: r_i(x) = A_i x + c_i + 0.1 (x·x) e.
    struct Blocked {
        a: Matrix,
        c: Vector,
    }

    impl Blocked {
        fn new() -> Self {
            let m = 12;
            let a = Matrix::from_fn(m, 3, |i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0 + 0.1 * j as f64);
            // Block 2 is an outlier, the others small.
            let c = Vector::from_fn(m, |i, _| if i / 3 == 2 { 8.0 } else { 0.05 * (i as f64 - 5.0) });
            Blocked { a, c }
        }
    }

    impl Residuals for Blocked {
        fn num_params(&self) -> usize {
            3
        }
        fn num_residuals(&self) -> usize {
            12
        }
        fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
            Ok(&self.a * x + &self.c + Vector::from_element(12, 0.1 * x.norm_squared()))
        }
    }

    impl Jacobian for Blocked {
        fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
            let mut j = self.a.clone();
            for mut row in j.row_iter_mut() {
                row += 0.2 * x.transpose();
            }
            Ok(j)
        }
    }

    /// ½‖r̃‖² is the robust cost; J̃ᵀr̃ is its gradient (central differences);
    /// J̃ᵀJ̃ is ρ′JᵀJ with the rank-one term of the module docs; linear loss is the
    /// plain problem.
    #[test]
    fn corrected_jacobian_gives_the_gradient_of_the_robust_cost() {
        let x = Vector::from_vec(vec![0.3, -0.2, 0.5]);
        let plain = Blocked::new();
        let r = plain.residuals(&x).unwrap();
        let j = plain.jacobian(&x).unwrap();
        assert!((finite_difference_jacobian(&plain, &x, 1e-6).unwrap() - &j).amax() < 1e-8);
        for loss in Loss::ALL {
            let scaled = ScaledLoss::new(loss, 0.7).unwrap();
            let p = Robust::new(Blocked::new(), scaled, 3).unwrap();
            let rt = p.residuals(&x).unwrap();
            let jt = p.jacobian(&x).unwrap();
            let cost = |x: &Vector| scaled.cost(&plain.residuals(x).unwrap(), 3);
            assert!((0.5 * rt.norm_squared() - cost(&x)).abs() < 1e-12, "{loss} cost");
            let gradient = jt.transpose() * &rt;
            for k in 0..3 {
                let h = 1e-6;
                let mut xp = x.clone();
                xp[k] += h;
                let mut xm = x.clone();
                xm[k] -= h;
                let fd = (cost(&xp) - cost(&xm)) / (2.0 * h);
                assert!(
                    (gradient[k] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{loss} ∂/∂x{k}: {} vs {fd}",
                    gradient[k]
                );
            }
            let mut gn = Matrix::zeros(3, 3);
            for i in 0..4 {
                let rb = r.rows(3 * i, 3).into_owned();
                let jb = j.rows(3 * i, 3).into_owned();
                let s = rb.norm_squared();
                let [rho, rho1, _] = scaled.evaluate(s);
                let jr = jb.transpose() * &rb;
                gn += rho1 * (jb.transpose() * &jb - (1.0 - rho1 * s / rho) / s * &jr * jr.transpose());
            }
            assert!(
                (jt.transpose() * &jt - &gn).amax() < 1e-10,
                "{loss} Gauss–Newton matrix"
            );
            if loss == Loss::Linear {
                assert!((&rt - &r).amax() == 0.0 && (&jt - &j).amax() == 0.0);
            } else {
                // The outlier block is down-weighted, the small ones untouched (huber) or nearly.
                assert!(rt.rows(6, 3).norm() < 0.5 * r.rows(6, 3).norm(), "{loss} outlier");
            }
        }
        assert!(Robust::new(Blocked::new(), ScaledLoss::new(Loss::Huber, 1.0).unwrap(), 5).is_err());
    }

    /// The IRLS linearisation: ΔX and J of block i scaled by √ρ′(sᵢ) of the plain
    /// residual, so that −JᵀΔX is the gradient of the robust cost (as J̃ᵀr̃).
    #[test]
    fn irls_linearisation_is_least_squares_weighted_by_rho_prime() {
        use crate::problem::linear_model::ErrorModel;
        let x = Vector::from_vec(vec![0.3, -0.2, 0.5]);
        let plain = Blocked::new();
        let scaled = ScaledLoss::new(Loss::Cauchy, 0.7).unwrap();
        let p = Robust::new(Blocked::new(), scaled, 3).unwrap();
        let config = LinearConfig::category(ErrorModel::FullPose, 1).unwrap();
        let mut model = p.linear_model(&x, config).unwrap();
        let l = model.linearize().unwrap();
        let r = plain.residuals(&x).unwrap();
        let j = plain.jacobian(&x).unwrap();
        for i in 0..4 {
            let w = scaled.evaluate(r.rows(3 * i, 3).norm_squared())[1].sqrt();
            assert!((l.error.rows(3 * i, 3) + w * r.rows(3 * i, 3)).amax() < 1e-15);
            assert!((l.jacobian.rows(3 * i, 3) - w * j.rows(3 * i, 3)).amax() < 1e-15);
        }
        let g = -(l.jacobian.transpose() * &l.error);
        let gt = p.jacobian(&x).unwrap().transpose() * p.residuals(&x).unwrap();
        assert!((g - gt).amax() < 1e-12);
        model.compensate(&Vector::from_element(3, 0.1)).unwrap();
        assert!((model.parameters() - x.add_scalar(0.1)).amax() < 1e-15);
    }

    /// 1.4826·MAD: of block norms 1..=5 (median 3, deviations 2,1,0,1,2, MAD 1).
    #[test]
    fn mad_scale_by_hand() {
        let r = Vector::from_vec(vec![1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(mad_scale(&r, 1), Some(1.4826));
        // Blocks of 2 rows (v, v): ‖r‖/√2 = |v|.
        let r2 = Vector::from_vec(vec![1.0, 1.0, 2.0, 2.0, 30.0, 30.0]);
        assert_eq!(mad_scale(&r2, 2), Some(1.4826));
        assert_eq!(mad_scale(&Vector::zeros(4), 1), None);
    }
}
