//! Aggregation over runs: quantiles, COCO's expected running time (aRT), the
//! runtime ECDF over cost targets, and convergence bands (Hansen et al., "COCO: a
//! platform for comparing continuous optimizers in a black-box setting", 2021;
//! "COCO: performance assessment", 2016).
//!
//! Conventions, used everywhere in the report:
//! - **Quantiles** are linear interpolations between order statistics (Hyndman & Fan
//!   type 7, NumPy's default): for n sorted values x₀ ≤ … ≤ xₙ₋₁, q(p) is read at
//!   h = (n − 1)p, x_⌊h⌋ + (h − ⌊h⌋)(x_⌊h⌋₊₁ − x_⌊h⌋). The median of an even count is the
//!   mean of the middle two. Every run counts: [`quantiles`] takes a value that does
//!   not exist (NaN) as +∞, so that a median over N runs is never flattered by leaving
//!   failures out.
//! - **Evaluations** are residual evaluations (cost and merit evaluations included,
//!   as counted by the framework's `Evaluator`); Jacobian evaluations are reported
//!   beside them, not added in.
//! - **aRT** = (evaluations of all runs) / (successful runs), ∞ when none succeeded
//!   (COCO's average running time with restarts, for a fixed budget per run).
//! - **Cost targets** are on the gap to a reference cost f_ref (the cost at the true
//!   parameters, or the best found when the truth is unknown), relative to the run's
//!   initial gap: target k is reached when cost − f_ref ≤ 10⁻ᵏ (cost₀ − f_ref),
//!   k = 1..8 ([`GAP_TARGETS`]). The ECDF at budget b is the fraction of (run, target)
//!   pairs whose target was reached within b evaluations (COCO's runtime ECDF).
//! - **Convergence bands** are, at each budget b, the quartiles over runs of the best
//!   cost found within b evaluations (the start's cost before any).

/// Relative gap targets 10⁻¹ … 10⁻⁸ of the ECDF.
pub const GAP_TARGETS: [f64; 8] = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8];

/// The 10 %, 50 % and 90 % quantiles of a measure over runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantiles {
    /// 10 % quantile.
    pub p10: f64,
    /// Median.
    pub median: f64,
    /// 90 % quantile.
    pub p90: f64,
}

/// Quantile p ∈ [0, 1] of `sorted` (ascending, not empty) by linear interpolation
/// (Hyndman & Fan type 7). Infinite neighbours give an infinite result.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let frac = h - lo as f64;
    if frac == 0.0 {
        sorted[lo]
    } else if sorted[lo].is_infinite() || sorted[hi].is_infinite() {
        // Avoid ∞ − ∞ = NaN: an interpolation that touches +∞ is +∞.
        f64::INFINITY
    } else {
        sorted[lo] + frac * (sorted[hi] - sorted[lo])
    }
}

/// The values ascending, NaN counted as +∞.
pub fn sorted_values(values: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values
        .into_iter()
        .map(|x| if x.is_nan() { f64::INFINITY } else { x })
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

/// 10/50/90 % quantiles of `values` (NaN counted as +∞); `None` when empty.
pub fn quantiles(values: impl IntoIterator<Item = f64>) -> Option<Quantiles> {
    let v = sorted_values(values);
    (!v.is_empty()).then(|| Quantiles {
        p10: quantile(&v, 0.1),
        median: quantile(&v, 0.5),
        p90: quantile(&v, 0.9),
    })
}

/// COCO's aRT: all evaluations of all runs divided by the number of successes;
/// ∞ when there are none.
pub fn average_running_time(evaluations: &[usize], successes: usize) -> f64 {
    if successes == 0 {
        f64::INFINITY
    } else {
        evaluations.iter().sum::<usize>() as f64 / successes as f64
    }
}

/// A run's cost over its evaluations: the cost before any evaluation, then
/// (evaluations used, cost) at each recorded iterate, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Cost at the start.
    pub initial_cost: f64,
    /// (evaluations so far, cost at that iterate), evaluations non-decreasing.
    pub points: Vec<(usize, f64)>,
}

impl Trace {
    /// The best cost found within `budget` evaluations (the start's before any);
    /// non-finite costs are ignored.
    pub fn best_within(&self, budget: usize) -> f64 {
        self.points
            .iter()
            .take_while(|(e, _)| *e <= budget)
            .map(|(_, c)| *c)
            .filter(|c| c.is_finite())
            .fold(self.initial_cost, f64::min)
    }

