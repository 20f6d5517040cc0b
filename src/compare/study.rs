//! Studies: robot × true-error level × measurement noise × number of poses ×
//! measurement kind × trials, and the solvers compared on them.
//!
//! # Built-in studies (`--problem NAME`)
//! The built-in studies are the study files `studies/NAME.toml` of the repository
//! ([`crate::compare::study_file`]), compiled in. Every simulated case draws each
//! trial with [`mrrcal_problems::simulate::simulate`] (thesis §6: true errors
//! N(0, σ²) on all 6n module parameters, joint values uniform within the limits,
//! Gaussian noise on what is measured) and holds out `validation-poses` poses (50).
//!
//! | study | robot | kind | poses | σ of the errors | noise (m, rad) | solvers |
//! |---|---|---|---|---|---|---|
//! | `mrr1` | MRR-1 (Table 6.1) | pose | 50 | 0.003 | 1e-5, 1e-5 | all |
//! | `mrr1-position` | MRR-1 | position | 50 | 0.003 | 1e-5 | all |
//! | `mrr1-hard` | MRR-1 | pose | 8 | 0.03 | 1e-4, 1e-4 | linear categories 1–4, then all others |
//! | `mrr1-reconfigured` | MRR-1, Fig. 7.2(b) | pose | 50 | 0.003 | 1e-5, 1e-5 | all |
//! | `arm6` | six-joint arm, 36 parameters | pose | 50 | 0.003 | 1e-5, 1e-5 | all |
//!
//! `mrr1` is the thesis's set-up (σ = 0.003, full pose, Table 6.3's scale) with the
//! noise of a good laser tracker (10 µm, 10 µrad). MRR-1's ±180° joint ranges
//! already take the tip's PRY angles across the quadrant limits of Eq. 4.22
//! (§3.1.3); `mrr1-hard` keeps them, makes the errors ten times larger, the poses
//! few (8: 48 residuals for 12 identifiable parameters) and the noise ten times
//! larger, lists the four linear categories of Table 4.1 as separate solvers, and
//! adds a perturbed start as wrong as the errors themselves (start levels 0 and
//! 0.03). Every other study starts from the nominal model only.
//!
//! **Bounds.** The bounded back ends (`ga`, `qp`, `pso`, the GA phase of `ga-lm`) get the
//! study default `lower = −5s`, `upper = 5s`, s the largest of σ and the
//! start-perturbation levels (at least the thesis's ±0.005), so that the box holds
//! the truth and the starts. The thesis's ±0.005 box is 1.7σ for σ = 0.003 and
//! excludes the truth in most trials (Table 6.3 itself has Δy₃ = 6.5e-3), which
//! makes the bounded back ends fail by construction (`qp` did in 5 of 12 trials
//! of `mrr1` with it); a ±5σ box holds all 18 N(0, σ²) errors with probability
//! 1 − 1e-5. `--opt` and spec options override it.
//!
//! # User files
//! `--robot/--data [--validation] [--truth]` is one instance. Deterministic solvers
//! give the same run on it every time, so `--trials` defaults to 1 there; with
//! `--trials N` each trial re-seeds the stochastic back ends and the start
//! perturbation (the data stay the same), which measures the solvers' own
//! randomness. Without `--truth` there is no oracle: the success reference is the
//! best validation error any run reached, and f_ref of the cost targets the lowest
//! final cost. Without `--validation` the identification data stand in for it (the
//! report says so).
//!
//! # Seeds
//! Trial t's seed is [`derive_seed`]`(seed, t)`; it seeds the simulation. The start
//! perturbation of trial t draws z ~ N(0, I) from `derive_seed(trial seed, 1)` and
//! starts level ℓ at x0 = ℓ·z (the same direction at every level); the back ends get
//! `derive_seed(trial seed, 2)`. All solvers see the same instance, start and seed.

use crate::compare::solvers::{DefaultOption, SolverSpec};
use crate::noise::AssumedNoise;
use crate::setup::{ModelSpec, Prepared};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::robot::Robot;
use mrrcal_problems::simulate::Noise;
use mrrcal_solvers::bounds::THESIS_BOUND;

