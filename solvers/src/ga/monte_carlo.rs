//! Loops 2 and 3 of Fig. 5.2 (§5.4, §6.3): Monte Carlo repetitions of the GA.
//!
//! - Loop 2 ([`running_mean`]): GA runs with seeds derived from the run seed
//!   ([`run_seed`]) until the running mean of their results (Eq. 5.8–5.9) moves by
//!   at most `mean-tolerance` Δ in the max-norm (Eq. 5.7), or `runs` is reached.
//! - Loop 3 ([`solve`]): the problem's residual blocks split into `configurations`
//!   disjoint random groups ([`split_blocks`]; the thesis's random configurations),
//!   loop 2 on each restricted problem, and the mean of the means (Eq. 5.10).
//!
//! With `runs = 1` and `configurations = 1` this is a single GA run whose history is
//! its generations; otherwise the history has one record per GA run, at the running
//! mean of its configuration (the data of the thesis's Fig. 6.11).

use super::population::jittered_copies;
use super::{minimize, Ga, Init, Options};
use crate::backend::Backend;
use crate::bounds::Bounds;
use crate::error::SolverError;
use crate::evaluation::{Counters, Evaluator, Objective};
use crate::linear::{self, ErrorModel};
use crate::problem::{Blocks, LinearModelSource, Merit, Residuals, Vector};
use crate::record::{SolverOutcome, Termination, TerminationStatus};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// SplitMix64's output function (Steele, Lea & Flood 2014): a bijective mixer.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn mix(seed: u64, salt: u64) -> u64 {
    splitmix64(seed ^ splitmix64(salt))
}

/// Seed of GA run `run` (from 0) of configuration `configuration` (from 0),
/// derived deterministically from the run seed `seed`.
pub fn run_seed(seed: u64, configuration: usize, run: usize) -> u64 {
    mix(mix(seed, configuration as u64 + 1), run as u64 + 1)
}

/// Blocks `0..num_blocks` shuffled with a generator derived from `seed` and dealt
/// into `groups` disjoint groups whose sizes differ by at most one, each sorted.
/// Needs `1 <= groups <= num_blocks`.
pub fn split_blocks(num_blocks: usize, groups: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut blocks: Vec<usize> = (0..num_blocks).collect();
    blocks.shuffle(&mut ChaCha8Rng::seed_from_u64(mix(seed, 0)));
    let mut split: Vec<Vec<usize>> = (0..groups)
        .map(|g| blocks.iter().copied().skip(g).step_by(groups).collect())
        .collect();
    split.iter_mut().for_each(|g| g.sort_unstable());
    split
}

/// What a loop-1 run needs besides the problem and its seed.
pub struct Search<'a> {
    /// The function minimised.
    pub objective: &'a Objective<'a>,
    /// The box.
    pub bounds: &'a Bounds,
    /// GA and Monte Carlo options.
    pub options: &'a Options,
    /// Individual to seed each run's population with (the linear result, §5.2.2):
    /// it and jittered copies fill half of the population.
    pub center: Option<&'a Vector>,
}

impl Search<'_> {
    /// The seed individuals of the run with seed `seed`; the jitter uses stream 1 of
    /// the run's generator, so it is independent of the GA's draws (stream 0).
    fn seeds(&self, seed: u64) -> Vec<Vector> {
        self.center.map_or_else(Vec::new, |center| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(1);
            let half = (self.options.population * self.options.subpopulations / 2).max(1);
            jittered_copies(center, self.bounds, half, self.options.init_jitter, &mut rng)
        })
    }
}

/// One finished GA run of loop 2, for an observer.
pub struct RunReport<'a> {
    /// Run number, from 0.
    pub run: usize,
    /// The run's outcome.
    pub outcome: &'a SolverOutcome,
    /// Running mean of the results so far (Eq. 5.9).
    pub mean: &'a Vector,
    /// Max-norm movement of the running mean by this run (Eq. 5.7); none for the first.
    pub movement: Option<f64>,
}

/// Loop 2's result.
#[derive(Debug, Clone)]
pub struct RunningMean {
    /// Mean of the runs' results.
    pub mean: Vector,
    /// Movement of the mean by the last run (none after one run).
    pub movement: Option<f64>,
    /// Every run's outcome, in order.
    pub outcomes: Vec<SolverOutcome>,
}

impl RunningMean {
    /// Generations over all runs.
    pub fn generations(&self) -> usize {
        self.outcomes.iter().map(|o| o.iterations).sum()
    }

