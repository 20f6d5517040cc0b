//! The per-run data as CSV: one row per run, in (level, trial, solver) order, every
//! number in shortest round-trip form (`1.7591e-5`), empty where a value does not
//! exist. `solve_seconds` only with timing.

use crate::compare::metrics::validation_or_data;
use crate::compare::Comparison;

/// Column names, in order (`solve_seconds` before `message` with timing).
pub const COLUMNS: &[&str] = &[
    "level",
    "start_sigma",
    "trial",
    "solver",
    "backend",
    "solver_seed",
    "outcome",
    "termination",
    "iterations",
    "residual_evaluations",
    "jacobian_evaluations",
    "effort",
    "initial_cost",
    "final_cost",
    "reference_cost",
    "validation_rms_position_before",
    "validation_rms_position_after",
    "validation_max_position_after",
    "validation_rms_orientation_before",
    "validation_rms_orientation_after",
    "validation_max_orientation_after",
    "data_rms_position_before",
    "data_rms_position_after",
    "data_max_position_after",
    "data_rms_orientation_before",
    "data_rms_orientation_after",
    "data_max_orientation_after",
    "reference_validation_rms_position",
    "reference_validation_rms_orientation",
    "parameter_error",
    "parameter_error_length",
    "parameter_error_angle",
    "parameter_error_fisher",
    "parameter_norm",
];

fn number(v: Option<f64>) -> String {
    match v {
        Some(v) if !v.is_nan() => format!("{v:e}"),
        _ => String::new(),
    }
}

/// The CSV text of every run of `c`.
pub fn write(c: &Comparison, timing: bool) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<&str> = COLUMNS.to_vec();
    if timing {
        head.push("solve_seconds");
    }
    head.push("message");
    w.write_record(&head).map_err(|e| e.to_string())?;
    for r in &c.runs {
        let reference = &c.references[r.trial];
        let run = r.run.as_ref();
        let record = run.map(|x| &x.record);
        let validation = run.map(validation_or_data);
        let mut row = vec![
            (r.level + 1).to_string(),
            number(Some(c.levels[r.level])),
            r.trial.to_string(),
            c.solvers[r.solver].label.clone(),
            c.solvers[r.solver].solver.clone(),
            r.solver_seed.to_string(),
            r.outcome.as_str().to_string(),
            record.map_or(String::new(), |x| x.termination.status.as_str().to_string()),
            record.map_or(String::new(), |x| x.iterations.to_string()),
            record.map_or(String::new(), |x| x.residual_evaluations.to_string()),
            record.map_or(String::new(), |x| x.jacobian_evaluations.to_string()),
            record.map_or(String::new(), |x| {
                crate::compare::metrics::record_effort(x).to_string()
            }),
            number(record.map(|x| x.initial_cost)),
            number(record.map(|x| x.final_cost)),
            number(Some(reference.cost)),
            number(validation.map(|v| v.before.rms_position)),
            number(validation.map(|v| v.after.rms_position)),
            number(validation.map(|v| v.after.max_position)),
            number(validation.and_then(|v| v.before.rms_orientation)),
            number(validation.and_then(|v| v.after.rms_orientation)),
            number(validation.and_then(|v| v.after.max_orientation)),
            number(run.map(|x| x.data.before.rms_position)),
            number(run.map(|x| x.data.after.rms_position)),
            number(run.map(|x| x.data.after.max_position)),
            number(run.and_then(|x| x.data.before.rms_orientation)),
            number(run.and_then(|x| x.data.after.rms_orientation)),
            number(run.and_then(|x| x.data.after.max_orientation)),
            number(Some(reference.validation_position)),
            number(reference.validation_orientation),
            number(r.parameter_error.map(|p| p.total)),
            number(r.parameter_error.map(|p| p.length)),
            number(r.parameter_error.map(|p| p.angle)),
            number(r.parameter_error.and_then(|p| p.fisher)),
            number(record.map(|x| x.parameters.iter().map(|v| v * v).sum::<f64>().sqrt())),
        ];
        if timing {
            row.push(number(record.map(|x| x.solve_seconds)));
        }
        row.push(match (record, &r.error) {
            (Some(x), _) => x.termination.message.clone(),
            (None, Some(e)) => e.clone(),
            (None, None) => String::new(),
        });
        w.write_record(&row).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}
