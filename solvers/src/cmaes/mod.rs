//! Back end `cmaes`: the covariance matrix adaptation evolution strategy (Hansen &
//! Ostermeier 2001, "Completely derandomized self-adaptation in evolution
//! strategies"; the `cmaes` crate, which follows Hansen 2016, "The CMA evolution
//! strategy: a tutorial") with IPOP restarts (Auger & Hansen 2005, "A restart CMA
//! evolution strategy with increasing population size"), on a scalar objective in the
//! box: ½‖r‖² or the problem's fitness (Lin 2008, Eq. 5.3–5.4).
//!
//! # Coordinates and the box
//! The search runs in box-normalised coordinates zᵢ = (xᵢ − lᵢ)/(uᵢ − lᵢ) of the
//! parameters whose box has a width (a parameter with lᵢ = uᵢ stays at lᵢ), so
//! `sigma0` is a fraction of every box width. A sample outside [0, 1]ⁿ is evaluated
//! at its projection onto the box and penalised by [`PENALTY`]·(1 + |f|)·‖z − Π(z)‖²
//! (projection with a quadratic penalty, Hansen's boundary handling in its simplest
//! form); the points reported are always projections, so the result is in the box.
//!
//! # Runs and restarts
//! The start point (projected into the box) is evaluated first, so the result is never
//! worse than it, and is the first run's mean; each of the
//! `restarts` further runs doubles the population λ (IPOP) and starts from a mean
//! uniform in the box. The crate's own IPOP/BIPOP restarter is not used: it draws
//! every run's mean uniformly in one range for all coordinates and cannot start from
//! x₀. Every random draw is seeded from the run seed: the restart means from a
//! `ChaCha8Rng::seed_from_u64(seed)`, each run's sampling from a seed drawn from it
//! (the crate's `CMAESOptions::seed`), and the objective is evaluated sequentially,
//! so a seed gives the same result bit for bit.
//!
//! # Ending
//! Runs stop on the crate's tests (`tol-fun` on the spread of objective values and
//! of the best values of recent generations, `tol-x` relative to `sigma0`,
//! stagnation, ill-conditioning, …). The search ends when the best objective reaches
//! `target-cost` (converged), when `max-evaluations` objective evaluations are used
//! (budget-exhausted), when the time budget is spent, or after the last restart,
//! with the status of the last run's reason ([`run_status`]). The result is the best
//! point evaluated in any run. The history has one record per generation (numbered
//! across runs) at the best point so far, with `sigma` and `run`.

use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::bounds::Bounds;
use crate::error::SolverError;
use crate::evaluation::{CostKind, Evaluator, Objective};
use crate::options::OptionReader;
use crate::problem::{Merit, Residuals, Vector};
use crate::record::{Termination, TerminationStatus};
use ::cmaes::{CMAESOptions, TerminationReason};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;

/// Weight of the quadratic penalty on the distance of a sample from the box (in
/// box-normalised coordinates), relative to 1 + |f| at its projection.
pub const PENALTY: f64 = 1e2;

/// Largest population λ of any run (after the IPOP doublings).
pub const MAX_POPULATION: usize = 100_000;

/// Largest evaluation budget.
pub const MAX_EVALUATIONS: usize = 1_000_000_000_000;

/// Options of `cmaes`.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// What is minimised: ½‖r‖² or the problem's fitness.
    pub cost: CostKind,
    /// Population λ of the first run; 0 for the default 4 + ⌊3 ln n⌋ (Hansen 2016).
    pub population: usize,
    /// Initial step size σ₀ as a fraction of every box width, in (0, 1].
    pub sigma0: f64,
    /// IPOP restarts after the first run, each with twice the population.
    pub restarts: usize,
    /// Objective evaluations over all runs.
    pub max_evaluations: usize,
    /// A run ends when the objective values of a generation, and the best values of
    /// recent generations, spread by less than this (the crate's `tol_fun`, `tol_fun_hist`).
    pub tol_fun: f64,
    /// A run ends when every standard deviation is below `tol-x`·σ₀ (relative).
    pub tol_x: f64,
    /// Stop (converged) when the best objective is ≤ this.
    pub target_cost: f64,
}

