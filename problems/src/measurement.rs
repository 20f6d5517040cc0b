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
}

impl MeasurementKind {
    /// Name as in `simulate --kind`.
    pub fn as_str(self) -> &'static str {
        match self {
            MeasurementKind::Position => "position",
            MeasurementKind::Pose => "pose",
            MeasurementKind::ThreePoint => "three-point",
            MeasurementKind::Distance => "distance",
        }
    }

    /// Parse a `--kind` value.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "position" => Some(MeasurementKind::Position),
            "pose" => Some(MeasurementKind::Pose),
            "three-point" => Some(MeasurementKind::ThreePoint),
            "distance" => Some(MeasurementKind::Distance),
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
}

/// One measurement: joint values (radians, metres) and what was observed there.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Line in the source file (1-based, counting the header), 0 if generated.
    pub line: usize,
    /// Joint values q (for the distance kind: the first configuration).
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
