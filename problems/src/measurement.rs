//! Measurements (docs/measurements.md): what was measured at which joint values.

use nalgebra::{Matrix3, Vector3};

/// The kind of a measurement set, told by the CSV columns present.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementKind {
    /// Tip position `x,y,z` (partial pose, thesis §4.1.2).
    Position,
    /// Tip position and rotation (full pose, §4.1.1).
    Pose,
    /// The three sphere centres of a target on the tip (Fig. 3.6–3.7).
    ThreePoint,
    /// Two joint readings whose tips touch two points a known distance apart (§7.4).
    Distance,
    /// Two joint readings whose tips match two full-pose targets of known relative
    /// pose (§7.4, the second Eq. 7.12).
    RelativePose,
}

impl MeasurementKind {
    /// Name as in `simulate --kind`.
    pub fn as_str(self) -> &'static str {
        match self {
            MeasurementKind::Position => "position",
            MeasurementKind::Pose => "pose",
            MeasurementKind::ThreePoint => "three-point",
            MeasurementKind::Distance => "distance",
            MeasurementKind::RelativePose => "relative-pose",
        }
    }

    /// The names of every kind, for messages ("position, pose, …").
    pub const NAMES: &'static str = "position, pose, three-point, distance, relative-pose";

    /// Whether a row holds two configurations whose tips are compared with each other
    /// (distance, relative-pose): such data do not depend on the frame they are
    /// measured in (the base pose is invisible; no registration, no `--relative-to`).
    pub fn is_paired(self) -> bool {
        matches!(self, MeasurementKind::Distance | MeasurementKind::RelativePose)
    }

    /// Whether a measurement observes a rotation (pose, relative-pose): its residual
    /// has three rotation rows after three position rows.
    pub fn has_orientation(self) -> bool {
        matches!(self, MeasurementKind::Pose | MeasurementKind::RelativePose)
    }

    /// Parse a `--kind` value.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "position" => Some(MeasurementKind::Position),
            "pose" => Some(MeasurementKind::Pose),
            "three-point" => Some(MeasurementKind::ThreePoint),
            "distance" => Some(MeasurementKind::Distance),
            "relative-pose" => Some(MeasurementKind::RelativePose),
            _ => None,
        }
    }
}

/// What one measurement observed.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// Tip position (m).
    Position(Vector3<f64>),
    /// Tip position (m) and rotation.
    Pose {
        /// Position.
        position: Vector3<f64>,
        /// Rotation (orthonormal: read matrices are projected onto SO(3)).
        rotation: Matrix3<f64>,
    },
    /// Target sphere centres (m), in the order of the robot's `[target] points`.
    ThreePoint([Vector3<f64>; 3]),
    /// Second joint reading and the known distance between the two touched points.
    Distance {
        /// Joint values of the second configuration.
        q_b: Vec<f64>,
        /// Distance d (m).
        distance: f64,
    },
    /// Second joint reading and the known pose P = (d, R_P) of target B in the frame
    /// of target A (the tip at q matches A, the tip at `q_b` matches B).
    RelativePose {
        /// Joint values of the second configuration.
        q_b: Vec<f64>,
        /// Position d of B in A's frame (m).
        position: Vector3<f64>,
        /// Rotation R_P of B in A's frame (orthonormal).
        rotation: Matrix3<f64>,
    },
}

impl Observation {
    /// The joint values of the second configuration of a paired observation.
    pub fn second_configuration(&self) -> Option<&[f64]> {
        match self {
            Observation::Distance { q_b, .. } | Observation::RelativePose { q_b, .. } => Some(q_b),
            _ => None,
        }
    }
}

/// One measurement: joint values (radians, metres) and what was observed there.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Line in the source file (1-based, counting the header), 0 if generated.
    pub line: usize,
    /// Joint values q (for the paired kinds: the first configuration).
    pub q: Vec<f64>,
    /// What was observed.
    pub observation: Observation,
    /// Standard deviation σ of the measured position (m), from the file's weight
    /// column (`--weight-column`); `None`: the dataset's common σ applies.
    pub sigma: Option<f64>,
}

/// A set of measurements of one kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Kind of every measurement.
    pub kind: MeasurementKind,
    /// Name (file path) for reports and messages.
    pub name: String,
    /// The measurements.
    pub measurements: Vec<Measurement>,
}
