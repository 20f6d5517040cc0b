//! `mrrcal calibrate`: identify Δg from measurements, write the calibrated robot.

use crate::calibration_run::{
    calibrate_measured, calibrated_robot, fix_unidentifiable, reassemble, unidentifiable_free_note,
    unidentifiable_note, unidentifiable_parameters, BeforeAfter, CalibrationRun,
};
use crate::cli::ModelArgs;
use crate::error::CliError;
use crate::inputs::{load_data_and_validation, load_robot};
use crate::output::Outputs;
use clap::Args;
use mrrcal_problems::accuracy::accuracy;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::io::robot_toml;
use mrrcal_problems::measurement::{Dataset, MeasurementKind};
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::robot::Robot;
use mrrcal_problems::three_point::{to_pose_dataset, RotationFit, ThreePointMethod};
use mrrcal_solvers::options::{parse_assignments, OptionMap};
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::registry;
use std::path::PathBuf;

/// Arguments of `calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Robot to calibrate: built-in name or TOML file.
    #[arg(long)]
    pub robot: String,
    /// Identification measurements (CSV, SPEC §3).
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
    /// Allow --out to replace the --robot file.
    #[arg(long)]
    pub force: bool,
    /// How three-point data is used: points (residual on the nine measured
    /// coordinates; default), kabsch (each measurement to a pose, least-squares
    /// rotation) or line-vectors (to a pose, the thesis's R_m = D_f D_o⁻¹, Eq. 3.53).
    #[arg(long, value_name = "METHOD")]
    pub three_point: Option<String>,
    /// Start from the per-module corrections of this calibrated robot (modules matched
    /// by listed index, e.g. after reassembly with a new path matrix); the "before"
    /// accuracy is then that of the reassembled modules.
    #[arg(long, value_name = "ROBOT")]
    pub from: Option<String>,
    /// Fix the parameters the data cannot see (identifiability analysis of the
    /// Jacobian at the start). Always done for distance data.
    #[arg(long)]
    pub auto_fix: bool,
    /// The calibration model.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// Build the calibration problem of a robot and dataset with the model options.
pub fn build_problem(
    robot: Robot,
    data: mrrcal_problems::measurement::Dataset,
    model: &ModelArgs,
) -> Result<CalibrationProblem, CliError> {
    for (name, w) in [("--w1", model.w1), ("--w2", model.w2)] {
        if !w.is_finite() || w < 0.0 {
            return Err(CliError::Usage(format!(
                "{name}: {w} must be a finite number >= 0"
            )));
        }
    }
    let layout =
        ParameterLayout::new(robot.modules.len(), model.base_errors, &model.fix).map_err(CliError::Usage)?;
    if layout.is_empty() {
        return Err(CliError::Usage("--fix leaves no parameter to identify".into()));
    }
    let weights = Weights {
        position: model.w1,
        orientation: model.w2,
    };
    CalibrationProblem::new(robot, layout, data, weights).map_err(CliError::Usage)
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
    for note in &r.notes {
        out.push_str(&format!("note: {note}\n"));
    }
    out
}

/// The `--three-point` method given, checked against the data kind.
fn three_point_method(args: &CalibrateArgs, kind: MeasurementKind) -> Result<ThreePointMethod, CliError> {
    let Some(text) = args.three_point.as_deref() else {
        return Ok(ThreePointMethod::DEFAULT);
    };
    let method = ThreePointMethod::parse(text).ok_or_else(|| {
        CliError::Usage(format!(
            "--three-point: '{text}' is not one of {}",
            ThreePointMethod::NAMES.join(", ")
        ))
    })?;
    if kind != MeasurementKind::ThreePoint {
        return Err(CliError::Usage(format!(
            "--three-point applies to three-point data; {} holds {} measurements",
            args.data,
            kind.as_str()
        )));
    }
    Ok(method)
}

/// The data a problem is built on, with what building it did.
struct ProblemData {
    /// The measurements (three-point data converted to poses when asked for).
    dataset: Dataset,
    /// Notes for the run record.
    notes: Vec<String>,
    /// Diagnostics for the run record (the loss of orthogonality of a conversion).
    diagnostics: Vec<(String, f64)>,
}

