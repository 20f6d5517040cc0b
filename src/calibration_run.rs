//! One calibration: a solver on a calibration problem, the calibrated robot, and its
//! accuracy before and after — shared by `calibrate` and `compare`.

use mrrcal_problems::accuracy::{accuracy, Accuracy};
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_problems::measurement::Dataset;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::{CalibrationInfo, Robot};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::identifiability::{select_identifiable, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Jacobian, Vector};
use mrrcal_solvers::record::{RunRecord, TerminationStatus};
use mrrcal_solvers::registry;
use serde::Serialize;
use std::collections::BTreeSet;

/// mrrcal's version, stated in every record and report.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Accuracy before and after calibration on one dataset.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BeforeAfter {
    /// With the model before calibration.
    pub before: Accuracy,
    /// With the calibrated model.
    pub after: Accuracy,
}

/// A finished calibration.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationRun {
    /// The solver's run record.
    pub record: RunRecord,
    /// Accuracy on the identification data.
    pub data: BeforeAfter,
    /// Accuracy on the validation data, when given.
    pub validation: Option<BeforeAfter>,
    /// Whether the solver failed (diverged, numerical error, or a worse cost than at the start).
    pub failed: bool,
}

/// Run solver `solver` on `problem` from x0 and measure the result.
pub fn calibrate(
    problem: &CalibrationProblem,
    solver: &str,
    options: &OptionMap,
    x0: &Vector,
    seed: u64,
    validation: Option<&Dataset>,
) -> Result<CalibrationRun, SolverError> {
    calibrate_measured(problem, solver, options, x0, seed, problem.dataset(), validation)
}

/// [`calibrate`], with the identification accuracy measured on `measured` instead of
/// the problem's own dataset: the measurements as taken, when the problem was given
/// a converted form of them (three-point centres converted to poses).
pub fn calibrate_measured(
    problem: &CalibrationProblem,
    solver: &str,
    options: &OptionMap,
    x0: &Vector,
    seed: u64,
    measured: &Dataset,
    validation: Option<&Dataset>,
) -> Result<CalibrationRun, SolverError> {
    let record = registry::run(solver, options, problem, x0, seed)?;
    let x = Vector::from_column_slice(&record.parameters);
    let before_robot = problem.corrected_robot(x0);
    let after_robot = problem.corrected_robot(&x);
    let measure = |d: &Dataset| BeforeAfter {
        before: accuracy(&before_robot, d),
        after: accuracy(&after_robot, d),
    };
    let failed = matches!(
        record.termination.status,
        TerminationStatus::Diverged | TerminationStatus::NumericalError
    ) || !record.final_cost.is_finite()
        || record.final_cost > record.initial_cost;
    Ok(CalibrationRun {
        data: measure(measured),
        validation: validation.map(measure),
        record,
        failed,
    })
}

/// The calibrated robot of a run: corrections applied to body/pry/base, and a
/// `[calibration]` table (SPEC §2).
pub fn calibrated_robot(problem: &CalibrationProblem, run: &CalibrationRun, date: String) -> Robot {
    let x = Vector::from_column_slice(&run.record.parameters);
    let mut robot = problem.corrected_robot(&x);
    let mut statistics = std::collections::BTreeMap::new();
    let mut put = |name: &str, v: Option<f64>| {
        if let Some(v) = v {
            statistics.insert(name.to_string(), v);
        }
    };
    put("data_rms_position_before", Some(run.data.before.rms_position));
    put("data_rms_position_after", Some(run.data.after.rms_position));
    put("data_rms_orientation_before", run.data.before.rms_orientation);
    put("data_rms_orientation_after", run.data.after.rms_orientation);
    if let Some(v) = &run.validation {
        put("validation_rms_position_before", Some(v.before.rms_position));
        put("validation_rms_position_after", Some(v.after.rms_position));
        put("validation_rms_orientation_before", v.before.rms_orientation);
        put("validation_rms_orientation_after", v.after.rms_orientation);
    }
    put("initial_cost", Some(run.record.initial_cost));
    put("final_cost", Some(run.record.final_cost));
    robot.calibration = Some(CalibrationInfo {
        solver: run.record.solver.clone(),
        identified: run
            .record
            .parameter_names
            .iter()
            .cloned()
            .zip(run.record.parameters.iter().copied())
            .collect(),
        statistics,
        date,
        dataset: problem.dataset().name.clone(),
        version: VERSION.to_string(),
    });
    robot
}

