//! The run record every back end returns (modelled on Ceres's `Solver::Summary`):
//! termination status and message, counts, framework-computed costs, history,
//! options as given and as used, time.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How a run ended. Numerical outcomes, never set-up errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum TerminationStatus {
    /// A convergence test of the back end was met (tolerance, fitness limit, …).
    Converged,
    /// A convergence test was met with parameters on a bound of the box (within
    /// 1e-12 of its width): the minimum in the box, possibly not the problem's.
    AtBound,
    /// The iteration, evaluation or time budget (`max-seconds`) ran out first.
    BudgetExhausted,
    /// No further progress possible although no convergence test was met
    /// (e.g. the step became too small at a non-stationary point).
    Stalled,
    /// The cost became NaN or infinite, or grew without bound.
    Diverged,
    /// A numerical failure inside the back end (singular system, sub-solver failure).
    NumericalError,
}

impl TerminationStatus {
    /// Kebab-case name, as in JSON and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            TerminationStatus::Converged => "converged",
            TerminationStatus::AtBound => "at-bound",
            TerminationStatus::BudgetExhausted => "budget-exhausted",
            TerminationStatus::Stalled => "stalled",
            TerminationStatus::Diverged => "diverged",
            TerminationStatus::NumericalError => "numerical-error",
        }
    }
}

/// Status plus a message with the numbers ("gradient tolerance reached: 3e-12 <= 1e-10").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Termination {
    /// Coarse status.
    pub status: TerminationStatus,
    /// What happened, with the numbers.
    pub message: String,
}

impl Termination {
    /// A termination with the given status and message.
    pub fn new(status: TerminationStatus, message: impl Into<String>) -> Self {
        Termination {
            status,
            message: message.into(),
        }
    }
}

/// One entry of the per-iteration history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration (generation, outer step) number, from 0.
    pub iteration: usize,
    /// Residual evaluations used up to this point.
    pub residual_evaluations: usize,
    /// Jacobian evaluations used up to this point.
    pub jacobian_evaluations: usize,
    /// Framework cost ½‖r‖² at the iterate (the best individual, for the GA).
    pub cost: f64,
    /// Back-end specific values (GA best/mean fitness, condition number of JᵀJ, …).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub extra: BTreeMap<String, f64>,
}

/// Counts of one phase of a composite back end (e.g. the GA and LM phases of `ga-lm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseSummary {
    /// Phase name (`ga`, `lm`).
    pub name: String,
    /// Iterations of the phase.
    pub iterations: usize,
    /// Residual evaluations of the phase.
    pub residual_evaluations: usize,
    /// Jacobian evaluations of the phase.
    pub jacobian_evaluations: usize,
    /// Framework cost at the end of the phase.
    pub final_cost: f64,
    /// How the phase ended.
    pub termination: Termination,
}

/// Everything a back end's run produced, in one convention for all back ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Back-end name.
    pub solver: String,
    /// Options as the user gave them.
    pub options_given: BTreeMap<String, String>,
    /// Every option as actually used, defaults filled in.
    pub options_used: BTreeMap<String, String>,
    /// Seed of the run's random generator (stochastic back ends; recorded for all).
    pub seed: u64,
    /// How the run ended.
    pub termination: Termination,
    /// Iterations (generations for the GA; Jacobian evaluations for LM).
    pub iterations: usize,
    /// Residual evaluations (cost and merit evaluations included).
    pub residual_evaluations: usize,
    /// Jacobian evaluations.
    pub jacobian_evaluations: usize,
    /// ½‖r‖² at the start, computed by the framework.
    pub initial_cost: f64,
    /// ½‖r‖² at the result, computed by the framework.
    pub final_cost: f64,
    /// Parameter names, in the order of `parameters`.
    pub parameter_names: Vec<String>,
    /// The result x.
    pub parameters: Vec<f64>,
    /// Per-iteration history.
    pub history: Vec<IterationRecord>,
    /// Per-phase counts for composite back ends; empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PhaseSummary>,
    /// Back-end specific final diagnostics (e.g. orthogonality loss ‖RᵀR − I‖).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub diagnostics: BTreeMap<String, f64>,
    /// Things the user must know about the run (fixed or regularised directions, …).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Wall time of the solve, seconds. The only field that differs between
    /// identical runs; [`RunRecord::without_timing`] clears it for comparisons.
    pub solve_seconds: f64,
}

