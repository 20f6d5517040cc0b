//! Every run's per-iteration history as CSV (`compare --history`): one row per
//! history entry, runs in (level, trial, solver) order as in the per-run CSV. The
//! cost is the framework's ½‖r‖² at the iterate (the best individual or vertex for
//! the population and simplex back ends); back-end specific extras are left out.
//! Runs a back end refused have no rows.

use crate::compare::Comparison;

/// Column names, in order.
pub const COLUMNS: &[&str] = &[
    "level",
    "start_sigma",
    "trial",
    "solver",
    "iteration",
    "residual_evaluations",
    "jacobian_evaluations",
    "cost",
];

/// The CSV text of the history of every run of `c`.
pub fn write(c: &Comparison) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS).map_err(|e| e.to_string())?;
    for r in &c.runs {
        let Some(run) = &r.run else { continue };
        for entry in &run.record.history {
            w.write_record([
                (r.level + 1).to_string(),
                format!("{:e}", c.levels[r.level]),
                r.trial.to_string(),
                c.solvers[r.solver].label.clone(),
                entry.iteration.to_string(),
                entry.residual_evaluations.to_string(),
                entry.jacobian_evaluations.to_string(),
                format!("{:e}", entry.cost),
            ])
            .map_err(|e| e.to_string())?;
        }
    }
    w.into_inner().map_err(|e| e.to_string())
}
