//! Trial instances and the runs on them: one seeded instance per trial (its own true
//! errors, identification and validation poses), every solver from the same start
//! with the same seed, and the measures of each run.

use crate::analysis::row_noise;
use crate::calibration_run::{calibrate_measured, measured_run, CalibrationRun};
use crate::compare::metrics::{ParameterError, Reference, ReferenceSource, RunResult, SuccessRule};
use crate::compare::study::{derive_seed, Source, Study};
use crate::error::CliError;
use crate::setup::prepare_problem;
use mrrcal_problems::accuracy::{accuracy_under, Accuracy};
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::params::ModelErrors;
use mrrcal_problems::robot::Robot;
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_solvers::identifiability::{row_space_projector, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::problem::{half_squared_norm, Jacobian, Matrix, Residuals, ScaledLoss, Vector};
use mrrcal_solvers::record::RunRecord;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Stream of a trial seed that draws the start perturbation.
const START_STREAM: u64 = 1;
/// Stream of a trial seed given to the back ends.
const SOLVER_STREAM: u64 = 2;

/// What is known of the truth of an instance.
#[derive(Debug, Clone)]
pub struct Truth {
    /// The true parameters x_true (free parameters of the problem's layout).
    pub x: Vector,
    /// Projector on the row space of J(x_true): the identifiable directions.
    pub projector: Matrix,
    /// The true robot's residual on the identification data, r_true (its cost is
    /// [`Truth::cost`]): where the model's residual at the pseudo-true parameters lands,
    /// whatever the truth holds in parameters the layout keeps fixed.
    pub residual: Vector,
    /// σₖ, the noise of residual row k (Σ = diag σₖ²); `None` when a row is noise-free.
    pub row_noise: Option<Vec<f64>>,
    /// Cost ½‖r‖² of the true robot on the identification data (the oracle cost).
    pub cost: f64,
    /// Accuracy of the true robot on the identification data.
    pub data: Accuracy,
    /// Accuracy of the true robot on the validation data.
    pub validation: Accuracy,
}

/// One trial's instance.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Trial index.
    pub trial: usize,
    /// The trial's seed.
    pub seed: u64,
    /// The calibration problem (nominal robot, identification data).
    pub problem: CalibrationProblem,
    /// The identification data as measured (the problem's may be converted).
    pub measured: Dataset,
    /// Validation data (the identification data when a user gave none).
    pub validation: Dataset,
    /// The truth, when known.
    pub truth: Option<Truth>,
    /// The robust loss of the fit (`--loss`), when not least squares.
    pub loss: Option<ScaledLoss>,
}

fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w - two_pi
    } else {
        w
    }
}

/// The error parameters that turn `nominal` into `truth` (body and base position
/// differences; PRY angle differences wrapped to (−π, π]). The robots must have the
/// same modules and joints.
pub fn errors_between(nominal: &Robot, truth: &Robot) -> Result<ModelErrors, String> {
    if nominal.modules.len() != truth.modules.len() {
        return Err(format!(
            "the truth has {} modules, the robot {}",
            truth.modules.len(),
            nominal.modules.len()
        ));
    }
    let mut errors = ModelErrors::zero(nominal.modules.len());
    for (i, (n, t)) in nominal.modules.iter().zip(&truth.modules).enumerate() {
        if n.joint != t.joint {
            return Err(format!(
                "module {}: the truth's joint differs from the robot's",
                i + 1
            ));
        }
        let db = t.body - n.body;
        let dt = t.pry - n.pry;
        errors.modules[i] = [
            db.x,
            db.y,
            db.z,
            wrap_angle(dt.x),
            wrap_angle(dt.y),
            wrap_angle(dt.z),
        ];
    }
    let dp = truth.base.position - nominal.base.position;
    let dt = truth.base.orientation - nominal.base.orientation;
    errors.base = [
        dp.x,
        dp.y,
        dp.z,
        wrap_angle(dt.x),
        wrap_angle(dt.y),
        wrap_angle(dt.z),
    ];
    Ok(errors)
}

