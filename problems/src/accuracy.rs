//! Pose accuracy of a robot model against measurements (ISO 9283 style: errors on
//! measured poses, as RMS and maximum), thesis Eq. 4.31a–b.

use crate::gravity::Gravity;
use crate::kinematics::Chain;
use crate::measurement::{Dataset, Observation};
use crate::robot::Robot;
use crate::rotation::rotation_angle;
use serde::Serialize;

/// RMS and maximum position and orientation error of a model on a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Accuracy {
    /// Measurements compared.
    pub count: usize,
    /// RMS of the position error norms ‖p − p_m‖ (m); for three-point data over
    /// every sphere centre, for distance data the distance errors |d − d_m|, for
    /// relative poses ‖R_aᵀ(p_b − p_a) − d‖.
    pub rms_position: f64,
    /// Largest position error (m).
    pub max_position: f64,
    /// RMS of the orientation error angles ∠(R R_mᵀ) (rad), pose and relative-pose
    /// (∠(R_aᵀR_b R_Pᵀ)) data only.
    pub rms_orientation: Option<f64>,
    /// Largest orientation error (rad), pose and relative-pose data only.
    pub max_orientation: Option<f64>,
}

/// The error of a model on one measurement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasurementError {
    /// Position error norms ‖p − p_m‖ (m): one for a position or pose, three for the
    /// sphere centres of three-point data, |d − d_m| for a distance,
    /// ‖R_aᵀ(p_b − p_a) − d‖ for a relative pose.
    pub position: Vec<f64>,
    /// Orientation error angle ∠(R R_mᵀ) (rad; relative poses: ∠(R_aᵀR_b R_Pᵀ)), pose
    /// and relative-pose data only.
    pub orientation: Option<f64>,
}

/// The error of `robot` on every measurement of `dataset`, in order, a compliant
/// robot loaded by the default [`Gravity`] ([`errors_under`]).
pub fn errors(robot: &Robot, dataset: &Dataset) -> Vec<MeasurementError> {
    errors_under(robot, dataset, &Gravity::default())
}

/// [`errors`] with a compliant robot's joints deflected under `gravity`
/// ([`Chain::loaded_tip`]).
pub fn errors_under(robot: &Robot, dataset: &Dataset, gravity: &Gravity) -> Vec<MeasurementError> {
    let chain = Chain::new(robot);
    let target = robot.target.as_ref().map(|t| t.points);
    dataset
        .measurements
        .iter()
        .map(|m| {
            let tip = chain.loaded_tip(&m.q, gravity);
            match &m.observation {
                Observation::Position(p) => MeasurementError {
                    position: vec![(tip.position - p).norm()],
                    orientation: None,
                },
                Observation::Pose {
                    position: p,
                    rotation,
                } => MeasurementError {
                    position: vec![(tip.position - p).norm()],
                    orientation: Some(rotation_angle(&(tip.rotation * rotation.transpose()))),
                },
                Observation::ThreePoint(centres) => MeasurementError {
                    position: target
                        .iter()
                        .flat_map(|points| {
                            points
                                .iter()
                                .zip(centres)
                                .map(|(t, c)| (tip.position + tip.rotation * t - c).norm())
                        })
                        .collect(),
                    orientation: None,
                },
                Observation::Distance { q_b, distance } => MeasurementError {
                    position: vec![((tip.position - chain.loaded_tip(q_b, gravity).position).norm()
                        - distance)
                        .abs()],
                    orientation: None,
                },
                Observation::RelativePose {
                    q_b,
                    position,
                    rotation,
                } => {
                    let relative = chain.loaded_tip(q_b, gravity).in_frame_of(&tip);
                    MeasurementError {
                        position: vec![(relative.position - position).norm()],
                        orientation: Some(rotation_angle(&(relative.rotation * rotation.transpose()))),
                    }
                }
            }
        })
        .collect()
}

/// Accuracy of `robot` on `dataset` (a compliant robot under the default [`Gravity`]).
pub fn accuracy(robot: &Robot, dataset: &Dataset) -> Accuracy {
    accuracy_under(robot, dataset, &Gravity::default())
}

/// Accuracy of `robot` on `dataset`, a compliant robot loaded by `gravity`.
pub fn accuracy_under(robot: &Robot, dataset: &Dataset, gravity: &Gravity) -> Accuracy {
    let errors = errors_under(robot, dataset, gravity);
    let position: Vec<f64> = errors.iter().flat_map(|e| e.position.iter().copied()).collect();
    let orientation: Vec<f64> = errors.iter().filter_map(|e| e.orientation).collect();
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    Accuracy {
        count: dataset.measurements.len(),
        rms_position: rms(&position),
        max_position: max(&position),
        rms_orientation: (!orientation.is_empty()).then(|| rms(&orientation)),
        max_orientation: (!orientation.is_empty()).then(|| max(&orientation)),
    }
}
