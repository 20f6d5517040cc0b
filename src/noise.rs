//! The measurement noise a Cramér–Rao analysis assumes: as stated (`--noise-*`, else
//! `--sigma-*`), or σ̂ estimated from the residuals of a fit when nothing was stated
//! (issue 12 §2; docs/statistics.md, "σ̂ in analyze and compare"). `analyze` and
//! `compare` on user files both take their noise from here.

use crate::calibration_run::{calibrate_measured, uncertainty};
use crate::error::CliError;
use crate::setup::unseen::{unseen_parameters, without};
use crate::setup::Prepared;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::simulate::Noise;
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Residuals, Vector};
use serde::Serialize;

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
    /// "σ̂ = … estimated from the residuals of a lm fit (m − rank = …)".
    pub fn describe(&self) -> String {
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

/// The noise assumed, and how σ̂ was found when it was not stated.
#[derive(Debug, Clone, PartialEq)]
pub struct AssumedNoise {
    /// σ per measured coordinate (m) and per rotation axis (rad).
    pub noise: Noise,
    /// How it was estimated; `None`: stated.
    pub estimate: Option<NoiseEstimate>,
}

impl AssumedNoise {
    /// One line for notes and run cards: the σ used, and where it came from.
    pub fn describe(&self, kind: MeasurementKind) -> String {
        let rotation = if kind.has_orientation() {
            format!(", σ_rot = {:.4e} rad", self.noise.rotation)
        } else {
            String::new()
        };
        match &self.estimate {
            None => format!("σ_pos = {:.4e} m{rotation}, as stated", self.noise.position),
            Some(e) => format!(
                "{}: σ_pos = {:.4e} m{rotation}",
                e.describe(),
                self.noise.position
            ),
        }
    }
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

/// The noise of the bound on `prepared`: per quantity as stated (`position`,
/// `rotation`: `--noise-*`, else `--sigma-*`), else σ̂/w (σ̂ in weighted units, w the
/// quantity's weight, so that σ̂/w is in m or rad). Orientation noise is needed only for
/// pose data; a quantity of weight 0 cannot be estimated and must be stated.
pub fn assumed_noise(
    position: Option<f64>,
    rotation: Option<f64>,
    prepared: &Prepared,
) -> Result<AssumedNoise, CliError> {
    let needs_rotation = prepared.problem.dataset().kind.has_orientation();
    if let Some(position) = position {
        if rotation.is_some() || !needs_rotation {
            return Ok(AssumedNoise {
                noise: Noise {
                    position,
                    rotation: rotation.unwrap_or_default(),
                },
                estimate: None,
            });
        }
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
    Ok(AssumedNoise {
        noise: Noise { position, rotation },
        estimate: Some(estimate),
    })
}
