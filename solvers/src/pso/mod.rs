//! Back end `pso`: argmin's particle swarm optimisation (Kennedy & Eberhart 1995,
//! "Particle swarm optimization") on a scalar objective in a box, a second
//! population-based global search beside the thesis's GA (ch. 5), as its future work
//! asks (compare methods for convergence and robustness).
//!
//! Each particle moves by v ← w·v + c₁·U(0, p − x) + c₂·U(0, g − x), x ← clamp(x + v),
//! p its own best point, g the swarm's; the defaults are the constants of SPSO 2011
//! (Zambrano-Bigiarini, Clerc & Rojas 2013, "Standard particle swarm optimisation
//! 2011 at CEC-2013"): w = 1/(2 ln 2) ≈ 0.721, c₁ = c₂ = ½ + ln 2 ≈ 1.193. The swarm
//! starts with one particle at x₀ (clamped into the box) and the others uniform in the
//! box, each with a velocity uniform in [l − x, u − x] (SPSO 2011), all from the
//! run's seed. Iterations are argmin's; the history has one entry per iteration at
//! the swarm's best point (`argmin_observer.rs`).
//!
//! The swarm has no convergence test of its own: it runs its budget, or stops
//! (`converged`) when the best objective reaches `target-cost`.

use crate::argmin_observer::{Cost, Tracker};
use crate::backend::{Backend, RunContext, Solve, SolverOutcome};
use crate::bounds::Bounds;
use crate::error::SolverError;
use crate::evaluation::{CostKind, Evaluator, Objective};
use crate::options::OptionReader;
use crate::problem::{Merit, Residuals, Vector};
use crate::record::{Termination, TerminationStatus};
use argmin::core::observers::ObserverMode;
use argmin::core::{CostFunction, Executor, TerminationReason};
use argmin::solver::particleswarm::{Particle, ParticleSwarm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of `pso`.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// What the back end minimises: ½‖r‖² or the problem's fitness.
    pub cost: CostKind,
    /// Particles in the swarm.
    pub particles: usize,
    /// Iteration budget (each iteration evaluates every particle once).
    pub max_iterations: usize,
    /// Inertia weight w.
    pub inertia: f64,
    /// Cognitive weight c₁ (pull towards the particle's own best point).
    pub cognitive: f64,
    /// Social weight c₂ (pull towards the swarm's best point).
    pub social: f64,
    /// Stop (converged) when the best objective is ≤ this.
    pub target_cost: f64,
}

impl Default for Options {
    /// ½‖r‖², 40 particles × 1000 iterations, SPSO 2011's
    /// weights, target cost 0.
    fn default() -> Self {
        Options {
            cost: CostKind::SumOfSquares,
            particles: 40,
            max_iterations: 1000,
            inertia: 0.721,
            cognitive: 1.193,
            social: 1.193,
            target_cost: 0.0,
        }
    }
}

impl Options {
    /// Read and validate `cost`, `particles`, `max-iterations`, `inertia`,
    /// `cognitive`, `social`, `target-cost`.
    pub fn read(reader: &mut OptionReader) -> Result<Options, SolverError> {
        let d = Options::default();
        let kinds = [CostKind::SumOfSquares, CostKind::Merit];
        let cost = kinds[reader.choice(
            "cost",
            d.cost.as_str(),
            &kinds.map(CostKind::as_str),
            "objective: 1/2 |r|^2 or the problem's fitness (thesis Eq. 5.3-5.4)",
        )?];
        let particles = reader.usize_in("particles", d.particles, 2, 1_000_000, "particles in the swarm")?;
        let max_iterations = reader.usize_in(
            "max-iterations",
            d.max_iterations,
            1,
            1_000_000_000,
            "iteration budget (each evaluates every particle)",
        )?;
        let mut weight = |name: &str, default: f64, help: &str| reader.f64_in(name, default, 0.0, 10.0, help);
        let inertia = weight("inertia", d.inertia, "inertia weight w of the velocity")?;
        let cognitive = weight(
            "cognitive",
            d.cognitive,
            "pull c1 towards the particle's own best",
        )?;
        let social = weight("social", d.social, "pull c2 towards the swarm's best")?;
        let target_cost = reader.f64_in(
            "target-cost",
            d.target_cost,
            f64::MIN,
            f64::MAX,
            "stop (converged) when the best objective is <= this",
        )?;
        Ok(Options {
            cost,
            particles,
            max_iterations,
            inertia,
            cognitive,
            social,
            target_cost,
        })
    }
}

/// Largest bound magnitude the swarm accepts (far beyond any calibration error).
pub const MAX_BOUND: f64 = 1e100;

