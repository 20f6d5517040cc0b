//! The robot model: a base and a serial chain of modules in the six-parameter
//! representation of thesis ch. 3 (docs/model.md). Internally angles are radians.

use crate::joint::{JointType, VariableKind};
use crate::reconfiguration::PathMatrix;
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// Where the chain starts: `p₀` and `R₀ = R_pry(orientation)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Base {
    /// Base position (m).
    pub position: Vector3<f64>,
    /// Base PRY orientation (rad).
    pub orientation: Vector3<f64>,
}

/// One module: joint, static body vector `b_s` and static PRY orientation `θ_s`
/// (Eq. 3.45–3.48).
#[derive(Debug, Clone, PartialEq)]
pub struct Module {
    /// Joint type.
    pub joint: JointType,
    /// Static body vector b_s in the module's frame after the joint (m).
    pub body: Vector3<f64>,
    /// Static orientation θ_s, R_s = R_pry(θ_s) (rad).
    pub pry: Vector3<f64>,
    /// One [min, max] per joint variable (rad or m). For a continuous joint, the
    /// range that simulation and design sample from (the joint itself has no limit).
    pub limits: Vec<[f64; 2]>,
    /// Whether the joint turns without limits (URDF `continuous`).
    pub continuous: bool,
    /// The names the module came with (a URDF joint and its links), if any.
    pub names: ModuleNames,
    /// Mass properties of the links the module moves with its joint (for the gravity
    /// torques of the compliance model), if known.
    pub inertial: Option<Inertial>,
    /// The joint's effort and velocity limits (URDF `<limit effort velocity>`), if known.
    pub drive: Option<Drive>,
    /// Compliance c of the joint under the static gravity load (docs/model.md): the joint
    /// deflects by δq = c·τ (rad/N·m for revolute, m/N for prismatic joints); 0 is rigid.
    /// Only revolute and prismatic joints have one ([`JointType::has_compliance`]).
    pub compliance: f64,
}

impl Default for Module {
    /// A `fixed` module with zero body vector and orientation, no names, no mass.
    fn default() -> Self {
        Module {
            joint: JointType::Fixed,
            body: Vector3::zeros(),
            pry: Vector3::zeros(),
            limits: Vec::new(),
            continuous: false,
            names: ModuleNames::default(),
            inertial: None,
            drive: None,
            compliance: 0.0,
        }
    }
}

/// The names of a module (docs/robot-toml.md `name`, `parent`, `child`): its joint's name (for
/// a `fixed` tool module, the tool's) and the links before and after it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ModuleNames {
    /// The joint's name, e.g. `arm_3_joint`; unique within a robot.
    pub name: Option<String>,
    /// The parent link.
    pub parent: Option<String>,
    /// The child link.
    pub child: Option<String>,
}

/// Mass and centre of mass of what a module carries (docs/robot-toml.md `mass`, `com`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the module's frame after its joint (m).
    pub com: Vector3<f64>,
}

/// A joint's effort and velocity limits, as URDF `<limit>` gives them (docs/robot-toml.md
/// `effort`, `velocity`); kept so that an exported URDF carries the real ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Maximum effort (N·m for revolute, N for prismatic joints).
    pub effort: f64,
    /// Maximum velocity (rad/s or m/s).
    pub velocity: f64,
}

impl Module {
    /// Default limits of a variable when the robot file gives none: ±180° for angles,
    /// [0, 0.3] m for slides.
    pub fn default_limits(joint: JointType) -> Vec<[f64; 2]> {
        joint
            .variables()
            .iter()
            .map(|kind| match kind {
                VariableKind::Angle => [-std::f64::consts::PI, std::f64::consts::PI],
                VariableKind::Length => [0.0, 0.3],
            })
            .collect()
    }
}

/// A three-point target (Fig. 3.6): sphere centres in the tip frame (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The three centres.
    pub points: [Vector3<f64>; 3],
}

/// What a calibration did, stored with a calibrated robot (docs/robot-toml.md).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CalibrationInfo {
    /// Back end used.
    pub solver: String,
    /// Identified Δg by parameter name (m, rad).
    pub identified: BTreeMap<String, f64>,
    /// Residual statistics (e.g. `rms_position_before`).
    pub statistics: BTreeMap<String, f64>,
    /// Date (UTC, ISO 8601).
    pub date: String,
    /// Dataset name (file).
    pub dataset: String,
    /// mrrcal version.
    pub version: String,
    /// The measured transform "measurement frame → base link", when the base errors
    /// were those of the measurement frame (a tracker's, not part of the robot).
    pub frame: Option<FrameTransform>,
}

/// A rigid transform given like the base: position (m) and PRY orientation (rad),
/// `x ↦ R_pry(orientation)·x + position`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTransform {
    /// Position (m).
    pub position: Vector3<f64>,
    /// PRY orientation (rad).
    pub orientation: Vector3<f64>,
}

/// A modular robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Name.
    pub name: String,
    /// Base.
    pub base: Base,
    /// Modules in listed (body) order; joint i is module i's.
    pub modules: Vec<Module>,
    /// Optional three-point target.
    pub target: Option<Target>,
    /// Optional path matrix: the chain order when it differs from the listed order.
    pub reconfiguration: Option<PathMatrix>,
    /// Present on calibrated robots.
    pub calibration: Option<CalibrationInfo>,
}

impl Robot {
    /// Total joint variables K (the q1..qK columns).
    pub fn num_joint_variables(&self) -> usize {
        self.modules.iter().map(|m| m.joint.variables().len()).sum()
    }

    /// Offset of module i's first joint variable in q (listed order).
    pub fn joint_offsets(&self) -> Vec<usize> {
        let mut offsets = Vec::with_capacity(self.modules.len());
        let mut next = 0;
        for m in &self.modules {
            offsets.push(next);
            next += m.joint.variables().len();
        }
        offsets
    }

    /// Kind of every joint variable, in q order.
    pub fn variable_kinds(&self) -> Vec<VariableKind> {
        self.modules
            .iter()
            .flat_map(|m| m.joint.variables().iter().copied())
            .collect()
    }

    /// Limits of every joint variable, in q order.
    pub fn variable_limits(&self) -> Vec<[f64; 2]> {
        self.modules
            .iter()
            .flat_map(|m| m.limits.iter().copied())
            .collect()
    }

    /// Whether any module has a non-zero compliance (the model of docs/model.md deflects).
    pub fn is_compliant(&self) -> bool {
        self.modules.iter().any(|m| m.compliance != 0.0)
    }

    /// Module indices (0-based, listed order) in chain order from the base: the
    /// path matrix's order (Eq. 7.5) when there is one, the listed order otherwise.
    pub fn chain_order(&self) -> Vec<usize> {
        match &self.reconfiguration {
            Some(path) => path.chain_order().to_vec(),
            None => (0..self.modules.len()).collect(),
        }
    }
}
