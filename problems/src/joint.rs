//! Joint types and their motion, Table 3.3 (docs/model.md).

use crate::rotation::{rot_x, rot_y, rot_z};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// What a joint variable measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableKind {
    /// An angle: degrees in files and on the command line, radians inside.
    Angle,
    /// A slide: metres everywhere.
    Length,
}

/// The joint of a module (Table 3.3, plus `fixed` for rigid offsets such as a tool).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    /// θ: R_m = Rz(θ), b_m = 0.
    Revolute,
    /// s: R_m = I, b_m = s·ẑ.
    Prismatic,
    /// θ, s: R_m = Rz(θ), b_m = s·ẑ.
    Cylindrical,
    /// θz, θy: R_m = Rz(θz)·Ry(θy), b_m = 0.
    Universal,
    /// θz, θy, θx: R_m = Rz(θz)·Ry(θy)·Rx(θx), b_m = 0.
    Spherical,
    /// No variable: R_m = I, b_m = 0.
    Fixed,
}

impl JointType {
    /// The joint's variables, in the order they are consumed from q.
    pub fn variables(self) -> &'static [VariableKind] {
        use VariableKind::{Angle, Length};
        match self {
            JointType::Revolute => &[Angle],
            JointType::Prismatic => &[Length],
            JointType::Cylindrical => &[Angle, Length],
            JointType::Universal => &[Angle, Angle],
            JointType::Spherical => &[Angle, Angle, Angle],
            JointType::Fixed => &[],
        }
    }

    /// Whether the joint can carry a compliance (docs/model.md): a single-variable joint,
    /// revolute (about its axis) or prismatic (along it); the multi-variable joints and
    /// `fixed` cannot.
    pub fn has_compliance(self) -> bool {
        matches!(self, JointType::Revolute | JointType::Prismatic)
    }

    /// Name as in robot files.
    pub fn as_str(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Prismatic => "prismatic",
            JointType::Cylindrical => "cylindrical",
            JointType::Universal => "universal",
            JointType::Spherical => "spherical",
            JointType::Fixed => "fixed",
        }
    }

    /// Joint motion (R_m, b_m) for joint variables `q` (radians, metres), Table 3.3.
    /// `q` has exactly `variables().len()` entries.
    pub fn motion(self, q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
        match self {
            JointType::Revolute => (rot_z(q[0]), Vector3::zeros()),
            JointType::Prismatic => (Matrix3::identity(), Vector3::new(0.0, 0.0, q[0])),
            JointType::Cylindrical => (rot_z(q[0]), Vector3::new(0.0, 0.0, q[1])),
            JointType::Universal => (rot_z(q[0]) * rot_y(q[1]), Vector3::zeros()),
            JointType::Spherical => (rot_z(q[0]) * rot_y(q[1]) * rot_x(q[2]), Vector3::zeros()),
            JointType::Fixed => (Matrix3::identity(), Vector3::zeros()),
        }
    }
}