/// Minimise `objective` in `bounds` from `x0` with argmin's particle swarm, the swarm
/// drawn from `seed`.
///
/// `objective` must evaluate through `evaluator`, which also records the history
/// (framework cost ½‖r‖² at the swarm's best point). `options.cost` is not used
/// here: the objective is given.
pub fn minimize<P: Residuals>(
    evaluator: &Evaluator<P>,
    objective: &Objective,
    x0: &Vector,
    bounds: &Bounds,
    options: &Options,
    seed: u64,
) -> Result<SolverOutcome, SolverError> {
    let setup = |reason: String| SolverError::Setup {
        solver: Pso::NAME.into(),
        reason,
    };
    let n = evaluator.num_params();
    if x0.len() != n || n == 0 {
        return Err(setup(format!(
            "start point has {} entries, the problem has {n} parameters (at least one needed)",
            x0.len()
        )));
    }
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(setup(format!("start point {x0} is not finite")));
    }
    if bounds.lower.len() != n {
        return Err(setup(format!(
            "bounds for {} parameters, the problem has {n}",
            bounds.lower.len()
        )));
    }
    // The swarm's arithmetic (differences, velocities of the box's width) must stay
    // finite: argmin panics on a NaN position.
    if let Some(bad) = bounds
        .lower
        .iter()
        .chain(bounds.upper.iter())
        .find(|v| v.abs() > MAX_BOUND)
    {
        return Err(setup(format!(
            "bound {bad} is beyond ±{MAX_BOUND:e}, too wide for the swarm"
        )));
    }
    let swarm = ParticleSwarm::new((bounds.lower.clone(), bounds.upper.clone()), options.particles)
        .with_inertia_factor(options.inertia)
        .and_then(|s| s.with_cognitive_factor(options.cognitive))
        .and_then(|s| s.with_social_factor(options.social))
        .map_err(|error| setup(format!("swarm weights: {error}")))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let tracker = Tracker::new(evaluator, objective);
    let cost = Cost(&tracker);
    let start = bounds.clamp(x0);
    let mut particles = Vec::with_capacity(options.particles);
    for k in 0..options.particles {
        let position = if k == 0 {
            start.clone()
        } else {
            uniform_in(&bounds.lower, &bounds.upper, &mut rng)
        };
        let velocity = uniform_in(
            &(&bounds.lower - &position),
            &(&bounds.upper - &position),
            &mut rng,
        );
        let value = cost.cost(&position).unwrap_or(f64::INFINITY);
        particles.push(Particle::new(position, value, velocity));
    }
    particles.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let max_iterations = options.max_iterations as u64;
    let target_cost = options.target_cost;
    let mut executor = Executor::new(cost, swarm.with_rng_generator(rng))
        .configure(|state| {
            state
                .population(particles)
                .max_iters(max_iterations)
                .target_cost(target_cost)
        })
        .add_observer(tracker.observer(), ObserverMode::Always);
    // The run's time budget (max-seconds), as argmin's timeout.
    if let Some(remaining) = evaluator.counters().remaining() {
        executor = executor.timeout(remaining);
    }
    let result = executor.run();
    Ok(tracker.outcome(
        result,
        &start,
        "no particle has a finite objective value",
        |reason, _| termination(reason, options),
    ))
}

/// A point uniform in the box [lower, upper] (a component with lower = upper is that value).
fn uniform_in(lower: &Vector, upper: &Vector, rng: &mut ChaCha8Rng) -> Vector {
    Vector::from_iterator(
        lower.len(),
        lower
            .iter()
            .zip(upper.iter())
            .map(|(l, u)| l + (u - l) * rng.random::<f64>()),
    )
}

/// Our status and message for argmin's termination reason, if it is one this back end stops on.
fn termination(reason: &TerminationReason, options: &Options) -> Option<Termination> {
    Some(match reason {
        TerminationReason::TargetCostReached => Termination::new(
            TerminationStatus::Converged,
            format!("best objective <= target-cost = {:e}", options.target_cost),
        ),
        TerminationReason::MaxItersReached => Termination::new(
            TerminationStatus::BudgetExhausted,
            format!(
                "max-iterations = {} reached ({} particles)",
                options.max_iterations, options.particles
            ),
        ),
        TerminationReason::Timeout => {
            Termination::new(TerminationStatus::BudgetExhausted, "time limit reached")
        }
        _ => return None,
    })
}

/// Back end `pso`.
pub struct Pso;

impl Backend for Pso {
    const NAME: &'static str = "pso";
    const SUMMARY: &'static str =
        "particle swarm (argmin, SPSO 2011 weights) in a box on 1/2 |r|^2 or the fitness; no derivatives";
    const BOX_OPTIONS: Option<&'static str> = Some("");
    type Options = Options;

    fn read_options(reader: &mut OptionReader) -> Result<Options, SolverError> {
        Options::read(reader)
    }
}

impl<P: Merit> Solve<P> for Pso {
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