impl Truth {
    /// The truth of `problem`: true robot `robot` (its cost and accuracies are
    /// computed from the robot itself, exact also for parameters the layout holds
    /// fixed) and true free parameters `x`; the cost is the robust one under `loss`.
    pub fn new(
        problem: &CalibrationProblem,
        robot: &Robot,
        x: Vector,
        validation: &Dataset,
        loss: Option<ScaledLoss>,
        noise: Noise,
    ) -> Result<Truth, CliError> {
        let at_truth = CalibrationProblem::new(
            robot.clone(),
            problem.layout().clone(),
            problem.dataset().clone(),
            problem.weights(),
        )
        .map_err(CliError::Usage)?
        .with_gravity(*problem.gravity());
        let zero = Vector::zeros(at_truth.num_params());
        let residual = at_truth
            .residuals(&zero)
            .map_err(|e| CliError::Usage(format!("the true robot cannot be evaluated: {e}")))?;
        let cost = loss.map_or_else(
            || half_squared_norm(&residual),
            |l| l.cost(&residual, problem.rows_per_measurement()),
        );
        let jacobian = problem
            .jacobian(&x)
            .map_err(|e| CliError::Usage(format!("the Jacobian at the truth cannot be evaluated: {e}")))?;
        let sigma = row_noise(problem, noise.position, noise.rotation);
        Ok(Truth {
            projector: row_space_projector(&jacobian, DEFAULT_RANK_TOLERANCE),
            row_noise: sigma.iter().all(|s| *s > 0.0).then_some(sigma),
            residual,
            x,
            cost,
            data: accuracy_under(robot, problem.dataset(), problem.gravity()),
            validation: accuracy_under(robot, validation, problem.gravity()),
        })
    }

    /// ‖P(x − x_true)‖ overall and per parameter group of `problem`, and the Fisher
    /// distance ‖Σ^{-1/2} (r(x) − r_true)‖ ([`ParameterError::fisher`]).
    pub fn parameter_error(&self, problem: &CalibrationProblem, x: &Vector) -> ParameterError {
        let d = &self.projector * (x - &self.x);
        let groups = problem.parameters();
        let norm_of = |group: &str| {
            d.iter()
                .zip(&groups)
                .filter(|(_, p)| p.group == group)
                .map(|(v, _)| v * v)
                .sum::<f64>()
                .sqrt()
        };
        ParameterError {
            fisher: self.fisher_distance(problem, x),
            total: d.norm(),
            length: norm_of("length"),
            angle: norm_of("angle"),
        }
    }

    /// ‖Σ^{-1/2} (r(x) − r_true)‖: the change of the whitened residual from the true
    /// robot's to the model's at x, on the identification postures. To first order it
    /// is ‖Σ^{-1/2} J (x − x*)‖, the Mahalanobis distance of x from the pseudo-true x*
    /// (the free parameters that reproduce the true robot best, x_true itself when the
    /// parameters held fixed carry no true error; else x* absorbs what the fixed ones
    /// are redundant with) under the Cramér–Rao covariance (JᵀΣ⁻¹J)⁺. `None` without a
    /// noise level, or when r(x) cannot be evaluated.
    fn fisher_distance(&self, problem: &CalibrationProblem, x: &Vector) -> Option<f64> {
        let sigma = self.row_noise.as_ref()?;
        let r = problem.residuals(x).ok()?;
        let d = r
            .iter()
            .zip(self.residual.iter())
            .zip(sigma)
            .map(|((a, b), s)| ((a - b) / s).powi(2))
            .sum::<f64>();
        d.is_finite().then(|| d.sqrt())
    }
}

/// The instances of `study`, one per trial (drawn in parallel on the current rayon
/// pool; each depends only on its trial seed).
pub fn instances(study: &Study) -> Result<Vec<Instance>, CliError> {
    (0..study.trials)
        .into_par_iter()
        .map(|trial| instance(study, trial))
        .collect()
}

fn instance(study: &Study, trial: usize) -> Result<Instance, CliError> {
    let seed = derive_seed(study.seed, trial as u64);
    match &study.source {
        Source::Simulated(design) => {
            let spec = SimulationSpec {
                kind: design.kind,
                poses: design.poses,
                validation_poses: design.validation_poses,
                error_sigma: design.error_sigma,
                base_errors: design.base_errors,
                noise: design.noise,
                seed,
            };
            let sim = simulate(&study.robot, None, &spec).map_err(CliError::Usage)?;
            let (problem, setup) = prepare_problem(study.robot.clone(), &sim.data, &study.model)?;
            let x = problem.layout().vector(&sim.errors);
            let truth = Truth::new(&problem, &sim.truth, x, &sim.validation, setup.loss, design.noise)?;
            Ok(Instance {
                trial,
                seed,
                problem,
                measured: sim.data,
                validation: sim.validation,
                truth: Some(truth),
                loss: setup.loss,
            })
        }
        Source::Files(files) => {
            let prepared = &files.prepared;
            let problem = prepared.problem.clone();
            let validation = prepared
                .validation
                .clone()
                .unwrap_or_else(|| prepared.measured.clone());
            let truth = match &files.truth {
                None => None,
                Some(robot) => {
                    let errors = errors_between(problem.robot(), robot)
                        .map_err(|e| CliError::Usage(format!("--truth: {e}")))?;
                    let x = problem.layout().vector(&errors);
                    Some(Truth::new(
                        &problem,
                        robot,
                        x,
                        &validation,
                        prepared.setup.loss,
                        files.noise.noise,
                    )?)
                }
            };
            Ok(Instance {
                trial,
                seed,
                problem,
                measured: prepared.measured.clone(),
                validation,
                truth,
                loss: prepared.setup.loss,
            })
        }
    }
}

