//! The thesis's genetic algorithm (Lin 2008, ch. 5), written after the MATLAB GA
//! toolbox the thesis used (R14 `ga`, defaults of the thesis's panel, Fig. 6.8).
//!
//! - Loop 1 (Fig. 5.2): one GA run, [`minimize`] ([`search`]): rank fitness scaling,
//!   elitism, selection, crossover, Gaussian mutation and migration between
//!   subpopulations (§5.2.3), from a uniform or a seeded initial population (§5.2.2).
//! - Loops 2 and 3: Monte Carlo repetitions ([`monte_carlo`], Eq. 5.7–5.10).
//!
//! The objective is the problem's fitness (Eq. 5.3–5.4, [`crate::problem::Merit`]) or
//! ½‖r‖². The population's fitness is evaluated in parallel (rayon); every random
//! draw comes, in a fixed order, from one `ChaCha8Rng` seeded from the run seed, so a
//! seed gives the same result bit for bit whatever the number of threads.

pub mod crossover;
pub mod migration;
pub mod monte_carlo;
pub mod mutation;
pub mod population;
pub mod search;
pub mod selection;

pub use search::minimize;

use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::error::SolverError;
use crate::evaluation::CostKind;
use crate::options::OptionReader;
use crate::problem::{Blocks, LinearModelSource, Merit};

/// Back end `ga`: the thesis's genetic algorithm with its Monte Carlo loops.
pub struct Ga;

/// How parents are chosen from the ranked population (MATLAB `SelectionFcn`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// Stochastic universal sampling on the rank-scaled expectations (`selectionstochunif`).
    StochasticUniform,
    /// The best-ranked of `size` individuals drawn at random (`selectiontournament`).
    Tournament {
        /// Individuals per tournament.
        size: usize,
    },
}

impl Selection {
    /// The option value naming this selection.
    pub fn as_str(self) -> &'static str {
        match self {
            Selection::StochasticUniform => "stochastic-uniform",
            Selection::Tournament { .. } => "tournament",
        }
    }
}

/// How two parents make a child (MATLAB `CrossoverFcn`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crossover {
    /// Each gene from one parent or the other at random (`crossoverscattered`).
    Scattered,
    /// A random convex combination of the two parents (`crossoverarithmetic`).
    Arithmetic,
}

impl Crossover {
    /// The option value naming this operator.
    pub fn as_str(self) -> &'static str {
        match self {
            Crossover::Scattered => "scattered",
            Crossover::Arithmetic => "arithmetic",
        }
    }
}

/// The initial population (§5.2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Init {
    /// Uniform in the bounds.
    Random,
    /// Seeded from the `linear` back end's position-only result: that individual plus
    /// jittered copies fill half of the population, the rest is uniform.
    Linear,
}

impl Init {
    /// The option value naming this initialisation.
    pub fn as_str(self) -> &'static str {
        match self {
            Init::Random => "random",
            Init::Linear => "linear",
        }
    }
}

/// Options of the GA. [`minimize`] (loop 1) reads the search fields (`population`
/// … `function_tolerance`); the back end also reads `cost`, `init`,
/// `init_jitter` and the Monte Carlo fields (`runs`, `mean_tolerance`, `configurations`).
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// What is minimised: the problem's fitness (Eq. 5.3–5.4) or ½‖r‖².
    pub cost: CostKind,
    /// Individuals in each subpopulation.
    pub population: usize,
    /// Generation budget G.
    pub generations: usize,
    /// Stop when the best objective is ≤ this (Converged).
    pub fitness_limit: f64,
    /// Best individuals of each subpopulation copied unchanged into the next generation.
    pub elite: usize,
    /// Parent selection.
    pub selection: Selection,
    /// Fraction of the non-elite children made by crossover; the rest by mutation.
    pub crossover_fraction: f64,
    /// Crossover operator.
    pub crossover: Crossover,
    /// Gaussian mutation σ at generation 0, as a fraction of each bound range.
    pub mutation_scale: f64,
    /// Shrink of σ over the run: σ_k = scale·(1 − shrink·k/G)·(upper − lower).
    pub mutation_shrink: f64,
    /// Number of subpopulations; ≥ 2 enables migration.
    pub subpopulations: usize,
    /// Generations between migrations.
    pub migration_interval: usize,
    /// Fraction of a subpopulation that migrates.
    pub migration_fraction: f64,
    /// Stop (Stalled) after this many generations without improvement of the best.
    pub stall_generations: usize,
    /// An improvement counts when it is more than this times |best|.
    pub function_tolerance: f64,
    /// Initial population.
    pub init: Init,
    /// σ of the jittered copies of the linear seed, as a fraction of each bound range.
    pub init_jitter: f64,
    /// Loop 2: maximum GA runs per configuration.
    pub runs: usize,
    /// Loop 2: stop when the running mean of the results moves by ≤ this (max-norm, Eq. 5.7).
    pub mean_tolerance: f64,
    /// Loop 3: number of disjoint random groups of residual blocks (Eq. 5.10).
    pub configurations: usize,
}