    /// The evaluations after which the cost was first ≤ `target`: 0 if the start
    /// already was, `None` if never.
    pub fn first_reaching(&self, target: f64) -> Option<usize> {
        if self.initial_cost <= target {
            return Some(0);
        }
        self.points.iter().find(|(_, c)| *c <= target).map(|(e, _)| *e)
    }

    /// Evaluations of the last point (0 for an empty trace).
    pub fn evaluations(&self) -> usize {
        self.points.last().map(|(e, _)| *e).unwrap_or(0)
    }
}

/// The evaluations after which `trace` first reached the relative gap target `t`
/// over `reference`: cost − reference ≤ t·(cost₀ − reference). A run that starts at
/// or below the reference reaches it at 0; one whose initial gap is not finite never.
pub fn first_hit(trace: &Trace, reference: f64, t: f64) -> Option<usize> {
    let gap = trace.initial_cost - reference;
    if !gap.is_finite() {
        None
    } else if gap <= 0.0 {
        Some(0)
    } else {
        trace.first_reaching(reference + t * gap)
    }
}

/// The runtime ECDF over (run, target) pairs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ecdf {
    /// Evaluations at which each reached pair was reached, ascending.
    hits: Vec<usize>,
    /// Number of (run, target) pairs, reached or not.
    pairs: usize,
}

impl Ecdf {
    /// No runs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a run with trace `trace` and reference cost `reference` over the relative
    /// gap `targets` ([`first_hit`]).
    pub fn add_run(&mut self, trace: &Trace, reference: f64, targets: &[f64]) {
        for t in targets {
            self.pairs += 1;
            if let Some(e) = first_hit(trace, reference, *t) {
                let at = self.hits.partition_point(|&h| h <= e);
                self.hits.insert(at, e);
            }
        }
    }

    /// Add `count` (run, target) pairs of a run that produced no trace (it failed to start).
    pub fn add_unreached(&mut self, count: usize) {
        self.pairs += count;
    }

    /// Number of (run, target) pairs.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// Fraction of pairs reached within `budget` evaluations.
    pub fn fraction_at(&self, budget: usize) -> f64 {
        if self.pairs == 0 {
            return 0.0;
        }
        self.hits.partition_point(|&h| h <= budget) as f64 / self.pairs as f64
    }

    /// The steps of the ECDF: (evaluations, fraction reached within them), one per
    /// distinct evaluation count at which a pair was reached.
    pub fn steps(&self) -> Vec<(usize, f64)> {
        let mut out: Vec<(usize, f64)> = Vec::new();
        for (i, &h) in self.hits.iter().enumerate() {
            let fraction = (i + 1) as f64 / self.pairs as f64;
            match out.last_mut() {
                Some(last) if last.0 == h => last.1 = fraction,
                _ => out.push((h, fraction)),
            }
        }
        out
    }
}

/// About `points` budgets from 1 to `max`, evenly spaced in log scale, distinct, with
/// 1 and `max` included.
pub fn log_grid(max: usize, points: usize) -> Vec<usize> {
    let max = max.max(1);
    let points = points.max(2);
    let step = (max as f64).ln() / (points - 1) as f64;
    let mut out: Vec<usize> = (0..points)
        .map(|i| ((i as f64 * step).exp().round() as usize).clamp(1, max))
        .collect();
    out.push(max);
    out.dedup();
    out
}

/// Quartiles over runs of the best cost within each budget.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Budgets (evaluations).
    pub budgets: Vec<usize>,
    /// 25 % quantile per budget.
    pub lower: Vec<f64>,
    /// Median per budget.
    pub median: Vec<f64>,
    /// 75 % quantile per budget.
    pub upper: Vec<f64>,
}

/// The convergence band of `traces` at `budgets` (an empty band for no traces).
pub fn convergence_band(traces: &[&Trace], budgets: &[usize]) -> Band {
    let mut band = Band {
        budgets: Vec::new(),
        lower: Vec::new(),
        median: Vec::new(),
        upper: Vec::new(),
    };
    if traces.is_empty() {
        return band;
    }
    for &b in budgets {
        let v = sorted_values(traces.iter().map(|t| t.best_within(b)));
        band.budgets.push(b);
        band.lower.push(quantile(&v, 0.25));
        band.median.push(quantile(&v, 0.5));
        band.upper.push(quantile(&v, 0.75));
    }
    band
}
