//! `mrrcal analyze --robot R --data D.csv`: which parameters the data can identify —
//! rank, singular values, κ, observability indices O1–O4, the unidentifiable
//! directions by name, and the Cramér–Rao bound with the validation accuracy it
//! predicts ([`crate::analysis`]). Without a stated noise level the bound uses σ̂
//! estimated from the residuals of a fit (docs/statistics.md, "σ̂ in analyze and compare").

use crate::analysis::{identifiability_of, IdentifiabilityReport};
use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::error::CliError;
use crate::noise::{assumed_noise, NoiseEstimate};
use crate::output::Outputs;
use crate::report::console;
use crate::setup::{prepare, Inputs};
use clap::Args;
use serde::Serialize;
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
    /// Default: --sigma-pos, else σ̂ estimated from the residuals of a fit.
    #[arg(long, allow_negative_numbers = true)]
    pub noise_pos: Option<f64>,
    /// σ of the noise on measured rotations (per axis) assumed for the Cramér–Rao bound,
    /// rad. Default: --sigma-rot, else σ̂ estimated from the residuals of a fit.
    #[arg(long, allow_negative_numbers = true)]
    pub noise_rot: Option<f64>,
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

/// The analysis in the JSON: the report and, when σ was estimated, how.
#[derive(Serialize)]
struct AnalysisJson<'a> {
    #[serde(flatten)]
    report: &'a IdentifiabilityReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    noise_estimate: Option<&'a NoiseEstimate>,
}

/// Analyse and print the report (and write the JSON).
pub fn run(args: &AnalyzeArgs) -> Result<(), CliError> {
    for (name, v) in [("--noise-pos", args.noise_pos), ("--noise-rot", args.noise_rot)] {
        if let Some(v) = v {
            crate::commands::non_negative(v, name)?;
        }
    }
    // The JSON's destination is checked before the fit and the analysis.
    let mut outputs = Outputs::new();
    outputs.input(&args.data);
    for input in [&args.robot.robot, &args.robot.urdf, &args.validation]
        .into_iter()
        .flatten()
    {
        outputs.input(input);
    }
    if let Some(json) = &args.json {
        outputs.output(json);
        outputs.check()?;
    }
    let inputs = Inputs {
        robot: args.robot.source()?,
        from: None,
        data: args.data.clone(),
        validation: args.validation.clone(),
        holdout: None,
        columns: args.columns.options()?,
    };
    let spec = args.model.spec(Defaults::ANALYZE)?;
    let prepared = prepare(&inputs, &spec)?;
    console::warn(&prepared.setup);
    for note in &prepared.setup.notes {
        crate::outln!("note: {note}");
    }
    let assumed = assumed_noise(
        args.noise_pos.or(spec.weights.sigma_position),
        args.noise_rot.or(spec.weights.sigma_rotation),
        &prepared,
    )?;
    let (noise_pos, noise_rot) = (assumed.noise.position, assumed.noise.rotation);
    let estimate = assumed.estimate.as_ref();
    if let Some(e) = estimate {
        crate::outln!("{}", assumed.describe(prepared.problem.dataset().kind));
        if !e.converged {
            crate::outln!("note: the fit σ̂ comes from did not converge; σ̂ is an upper estimate");
        }
    }
    let report = identifiability_of(
        &prepared.problem,
        noise_pos,
        noise_rot,
        prepared.validation.as_ref(),
    );
    crate::out!("{}", report.to_text());
    if let Some(json) = &args.json {
        let record = AnalysisJson {
            report: &report,
            noise_estimate: estimate,
        };
        let text = serde_json::to_string_pretty(&record).map_err(|e| CliError::Output(e.to_string()))?;
        outputs.add(json, text + "\n");
        outputs.commit()?;
        crate::outln!("wrote {}", json.display());
    }
    Ok(())
}