    /// Loop 2's ending: with one run allowed, that run's; otherwise Diverged if a run
    /// diverged, Converged if the mean moved by ≤ Δ, BudgetExhausted if `runs` ran out.
    pub fn termination(&self, options: &Options) -> Termination {
        let runs = self.outcomes.len();
        if options.runs == 1 {
            return self.outcomes[0].termination.clone();
        }
        if let Some((i, o)) = self
            .outcomes
            .iter()
            .enumerate()
            .find(|(_, o)| o.termination.status == TerminationStatus::Diverged)
        {
            return Termination::new(
                TerminationStatus::Diverged,
                format!("GA run {} of {runs} diverged: {}", i + 1, o.termination.message),
            );
        }
        let movement = self.movement.unwrap_or(f64::INFINITY);
        if movement <= options.mean_tolerance {
            Termination::new(
                TerminationStatus::Converged,
                format!(
                    "running mean moved {movement:e} <= mean-tolerance {:e} after {runs} GA runs",
                    options.mean_tolerance
                ),
            )
        } else {
            Termination::new(
                TerminationStatus::BudgetExhausted,
                format!(
                    "{runs} GA runs done; the running mean still moved {movement:e} > mean-tolerance {:e}",
                    options.mean_tolerance
                ),
            )
        }
    }
}

/// Loop 2 of Fig. 5.2: GA runs `k = 0, 1, …` with seeds `run_seed(seed, configuration, k)`
/// on `evaluator`, keeping the running mean of their results (Eq. 5.9), until it
/// moves by ≤ `mean-tolerance` (max-norm, Eq. 5.7, from the second run on) or
/// `runs` runs are done. `observer` sees every run as it finishes.
pub fn running_mean<P: Residuals>(
    evaluator: &Evaluator<P>,
    search: &Search,
    seed: u64,
    configuration: usize,
    observer: &mut dyn FnMut(RunReport),
) -> Result<RunningMean, SolverError> {
    let options = search.options;
    let mut outcomes = Vec::new();
    let mut mean = Vector::zeros(evaluator.num_params());
    let mut movement = None;
    for run in 0..options.runs {
        let run_seed = run_seed(seed, configuration, run);
        let outcome = minimize(
            evaluator,
            search.objective,
            search.bounds,
            &search.seeds(run_seed),
            options,
            run_seed,
        )?;
        // Eq. 5.9: mean_k = (mean_{k-1}·(k − 1) + Δg_k) / k.
        let k = (run + 1) as f64;
        let next = (&mean * (k - 1.0) + &outcome.x) / k;
        movement = (run > 0).then(|| (&next - &mean).amax());
        mean = next;
        observer(RunReport {
            run,
            outcome: &outcome,
            mean: &mean,
            movement,
        });
        outcomes.push(outcome);
        if movement.is_some_and(|m| m <= options.mean_tolerance) {
            break;
        }
    }
    Ok(RunningMean {
        mean,
        movement,
        outcomes,
    })
}

/// The linear formulation's position-only result as the seed individual (§5.2.2),
/// clamped into the bounds, with a note saying how it went. The linear iteration is
/// counted but not recorded in the history.
fn linear_center<P: Residuals + LinearModelSource>(
    problem: &P,
    counters: &Counters,
    x0: &Vector,
    bounds: &Bounds,
) -> Result<(Option<Vector>, String), SolverError> {
    let options = linear::Options {
        error_model: ErrorModel::Position,
        ..linear::Options::default()
    };
    let outcome = linear::identify(&Evaluator::new(problem, counters), x0, &options)?;
    let ended = format!(
        "{}: {}",
        outcome.termination.status.as_str(),
        outcome.termination.message
    );
    if !outcome.x.iter().all(|v| v.is_finite()) {
        return Ok((
            None,
            format!("init=linear: the linear result is not finite ({ended}); uniform initial population"),
        ));
    }
    let center = bounds.clamp(&outcome.x);
    let clamped = center
        .iter()
        .zip(outcome.x.iter())
        .filter(|(a, b)| a != b)
        .count();
    let note = format!(
        "init=linear: seeded from the linear back end, position error model ({ended}); \
         {clamped} of {} components clamped into the bounds",
        center.len()
    );
    Ok((Some(center), note))
}

