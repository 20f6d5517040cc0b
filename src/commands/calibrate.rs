//! `mrrcal calibrate`: identify Δg from measurements, write the calibrated robot.

use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::calibration_run::{
    calibrate_measured, calibrated_robot, uncertainty, BeforeAfter, CalibrationRun,
};
use crate::error::CliError;
use crate::output::Outputs;
use crate::report::console::{self, NoiseFloor};
use crate::report::residuals;
use crate::setup::validation::parse_fraction;
use crate::setup::{prepare, Holdout, Inputs, Knowledge, ModelSpec, Prepared, RobotSource};
use clap::Args;
use mrrcal_problems::accuracy::accuracy_under;
use mrrcal_problems::io::robot_toml;
use mrrcal_solvers::options::{parse_assignments, OptionMap};
use mrrcal_solvers::problem::Residuals;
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
    /// Without --validation: hold out this share of --data for validation, chosen by
    /// a split seeded by --seed (e.g. 25% or 0.25).
    #[arg(long, value_name = "SHARE", conflicts_with = "validation")]
    pub holdout: Option<String>,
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
    /// Allow --out to replace the --robot file.
    #[arg(long)]
    pub force: bool,
    /// Also write the residual of every measurement as CSV here (error, normalised
    /// residual, leverage, outlier flags; docs/statistics.md).
    #[arg(long, value_name = "FILE")]
    pub residuals: Option<PathBuf>,
    /// Start from the per-module corrections of this calibrated robot (modules matched
    /// by listed index, e.g. after reassembly with a new path matrix); the "before"
    /// accuracy is then that of the reassembled modules.
    #[arg(long, value_name = "ROBOT")]
    pub from: Option<String>,
    /// How the measurement files are read.
    #[command(flatten)]
    pub columns: ColumnArgs,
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

/// The noise floor of a run's verdicts: σ as given (`--sigma-pos`), else estimated
/// from the residuals of the fit, σ̂² = ‖r‖² / (m − p) in the residual's weighted
/// units, divided by w₁ for a coordinate (p the free parameters, all identifiable
/// when the unseen are fixed). None when there are no degrees of freedom left.
fn noise_floor(prepared: &Prepared, spec: &ModelSpec, run: &CalibrationRun) -> Option<NoiseFloor> {
    let kind = prepared.measured.kind;
    if let Some(sigma) = spec.weights.sigma_position {
        return Some(NoiseFloor {
            sigma_position: sigma,
            estimated: false,
            kind,
        });
    }
    let m = prepared.problem.num_residuals();
    let p = prepared.problem.num_params();
    (m > p && spec.weights.position > 0.0).then(|| NoiseFloor {
        sigma_position: (2.0 * run.record.final_cost / (m - p) as f64).sqrt() / spec.weights.position,
        estimated: true,
        kind,
    })
}

/// Calibrate and write the outputs.
pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    let mut outputs = Outputs::new();
    outputs.input(&args.data).force(args.force);
    for robot in args.robot.robot.iter().chain(&args.robot.urdf) {
        outputs.replaceable_input(robot);
    }
    for input in args.validation.iter().chain(&args.from) {
        outputs.input(input);
    }
    outputs.output(&args.out);
    for path in args.json.iter().chain(&args.residuals) {
        outputs.output(path);
    }
    outputs.check()?;
    let given = solver_options(&args.solver, &args.options)?;
    let inputs = Inputs {
        robot: args.robot.source()?,
        from: args.from.clone().map(RobotSource::Named),
        data: args.data.clone(),
        validation: args.validation.clone(),
        holdout: args
            .holdout
            .as_deref()
            .map(|h| {
                parse_fraction(h).map(|fraction| Holdout {
                    fraction,
                    seed: args.seed,
                })
            })
            .transpose()
            .map_err(CliError::Usage)?,
        columns: args.columns.options()?,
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
        prepared.setup.loss,
    )?;
    if let Some(inside) = &prepared.validation_in_range {
        let x = Vector::from_column_slice(&run.record.parameters);
        run.validation_in_range = Some(BeforeAfter {
            before: accuracy_under(&problem.corrected_robot(&x0), inside, problem.gravity()),
            after: accuracy_under(&problem.corrected_robot(&x), inside, problem.gravity()),
        });
    }
    run.uncertainty = uncertainty(
        problem,
        &Vector::from_column_slice(&run.record.parameters),
        spec.weights.sigma_position.is_some(),
    );
    let mut setup = prepared.setup.clone();
    if let Some(u) = run.uncertainty.as_ref().filter(|u| !u.correlated.is_empty()) {
        let (a, b, rho) = &u.correlated[0];
        setup.notes.push(format!(
            "{} pairs of identified parameters correlate with |ρ| > 0.9 (most: {a} and {b}, ρ = {rho:.3}): the data \
             tell their sum better than their split (standard errors in the run record)",
            u.correlated.len()
        ));
    }
    run.setup = Some(setup);
    let noise = noise_floor(&prepared, &spec, &run);
    crate::out!("{}", console::summary(&run, noise.as_ref()));
    if let Some(path) = &args.residuals {
        let rows = residuals::residual_rows(
            problem,
            &Vector::from_column_slice(&run.record.parameters),
            &prepared.measured,
            prepared.validation.as_ref(),
            prepared.validation_in_range.as_ref(),
        );
        crate::out!("{}", residuals::summary(&rows));
        outputs.add(path, residuals::to_csv(&rows));
    }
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
    let robot_base = (spec.frame == Knowledge::Unknown).then_some(&prepared.nominal.base);
    let mut calibrated = calibrated_robot(problem, &run, crate::output::today()?, robot_base);
    if let Some(info) = calibrated.calibration.as_mut() {
        info.statistics
            .extend(prepared.setup.diagnostics.iter().map(|(k, v)| (k.clone(), *v)));
    }
    outputs.add(&args.out, robot_toml::write(&calibrated));
    outputs.commit()?;
    crate::outln!("wrote {}", args.out.display());
    Ok(())
}
