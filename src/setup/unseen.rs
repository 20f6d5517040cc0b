//! The free parameters the data cannot see, and the problem with them held fixed.

use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_solvers::identifiability::{select_identifiable, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::problem::{Jacobian, Vector};

/// The positions (in the problem's vector) of the free parameters the data cannot
/// see: the identifiability analysis of the Jacobian at x = 0 (`select_identifiable`,
/// rank tolerance [`DEFAULT_RANK_TOLERANCE`]) keeps a subset of columns of full
/// numerical rank; these are the others (each is, as far as the data can tell, a
/// combination of the kept ones).
pub fn unseen_positions(problem: &CalibrationProblem) -> Result<Vec<usize>, String> {
    let x0 = Vector::zeros(problem.layout().len());
    let jacobian = problem
        .jacobian(&x0)
        .map_err(|e| format!("identifiability analysis: {e}"))?;
    let kept = select_identifiable(&jacobian, DEFAULT_RANK_TOLERANCE);
    if kept.is_empty() {
        return Err(format!(
            "{}: the data cannot see any of the free parameters",
            problem.dataset().name
        ));
    }
    Ok((0..problem.layout().len())
        .filter(|k| !kept.contains(k))
        .collect())
}

/// The problem with the parameters at `positions` held fixed at zero.
pub fn without(problem: &CalibrationProblem, positions: &[usize]) -> Result<CalibrationProblem, String> {
    let layout = problem.layout();
    let kept = layout
        .free_indices()
        .iter()
        .enumerate()
        .filter(|(k, _)| !positions.contains(k))
        .map(|(_, &i)| i);
    let layout = ParameterLayout::from_indices(layout.space().clone(), kept);
    CalibrationProblem::new(
        problem.robot().clone(),
        layout,
        problem.dataset().clone(),
        problem.weights(),
    )
}

/// The note for parameters fixed because the data cannot see them.
pub fn fixed_note(labels: &[String]) -> String {
    format!(
        "fixed {} parameters the data cannot see (identifiability analysis of the Jacobian at the start, rank \
         tolerance {DEFAULT_RANK_TOLERANCE:e}): {}",
        labels.len(),
        labels.join(", ")
    )
}

/// The note for a run that leaves parameters the data cannot see free.
pub fn free_note(labels: &[String]) -> String {
    format!(
        "the data cannot see {} of the free parameters (e.g. {}; identifiability analysis at the start): their share of \
         the corrections is arbitrary, so this model fits these data but its modules may not carry over to another \
         assembly (calibrate --from); --unseen fix holds them at nominal",
        labels.len(),
        labels.join(", ")
    )
}
