//! The root-mean-square pose errors of the linear method (thesis Eq. 4.31a–c).

use super::RowKind;
use crate::problem::Vector;

/// RMSPE, RMSOE and RMSE of a stacked pose error ΔX (Lin 2008, Eq. 4.31a–c).
///
/// Each is the root mean square over the rows of one kind, per component:
/// RMSPE = √(Σ_{position rows} ΔXᵢ² / #position rows) (m), RMSOE the same over the
/// orientation rows (rad), RMSE over all rows (mixed units, as in the thesis). The
/// thesis's "1/n Σ₁³ |Δp|²" reads as the mean over the n measured poses of the
/// squared error *norm*; that is √3 times the per-component RMSPE here (√6 times the
/// RMSE for full-pose rows), a constant factor that changes no comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseErrorRms {
    /// RMS over the position rows; `None` when there are none.
    pub rmspe: Option<f64>,
    /// RMS over the orientation rows; `None` when there are none.
    pub rmsoe: Option<f64>,
    /// RMS over all rows (0 for an empty ΔX).
    pub rmse: f64,
}

/// RMSPE, RMSOE and RMSE of `error` whose rows are of `row_kinds` (same length).
///
/// # Example
/// ```
/// use mrrcal_solvers::linear::{pose_error_rms, RowKind};
/// use mrrcal_solvers::problem::Vector;
/// let e = Vector::from_vec(vec![3.0, 4.0, 0.0, 0.0]);
/// let kinds = [RowKind::Position, RowKind::Position, RowKind::Orientation, RowKind::Orientation];
/// let rms = pose_error_rms(&e, &kinds);
/// assert_eq!(rms.rmspe, Some((12.5f64).sqrt()));
/// assert_eq!(rms.rmsoe, Some(0.0));
/// assert_eq!(rms.rmse, 2.5);
/// ```
pub fn pose_error_rms(error: &Vector, row_kinds: &[RowKind]) -> PoseErrorRms {
    let rms_of = |keep: &dyn Fn(RowKind) -> bool| {
        let (count, sum) = error
            .iter()
            .zip(row_kinds)
            .filter(|(_, kind)| keep(**kind))
            .fold((0usize, 0.0), |(count, sum), (e, _)| (count + 1, sum + e * e));
        (count > 0).then(|| (sum / count as f64).sqrt())
    };
    PoseErrorRms {
        rmspe: rms_of(&|kind| kind == RowKind::Position),
        rmsoe: rms_of(&|kind| kind == RowKind::Orientation),
        rmse: rms_of(&|_| true).unwrap_or(0.0),
    }
}