impl RunRecord {
    /// Whether the result is a model one may use: the run did not diverge or fail
    /// numerically, and its final cost is finite and no higher than the start's.
    /// (`at-bound`, `stalled` and `budget-exhausted` results are usable: the best
    /// point found; the status says how far to trust it.)
    pub fn is_usable(&self) -> bool {
        !matches!(
            self.termination.status,
            TerminationStatus::Diverged | TerminationStatus::NumericalError
        ) && self.final_cost.is_finite()
            && self.final_cost <= self.initial_cost
    }

    /// One line in the manner of Ceres's `Summary::BriefReport`: back end, status,
    /// iterations, evaluations, costs, time and the termination message, e.g.
    /// `lm: converged after 7 iterations (8 residual, 7 Jacobian evaluations), cost
    /// 1.234e1 -> 3.400e-5 in 0.002 s: gtol reached …`.
    pub fn brief(&self) -> String {
        format!(
            "{}: {} after {} iterations ({} residual, {} Jacobian evaluations), cost {:.3e} -> {:.3e} \
             in {:.3} s: {}",
            self.solver,
            self.termination.status.as_str(),
            self.iterations,
            self.residual_evaluations,
            self.jacobian_evaluations,
            self.initial_cost,
            self.final_cost,
            self.solve_seconds,
            self.termination.message
        )
    }

    /// The record with its wall time zeroed: identical inputs and seed give
    /// byte-identical serialisations of this.
    pub fn without_timing(&self) -> RunRecord {
        RunRecord {
            solve_seconds: 0.0,
            ..self.clone()
        }
    }
}

/// What a back end returns; the framework turns it into a [`RunRecord`].
#[derive(Debug, Clone)]
pub struct SolverOutcome {
    /// The result x.
    pub x: crate::problem::Vector,
    /// How the run ended.
    pub termination: Termination,
    /// Iterations done.
    pub iterations: usize,
    /// Per-phase counts, for composite back ends.
    pub phases: Vec<PhaseSummary>,
    /// Final diagnostics.
    pub diagnostics: BTreeMap<String, f64>,
    /// Notes for the user.
    pub notes: Vec<String>,
}

impl SolverOutcome {
    /// An outcome with no phases, diagnostics or notes.
    pub fn new(x: crate::problem::Vector, termination: Termination, iterations: usize) -> Self {
        SolverOutcome {
            x,
            termination,
            iterations,
            phases: Vec::new(),
            diagnostics: BTreeMap::new(),
            notes: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(status: TerminationStatus, initial_cost: f64, final_cost: f64) -> RunRecord {
        RunRecord {
            solver: "lm".into(),
            options_given: BTreeMap::new(),
            options_used: BTreeMap::new(),
            seed: 1,
            termination: Termination::new(status, "gtol reached"),
            iterations: 7,
            residual_evaluations: 8,
            jacobian_evaluations: 7,
            initial_cost,
            final_cost,
            parameter_names: vec!["x0".into()],
            parameters: vec![1.0],
            history: Vec::new(),
            phases: Vec::new(),
            diagnostics: BTreeMap::new(),
            notes: Vec::new(),
            solve_seconds: 0.0021,
        }
    }

    #[test]
    fn usable_results_are_finite_no_worse_than_the_start_and_not_failures() {
        use TerminationStatus::*;
        for status in [Converged, AtBound, BudgetExhausted, Stalled] {
            assert!(record(status, 2.0, 1.0).is_usable(), "{status:?}");
            assert!(
                !record(status, 2.0, 3.0).is_usable(),
                "{status:?} worse than the start"
            );
            assert!(!record(status, 2.0, f64::NAN).is_usable(), "{status:?} NaN");
        }
        for status in [Diverged, NumericalError] {
            assert!(!record(status, 2.0, 1.0).is_usable(), "{status:?}");
        }
    }

    #[test]
    fn brief_is_one_line_with_the_counts_costs_and_message() {
        let line = record(TerminationStatus::AtBound, 12.34, 3.4e-5).brief();
        assert_eq!(
            line,
            "lm: at-bound after 7 iterations (8 residual, 7 Jacobian evaluations), \
             cost 1.234e1 -> 3.400e-5 in 0.002 s: gtol reached"
        );
    }
}