impl Default for Options {
    /// ½‖r‖², default population, σ₀ = 0.3 of the box (Hansen: a quarter to a third of
    /// the search range), 4 restarts, 100 000 evaluations, tol-fun 1e-15 (calibration
    /// costs are ~1e-8), tol-x 1e-12, target cost 0.
    fn default() -> Self {
        Options {
            cost: CostKind::SumOfSquares,
            population: 0,
            sigma0: 0.3,
            restarts: 4,
            max_evaluations: 100_000,
            tol_fun: 1e-15,
            tol_x: 1e-12,
            target_cost: 0.0,
        }
    }
}

impl Options {
    /// Read and validate `cost`, `population`, `sigma0`, `restarts`,
    /// `max-evaluations`, `tol-fun`, `tol-x`, `target-cost`; λ·2^restarts is bounded
    /// by [`MAX_POPULATION`].
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let d = Options::default();
        let kinds = [CostKind::SumOfSquares, CostKind::Merit];
        let cost = kinds[reader.choice(
            "cost",
            d.cost.as_str(),
            &kinds.map(CostKind::as_str),
            "objective: 1/2 |r|^2 or the problem's fitness (thesis Eq. 5.3-5.4)",
        )?];
        let population = reader.usize_in(
            "population",
            d.population,
            0,
            MAX_POPULATION,
            "population lambda of the first run; 0 = 4 + floor(3 ln n)",
        )?;
        let sigma0 = reader.f64_in(
            "sigma0",
            d.sigma0,
            0.0,
            1.0,
            "initial step size as a fraction of every box width, in (0, 1]",
        )?;
        if sigma0 <= 0.0 {
            return Err(reader.invalid("sigma0", sigma0, "must be > 0"));
        }
        let restarts = reader.usize_in(
            "restarts",
            d.restarts,
            0,
            16,
            "IPOP restarts after the first run, each doubling the population",
        )?;
        let largest = population
            .max(2)
            .checked_shl(restarts as u32)
            .unwrap_or(usize::MAX);
        if largest > MAX_POPULATION {
            return Err(reader.invalid(
                "restarts",
                restarts,
                format!("population {population} doubled {restarts} times exceeds {MAX_POPULATION}"),
            ));
        }
        let max_evaluations = reader.usize_in(
            "max-evaluations",
            d.max_evaluations,
            1,
            MAX_EVALUATIONS,
            "objective evaluations over all runs",
        )?;
        let tol_fun = reader.f64_in(
            "tol-fun",
            d.tol_fun,
            0.0,
            f64::MAX,
            "a run ends when objective values spread by less than this (absolute)",
        )?;
        let tol_x = reader.f64_in(
            "tol-x",
            d.tol_x,
            0.0,
            1.0,
            "a run ends when every standard deviation is below tol-x * sigma0",
        )?;
        let target_cost = reader.f64_in(
            "target-cost",
            d.target_cost,
            f64::MIN,
            f64::MAX,
            "stop (converged) when the best objective is <= this",
        )?;
        Ok(Options {
            cost,
            population,
            sigma0,
            restarts,
            max_evaluations,
            tol_fun,
            tol_x,
            target_cost,
        })
    }
}

/// The box-normalised coordinates of the parameters with a width.
struct Normalised<'b> {
    bounds: &'b Bounds,
    free: Vec<usize>,
}

impl Normalised<'_> {
    /// The point of the box at z (projected onto [0, 1]) and ‖z − Π(z)‖².
    fn point(&self, z: &[f64]) -> (Vector, f64) {
        let mut x = self.bounds.lower.clone();
        let mut outside = 0.0;
        for (&i, &zi) in self.free.iter().zip(z) {
            let projected = zi.clamp(0.0, 1.0);
            outside += (zi - projected).powi(2);
            x[i] += projected * (self.bounds.upper[i] - self.bounds.lower[i]);
        }
        (x, outside)
    }

    /// z of a point of the box.
    fn of(&self, x: &Vector) -> Vec<f64> {
        let clamped = self.bounds.clamp(x);
        self.free
            .iter()
            .map(|&i| (clamped[i] - self.bounds.lower[i]) / (self.bounds.upper[i] - self.bounds.lower[i]))
            .collect()
    }
}