impl Default for Options {
    /// The thesis's panel (Fig. 6.8) where it sets a value (population 50, 1500
    /// generations, fitness limit 1e-5, w1 = w2 = 1; its box ±0.005 is
    /// [`crate::bounds::THESIS_BOUND`], given by the set-up), MATLAB's defaults
    /// elsewhere, except for two settings the thesis says it tuned "after several
    /// trials" (§6.2) towards "high crossover and low mutation": arithmetic crossover
    /// and a mutation σ of 0.3 of the bound range. With MATLAB's scattered crossover
    /// and σ = 1 the single configuration of §6.2 stalls near 5e-5; with these it
    /// reaches the 1e-5 limit in about 250 generations, as Fig. 6.9 does (tested in
    /// tests/solvers_on_robots.rs).
    fn default() -> Self {
        Options {
            cost: CostKind::Merit,
            population: 50,
            generations: 1500,
            fitness_limit: 1e-5,
            elite: 2,
            selection: Selection::StochasticUniform,
            crossover_fraction: 0.8,
            crossover: Crossover::Arithmetic,
            mutation_scale: 0.3,
            mutation_shrink: 1.0,
            subpopulations: 1,
            migration_interval: 20,
            migration_fraction: 0.2,
            stall_generations: 200,
            function_tolerance: 1e-12,
            init: Init::Random,
            init_jitter: 0.05,
            runs: 1,
            mean_tolerance: 1e-4,
            configurations: 1,
        }
    }
}

/// Most individuals of one generation (population × subpopulations): 1e6 (tens of
/// megabytes of parameters for a 36-parameter problem, far beyond the thesis's 50).
pub const MAX_INDIVIDUALS: usize = 1_000_000;
/// Most subpopulations.
pub const MAX_SUBPOPULATIONS: usize = 10_000;
/// Most GA runs per configuration (Monte Carlo loop 2).
pub const MAX_RUNS: usize = 100_000;
/// Most of any other count (generations, intervals, configurations).
pub const MAX_COUNT: usize = 1_000_000_000;
/// Most objective evaluations a run may plan: 1e13 (days of work on the cheapest problem).
pub const MAX_EVALUATIONS: usize = 10_000_000_000_000;

/// An option value that breaks a rule: option name, value, reason.
pub(crate) struct Violation {
    option: &'static str,
    value: String,
    reason: String,
}

fn whole_at_least(option: &'static str, value: usize, min: usize) -> Result<(), Violation> {
    if value < min {
        return Err(Violation {
            option,
            value: value.to_string(),
            reason: format!("must be a whole number >= {min}"),
        });
    }
    Ok(())
}

fn number_in(option: &'static str, value: f64, min: f64, max: f64) -> Result<(), Violation> {
    if !value.is_finite() || value < min || value > max {
        return Err(Violation {
            option,
            value: value.to_string(),
            reason: format!("must be a finite number in [{min}, {max}]"),
        });
    }
    Ok(())
}

/// Read option `name`, one of `all` (named by `as_str`), default `default`.
fn read_choice<T: Copy>(
    reader: &mut OptionReader,
    name: &str,
    default: T,
    all: &[T],
    as_str: fn(T) -> &'static str,
    help: &str,
) -> Result<T, SolverError> {
    let names: Vec<&str> = all.iter().map(|c| as_str(*c)).collect();
    Ok(all[reader.choice(name, as_str(default), &names, help)?])
}