/// The `ga` back end: loop 3 of Fig. 5.2 over loop 2 over loop 1, on the problem of
/// `evaluator` in `bounds` from `x0` (used by `init = linear` only). The result is Δg_global,
/// the mean over configurations of the loop-2 means (Eq. 5.10); its status is the
/// least successful of the configurations' (order converged < budget-exhausted <
/// stalled < diverged < numerical-error). Diagnostics `monte-carlo-runs`,
/// `monte-carlo-configurations`, and per configuration `configuration-J-runs`,
/// `configuration-J-mean-movement`, say how many runs each loop took.
pub fn solve<P: Merit + Blocks + LinearModelSource>(
    evaluator: &Evaluator<P>,
    x0: &Vector,
    bounds: &Bounds,
    options: &Options,
    seed: u64,
) -> Result<SolverOutcome, SolverError> {
    let problem = evaluator.problem();
    let blocks = problem.num_blocks();
    if options.configurations > blocks {
        return Err(SolverError::InvalidOption {
            solver: Ga::NAME.into(),
            option: "configurations".into(),
            value: options.configurations.to_string(),
            reason: format!("exceeds the problem's {blocks} residual blocks"),
        });
    }
    let monte_carlo = options.runs > 1 || options.configurations > 1;
    let groups: Vec<Option<Vec<usize>>> = if options.configurations == 1 {
        vec![None]
    } else {
        split_blocks(blocks, options.configurations, seed)
            .into_iter()
            .map(Some)
            .collect()
    };
    let mut notes = Vec::new();
    let mut loops = Vec::with_capacity(groups.len());
    let mut record = 0;
    for (j, group) in groups.iter().enumerate() {
        let restricted = group.as_ref().map(|g| problem.restrict(g));
        let part = restricted.as_ref().unwrap_or(problem);
        let center = match options.init {
            Init::Random => None,
            Init::Linear => {
                let (center, note) = linear_center(part, evaluator.counters(), x0, bounds)?;
                notes.push(note);
                center
            }
        };
        // In Monte Carlo mode the runs' generations are not the history: each run
        // gets an evaluator of its own (same counters) and the history has one
        // record per run instead.
        let own;
        let runs_on = if monte_carlo {
            own = Evaluator::new(part, evaluator.counters());
            &own
        } else {
            evaluator
        };
        let objective = |x: &Vector| runs_on.scalar(options.cost, x);
        let search = Search {
            objective: &objective,
            bounds,
            options,
            center: center.as_ref(),
        };
        let mut observe = |report: RunReport| {
            if !monte_carlo {
                return;
            }
            let mut extra = vec![
                ("configuration", (j + 1) as f64),
                ("run", (report.run + 1) as f64),
            ];
            if let Some(best) = report.outcome.diagnostics.get("best-fitness") {
                extra.push(("run-best-fitness", *best));
            }
            if let Some(movement) = report.movement {
                extra.push(("mean-movement", movement));
            }
            evaluator.record_iteration(record, report.mean, &extra);
            record += 1;
        };
        loops.push((group, running_mean(runs_on, &search, seed, j, &mut observe)?));
    }
    if !monte_carlo {
        // One configuration, one run: that run's outcome as it is.
        if let Some(mut outcome) = loops.pop().and_then(|(_, mut single)| single.outcomes.pop()) {
            outcome.notes.splice(0..0, notes);
            outcome.diagnostics.insert("monte-carlo-runs".into(), 1.0);
            outcome
                .diagnostics
                .insert("monte-carlo-configurations".into(), 1.0);
            return Ok(outcome);
        }
    }
    Ok(combine(&loops, blocks, options, notes))
}

/// Loop 3's outcome from the loop-2 results of every configuration (Eq. 5.10).
fn combine(
    loops: &[(&Option<Vec<usize>>, RunningMean)],
    blocks: usize,
    options: &Options,
    mut notes: Vec<String>,
) -> SolverOutcome {
    let m = loops.len() as f64;
    let global = loops
        .iter()
        .fold(Vector::zeros(loops[0].1.mean.len()), |sum, (_, l)| sum + &l.mean)
        / m;
    let mut diagnostics = std::collections::BTreeMap::new();
    let mut summaries = Vec::with_capacity(loops.len());
    let mut status = TerminationStatus::Converged;
    for (j, (group, l)) in loops.iter().enumerate() {
        let termination = l.termination(options);
        status = status.max(termination.status);
        let runs = l.outcomes.len();
        diagnostics.insert(format!("configuration-{}-runs", j + 1), runs as f64);
        if let Some(movement) = l.movement {
            diagnostics.insert(format!("configuration-{}-mean-movement", j + 1), movement);
        }
        let size = group.as_ref().map_or(blocks, Vec::len);
        notes.push(format!(
            "configuration {} ({size} of {blocks} blocks): {runs} GA run(s), {}: {}",
            j + 1,
            termination.status.as_str(),
            termination.message
        ));
        summaries.push(format!(
            "configuration {}: {} after {runs} run(s)",
            j + 1,
            termination.status.as_str()
        ));
    }
    let total_runs: usize = loops.iter().map(|(_, l)| l.outcomes.len()).sum();
    diagnostics.insert("monte-carlo-runs".into(), total_runs as f64);
    diagnostics.insert("monte-carlo-configurations".into(), m);
    let message = if loops.len() == 1 {
        format!("Monte Carlo loop 2: {}", loops[0].1.termination(options).message)
    } else {
        format!(
            "Monte Carlo loop 3: mean of {} configurations' means (Eq. 5.10); {}",
            loops.len(),
            summaries.join(", ")
        )
    };
    let generations = loops.iter().map(|(_, l)| l.generations()).sum();
    SolverOutcome {
        x: global,
        termination: Termination::new(status, message),
        iterations: generations,
        phases: Vec::new(),
        diagnostics,
        notes,
    }
}