/// The best point evaluated so far, and the bookkeeping of bad values.
struct Search {
    best: Option<(f64, Vector)>,
    bad: usize,
    first_bad: Option<String>,
}

/// Our status for the reasons a run ended with: converged on the crate's
/// convergence tests, budget-exhausted on its budgets, diverged when the steps grew
/// without bound, a numerical error on a broken covariance or objective.
pub fn run_status(reasons: &[TerminationReason]) -> TerminationStatus {
    use TerminationReason::*;
    let status = |reason: &TerminationReason| match reason {
        FunTarget | TolFun | TolFunRel | TolFunHist | TolX | TolStagnation | NoEffectAxis | NoEffectCoord => {
            TerminationStatus::Converged
        }
        MaxFunctionEvals | MaxGenerations | MaxTime => TerminationStatus::BudgetExhausted,
        TolXUp => TerminationStatus::Diverged,
        TolConditionCov | InvalidFunctionValue | PosDefCov => TerminationStatus::NumericalError,
    };
    reasons
        .iter()
        .map(status)
        .min()
        .unwrap_or(TerminationStatus::NumericalError)
}

/// Minimise `objective` in `bounds` from `x0` by CMA-ES with IPOP restarts, every
/// random draw from `seed` (see the module docs). `options.cost` is not used here:
/// the objective is given; it must evaluate through `evaluator`, whose history gets
/// one record per generation.
pub fn minimize<P: Residuals>(
    evaluator: &Evaluator<P>,
    objective: &Objective,
    x0: &Vector,
    bounds: &Bounds,
    options: &Options,
    seed: u64,
) -> Result<SolverOutcome, SolverError> {
    let n = evaluator.num_params();
    if x0.len() != n || bounds.lower.len() != n || bounds.upper.len() != n {
        return Err(SolverError::Setup {
            solver: Cmaes::NAME.into(),
            reason: format!(
                "the problem has {n} parameters, the start point {} and the bounds {}/{}",
                x0.len(),
                bounds.lower.len(),
                bounds.upper.len()
            ),
        });
    }
    let space = Normalised {
        bounds,
        free: (0..n).filter(|&i| bounds.upper[i] > bounds.lower[i]).collect(),
    };
    let start = bounds.clamp(x0);
    if space.free.is_empty() {
        let termination = Termination::new(
            TerminationStatus::Converged,
            "the box leaves no parameter free (lower = upper for all)",
        );
        return Ok(SolverOutcome::new(start, termination, 0));
    }
    let search = RefCell::new(Search {
        best: None,
        bad: 0,
        first_bad: None,
    });
    let evaluate = |z: &::cmaes::DVector<f64>| -> f64 {
        let (x, outside) = space.point(z.as_slice());
        let value = match objective(&x) {
            Ok(v) if v.is_finite() => v,
            other => {
                let mut s = search.borrow_mut();
                s.bad += 1;
                if s.first_bad.is_none() {
                    s.first_bad = Some(match other {
                        Ok(v) => format!("value {v}"),
                        Err(e) => e.to_string(),
                    });
                }
                return f64::INFINITY;
            }
        };
        let mut s = search.borrow_mut();
        if s.best.as_ref().is_none_or(|(b, _)| value < *b) {
            s.best = Some((value, x));
        }
        value + PENALTY * (1.0 + value.abs()) * outside
    };
    // The start itself is a candidate: the result is never worse than it.
    evaluate(&::cmaes::DVector::from_vec(space.of(&start)));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut evaluations = 1;
    let mut generation = 0;
    let mut runs = 0;
    let mut lambda = options.population;
    let mut termination = None;
    let mut last_message = String::new();
    for run in 0..=options.restarts {
        if evaluations >= options.max_evaluations {
            termination = Some(Termination::new(
                TerminationStatus::BudgetExhausted,
                format!(
                    "{evaluations} evaluations of max-evaluations = {} used ({last_message})",
                    options.max_evaluations
                ),
            ));
            break;
        }
        let mean = if run == 0 {
            space.of(&start)
        } else {
            (0..space.free.len()).map(|_| rng.random::<f64>()).collect()
        };
        let mut settings = CMAESOptions::new(mean, options.sigma0)
            .seed(rng.random())
            .tol_fun(options.tol_fun)
            .tol_fun_hist(options.tol_fun)
            .tol_x(options.tol_x * options.sigma0)
            .max_function_evals(options.max_evaluations - evaluations);
        if lambda > 0 {
            settings = settings.population_size(lambda);
        }
        lambda = (2 * settings.population_size).min(MAX_POPULATION);
        let mut cmaes = settings.build(&evaluate).map_err(|e| SolverError::Setup {
            solver: Cmaes::NAME.into(),
            reason: format!("CMA-ES options: {e:?}"),
        })?;
        runs += 1;
        let ended = loop {
            let step = cmaes.next();
            generation += 1;
            if let Some((_, x)) = &search.borrow().best {
                let extra = [("sigma", cmaes.sigma()), ("run", runs as f64)];
                evaluator.record_iteration(generation, x, &extra);
            }
            if let Some(data) = step {
                break data.reasons;
            }
            if evaluator.out_of_time() {
                break vec![TerminationReason::MaxTime];
            }
        };
        evaluations += cmaes.function_evals();
        let status = run_status(&ended);
        last_message = format!(
            "run {runs} (population {}): {ended:?}",
            cmaes.parameters().lambda()
        );
        let best = search.borrow().best.as_ref().map(|(b, _)| *b);
        if best.is_some_and(|b| b <= options.target_cost) {
            termination = Some(Termination::new(
                TerminationStatus::Converged,
                format!(
                    "best objective <= target-cost = {:e} ({last_message})",
                    options.target_cost
                ),
            ));
            break;
        }
        if ended.contains(&TerminationReason::MaxTime) {
            termination = Some(Termination::new(
                TerminationStatus::BudgetExhausted,
                format!("time limit reached after {evaluations} evaluations ({last_message})"),
            ));
            break;
        }
        termination = Some(Termination::new(
            status,
            format!("{} restarts done; last {last_message}", runs - 1),
        ));
    }
    let Search { best, bad, first_bad } = search.into_inner();
    let termination =
        termination.unwrap_or_else(|| Termination::new(TerminationStatus::NumericalError, last_message));
    let mut outcome = match best {
        Some((value, x)) if value.is_finite() => SolverOutcome::new(x, termination, generation),
        _ => SolverOutcome::new(
            start,
            Termination::new(
                TerminationStatus::Diverged,
                "no sample has a finite objective value",
            ),
            generation,
        ),
    };
    outcome.diagnostics.insert("runs".into(), runs as f64);
    if let Some(first) = first_bad {
        outcome.notes.push(format!(
            "{bad} objective evaluation(s) failed or were NaN, taken as +inf (first: {first})"
        ));
    }
    Ok(outcome)
}

/// Back end `cmaes`.
pub struct Cmaes;

impl Backend for Cmaes {
    const NAME: &'static str = "cmaes";
    const SUMMARY: &'static str =
        "CMA-ES (cmaes crate) with IPOP restarts in the box on 1/2 |r|^2 or the fitness; no derivatives";
    const BOX_OPTIONS: Option<&'static str> = Some("");
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Merit> Solve<P> for Cmaes {
    fn solve(context: &RunContext<P>, options: &Options) -> Result<SolverOutcome, SolverError> {
        let kind = options.cost;
        let objective = |x: &Vector| context.evaluator.scalar(kind, x);
        minimize(
            &context.evaluator,
            &objective,
            &context.x0,
            &context.bounds,
            options,
            context.seed,
        )
    }
}
