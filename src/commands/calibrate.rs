//! `mrrcal calibrate`: identify Δg from measurements, write the calibrated robot.

use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::calibration_run::{
    calibrate_measured, calibrated_robot, uncertainty, BeforeAfter, CalibrationRun,
};
use crate::error::CliError;
use crate::output::Outputs;
use crate::report::calibration::{identified, postures, CalibrationReport};
use crate::report::console::{self, NoiseFloor};
use crate::report::residuals;
use crate::report::RunCard;
use crate::setup::validation::parse_fraction;
use crate::setup::{prepare, Holdout, Inputs, Knowledge, ModelSpec, Prepared, RobotSource};
use clap::Args;
use mrrcal_problems::accuracy::accuracy_under;
use mrrcal_problems::io::robot_toml;
use mrrcal_solvers::options::{parse_assignments, OptionMap};
use mrrcal_solvers::problem::Residuals;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::registry;
use std::path::{Path, PathBuf};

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
    /// Also write a Markdown report of the calibration here, with SVG plots beside it
    /// (STEM-errors.svg, STEM-joints.svg, STEM-parameters.svg; docs/outputs.md).
    #[arg(long, value_name = "FILE.md")]
    pub report: Option<PathBuf>,
    /// Leave the solve time and the date out of the report: the same inputs and seed
    /// give byte-identical reports.
    #[arg(long, requires = "report")]
    pub no_timing: bool,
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
    let report = args.report.as_deref().map(report_files).transpose()?;
    if let Some((path, plots)) = &report {
        outputs.output(path);
        for plot in plots {
            outputs.output(plot);
        }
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
    let (values, parameters) = (problem.num_residuals(), problem.num_params());
    if values <= parameters {
        setup.warnings.push(console::interpolation_warning(
            values,
            parameters,
            prepared.measured.measurements.len(),
        ));
    }
    let frame_unknown = spec.frame == Knowledge::Unknown && args.validation.is_some();
    if let Some(w) = console::foreign_frame_warning(&run).filter(|_| frame_unknown) {
        setup.warnings.push(w);
    }
    console::warn(&setup);
    run.setup = Some(setup);
    let noise = noise_floor(&prepared, &spec, &run);
    crate::out!("{}", console::summary(&run, noise.as_ref()));
    let x = Vector::from_column_slice(&run.record.parameters);
    // The residual rows (an SVD of J for the leverages) only when an output uses them.
    let rows = if args.residuals.is_some() || report.is_some() {
        residuals::residual_rows(
            problem,
            &x,
            &prepared.measured,
            prepared.validation.as_ref(),
            prepared.validation_in_range.as_ref(),
        )
    } else {
        Vec::new()
    };
    if let Some(path) = &args.residuals {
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
    if let Some((path, plots)) = &report {
        let card = run_card(args, &prepared, &run)?;
        let stem = stem_of(path)?;
        let postures = postures(problem, &x0, &x, &prepared.measured, prepared.validation.as_ref());
        let parameters = identified(problem, &run);
        let joints = problem.robot().variable_kinds();
        let report = CalibrationReport {
            card: &card,
            run: &run,
            noise: noise.as_ref(),
            residuals: &rows,
            postures: &postures,
            joints: &joints,
            parameters: &parameters,
            stem: &stem,
        };
        outputs.add(path, report.markdown());
        for ((_, svg), plot) in report
            .side_files()
            .map_err(CliError::Output)?
            .into_iter()
            .zip(plots)
        {
            outputs.add(plot, svg);
        }
    }
    outputs.commit()?;
    crate::outln!("wrote {}", args.out.display());
    Ok(())
}

/// The file-name stem of the report `path` (`cal` for `cal.md`).
fn stem_of(path: &Path) -> Result<String, CliError> {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| CliError::Output(format!("--report {}: not a file path", path.display())))
}

/// The report `path` and the plots beside it, in the order of
/// [`CalibrationReport::side_files`], named before any work.
fn report_files(path: &Path) -> Result<(PathBuf, Vec<PathBuf>), CliError> {
    let stem = stem_of(path)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let plots = ["errors", "joints", "parameters"]
        .iter()
        .map(|kind| dir.join(format!("{stem}-{kind}.svg")))
        .collect();
    Ok((path.to_path_buf(), plots))
}

/// The run card of the report: the data, the solver with its options as used and
/// its seed, the version and, unless `--no-timing`, the solve time and the date.
fn run_card(args: &CalibrateArgs, prepared: &Prepared, run: &CalibrationRun) -> Result<RunCard, CliError> {
    let r = &run.record;
    let measured = &prepared.measured;
    let mut rows = vec![
        ("robot".to_string(), format!("`{}`", prepared.setup.robot)),
        (
            "data".to_string(),
            format!(
                "`{}`: {} {} measurements",
                measured.name,
                measured.measurements.len(),
                measured.kind.as_str()
            ),
        ),
        (
            "validation".to_string(),
            match (&prepared.validation, &args.holdout) {
                (Some(v), Some(h)) => format!(
                    "{} measurements held out of `{}` (--holdout {h}, split seed {})",
                    v.measurements.len(),
                    measured.name,
                    args.seed
                ),
                (Some(v), None) => format!("`{}`: {} measurements", v.name, v.measurements.len()),
                (None, _) => "none: the fit error is optimistic".into(),
            },
        ),
        ("solver".to_string(), format!("`{}`", r.solver)),
    ];
    let used: Vec<String> = r.options_used.iter().map(|(k, v)| format!("`{k}={v}`")).collect();
    rows.push((
        "options as used".into(),
        if used.is_empty() {
            "–".into()
        } else {
            used.join(" ")
        },
    ));
    rows.push(("seed".into(), args.seed.to_string()));
    rows.push(("mrrcal".into(), crate::calibration_run::VERSION.to_string()));
    if !args.no_timing {
        rows.push(("solve time".into(), format!("{:.1} ms", r.solve_seconds * 1e3)));
        rows.push(("date".into(), crate::output::today()?));
    }
    Ok(RunCard {
        title: format!("Calibration of {} on {}", prepared.setup.robot, measured.name),
        description: format!(
            "The model identified from `{}` by `{}`, its accuracy before and after, the error of every posture, \
             the identified parameters with their standard errors, and the rows that stand out.",
            measured.name, r.solver
        ),
        rows,
    })
}