/// The data the problem is built on: three-point data converted to poses when
/// `method` says so, with the notes and diagnostics of the conversion.
fn problem_data(data: &Dataset, robot: &Robot, method: ThreePointMethod) -> Result<ProblemData, CliError> {
    let unchanged = |notes: Vec<String>| ProblemData {
        dataset: data.clone(),
        notes,
        diagnostics: Vec::new(),
    };
    if data.kind != MeasurementKind::ThreePoint {
        return Ok(unchanged(Vec::new()));
    }
    let (fit, equation) = match method {
        ThreePointMethod::Points => {
            return Ok(unchanged(vec![
                "three-point data: residual on the nine measured coordinates p + R t_k − m_k (--three-point points)".into(),
            ]));
        }
        ThreePointMethod::Pose(fit @ RotationFit::Kabsch) => {
            (fit, "least-squares rotation (Kabsch), orthonormal")
        }
        ThreePointMethod::Pose(fit @ RotationFit::LineVectors) => (
            fit,
            "R_m = D_f D_o⁻¹ (Eq. 3.50–3.53), projected onto the nearest rotation for the pose residual",
        ),
    };
    let target = robot.target.as_ref().ok_or_else(|| {
        CliError::Usage(format!(
            "{}: three-point measurements need a [target] in the robot file",
            data.name
        ))
    })?;
    let c = to_pose_dataset(data, target, fit).map_err(CliError::Usage)?;
    let note = format!(
        "three-point data converted to {} poses by {} ({equation}); loss of orthogonality ‖R_mᵀR_m − I‖ \
         before projection: max {:.3e}, RMS {:.3e}",
        c.dataset.measurements.len(),
        method.as_str(),
        c.orthogonality_loss_max,
        c.orthogonality_loss_rms
    );
    Ok(ProblemData {
        diagnostics: vec![
            (
                "three_point_orthogonality_loss_max".into(),
                c.orthogonality_loss_max,
            ),
            (
                "three_point_orthogonality_loss_rms".into(),
                c.orthogonality_loss_rms,
            ),
        ],
        dataset: c.dataset,
        notes: vec![note],
    })
}

/// Calibrate and write the outputs.
pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    let mut outputs = Outputs::new();
    outputs
        .input(&args.data)
        .replaceable_input(&args.robot)
        .force(args.force);
    for input in args.validation.iter().chain(&args.from) {
        outputs.input(input);
    }
    outputs.output(&args.out);
    if let Some(json) = &args.json {
        outputs.output(json);
    }
    outputs.check()?;
    let given = solver_options(&args.solver, &args.options)?;
    let nominal = load_robot(&args.robot)?;
    let robot = match &args.from {
        None => nominal.clone(),
        Some(from) => {
            let source = load_robot(from)?;
            reassemble(&nominal, &source).map_err(|m| CliError::Usage(format!("--from {from}: {m}")))?
        }
    };
    let (data, validation) = load_data_and_validation(&args.data, args.validation.as_deref(), &robot)?;
    let method = three_point_method(args, data.kind)?;
    let ProblemData {
        dataset: converted,
        mut notes,
        diagnostics,
    } = problem_data(&data, &robot, method)?;
    let problem = build_problem(robot, converted, &args.model)?;
    let problem = if args.auto_fix || data.kind == MeasurementKind::Distance {
        let (problem, fixed) = fix_unidentifiable(&problem).map_err(CliError::Usage)?;
        if !fixed.is_empty() {
            notes.push(unidentifiable_note(&fixed));
        }
        problem
    } else {
        // Only a warning here: a failed analysis (non-finite Jacobian) is the solver's to report.
        if let Ok(unseen) = unidentifiable_parameters(&problem) {
            if !unseen.is_empty() {
                notes.push(unidentifiable_free_note(&unseen));
            }
        }
        problem
    };
    let mut from_statistics = Vec::new();
    if let Some(from) = &args.from {
        let rms = |d: &Dataset, r: &Robot| accuracy(r, d).rms_position;
        let mut note = format!(
            "started from the module corrections of {from} (modules matched by listed index; base from {}): \
             before re-identification, data RMS position {:.3e} m (nominal model {:.3e} m)",
            args.robot,
            rms(&data, problem.robot()),
            rms(&data, &nominal)
        );
        from_statistics.push(("from_nominal_data_rms_position".to_string(), rms(&data, &nominal)));
        if let Some(v) = &validation {
            note.push_str(&format!(
                ", validation RMS position {:.3e} m (nominal model {:.3e} m)",
                rms(v, problem.robot()),
                rms(v, &nominal)
            ));
            from_statistics.push((
                "from_nominal_validation_rms_position".to_string(),
                rms(v, &nominal),
            ));
        }
        notes.push(note);
    }
    let x0 = Vector::zeros(problem.layout().len());
    let mut run = calibrate_measured(
        &problem,
        &args.solver,
        &given,
        &x0,
        args.seed,
        &data,
        validation.as_ref(),
    )?;
    run.record.notes.splice(0..0, notes);
    run.record.diagnostics.extend(diagnostics);
    crate::out!("{}", summary(&run));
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
    let mut calibrated = calibrated_robot(&problem, &run, crate::output::today()?);
    if let Some(info) = calibrated.calibration.as_mut() {
        info.statistics.extend(from_statistics);
    }
    outputs.add(&args.out, robot_toml::write(&calibrated));
    outputs.commit()?;
    crate::outln!("wrote {}", args.out.display());
    Ok(())
}
