//! What is measured per run, how a run is judged, and the per-solver summary.
//!
//! # Success
//! A run succeeds when its **validation** RMS position error (poses not used for
//! identification) is at most `max(1.5 × reference, 1e-9 m)`, and, on data that
//! measure orientation, its RMS orientation error at most `max(1.5 × reference,
//! 1e-9 rad)` ([`SuccessRule`]). The reference is the error of the true robot on
//! the same poses (the "oracle": the noise floor no calibration can beat) when the
//! truth is known, else the best any run reached on that instance. The absolute floor
//! keeps noise-free studies meaningful: their oracle is rounding (~1e-16), and a
//! calibration at 1e-9 m is exact for any robot.
//!
//! # Failures ([`Outcome`])
//! Each run gets one outcome, decided in this order: `error` (the back end refused
//! the instance at run time, e.g. a start outside its bounds: no record);
//! `diverged` (NaN or infinite final cost); `success` (the criterion above, whatever
//! the back end's own termination said); `data-limited` (the run ended at the best
//! cost any run reached on the instance, within a relative [`AT_BEST_FIT`]: the
//! least-squares fit of these poses itself misses the criterion, a limit of the data
//! rather than of the solver); otherwise by the termination status: `diverged`
//! (divergence or a numerical error), `budget` (budget exhausted), `stalled` (no
//! progress at a non-stationary point), `wrong-minimum` (it converged by its own
//! test, to a point with a higher cost than the best fit and without the truth's
//! accuracy).

use crate::calibration_run::CalibrationRun;
use crate::compare::aggregate::{average_running_time, quantiles, Quantiles};
use mrrcal_problems::accuracy::Accuracy;
use mrrcal_solvers::record::{RunRecord, TerminationStatus};
use std::collections::BTreeMap;

/// Relative tolerance on the cost within which a run is at the instance's best fit.
pub const AT_BEST_FIT: f64 = 1e-6;

/// How a run ended, judged against the reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Outcome {
    /// Validation accuracy within the success thresholds.
    Success,
    /// At the instance's best fit, which itself is not a success.
    DataLimited,
    /// Converged by the back end's own test, but not to a successful accuracy.
    WrongMinimum,
    /// Stopped at a non-stationary point.
    Stalled,
    /// Budget exhausted before a successful accuracy.
    Budget,
    /// NaN or infinite cost, divergence or a numerical error.
    Diverged,
    /// The back end refused the instance at run time (no record).
    Error,
}

impl Outcome {
    /// Every outcome, in report order.
    pub const ALL: [Outcome; 7] = [
        Outcome::Success,
        Outcome::DataLimited,
        Outcome::WrongMinimum,
        Outcome::Stalled,
        Outcome::Budget,
        Outcome::Diverged,
        Outcome::Error,
    ];

    /// Kebab-case name, as in tables and CSV.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::DataLimited => "data-limited",
            Outcome::WrongMinimum => "wrong-minimum",
            Outcome::Stalled => "stalled",
            Outcome::Budget => "budget",
            Outcome::Diverged => "diverged",
            Outcome::Error => "error",
        }
    }
}

/// Where the success reference of an instance came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceSource {
    /// The true robot (simulated studies, or `--truth`).
    Truth,
    /// The best run on the instance (the truth is unknown).
    BestRun,
}

/// The reference an instance's runs are judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Where it came from.
    pub source: ReferenceSource,
    /// Validation RMS position error of the reference (m).
    pub validation_position: f64,
    /// Validation RMS orientation error (rad), when the data measure orientation.
    pub validation_orientation: Option<f64>,
    /// Cost ½‖r‖² of the reference on the identification data (f_ref of the ECDF targets).
    pub cost: f64,
    /// The lowest final cost of any run on the instance (the best fit found).
    pub best_cost: f64,
    /// The true robot's accuracy on (identification data, validation data), when known.
    pub oracle: Option<(Accuracy, Accuracy)>,
    /// ‖x_true‖, when known.
    pub truth_norm: Option<f64>,
}