/// The start of trial seed `seed` at perturbation `level`: x0 = level·z, z ~ N(0, I)
/// drawn from the trial's start stream (the same z at every level).
pub fn start_point(seed: u64, parameters: usize, level: f64) -> Vector {
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, START_STREAM));
    Vector::from_iterator(
        parameters,
        (0..parameters).map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            level * z
        }),
    )
}

/// The seed the back ends get on the trial of seed `seed`.
pub fn solver_seed(seed: u64) -> u64 {
    derive_seed(seed, SOLVER_STREAM)
}

/// The start of solver entry runs at level `level` of `study` on `instance`.
fn start_of(study: &Study, instance: &Instance, level: usize) -> Vector {
    start_point(
        instance.seed,
        instance.problem.num_params(),
        study.start_perturbation[level],
    )
}

/// Run solver entry `solver` of `study` on `instance` from start level `level`.
/// A back end that refuses the instance at run time gives a run without a record
/// (outcome `error`); every other outcome is set by [`judge`].
pub fn run_one(study: &Study, instance: &Instance, level: usize, solver: usize) -> RunResult {
    let spec = &study.solvers[solver];
    let result = calibrate_measured(
        &instance.problem,
        &spec.solver,
        &spec.options,
        &start_of(study, instance, level),
        solver_seed(instance.seed),
        &instance.measured,
        Some(&instance.validation),
        instance.loss,
    );
    let (run, error) = match result {
        Ok(run) => (Some(run), None),
        Err(e) => (None, Some(e.to_string())),
    };
    result_of(instance, level, solver, run, error)
}

/// The run of solver entry `solver` at level `level` on `instance` rebuilt from what
/// the back end returned, its record or its refusal (a run read back from a shard
/// file): the same [`RunResult`] as [`run_one`]'s.
pub fn rebuild(
    study: &Study,
    instance: &Instance,
    level: usize,
    solver: usize,
    solved: Result<RunRecord, String>,
) -> RunResult {
    let (run, error) = match solved {
        Ok(record) => (
            Some(measured_run(
                &instance.problem,
                record,
                &start_of(study, instance, level),
                &instance.measured,
                Some(&instance.validation),
            )),
            None,
        ),
        Err(e) => (None, Some(e)),
    };
    result_of(instance, level, solver, run, error)
}

fn result_of(
    instance: &Instance,
    level: usize,
    solver: usize,
    run: Option<CalibrationRun>,
    error: Option<String>,
) -> RunResult {
    let parameter_error = match (&instance.truth, &run) {
        (Some(truth), Some(run)) => Some(truth.parameter_error(
            &instance.problem,
            &Vector::from_column_slice(&run.record.parameters),
        )),
        _ => None,
    };
    RunResult {
        level,
        trial: instance.trial,
        solver,
        solver_seed: solver_seed(instance.seed),
        run,
        error,
        parameter_error,
        outcome: crate::compare::metrics::Outcome::Error,
    }
}

/// The success reference of each instance: the truth's accuracy and cost when known,
/// else the best run on the instance (lowest validation errors, lowest final cost).
pub fn references(instances: &[Instance], runs: &[RunResult]) -> Vec<Reference> {
    instances
        .iter()
        .map(|instance| {
            let mine: Vec<&RunResult> = runs.iter().filter(|r| r.trial == instance.trial).collect();
            let best = |f: &dyn Fn(&RunResult) -> f64| {
                mine.iter()
                    .map(|r| f(r))
                    .filter(|v| v.is_finite())
                    .fold(f64::NAN, f64::min)
            };
            let best_cost = best(&|r| r.run.as_ref().map_or(f64::NAN, |c| c.record.final_cost));
            match &instance.truth {
                Some(t) => Reference {
                    source: ReferenceSource::Truth,
                    validation_position: t.validation.rms_position,
                    validation_orientation: t.validation.rms_orientation,
                    cost: t.cost,
                    best_cost,
                    oracle: Some((t.data, t.validation)),
                    truth_norm: Some(t.x.norm()),
                },
                None => Reference {
                    source: ReferenceSource::BestRun,
                    validation_position: best(&|r| r.validation_position()),
                    validation_orientation: instance
                        .validation
                        .kind
                        .has_orientation()
                        .then(|| best(&|r| r.validation_orientation())),
                    cost: best_cost,
                    best_cost,
                    oracle: None,
                    truth_norm: None,
                },
            }
        })
        .collect()
}

/// Set every run's outcome by `rule` against its instance's reference.
pub fn judge(runs: &mut [RunResult], references: &[Reference], rule: &SuccessRule) {
    for r in runs {
        r.outcome = rule.classify(r.run.as_ref(), &references[r.trial]);
    }
}
