//! `mrrcal compare`: back ends compared for convergence and robustness on identical
//! datasets.
//!
//! A [`study::Study`] is a robot, an instance design (true-error level, noise, number
//! of poses, measurement kind) and a number of trials; each trial is one seeded
//! instance ([`trial::Instance`]). Every solver entry runs on every instance from the
//! same start (the nominal model, Δg = 0, and for robustness perturbed starts, one
//! row group per level) with the same seed. The runs are judged against the true
//! robot's own accuracy ([`metrics`]) and aggregated COCO-style ([`aggregate`]); the
//! report ([`crate::report`]) is rendered from the resulting [`Comparison`].
//!
//! Runs are independent jobs (level, trial, solver) executed in parallel on the
//! current rayon pool and collected in job order, so the numbers do not depend on
//! the thread count.

pub mod aggregate;
pub mod bootstrap;
pub mod metrics;
pub mod shard;
pub mod solvers;
pub mod stats;
pub mod study;
pub mod study_file;
pub mod trial;

use aggregate::{convergence_band, first_hit, Band, Ecdf, Trace, GAP_TARGETS};
use metrics::{summarize, Reference, RunResult, SolverSummary, SuccessRule};
use rayon::prelude::*;
use solvers::SolverSpec;

/// Everything a comparison produced: the solver entries, levels, per-trial
/// references and every run, in (level, trial, solver) order.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The solver entries, in report order.
    pub solvers: Vec<SolverSpec>,
    /// Start-perturbation levels.
    pub levels: Vec<f64>,
    /// Number of trials.
    pub trials: usize,
    /// Success reference of each trial.
    pub references: Vec<Reference>,
    /// The success rule the outcomes were judged by.
    pub rule: SuccessRule,
    /// Every run, ordered by level, then trial, then solver.
    pub runs: Vec<RunResult>,
    /// The study's master seed (it also seeds the report's bootstrap resamples).
    pub seed: u64,
}

impl Comparison {
    /// The runs of solver entry `solver` at level `level`, by trial.
    pub fn runs_of(&self, level: usize, solver: usize) -> Vec<&RunResult> {
        self.runs
            .iter()
            .filter(|r| r.level == level && r.solver == solver)
            .collect()
    }

    /// Aggregate of solver entry `solver` at level `level`.
    pub fn summary(&self, level: usize, solver: usize) -> SolverSummary {
        summarize(&self.runs_of(level, solver))
    }

    /// The cost trace of a run against effort ([`metrics::effort`]: residual
    /// evaluations, a Jacobian counted as n) (none for a run that did not start): the
    /// initial cost, every recorded iterate, and the final point.
    pub fn trace(run: &RunResult) -> Option<Trace> {
        let record = &run.run.as_ref()?.record;
        let n = record.parameters.len();
        let mut points: Vec<(usize, f64)> = record
            .history
            .iter()
            .map(|h| {
                (
                    metrics::effort(h.residual_evaluations, h.jacobian_evaluations, n),
                    h.cost,
                )
            })
            .collect();
        points.push((metrics::record_effort(record), record.final_cost));
        Some(Trace {
            initial_cost: record.initial_cost,
            points,
        })
    }

    /// Runtime ECDF of solver entry `solver` at level `level` over [`GAP_TARGETS`].
    pub fn ecdf(&self, level: usize, solver: usize) -> Ecdf {
        let mut ecdf = Ecdf::new();
        for run in self.runs_of(level, solver) {
            match Self::trace(run) {
                Some(trace) => ecdf.add_run(&trace, self.references[run.trial].cost, &GAP_TARGETS),
                None => ecdf.add_unreached(GAP_TARGETS.len()),
            }
        }
        ecdf
    }

    /// For each of [`GAP_TARGETS`], per run of solver entry `solver` at level `level`,
    /// the residual evaluations after which the run first reached the target (`None`:
    /// never, or the run did not start).
    pub fn target_hits(&self, level: usize, solver: usize) -> Vec<Vec<Option<usize>>> {
        let runs = self.runs_of(level, solver);
        GAP_TARGETS
            .iter()
            .map(|t| {
                runs.iter()
                    .map(|run| first_hit(&Self::trace(run)?, self.references[run.trial].cost, *t))
                    .collect()
            })
            .collect()
    }

    /// Convergence band (quartiles of the best cost so far) of solver entry `solver`
    /// at level `level` at `budgets`.
    pub fn band(&self, level: usize, solver: usize, budgets: &[usize]) -> Band {
        let traces: Vec<Trace> = self
            .runs_of(level, solver)
            .into_iter()
            .filter_map(Self::trace)
            .collect();
        convergence_band(&traces.iter().collect::<Vec<_>>(), budgets)
    }

    /// Most effort of any run at level `level`.
    pub fn max_effort(&self, level: usize) -> usize {
        self.runs
            .iter()
            .filter(|r| r.level == level)
            .map(RunResult::effort)
            .max()
            .unwrap_or(1)
    }
}

/// One run of a study: start level, trial and solver entry (indices).
pub type Job = (usize, usize, usize);

/// Every (level, trial, solver) job of `study` on `trials` instances, levels
/// outermost, solvers innermost: the order of [`Comparison::runs`].
pub fn jobs(study: &study::Study, trials: usize) -> Vec<Job> {
    (0..study.start_perturbation.len())
        .flat_map(|l| (0..trials).flat_map(move |t| (0..study.solvers.len()).map(move |s| (l, t, s))))
        .collect()
}

/// Run `jobs` of `study` on `instances` in parallel on the current rayon pool, calling
/// `progress` after each job; the runs are in job order and not yet judged.
pub fn run_jobs(
    study: &study::Study,
    instances: &[trial::Instance],
    jobs: &[Job],
    progress: &(dyn Fn() + Sync),
) -> Vec<RunResult> {
    jobs.par_iter()
        .map(|&(level, t, solver)| {
            let run = trial::run_one(study, &instances[t], level, solver);
            progress();
            run
        })
        .collect()
}

/// The comparison of every run of `study` (all its jobs, in [`jobs`] order): the
/// references of the instances and every run judged by `rule`.
pub fn assemble(
    study: &study::Study,
    instances: &[trial::Instance],
    mut runs: Vec<RunResult>,
    rule: SuccessRule,
) -> Comparison {
    let references = trial::references(instances, &runs);
    trial::judge(&mut runs, &references, &rule);
    Comparison {
        solvers: study.solvers.clone(),
        levels: study.start_perturbation.clone(),
        trials: instances.len(),
        references,
        rule,
        runs,
        seed: study.seed,
    }
}

/// Run every job of `study` on `instances` (see [`run_jobs`]) and judge the runs.
pub fn run_study(
    study: &study::Study,
    instances: &[trial::Instance],
    rule: SuccessRule,
    progress: &(dyn Fn() + Sync),
) -> Comparison {
    let runs = run_jobs(study, instances, &jobs(study, instances.len()), progress);
    assemble(study, instances, runs, rule)
}