/// Back ends in the default `--solvers` list.
pub const DEFAULT_SOLVERS: &[&str] = &["linear", "lm", "nelder-mead", "ga", "ga-lm", "qp", "pso", "cmaes"];

/// How a simulated study's instances are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationDesign {
    /// Measurement kind.
    pub kind: MeasurementKind,
    /// Identification poses per trial.
    pub poses: usize,
    /// Validation poses per trial.
    pub validation_poses: usize,
    /// σ of the true errors (m, rad).
    pub error_sigma: f64,
    /// Measurement noise.
    pub noise: Noise,
    /// Whether the base gets true errors (and is identified).
    pub base_errors: bool,
}

/// A user's single instance.
#[derive(Debug, Clone)]
pub struct FileInstance {
    /// The problem made from the files, as `calibrate` makes it ([`crate::setup::prepare`]).
    pub prepared: Prepared,
    /// The true robot, if given.
    pub truth: Option<Robot>,
    /// Measurement noise assumed for the identifiability analysis: stated, or σ̂
    /// estimated from the residuals of a fit.
    pub noise: AssumedNoise,
}

/// Where a study's instances come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// Simulated per trial.
    Simulated(SimulationDesign),
    /// One instance from files.
    Files(Box<FileInstance>),
}

/// A study, resolved from `--problem` or files and the command line.
#[derive(Debug, Clone)]
pub struct Study {
    /// Study name, the report's title (`mrr1`; for user files the data file).
    pub name: String,
    /// The case of a study file with several (`ur5-position`: the value of every
    /// axis with more than one value); empty for a one-case study.
    pub case: String,
    /// One sentence on what the study is for.
    pub description: String,
    /// The nominal robot (the model being corrected).
    pub robot: Robot,
    /// Where the instances come from.
    pub source: Source,
    /// The calibration model.
    pub model: ModelSpec,
    /// Trials.
    pub trials: usize,
    /// Master seed.
    pub seed: u64,
    /// Start-perturbation levels (σ of x0 per parameter; 0 = the nominal start).
    pub start_perturbation: Vec<f64>,
    /// The solver entries.
    pub solvers: Vec<SolverSpec>,
}

impl Study {
    /// The measurement noise of the study (assumed, for files).
    pub fn noise(&self) -> Noise {
        match &self.source {
            Source::Simulated(d) => d.noise,
            Source::Files(f) => f.noise.noise,
        }
    }
}

/// The study's default options for the bounded back ends: ±max(5·`scale`, 0.005),
/// `scale` the largest of the error σ and the start-perturbation levels, so that the
/// box holds the truth and the starts.
pub fn default_bounds(scale: f64) -> Vec<DefaultOption> {
    let bound = (5.0 * scale).max(THESIS_BOUND);
    let mut out = Vec::new();
    for (solver, lower, upper) in [
        ("ga", "lower", "upper"),
        ("qp", "lower", "upper"),
        ("ga-lm", "ga.lower", "ga.upper"),
        ("pso", "lower", "upper"),
        ("cmaes", "lower", "upper"),
    ] {
        for (name, value) in [(lower, -bound), (upper, bound)] {
            out.push(DefaultOption {
                solver,
                name,
                value: format!("{value}"),
            });
        }
    }
    out
}

/// SplitMix64's finaliser (Steele, Lea & Flood, "Fast splittable pseudorandom
/// number generators", OOPSLA 2014): a bijective 64-bit mix.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stream `stream` of `parent` (trial seeds, start and solver streams).
pub fn derive_seed(parent: u64, stream: u64) -> u64 {
    splitmix64(parent ^ splitmix64(stream))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_are_distinct_and_fixed() {
        let seeds: Vec<u64> = (0..100).map(|t| derive_seed(1, t)).collect();
        let mut unique = seeds.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), seeds.len());
        // SplitMix64 of 0 is a published test value (the first output of a
        // SplitMix64 generator seeded with 0).
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn default_bounds_cover_five_sigma() {
        let bounds = default_bounds(0.003);
        assert!(bounds
            .iter()
            .any(|d| d.solver == "ga-lm" && d.name == "ga.upper" && d.value == "0.015"));
    }
}
