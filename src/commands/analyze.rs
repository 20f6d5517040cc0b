//! `mrrcal analyze --robot R --data D.csv`: which parameters the data can identify —
//! rank, singular values, κ, observability indices O1–O4, the unidentifiable
//! directions by name, and the Cramér–Rao bound with the validation accuracy it
//! predicts ([`crate::analysis`]).

use crate::analysis::identifiability_of;
use crate::cli::ModelArgs;
use crate::commands::calibrate::build_problem;
use crate::error::CliError;
use crate::inputs::{load_dataset, load_robot};
use crate::output::Outputs;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `analyze`.
#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// Robot: built-in name or TOML file.
    #[arg(long)]
    pub robot: String,
    /// Identification measurements (CSV, SPEC §3).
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
    /// The calibration model.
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
    let robot = load_robot(&args.robot)?;
    let data = load_dataset(&args.data, &robot)?;
    let validation = args
        .validation
        .as_deref()
        .map(|v| load_dataset(v, &robot))
        .transpose()?;
    let problem = build_problem(robot, data, &args.model)?;
    let report = identifiability_of(&problem, args.noise_pos, args.noise_rot, validation.as_ref());
    crate::out!("{}", report.to_text());
    if let Some(json) = &args.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| CliError::Output(e.to_string()))?;
        let mut outputs = Outputs::new();
        outputs.input(&args.robot).input(&args.data);
        if let Some(validation) = &args.validation {
            outputs.input(validation);
        }
        outputs.add(json, text + "\n");
        outputs.commit()?;
        crate::outln!("wrote {}", json.display());
    }
    Ok(())
}