impl Options {
    /// Read the options with the defaults of [`Options::default`].
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Self::read_with_defaults(reader, &Options::default())
    }

    /// Read the options with the caller's defaults (e.g. `ga-lm`'s shorter budget).
    /// Every value is validated here, before any work, and only here: each count is
    /// bounded ([`MAX_INDIVIDUALS`], [`MAX_COUNT`]) and so are the products that size
    /// allocations and the evaluation budget ([`MAX_EVALUATIONS`]).
    pub fn read_with_defaults(reader: &mut OptionReader, defaults: &Options) -> Result<Options, SolverError> {
        let cost = read_choice(
            reader,
            "cost",
            defaults.cost,
            &[CostKind::Merit, CostKind::SumOfSquares],
            CostKind::as_str,
            "objective: the problem's fitness (Eq. 5.3-5.4) or 1/2|r|^2",
        )?;
        let population = reader.usize_in(
            "population",
            defaults.population,
            2,
            MAX_INDIVIDUALS,
            "individuals per subpopulation (>= 2)",
        )?;
        let generations = reader.usize_in(
            "generations",
            defaults.generations,
            1,
            MAX_COUNT,
            "generation budget (>= 1)",
        )?;
        let fitness_limit = reader.parse(
            "fitness-limit",
            defaults.fitness_limit,
            "stop (converged) when the best objective is <= this",
        )?;
        let elite = reader.usize_in(
            "elite",
            defaults.elite,
            0,
            MAX_INDIVIDUALS,
            "best individuals kept unchanged per subpopulation (< population)",
        )?;
        let default_size = match defaults.selection {
            Selection::StochasticUniform => 2,
            Selection::Tournament { size } => size,
        };
        let selection = read_choice(
            reader,
            "selection",
            defaults.selection,
            &[
                Selection::StochasticUniform,
                Selection::Tournament { size: default_size },
            ],
            Selection::as_str,
            "parent selection on rank-scaled fitness (expectation ~ 1/sqrt(rank))",
        )?;
        let tournament_size = reader.usize_in(
            "tournament-size",
            default_size,
            2,
            MAX_INDIVIDUALS,
            "individuals per tournament, for selection=tournament (2..population)",
        )?;
        let crossover_fraction = reader.parse(
            "crossover-fraction",
            defaults.crossover_fraction,
            "fraction of non-elite children made by crossover, the rest by mutation ([0, 1])",
        )?;
        let crossover = read_choice(
            reader,
            "crossover",
            defaults.crossover,
            &[Crossover::Scattered, Crossover::Arithmetic],
            Crossover::as_str,
            "crossover operator",
        )?;
        let mutation_scale = reader.parse(
            "mutation-scale",
            defaults.mutation_scale,
            "Gaussian mutation sigma at generation 0, as a fraction of each bound range (>= 0)",
        )?;
        let mutation_shrink = reader.parse(
            "mutation-shrink",
            defaults.mutation_shrink,
            "sigma_k = scale (1 - shrink k/G) (upper - lower); shrink in [0, 1]",
        )?;
        let subpopulations = reader.usize_in(
            "subpopulations",
            defaults.subpopulations,
            1,
            MAX_SUBPOPULATIONS,
            "number of subpopulations; >= 2 migrates between them (ring, forward)",
        )?;
        let migration_interval = reader.usize_in(
            "migration-interval",
            defaults.migration_interval,
            1,
            MAX_COUNT,
            "generations between migrations (>= 1)",
        )?;
        let migration_fraction = reader.parse(
            "migration-fraction",
            defaults.migration_fraction,
            "fraction of a subpopulation whose best replace the next one's worst ([0, 1])",
        )?;
        let stall_generations = reader.usize_in(
            "stall-generations",
            defaults.stall_generations,
            1,
            MAX_COUNT,
            "stop (stalled) after this many generations without improvement (>= 1)",
        )?;
        let function_tolerance = reader.parse(
            "function-tolerance",
            defaults.function_tolerance,
            "an improvement of the best counts when > function-tolerance * |best| (>= 0)",
        )?;
        let init = read_choice(
            reader,
            "init",
            defaults.init,
            &[Init::Random, Init::Linear],
            Init::as_str,
            "initial population: uniform in the bounds, or seeded from the linear back end (5.2.2)",
        )?;
        let init_jitter = reader.parse(
            "init-jitter",
            defaults.init_jitter,
            "sigma of the jittered copies of the linear seed, fraction of each bound range ([0, 1])",
        )?;
        let runs = reader.usize_in(
            "runs",
            defaults.runs,
            1,
            MAX_RUNS,
            "Monte Carlo loop 2: maximum GA runs per configuration (>= 1)",
        )?;
        let mean_tolerance = reader.parse(
            "mean-tolerance",
            defaults.mean_tolerance,
            "Monte Carlo loop 2: stop when the running mean moves by <= this, max-norm (Eq. 5.7)",
        )?;
        let configurations = reader.usize_in(
            "configurations",
            defaults.configurations,
            1,
            MAX_COUNT,
            "Monte Carlo loop 3: disjoint random groups of residual blocks, averaged (Eq. 5.10)",
        )?;
        let options = Options {
            cost,
            population,
            generations,
            fitness_limit,
            elite,
            selection: match selection {
                Selection::StochasticUniform => Selection::StochasticUniform,
                Selection::Tournament { .. } => Selection::Tournament {
                    size: tournament_size,
                },
            },
            crossover_fraction,
            crossover,
            mutation_scale,
            mutation_shrink,
            subpopulations,
            migration_interval,
            migration_fraction,
            stall_generations,
            function_tolerance,
            init,
            init_jitter,
            runs,
            mean_tolerance,
            configurations,
        };
        // The tournament size is checked even when another selection is chosen:
        // every given value is valid or rejected.
        whole_at_least("tournament-size", tournament_size, 2)
            .and_then(|()| options.validate())
            .map_err(|v| reader.invalid(v.option, v.value, v.reason))?;
        Ok(options)
    }

    /// Every rule on the values (ranges, relations and products), checked once when
    /// the options are read.
    fn validate(&self) -> Result<(), Violation> {
        whole_at_least("population", self.population, 2)?;
        whole_at_least("generations", self.generations, 1)?;
        number_in("fitness-limit", self.fitness_limit, f64::MIN, f64::MAX)?;
        if self.elite >= self.population {
            return Err(Violation {
                option: "elite",
                value: self.elite.to_string(),
                reason: format!("must be less than population = {}", self.population),
            });
        }
        if let Selection::Tournament { size } = self.selection {
            whole_at_least("tournament-size", size, 2)?;
            if size > self.population {
                return Err(Violation {
                    option: "tournament-size",
                    value: size.to_string(),
                    reason: format!("must not exceed population = {}", self.population),
                });
            }
        }
        number_in("crossover-fraction", self.crossover_fraction, 0.0, 1.0)?;
        number_in("mutation-scale", self.mutation_scale, 0.0, f64::MAX)?;
        number_in("mutation-shrink", self.mutation_shrink, 0.0, 1.0)?;
        whole_at_least("subpopulations", self.subpopulations, 1)?;
        whole_at_least("migration-interval", self.migration_interval, 1)?;
        number_in("migration-fraction", self.migration_fraction, 0.0, 1.0)?;
        whole_at_least("stall-generations", self.stall_generations, 1)?;
        number_in("function-tolerance", self.function_tolerance, 0.0, f64::MAX)?;
        number_in("init-jitter", self.init_jitter, 0.0, 1.0)?;
        whole_at_least("runs", self.runs, 1)?;
        number_in("mean-tolerance", self.mean_tolerance, 0.0, f64::MAX)?;
        whole_at_least("configurations", self.configurations, 1)?;
        let individuals = self
            .population
            .checked_mul(self.subpopulations)
            .filter(|&total| total <= MAX_INDIVIDUALS);
        let Some(individuals) = individuals else {
            return Err(Violation {
                option: "population",
                value: self.population.to_string(),
                reason: format!(
                    "population × subpopulations = {} × {} exceeds {MAX_INDIVIDUALS} individuals",
                    self.population, self.subpopulations
                ),
            });
        };
        let evaluations = [self.generations.saturating_add(1), self.runs, self.configurations]
            .into_iter()
            .try_fold(individuals, usize::checked_mul)
            .filter(|&total| total <= MAX_EVALUATIONS);
        if evaluations.is_none() {
            return Err(Violation {
                option: "generations",
                value: self.generations.to_string(),
                reason: format!(
                    "population × subpopulations × (generations + 1) × runs × configurations \
                     exceeds {MAX_EVALUATIONS:e} evaluations"
                ),
            });
        }
        Ok(())
    }
}

impl Backend for Ga {
    const NAME: &'static str = "ga";
    const BOX_OPTIONS: Option<&'static str> = Some("");
    const SUMMARY: &'static str =
        "genetic algorithm of the thesis (ch. 5, MATLAB-GA-like) with Monte Carlo loops (Fig. 5.2)";
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Merit + Blocks + LinearModelSource> Solve<P> for Ga {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        monte_carlo::solve(
            &context.evaluator,
            &context.x0,
            &context.bounds,
            options,
            context.seed,
        )
    }
}