/// The success criterion: within `factor` × the reference, with absolute floors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuccessRule {
    /// Allowed ratio to the reference's validation RMS error.
    pub factor: f64,
    /// Threshold floor for position (m).
    pub floor_position: f64,
    /// Threshold floor for orientation (rad).
    pub floor_orientation: f64,
}

impl Default for SuccessRule {
    /// 1.5 × the reference, floors 1e-9 m and 1e-9 rad.
    fn default() -> Self {
        SuccessRule {
            factor: 1.5,
            floor_position: 1e-9,
            floor_orientation: 1e-9,
        }
    }
}

impl SuccessRule {
    /// Position and orientation thresholds for a reference.
    pub fn thresholds(&self, reference: &Reference) -> (f64, Option<f64>) {
        (
            (self.factor * reference.validation_position).max(self.floor_position),
            reference
                .validation_orientation
                .map(|o| (self.factor * o).max(self.floor_orientation)),
        )
    }

    /// Classify a run (see the module docs).
    pub fn classify(&self, run: Option<&CalibrationRun>, reference: &Reference) -> Outcome {
        let Some(run) = run else {
            return Outcome::Error;
        };
        if !run.record.final_cost.is_finite() {
            return Outcome::Diverged;
        }
        if self.accurate(run, reference) {
            return Outcome::Success;
        }
        if run.record.final_cost <= reference.best_cost * (1.0 + AT_BEST_FIT) {
            return Outcome::DataLimited;
        }
        match run.record.termination.status {
            TerminationStatus::BudgetExhausted => Outcome::Budget,
            TerminationStatus::Stalled => Outcome::Stalled,
            TerminationStatus::Converged | TerminationStatus::AtBound => Outcome::WrongMinimum,
            TerminationStatus::Diverged | TerminationStatus::NumericalError => Outcome::Diverged,
        }
    }

    fn accurate(&self, run: &CalibrationRun, reference: &Reference) -> bool {
        let (position, orientation) = self.thresholds(reference);
        let after = run.validation.as_ref().unwrap_or(&run.data).after;
        let position_ok = after.rms_position <= position;
        let orientation_ok = match (orientation, after.rms_orientation) {
            (Some(limit), Some(value)) => value <= limit,
            (Some(_), None) => false,
            (None, _) => true,
        };
        position_ok && orientation_ok
    }
}

/// Error of the identified parameters in the identifiable subspace, ‖P(x − x_true)‖
/// with P the projector on the row space of J at the truth: only what the data can
/// see. Split by parameter group (the entries of P(x − x_true) of each group).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterError {
    /// Whole vector (mixed units: m and rad).
    pub total: f64,
    /// Length parameters (m).
    pub length: f64,
    /// Angle parameters (rad).
    pub angle: f64,
    /// The error in the metric of the Fisher information, ‖Σ^{-1/2} (r(x) − r_true)‖
    /// with r_true the true robot's residual and Σ the residual noise: to first order
    /// ‖Σ^{-1/2} J (x − x*)‖, the Mahalanobis distance from the pseudo-true x* (x_true
    /// when the fixed parameters carry no true error) under the Cramér–Rao covariance
    /// (JᵀΣ⁻¹J)⁺ in the identifiable subspace (directions the data do not see weigh
    /// nothing, barely seen ones little). An efficient estimate has E(d²) = rank.
    /// `None` when the noise is zero or unknown.
    pub fisher: Option<f64>,
}

/// One run of one solver on one trial instance at one start level.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Index of the start-perturbation level.
    pub level: usize,
    /// Trial index.
    pub trial: usize,
    /// Index of the solver entry.
    pub solver: usize,
    /// Seed given to the back end.
    pub solver_seed: u64,
    /// The calibration (record and accuracy), or `None` when the back end refused to run.
    pub run: Option<CalibrationRun>,
    /// The refusal, when it refused.
    pub error: Option<String>,
    /// Identifiable parameter error, when the truth is known and the run has a result.
    pub parameter_error: Option<ParameterError>,
    /// The judgement.
    pub outcome: Outcome,
}

