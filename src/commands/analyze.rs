//! `mrrcal analyze --robot R --data D.csv`: which parameters the data can identify —
//! rank, singular values, κ, observability indices O1–O4, the unidentifiable
//! directions by name, and the Cramér–Rao bound with the validation accuracy it
//! predicts ([`crate::analysis`]). Without a stated noise level the bound uses σ̂
//! estimated from the residuals of a fit (docs/statistics.md, "σ̂ in analyze").

use crate::analysis::{identifiability_of, IdentifiabilityReport};
use crate::args::{ColumnArgs, Defaults, ModelArgs, RobotArgs};
use crate::calibration_run::{calibrate_measured, uncertainty};
use crate::error::CliError;
use crate::output::Outputs;
use crate::report::console;
use crate::setup::unseen::{unseen_parameters, without};
use crate::setup::{prepare, Inputs, ModelSpec, Prepared};
use clap::Args;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Residuals, Vector};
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

/// The solver of the fit σ̂ is estimated from: `calibrate`'s default.
const FIT_SOLVER: &str = "lm";

/// σ̂ estimated from the residuals of a fit, when no noise level was stated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseEstimate {
    /// σ̂ in the weighted residual's units: σ̂² = ‖r‖² / (m − rank) at the fit.
    pub sigma: f64,
    /// Residual rows m.
    pub residual_rows: usize,
    /// Rank of the fitted problem: its free parameters once the unseen are fixed.
    pub rank: usize,
    /// The solver of the fit (`calibrate`'s default, default options, seed 1).
    pub solver: String,
    /// Whether the fit's solver converged by its own test.
    pub converged: bool,
}

impl NoiseEstimate {
    /// "σ̂ = … estimated from the residuals (m − rank = …)".
    fn describe(&self) -> String {
        format!(
            "σ̂ = {:.4e} (weighted residual units) estimated from the residuals of a {} fit (m − rank = {} − {} = {})",
            self.sigma,
            self.solver,
            self.residual_rows,
            self.rank,
            self.residual_rows - self.rank
        )
    }
}

/// The analysis in the JSON: the report and, when σ was estimated, how.
#[derive(Serialize)]
struct AnalysisJson<'a> {
    #[serde(flatten)]
    report: &'a IdentifiabilityReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    noise_estimate: Option<&'a NoiseEstimate>,
}

/// σ̂ of `prepared`'s problem from `calibrate`'s fit of it: the same problem with the
/// parameters the data cannot see held fixed (as `calibrate` fixes them), solved by
/// `lm` (`FIT_SOLVER`) from x = 0 under the setup's loss; σ̂² = ‖r‖² / (m − rank) of the
/// plain residual at the result, rank = the free parameters left (full rank by
/// construction), as [`crate::calibration_run::uncertainty`] computes it for `calibrate`.
pub fn estimate_noise(prepared: &Prepared) -> Result<NoiseEstimate, CliError> {
    let unseen = unseen_parameters(&prepared.problem).map_err(CliError::Usage)?;
    let positions: Vec<usize> = unseen.iter().map(|u| u.position).collect();
    let problem = without(&prepared.problem, &positions).map_err(CliError::Usage)?;
    let (m, rank) = (problem.num_residuals(), problem.num_params());
    let no_dof = || {
        CliError::Usage(format!(
            "{}: {m} residual rows leave no degree of freedom over {rank} identifiable parameters to estimate σ from; \
             give --noise-pos and --noise-rot",
            prepared.measured.name
        ))
    };
    if m <= rank {
        return Err(no_dof());
    }
    let run = calibrate_measured(
        &problem,
        FIT_SOLVER,
        &OptionMap::default(),
        &Vector::zeros(rank),
        1,
        &prepared.measured,
        None,
        prepared.setup.loss,
    )?;
    let x = Vector::from_column_slice(&run.record.parameters);
    let fitted = uncertainty(&problem, &x, false).ok_or_else(no_dof)?;
    if !fitted.sigma.is_finite() {
        return Err(CliError::SolverFailed(format!(
            "the {FIT_SOLVER} fit to estimate σ from ended at a non-finite residual ({}); give --noise-pos and --noise-rot",
            run.record.termination.message
        )));
    }
    Ok(NoiseEstimate {
        sigma: fitted.sigma,
        residual_rows: m,
        rank,
        solver: FIT_SOLVER.into(),
        converged: !run.failed,
    })
}

/// The noise of the bound: per quantity as stated (`--noise-*`, else `--sigma-*`),
/// else σ̂/w (σ̂ in weighted units, w the quantity's weight). Orientation noise is
/// needed only for pose data.
fn noise(
    args: &AnalyzeArgs,
    spec: &ModelSpec,
    prepared: &Prepared,
) -> Result<(f64, f64, Option<NoiseEstimate>), CliError> {
    let position = args.noise_pos.or(spec.weights.sigma_position);
    let rotation = args.noise_rot.or(spec.weights.sigma_rotation);
    let needs_rotation = prepared.problem.dataset().kind.has_orientation();
    if position.is_some() && (rotation.is_some() || !needs_rotation) {
        return Ok((position.unwrap_or_default(), rotation.unwrap_or_default(), None));
    }
    let estimate = estimate_noise(prepared)?;
    let per = |stated: Option<f64>, weight: f64, option: &str| match stated {
        Some(s) => Ok(s),
        None if weight > 0.0 => Ok(estimate.sigma / weight),
        None => Err(CliError::Usage(format!(
            "its weight is 0, so σ̂ of the residuals says nothing of this quantity's noise; give {option}"
        ))),
    };
    let w = prepared.problem.weights();
    let position = per(position, w.position, "--noise-pos")?;
    let rotation = if needs_rotation {
        per(rotation, w.orientation, "--noise-rot")?
    } else {
        rotation.unwrap_or_default()
    };
    Ok((position, rotation, Some(estimate)))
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
    let (noise_pos, noise_rot, estimate) = noise(args, &spec, &prepared)?;
    if let Some(e) = &estimate {
        crate::outln!(
            "{}: σ_pos = {noise_pos:.4e} m{}",
            e.describe(),
            if prepared.problem.dataset().kind.has_orientation() {
                format!(", σ_rot = {noise_rot:.4e} rad")
            } else {
                String::new()
            }
        );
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
            noise_estimate: estimate.as_ref(),
        };
        let text = serde_json::to_string_pretty(&record).map_err(|e| CliError::Output(e.to_string()))?;
        outputs.add(json, text + "\n");
        outputs.commit()?;
        crate::outln!("wrote {}", json.display());
    }
    Ok(())
}
