//! `mrrcal evaluate --robot cal.toml --data new.csv`: the accuracy of an existing
//! model on new measurements — yesterday's calibration checked today. The model is
//! not changed; only what is not part of the robot is: with `--frame unknown` (the
//! default for measurement files) the measurement frame is registered again (closed
//! form, then `lm` on the six frame parameters; not for the frame-free distance and
//! relative-pose data), and with `--tool unknown` the tool.

use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::calibration_run::calibrate_measured;
use crate::error::CliError;
use crate::output::Outputs;
use crate::setup::{prepare, Inputs, Knowledge, ModelPreset, SetupRecord};
use clap::Args;
use mrrcal_problems::accuracy::{accuracy_under, Accuracy};
use mrrcal_problems::registration::apply_world;
use mrrcal_problems::rotation::pry_matrix;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use mrrcal_solvers::record::RunRecord;
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `evaluate`.
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// The model to evaluate (e.g. a calibrated robot TOML).
    #[command(flatten)]
    pub robot: RobotArgs,
    /// The new measurements (CSV).
    #[arg(long)]
    pub data: String,
    /// Also write the evaluation (setup and accuracy) as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// How the measurement files are read.
    #[command(flatten)]
    pub columns: ColumnArgs,
    /// What is registered again: --frame (default unknown) and --tool (default known:
    /// the model's tool is evaluated); --model must stay registration.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// The accuracy of a model on new measurements.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The measurements.
    pub data: String,
    /// How many.
    pub poses: usize,
    /// The model's accuracy (after the frame/tool registration when asked for).
    pub accuracy: Accuracy,
    /// The accuracy after the closed-form registration alone, before `lm` refined it.
    pub closed_form: Option<Accuracy>,
    /// What the setup did.
    pub setup: Option<SetupRecord>,
    /// The run record of the registration (`lm` on the frame and tool parameters).
    pub registration: Option<RunRecord>,
}

impl Evaluation {
    /// What `evaluate` prints.
    pub fn text(&self) -> String {
        let a = &self.accuracy;
        let mut out = format!(
            "{}, {} poses: RMS {:.4} mm, max {:.4} mm{}\n",
            self.data,
            self.poses,
            a.rms_position * 1e3,
            a.max_position * 1e3,
            match (a.rms_orientation, a.max_orientation) {
                (Some(r), Some(m)) => format!(", RMS {:.4}°, max {:.4}°", r.to_degrees(), m.to_degrees()),
                _ => String::new(),
            }
        );
        if let Some(record) = &self.registration {
            out.push_str(&format!("frame/tool registered again by {}\n", record.brief()));
        }
        for note in self.setup.iter().flat_map(|s| &s.notes) {
            out.push_str(&format!("note: {note}\n"));
        }
        out
    }
}

/// Evaluate and print (and write the JSON).
pub fn run(args: &EvaluateArgs) -> Result<(), CliError> {
    let mut outputs = Outputs::new();
    outputs.input(&args.data);
    for robot in args.robot.robot.iter().chain(&args.robot.urdf) {
        outputs.input(robot);
    }
    if let Some(json) = &args.json {
        outputs.output(json);
    }
    outputs.check()?;
    let mut spec = args.model.spec(Defaults::MEASURED)?;
    if spec.preset != ModelPreset::Full && spec.preset != ModelPreset::Registration || !spec.free.is_empty() {
        return Err(CliError::Usage(
            "evaluate changes no part of the robot: only --frame and --tool can be registered again (no --model, --free)"
                .into(),
        ));
    }
    spec.preset = ModelPreset::Registration;
    spec.tool = spec.tool.or(Some(Knowledge::Known));
    let inputs = Inputs {
        robot: args.robot.source()?,
        from: None,
        data: args.data.clone(),
        validation: None,
        holdout: None,
        columns: args.columns.options()?,
    };
    // Paired data (distance, relative-pose) do not depend on the measurement frame:
    // there is no frame to register, only a tool.
    let frame_free = || -> Result<bool, CliError> {
        let robot = inputs.robot.load()?;
        let read = crate::inputs::load_dataset(&args.data, &robot, &inputs.columns)?;
        Ok(read.dataset.kind.is_paired())
    };
    let registered =
        spec.tool == Some(Knowledge::Unknown) || (spec.frame == Knowledge::Unknown && !frame_free()?);
    let evaluation = if registered {
        let prepared = prepare(&inputs, &spec)?;
        crate::report::console::warn(&prepared.setup);
        let x0 = Vector::zeros(prepared.problem.layout().len());
        let run = calibrate_measured(
            &prepared.problem,
            "lm",
            &OptionMap::new(),
            &x0,
            1,
            &prepared.measured,
            None,
            prepared.setup.loss,
        )?;
        Evaluation {
            data: prepared.measured.name.clone(),
            poses: run.data.after.count,
            accuracy: run.data.after,
            closed_form: Some(run.data.before),
            setup: Some(prepared.setup),
            registration: Some(run.record),
        }
    } else {
        let mut robot = inputs.robot.load()?;
        // A calibration in an unknown frame keeps the frame it measured apart from
        // the robot; with --frame known that frame is the one to use.
        if let Some(f) = robot.calibration.as_ref().and_then(|c| c.frame) {
            robot = apply_world(&robot, &(pry_matrix(&f.orientation), f.position));
        }
        let read = crate::inputs::load_dataset(&args.data, &robot, &inputs.columns)?;
        for w in &read.warnings {
            eprintln!("warning: {}: {w}", args.data);
        }
        let data = read.dataset;
        let accuracy = accuracy_under(&robot, &data, &args.model.load.gravity()?);
        Evaluation {
            data: data.name.clone(),
            poses: accuracy.count,
            accuracy,
            closed_form: None,
            setup: None,
            registration: None,
        }
    };
    crate::out!("{}", evaluation.text());
    if let Some(json) = &args.json {
        let text = serde_json::to_string_pretty(&evaluation).map_err(|e| CliError::Output(e.to_string()))?;
        outputs.add(json, text + "\n");
        outputs.commit()?;
        crate::outln!("wrote {}", json.display());
    }
    Ok(())
}