/// The effort of `residuals` residual and `jacobians` Jacobian evaluations of a
/// problem of `n` parameters, in residual evaluations: a Jacobian counts as n, what a
/// forward-difference Jacobian costs (one residual evaluation per column), so that
/// derivative-based and derivative-free back ends are compared on one axis.
pub fn effort(residuals: usize, jacobians: usize, n: usize) -> usize {
    residuals + n * jacobians
}

/// The effort of a whole run ([`effort`]).
pub fn record_effort(record: &RunRecord) -> usize {
    effort(
        record.residual_evaluations,
        record.jacobian_evaluations,
        record.parameters.len(),
    )
}

impl RunResult {
    /// Effort in residual evaluations, Jacobians counted as n ([`effort`]; 0 for a run
    /// that did not start).
    pub fn effort(&self) -> usize {
        self.run.as_ref().map_or(0, |r| record_effort(&r.record))
    }

    /// Validation RMS position error after calibration (NaN without a run).
    pub fn validation_position(&self) -> f64 {
        self.run
            .as_ref()
            .map_or(f64::NAN, |r| validation_or_data(r).after.rms_position)
    }

    /// Validation RMS orientation error after calibration (NaN without a run or orientation data).
    pub fn validation_orientation(&self) -> f64 {
        self.run
            .as_ref()
            .and_then(|r| validation_or_data(r).after.rms_orientation)
            .unwrap_or(f64::NAN)
    }
}

/// The validation accuracy of a run (its identification data's when it has none).
pub fn validation_or_data(run: &CalibrationRun) -> &crate::calibration_run::BeforeAfter {
    run.validation.as_ref().unwrap_or(&run.data)
}

/// One solver's aggregate over the runs of a start level.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverSummary {
    /// Runs.
    pub runs: usize,
    /// Successful runs.
    pub successes: usize,
    /// aRT in effort, residual evaluations with a Jacobian counted as n (∞ when no success).
    pub art: f64,
    /// Effort ([`effort`]).
    pub effort: Quantiles,
    /// Residual evaluations.
    pub residual_evaluations: Quantiles,
    /// Jacobian evaluations.
    pub jacobian_evaluations: Quantiles,
    /// Iterations.
    pub iterations: Quantiles,
    /// Wall time of the solve (s).
    pub seconds: Quantiles,
    /// Validation RMS position error after (m).
    pub validation_position: Quantiles,
    /// Validation max position error after (m).
    pub validation_max_position: Quantiles,
    /// Validation RMS orientation error after (rad), orientation data only.
    pub validation_orientation: Option<Quantiles>,
    /// Validation max orientation error after (rad), orientation data only.
    pub validation_max_orientation: Option<Quantiles>,
    /// Identification-data RMS position error after (m).
    pub data_position: Quantiles,
    /// Identification-data RMS orientation error after (rad), orientation data only.
    pub data_orientation: Option<Quantiles>,
    /// Identifiable parameter error (when the truth is known): total, length, angle.
    pub parameter_error: Option<[Quantiles; 3]>,
    /// Parameter error in the Fisher metric ([`ParameterError::fisher`]), when known.
    pub fisher_error: Option<Quantiles>,
    /// Norm ‖x‖ of the identified parameters (mixed units): how far from the nominal
    /// model the solution lies, including along directions the data cannot see.
    pub parameter_norm: Quantiles,
    /// Termination statuses (runs that started).
    pub terminations: BTreeMap<TerminationStatus, usize>,
    /// Outcomes.
    pub outcomes: BTreeMap<Outcome, usize>,
}

