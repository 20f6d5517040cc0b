//! Percentile-bootstrap confidence intervals over trials (Efron & Tibshirani, *An
//! Introduction to the Bootstrap*, 1993, §13.3): draw [`RESAMPLES`] resamples of the
//! trials with replacement, recompute the statistic on each, and read the interval
//! between the (1 − γ)/2 and (1 + γ)/2 quantiles of the recomputed values, γ =
//! [`CONFIDENCE`] (quantiles of type 7, as everywhere in the report:
//! [`crate::compare::aggregate::quantile`]).
//!
//! The resamples of start level `l` are drawn by ChaCha8 from
//! `derive_seed(derive_seed(study seed, STREAM), l)` and shared by every solver entry
//! of the level (a paired bootstrap: solver a and b see the same resampled trials), so
//! the intervals depend on the study's seed only: the same in every report of the
//! study, whatever the thread count or the sharding.

use crate::compare::aggregate::{average_running_time, quantile, sorted_values};
use crate::compare::metrics::Outcome;
use crate::compare::study::derive_seed;
use crate::compare::Comparison;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Resamples per interval.
pub const RESAMPLES: usize = 2000;

/// Confidence level γ of the intervals.
pub const CONFIDENCE: f64 = 0.95;

/// Stream of the study seed that seeds the bootstrap ([`derive_seed`]); trial seeds use
/// streams 0 … trials − 1 of the same seed, so this one is far above any trial count.
const STREAM: u64 = 0xB007_57A9_0000_0000;

/// A point estimate and its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The statistic on the trials as observed.
    pub estimate: f64,
    /// Lower end, the (1 − γ)/2 quantile of the resampled statistic.
    pub lower: f64,
    /// Upper end, the (1 + γ)/2 quantile.
    pub upper: f64,
}

/// `count` resamples of the indices 0 … n − 1, with replacement, drawn from `seed`.
pub fn resamples(n: usize, count: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| (0..n).map(|_| rng.random_range(0..n.max(1))).collect())
        .collect()
}

/// The percentile interval at level `confidence` of `statistic` (a function of the
/// values of one resample, in resample order) over `samples`: its value on `samples`
/// and the quantiles of its values on each of `draws` (index resamples of `samples`).
/// A NaN statistic counts as +∞.
pub fn percentile_interval<T>(
    samples: &[T],
    draws: &[Vec<usize>],
    confidence: f64,
    statistic: impl Fn(&[&T]) -> f64,
) -> Interval {
    let all: Vec<&T> = samples.iter().collect();
    let estimate = statistic(&all);
    let values = sorted_values(draws.iter().map(|d| {
        let resample: Vec<&T> = d.iter().map(|&i| &samples[i]).collect();
        statistic(&resample)
    }));
    if values.is_empty() {
        return Interval {
            estimate,
            lower: estimate,
            upper: estimate,
        };
    }
    let tail = (1.0 - confidence) / 2.0;
    Interval {
        estimate,
        lower: quantile(&values, tail),
        upper: quantile(&values, 1.0 - tail),
    }
}

/// One trial's run of a solver, as the bootstrapped statistics see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialRun {
    /// Whether the run succeeded.
    pub success: bool,
    /// Its effort ([`crate::compare::metrics::effort`]).
    pub effort: usize,
    /// Its validation RMS position error (NaN without a result).
    pub validation: f64,
}

/// Success rate of `runs`: successes / runs.
pub fn success_rate(runs: &[&TrialRun]) -> f64 {
    runs.iter().filter(|r| r.success).count() as f64 / runs.len().max(1) as f64
}

/// aRT of `runs` ([`average_running_time`]): ∞ when none succeeded.
pub fn art(runs: &[&TrialRun]) -> f64 {
    let efforts: Vec<usize> = runs.iter().map(|r| r.effort).collect();
    average_running_time(&efforts, runs.iter().filter(|r| r.success).count())
}

/// Median validation RMS position error of `runs`, a run without one counting as +∞.
pub fn median_validation(runs: &[&TrialRun]) -> f64 {
    let v = sorted_values(runs.iter().map(|r| r.validation));
    if v.is_empty() {
        f64::NAN
    } else {
        quantile(&v, 0.5)
    }
}

/// The intervals of one solver entry at one start level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverIntervals {
    /// Success rate.
    pub success_rate: Interval,
    /// aRT in effort.
    pub art: Interval,
    /// Median validation RMS position error (m).
    pub median_validation: Interval,
}

impl Comparison {
    /// The resamples of the trials of start level `level` ([`RESAMPLES`], seeded from
    /// the study seed and the level), shared by all solver entries.
    pub fn bootstrap_draws(&self, level: usize) -> Vec<Vec<usize>> {
        resamples(
            self.trials,
            RESAMPLES,
            derive_seed(derive_seed(self.seed, STREAM), level as u64),
        )
    }

    /// Bootstrap intervals of solver entry `solver` at `level` over the resamples
    /// `draws` ([`Comparison::bootstrap_draws`]).
    pub fn intervals(&self, level: usize, solver: usize, draws: &[Vec<usize>]) -> SolverIntervals {
        let runs: Vec<TrialRun> = self
            .runs_of(level, solver)
            .iter()
            .map(|r| TrialRun {
                success: r.outcome == Outcome::Success,
                effort: r.effort(),
                validation: r.validation_position(),
            })
            .collect();
        SolverIntervals {
            success_rate: percentile_interval(&runs, draws, CONFIDENCE, success_rate),
            art: percentile_interval(&runs, draws, CONFIDENCE, art),
            median_validation: percentile_interval(&runs, draws, CONFIDENCE, median_validation),
        }
    }
}
