//! `mrrcal analyze --robot R --data D.csv`: which parameters the data can identify —
//! rank, singular values, κ, observability indices O1–O4, the unidentifiable
//! directions by name, and the Cramér–Rao bound with the validation accuracy it
//! predicts ([`crate::analysis`]).

use crate::analysis::identifiability_of;
use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::error::CliError;
use crate::output::Outputs;
use crate::report::console;
use crate::setup::{prepare, Inputs};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `analyze`.
#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// The robot.
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Identification measurements (CSV, docs/measurements.md).
    #[arg(long)]
    pub data: String,
    /// Validation measurements, for the predicted accuracy of the calibrated model.
    #[arg(long)]
    pub validation: Option<String>,
    /// σ of the noise on measured coordinates assumed for the Cramér–Rao bound, m.
    #[arg(long, default_value_t = 1e-5, allow_negative_numbers = true)]
    pub noise_pos: f64,
    /// σ of the noise on measured rotations (per axis) assumed for the Cramér–Rao bound, rad.
    #[arg(long, default_value_t = 1e-5, allow_negative_numbers = true)]
    pub noise_rot: f64,
    /// Also write the analysis as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// How the measurement files are read.
    #[command(flatten)]
    pub columns: ColumnArgs,
    /// The calibration model (here --unseen defaults to free: the analysis shows what
    /// the data cannot see).
    #[command(flatten)]
    pub model: ModelArgs,
}

/// Analyse and print the report (and write the JSON).
pub fn run(args: &AnalyzeArgs) -> Result<(), CliError> {
    for (name, v) in [("--noise-pos", args.noise_pos), ("--noise-rot", args.noise_rot)] {
        if !v.is_finite() || v < 0.0 {
            return Err(CliError::Usage(format!(
                "{name}: {v} must be a finite number >= 0"
            )));
        }
    }
    let inputs = Inputs {
        robot: args.robot.source()?,
        from: None,
        data: args.data.clone(),
        validation: args.validation.clone(),
        holdout: None,
        columns: args.columns.options()?,
    };
    let prepared = prepare(&inputs, &args.model.spec(Defaults::ANALYZE)?)?;
    console::warn(&prepared.setup);
    for note in &prepared.setup.notes {
        crate::outln!("note: {note}");
    }
    let report = identifiability_of(
        &prepared.problem,
        args.noise_pos,
        args.noise_rot,
        prepared.validation.as_ref(),
    );
    crate::out!("{}", report.to_text());
    if let Some(json) = &args.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| CliError::Output(e.to_string()))?;
        let mut outputs = Outputs::new();
        outputs.input(&args.data);
        for input in [&args.robot.robot, &args.robot.urdf, &args.validation]
            .into_iter()
            .flatten()
        {
            outputs.input(input);
        }
        outputs.add(json, text + "\n");
        outputs.commit()?;
        crate::outln!("wrote {}", json.display());
    }
    Ok(())
}