/// The free parameters of `problem` the data cannot see: the identifiability analysis
/// of the Jacobian at x = 0 (`select_identifiable`, rank tolerance
/// `DEFAULT_RANK_TOLERANCE`) keeps a subset of columns of full numerical rank; these
/// are the others (one choice among equivalent ones: each is, as far as the data can
/// tell, a combination of the kept ones).
pub fn unidentifiable_parameters(problem: &CalibrationProblem) -> Result<Vec<String>, String> {
    let x0 = Vector::zeros(problem.layout().len());
    let jacobian = problem
        .jacobian(&x0)
        .map_err(|e| format!("identifiability analysis: {e}"))?;
    let kept = select_identifiable(&jacobian, DEFAULT_RANK_TOLERANCE, None)
        .map(|s| s.kept)
        .unwrap_or_default();
    if kept.is_empty() {
        return Err(format!(
            "{}: the data cannot see any of the free parameters",
            problem.dataset().name
        ));
    }
    let names: Vec<String> = problem
        .layout()
        .parameters()
        .into_iter()
        .map(|p| p.name)
        .collect();
    Ok(names
        .into_iter()
        .enumerate()
        .filter(|(k, _)| !kept.contains(k))
        .map(|(_, n)| n)
        .collect())
}

/// The problem with the parameters the data cannot see ([`unidentifiable_parameters`])
/// fixed at zero: the layout is rebuilt without them. Returns the new problem and
/// their names (empty: the problem unchanged).
pub fn fix_unidentifiable(problem: &CalibrationProblem) -> Result<(CalibrationProblem, Vec<String>), String> {
    let unseen = unidentifiable_parameters(problem)?;
    if unseen.is_empty() {
        return Ok((problem.clone(), unseen));
    }
    let layout = problem.layout();
    let free: BTreeSet<String> = layout
        .parameters()
        .into_iter()
        .map(|p| p.name)
        .filter(|n| !unseen.contains(n))
        .collect();
    // Every candidate parameter that stays free is kept; the rest (the user's --fix and
    // the unseen) are fixed.
    let candidates = ParameterLayout::new(layout.modules(), layout.has_base(), &[])?;
    let fixed: Vec<String> = candidates
        .parameters()
        .into_iter()
        .map(|p| p.name)
        .filter(|n| !free.contains(n))
        .collect();
    let new_layout = ParameterLayout::new(layout.modules(), layout.has_base(), &fixed)?;
    let rebuilt = CalibrationProblem::new(
        problem.robot().clone(),
        new_layout,
        problem.dataset().clone(),
        problem.weights(),
    )?;
    Ok((rebuilt, unseen))
}

/// The note of [`fix_unidentifiable`] for the run record and stdout.
pub fn unidentifiable_note(fixed: &[String]) -> String {
    format!(
        "fixed {} parameters the data cannot see (identifiability analysis of the Jacobian at the start, rank tolerance {DEFAULT_RANK_TOLERANCE:e}): {}",
        fixed.len(),
        fixed.join(", ")
    )
}

/// The note for a run that leaves parameters the data cannot see free.
pub fn unidentifiable_free_note(unseen: &[String]) -> String {
    format!(
        "the data cannot see {} of the free parameters (e.g. {}; identifiability analysis at the start): their share of \
         the corrections is arbitrary, so this model fits these data but its modules may not carry over to another \
         assembly (calibrate --from); --auto-fix holds them at nominal",
        unseen.len(),
        unseen.join(", ")
    )
}

/// `robot` reassembled from the physical modules of `from` (thesis ch. 7): identified
/// errors belong to the modules, so module i of `robot` takes the (calibrated) body
/// vector and static orientation of module i of `from`, whatever the chain order of
/// either (a path matrix re-orders the chain, not the listed modules). The base,
/// limits, target and path matrix stay `robot`'s. Fails unless both have the same
/// module count and the same joint type at every listed index.
pub fn reassemble(robot: &Robot, from: &Robot) -> Result<Robot, String> {
    if robot.modules.len() != from.modules.len() {
        return Err(format!(
            "'{}' has {} modules, '{}' has {}: modules are matched by listed index, so the counts must be equal",
            from.name,
            from.modules.len(),
            robot.name,
            robot.modules.len()
        ));
    }
    let mut out = robot.clone();
    for (i, (target, source)) in out.modules.iter_mut().zip(&from.modules).enumerate() {
        if target.joint != source.joint {
            return Err(format!(
                "module {} is {} in '{}' but {} in '{}': modules are matched by listed index",
                i + 1,
                source.joint.as_str(),
                from.name,
                target.joint.as_str(),
                robot.name
            ));
        }
        target.body = source.body;
        target.pry = source.pry;
    }
    out.calibration = None;
    Ok(out)
}

/// Today's UTC date (ISO 8601), or the date of `SOURCE_DATE_EPOCH` when set, so that
/// outputs can be made byte-reproducible.
pub fn today() -> String {
    let seconds = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse::<i64>().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs() as i64)
                .unwrap_or(0)
        });
    // Howard Hinnant's civil_from_days.
    let z = seconds.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn date_of_known_epochs() {
        std::env::set_var("SOURCE_DATE_EPOCH", "0");
        assert_eq!(super::today(), "1970-01-01");
        std::env::set_var("SOURCE_DATE_EPOCH", "1797120000");
        assert_eq!(super::today(), "2026-12-13");
        std::env::remove_var("SOURCE_DATE_EPOCH");
    }
}