fn all_quantiles(values: Vec<f64>) -> Quantiles {
    quantiles(values).unwrap_or(Quantiles {
        p10: f64::NAN,
        median: f64::NAN,
        p90: f64::NAN,
    })
}

/// Aggregate the runs of one solver at one level (not empty). Orientation measures
/// exist when the data measure orientation (the first run with a result says). A
/// run that did not start counts as +∞ in the accuracy measures and as 0 in the
/// counts and the time (it used none).
pub fn summarize(runs: &[&RunResult]) -> SolverSummary {
    let of = |f: &dyn Fn(&CalibrationRun) -> f64| -> Quantiles {
        all_quantiles(runs.iter().map(|r| r.run.as_ref().map_or(f64::NAN, f)).collect())
    };
    let count = |f: &dyn Fn(&CalibrationRun) -> usize| -> Quantiles {
        all_quantiles(runs.iter().map(|r| r.run.as_ref().map_or(0, f) as f64).collect())
    };
    let has_orientation = runs
        .iter()
        .find_map(|r| r.run.as_ref())
        .is_some_and(|r| validation_or_data(r).after.rms_orientation.is_some());
    let orientation = |f: &dyn Fn(&CalibrationRun) -> Option<f64>| -> Option<Quantiles> {
        has_orientation.then(|| of(&|r| f(r).unwrap_or(f64::NAN)))
    };
    let successes = runs.iter().filter(|r| r.outcome == Outcome::Success).count();
    let evaluations: Vec<usize> = runs.iter().map(|r| r.effort()).collect();
    let fisher_error = runs
        .iter()
        .any(|r| r.parameter_error.is_some_and(|p| p.fisher.is_some()))
        .then(|| {
            all_quantiles(
                runs.iter()
                    .map(|r| r.parameter_error.and_then(|p| p.fisher).unwrap_or(f64::NAN))
                    .collect(),
            )
        });
    let parameter_error = runs.iter().any(|r| r.parameter_error.is_some()).then(|| {
        let pe = |f: &dyn Fn(&ParameterError) -> f64| {
            all_quantiles(
                runs.iter()
                    .map(|r| r.parameter_error.as_ref().map_or(f64::NAN, f))
                    .collect(),
            )
        };
        [pe(&|p| p.total), pe(&|p| p.length), pe(&|p| p.angle)]
    });
    let mut terminations = BTreeMap::new();
    for r in runs.iter().filter_map(|r| r.run.as_ref()) {
        *terminations.entry(r.record.termination.status).or_insert(0) += 1;
    }
    let mut outcomes = BTreeMap::new();
    for r in runs {
        *outcomes.entry(r.outcome).or_insert(0) += 1;
    }
    SolverSummary {
        runs: runs.len(),
        successes,
        art: average_running_time(&evaluations, successes),
        effort: all_quantiles(evaluations.iter().map(|e| *e as f64).collect()),
        residual_evaluations: count(&|r| r.record.residual_evaluations),
        jacobian_evaluations: count(&|r| r.record.jacobian_evaluations),
        iterations: count(&|r| r.record.iterations),
        seconds: all_quantiles(
            runs.iter()
                .map(|r| r.run.as_ref().map_or(0.0, |x| x.record.solve_seconds))
                .collect(),
        ),
        validation_position: of(&|r| validation_or_data(r).after.rms_position),
        validation_max_position: of(&|r| validation_or_data(r).after.max_position),
        validation_orientation: orientation(&|r| validation_or_data(r).after.rms_orientation),
        validation_max_orientation: orientation(&|r| validation_or_data(r).after.max_orientation),
        data_position: of(&|r| r.data.after.rms_position),
        data_orientation: orientation(&|r| r.data.after.rms_orientation),
        parameter_error,
        fisher_error,
        parameter_norm: of(&|r| r.record.parameters.iter().map(|v| v * v).sum::<f64>().sqrt()),
        terminations,
        outcomes,
    }
}
