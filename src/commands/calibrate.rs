//! `mrrcal calibrate`: identify Δg from measurements, write the calibrated robot.

use crate::args::{Defaults, ModelArgs, RobotArgs};
use crate::calibration_run::{calibrate_measured, calibrated_robot, today, BeforeAfter, CalibrationRun};
use crate::error::CliError;
use crate::output::Outputs;
use crate::setup::{prepare, Inputs, RobotSource};
use clap::Args;
use mrrcal_problems::io::robot_toml;
use mrrcal_solvers::options::{parse_assignments, OptionMap};
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::registry;
use std::path::PathBuf;

/// Arguments of `calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The robot to calibrate.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Identification measurements (CSV, docs/measurements.md).
    #[arg(long)]
    pub data: String,
    /// Validation measurements (poses not used for identification), for the accuracy report.
    #[arg(long)]
    pub validation: Option<String>,
    /// Solver (see `mrrcal solvers`).
    #[arg(long, default_value = "lm")]
    pub solver: String,
    /// Solver option NAME=VALUE (repeatable), e.g. --opt generations=250.
    #[arg(long = "opt", value_name = "NAME=VALUE")]
    pub options: Vec<String>,
    /// Random seed of stochastic solvers.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Calibrated robot TOML to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the run record as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Start from the per-module corrections of this calibrated robot (modules matched
    /// by listed index, e.g. after reassembly with a new path matrix); the "before"
    /// accuracy is then that of the reassembled modules.
    #[arg(long, value_name = "ROBOT")]
    pub from: Option<String>,
    /// The calibration model.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// Parse `--opt` assignments and validate them for `solver` before any work.
pub fn solver_options(solver: &str, options: &[String]) -> Result<OptionMap, CliError> {
    let given = parse_assignments(options).map_err(|e| CliError::Usage(format!("--opt: {e}")))?;
    registry::validate(solver, &given)?;
    Ok(given)
}

fn accuracy_lines(label: &str, ba: &BeforeAfter) -> String {
    let orientation = |v: Option<f64>| {
        v.map(|v| format!("{v:>14.3e}"))
            .unwrap_or_else(|| format!("{:>14}", "-"))
    };
    format!(
        "{label:<20}{:>14.3e}{:>14.3e}{}{}\n{:<20}{:>14.3e}{:>14.3e}{}{}\n",
        ba.before.rms_position,
        ba.before.max_position,
        orientation(ba.before.rms_orientation),
        orientation(ba.before.max_orientation),
        "  after",
        ba.after.rms_position,
        ba.after.max_position,
        orientation(ba.after.rms_orientation),
        orientation(ba.after.max_orientation),
    )
}

/// A human summary of a calibration run.
pub fn summary(run: &CalibrationRun) -> String {
    let r = &run.record;
    let mut out = format!(
        "solver {}: {} — {}\n  iterations {}, residual evaluations {}, Jacobian evaluations {}, cost {:.6e} -> {:.6e}, {:.3} ms\n\n",
        r.solver,
        r.termination.status.as_str(),
        r.termination.message,
        r.iterations,
        r.residual_evaluations,
        r.jacobian_evaluations,
        r.initial_cost,
        r.final_cost,
        r.solve_seconds * 1e3
    );
    out.push_str(&format!(
        "{:<20}{:>14}{:>14}{:>14}{:>14}\n",
        "accuracy", "RMS pos (m)", "max pos (m)", "RMS rot (rad)", "max rot (rad)"
    ));
    out.push_str(&accuracy_lines("data  before", &run.data));
    if let Some(v) = &run.validation {
        out.push_str(&accuracy_lines("validation  before", v));
    }
    let setup_notes = run.setup.iter().flat_map(|s| &s.notes);
    for note in setup_notes.chain(&r.notes) {
        out.push_str(&format!("note: {note}\n"));
    }
    out
}

/// Calibrate and write the outputs.
pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    let given = solver_options(&args.solver, &args.options)?;
    let inputs = Inputs {
        robot: args.robot.source()?,
        from: args.from.clone().map(RobotSource::Named),
        data: args.data.clone(),
        validation: args.validation.clone(),
    };
    let spec = args.model.spec(Defaults::MEASURED)?;
    let prepared = prepare(&inputs, &spec)?;
    let problem = &prepared.problem;
    let x0 = Vector::zeros(problem.layout().len());
    let mut run = calibrate_measured(
        problem,
        &args.solver,
        &given,
        &x0,
        args.seed,
        &prepared.measured,
        prepared.validation.as_ref(),
    )?;
    run.setup = Some(prepared.setup.clone());
    crate::out!("{}", summary(&run));
    let mut outputs = Outputs::new();
    if let Some(json) = &args.json {
        let text = serde_json::to_string_pretty(&run).map_err(|e| CliError::Output(e.to_string()))?;
        outputs.add(json, text + "\n");
    }
    if run.failed {
        // The run record of a failure is still worth having; the robot is not written.
        outputs.commit()?;
        return Err(CliError::SolverFailed(format!(
            "solver {} failed ({}): {}; {} not written",
            run.record.solver,
            run.record.termination.status.as_str(),
            run.record.termination.message,
            args.out.display()
        )));
    }
    let mut calibrated = calibrated_robot(problem, &run, today());
    if let Some(info) = calibrated.calibration.as_mut() {
        info.statistics
            .extend(prepared.setup.diagnostics.iter().map(|(k, v)| (k.clone(), *v)));
    }
    outputs.add(&args.out, robot_toml::write(&calibrated));
    outputs.commit()?;
    crate::outln!("wrote {}", args.out.display());
    Ok(())
}
