//! The calibration model a user asks for, clap-free ([`ModelSpec`]), and the free
//! parameters it gives on a robot ([`free_parameters`]).
//!
//! A model is a preset (which error parameters are candidates), what is known of the
//! measurement frame and of the tool, and the user's `--fix`/`--free` adjustments.
//! The presets (docs/model.md):
//!
//! | preset | free parameters |
//! |---|---|
//! | `registration` | the frame (`base.*`, when unknown) and the tool (`tool.*`, when unknown) |
//! | `joint-offsets` | those, plus one zero offset per joint: `ds` (revolute, cylindrical, universal, spherical: the first angle), `dz` (prismatic, cylindrical: along the axis) |
//! | `full` | every parameter of every module, plus the frame when unknown |
//! | `auto` | one of the three, chosen by cross-validation ([`super::select`]) |
//!
//! A zero offset is exact in the six-parameter model: R_s = Rx·Ry·Rz(θz) is followed
//! by the joint's Rz(q), so Δs adds to q (Eq. 4.29); a slide's Δz of b_s is along ẑ,
//! the slide's axis (Eq. 4.28).

use mrrcal_problems::gravity::{loaded_links, Gravity};
use mrrcal_problems::joint::JointType;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::params::{ParameterLayout, ParameterSpace};
use mrrcal_problems::robot::Robot;
use mrrcal_problems::three_point::ThreePointMethod;
use mrrcal_solvers::problem::Loss;
use serde::Serialize;
use std::collections::BTreeSet;

/// Which error parameters a model makes candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelPreset {
    /// The measurement frame and the tool only.
    Registration,
    /// Frame, tool and one zero offset per joint.
    JointOffsets,
    /// Every parameter.
    Full,
    /// The simplest of the three others that cross-validation cannot tell from the
    /// best ([`super::select`]), chosen before the problem is made.
    Auto,
}

impl ModelPreset {
    /// The names on the command line.
    pub const NAMES: [&'static str; 4] = ["registration", "joint-offsets", "full", "auto"];

    /// Parse a `--model` value.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "registration" => Some(ModelPreset::Registration),
            "joint-offsets" => Some(ModelPreset::JointOffsets),
            "full" => Some(ModelPreset::Full),
            "auto" => Some(ModelPreset::Auto),
            _ => None,
        }
    }

    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelPreset::Registration => "registration",
            ModelPreset::JointOffsets => "joint-offsets",
            ModelPreset::Full => "full",
            ModelPreset::Auto => "auto",
        }
    }
}

/// Whether a transform (the measurement frame, the tool) is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Knowledge {
    /// As in the robot file; its parameters are held fixed.
    Known,
    /// To be identified.
    Unknown,
}

impl Knowledge {
    /// Parse `known` or `unknown`.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "known" => Some(Knowledge::Known),
            "unknown" => Some(Knowledge::Unknown),
            _ => None,
        }
    }

    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Knowledge::Known => "known",
            Knowledge::Unknown => "unknown",
        }
    }
}

/// What happens to the free parameters the data cannot see (identifiability
/// analysis of the Jacobian at the start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Unseen {
    /// Held at nominal: only the identifiable set is free (the default; always for
    /// distance data, whose Jacobian is rank deficient by construction).
    Fix,
    /// Left free; `lm` steps in the directions the data see, the others are arbitrary.
    Free,
}

/// Weights of the residual (Eq. 5.4's w₁, w₂), with where they came from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WeightSpec {
    /// w₁, per metre.
    pub position: f64,
    /// w₂, per radian.
    pub orientation: f64,
    /// σ of a measured coordinate (m), when the weights came from `--sigma-pos`.
    pub sigma_position: Option<f64>,
    /// σ of a measured rotation (rad), when the weights came from `--sigma-rot`.
    pub sigma_rotation: Option<f64>,
    /// Per-axis factors of w₁ (x, y, z of the measurement frame; ones unless
    /// `--sigma-pos` gave three values: σ̄/σₓ, σ̄/σ_y, σ̄/σ_z with σ̄ their geometric mean).
    pub position_axes: [f64; 3],
    /// Per-axis factors of w₂ (likewise from three `--sigma-rot` values).
    pub orientation_axes: [f64; 3],
}

impl Default for WeightSpec {
    /// w₁ = w₂ = 1, as in the thesis's GA panel (Fig. 6.8).
    fn default() -> Self {
        WeightSpec {
            position: 1.0,
            orientation: 1.0,
            sigma_position: None,
            sigma_rotation: None,
            position_axes: [1.0; 3],
            orientation_axes: [1.0; 3],
        }
    }
}

/// The robust loss of the fit (`--loss`, `--loss-scale`; docs/statistics.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LossSpec {
    /// The loss; `linear` is ordinary least squares.
    pub loss: Loss,
    /// The scale S in the residual's units; `None`: a robust estimate of the noise
    /// from a preliminary fit (`default_scale` in `crate::setup`).
    pub scale: Option<f64>,
}

impl Default for LossSpec {
    /// Linear: ordinary least squares.
    fn default() -> Self {
        LossSpec {
            loss: Loss::Linear,
            scale: None,
        }
    }
}

/// The calibration model: everything that, with a robot and measurements, makes the
/// problem. Built by the clap structs of every command (`crate::args`), by study
/// definitions, and by tests.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelSpec {
    /// Which parameters are candidates.
    pub preset: ModelPreset,
    /// The measurement frame.
    pub frame: Knowledge,
    /// The tool (the robot's last module when it is `fixed`); `None`: unknown when
    /// the robot has a tool module, else known.
    pub tool: Option<Knowledge>,
    /// Patterns of parameters to hold fixed (`m2.dz`, `m3.*`, `*.ds`, `arm_3_joint.ds`).
    pub fix: Vec<String>,
    /// Patterns of parameters to free beyond the preset (same forms).
    pub free: Vec<String>,
    /// The residual's weights.
    pub weights: WeightSpec,
    /// The parameters the data cannot see.
    pub unseen: Unseen,
    /// How three-point data is used.
    #[serde(serialize_with = "three_point_name")]
    pub three_point: ThreePointMethod,
    /// The robust loss of the fit (the calibrated robot and its accuracy are always
    /// measured on the plain model).
    pub loss: LossSpec,
    /// Whether the joints' compliances are candidates too (`--compliance`).
    pub compliance: bool,
    /// Gravity and payload of the compliance model (`--gravity`, `--payload`).
    pub gravity: Gravity,
    /// The settings given explicitly (`model`, `frame`, `tool`, `unseen`), for the
    /// reasons of the setup record; the others are defaults.
    #[serde(skip)]
    pub given: BTreeSet<&'static str>,
}

fn three_point_name<S: serde::Serializer>(m: &ThreePointMethod, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(m.as_str())
}

impl Default for ModelSpec {
    /// `full`, frame known, tool by robot, nothing fixed, unit weights, unseen fixed.
    fn default() -> Self {
        ModelSpec {
            preset: ModelPreset::Full,
            frame: Knowledge::Known,
            tool: None,
            fix: Vec::new(),
            free: Vec::new(),
            weights: WeightSpec::default(),
            unseen: Unseen::Fix,
            three_point: ThreePointMethod::DEFAULT,
            loss: LossSpec::default(),
            compliance: false,
            gravity: Gravity::default(),
            given: BTreeSet::new(),
        }
    }
}

/// The index of the robot's tool module: its last module when that is `fixed`.
pub fn tool_module(robot: &Robot) -> Option<usize> {
    robot
        .modules
        .last()
        .filter(|m| m.joint == JointType::Fixed)
        .map(|_| robot.modules.len() - 1)
}

/// Components (0..6, Δg order) of a module's zero offsets: `ds` for a joint whose
/// first variable is an angle about z, `dz` for a slide along z.
pub fn zero_offset_components(joint: JointType) -> &'static [usize] {
    match joint {
        JointType::Revolute | JointType::Universal | JointType::Spherical => &[5],
        JointType::Prismatic => &[2],
        JointType::Cylindrical => &[5, 2],
        JointType::Fixed => &[],
    }
}

/// The free parameters `spec` gives on `robot`, and what was decided on the way.
#[derive(Debug, Clone)]
pub struct FreeParameters {
    /// The layout.
    pub layout: ParameterLayout,
    /// The tool's knowledge as used (the default resolved).
    pub tool: Knowledge,
    /// What the user should know of the choice (joints without a compliance).
    pub notes: Vec<String>,
}

/// The layout of `spec` on `robot`: the preset's candidates, minus the tool's when it
/// is known, minus `--fix`, plus `--free`. Errors name the option.
pub fn free_parameters(robot: &Robot, spec: &ModelSpec) -> Result<FreeParameters, String> {
    let space = ParameterSpace::of(robot);
    let tool = tool_module(robot);
    let tool_knowledge = match (spec.tool, tool) {
        (Some(Knowledge::Unknown), None) => {
            return Err(format!(
                "--tool unknown: robot '{}' ends with a {} module, not a fixed tool module (add a [[module]] with \
                 joint = \"fixed\" for the tool)",
                robot.name,
                robot.modules.last().map_or("no", |m| m.joint.as_str())
            ))
        }
        (Some(k), _) => k,
        (None, Some(_)) => Knowledge::Unknown,
        (None, None) => Knowledge::Known,
    };
    let with_base = spec.frame == Knowledge::Unknown;
    let mut everything = space.all(with_base);
    everything.extend(space.compliances());
    let mut notes = Vec::new();
    let mut free: BTreeSet<usize> = BTreeSet::new();
    if with_base {
        free.extend(0..6);
    }
    let tool_indices: Vec<usize> = tool
        .map(|t| (0..6).map(|k| ParameterSpace::module_index(t, k)).collect())
        .unwrap_or_default();
    if tool_knowledge == Knowledge::Unknown {
        free.extend(&tool_indices);
    }
    match spec.preset {
        ModelPreset::Registration => {}
        ModelPreset::JointOffsets => {
            for (m, module) in robot.modules.iter().enumerate() {
                free.extend(
                    zero_offset_components(module.joint)
                        .iter()
                        .map(|&k| ParameterSpace::module_index(m, k)),
                );
            }
        }
        ModelPreset::Full => {
            free.extend(space.all(with_base).iter().filter(|i| !tool_indices.contains(i)));
        }
        ModelPreset::Auto => {
            return Err(
                "--model auto is resolved by cross-validation before the parameters are chosen \
                        (setup::select)"
                    .into(),
            )
        }
    }
    if spec.compliance {
        let (compliances, note) = compliance_candidates(robot, &spec.gravity)?;
        free.extend(compliances);
        notes.extend(note);
    }
    for pattern in &spec.fix {
        for i in space.matching(pattern, &everything, "--fix")? {
            free.remove(&i);
        }
    }
    for pattern in &spec.free {
        let mut candidates = space.all(true);
        candidates.extend(space.compliances());
        let found = space.matching(pattern, &candidates, "--free")?;
        if let Some(&base) = found.iter().find(|&&i| i < 6 && !with_base) {
            return Err(format!(
                "--free '{pattern}': {} is a parameter of the measurement frame, free only with --frame unknown",
                space.name(base)
            ));
        }
        free.extend(found);
    }
    if free.is_empty() {
        return Err(format!(
            "the model leaves no parameter to identify (--model {}, --frame {}, --tool {}{})",
            spec.preset.as_str(),
            spec.frame.as_str(),
            tool_knowledge.as_str(),
            if spec.fix.is_empty() { "" } else { ", --fix" }
        ));
    }
    Ok(FreeParameters {
        layout: ParameterLayout::from_indices(space, free),
        tool: tool_knowledge,
        notes,
    })
}

/// The compliances `--compliance` adds: those of the revolute and prismatic joints
/// that carry a mass (their module's or a later one's, or the payload), and a note
/// naming the multi-variable joints, which get none. A robot without any mass is an
/// error: there is no gravity load to deflect a joint.
fn compliance_candidates(robot: &Robot, gravity: &Gravity) -> Result<(Vec<usize>, Option<String>), String> {
    let space = ParameterSpace::of(robot);
    let chain = Chain::new(robot);
    let loaded = loaded_links(&chain, gravity);
    if !loaded.iter().any(|l| *l) {
        return Err(format!(
            "--compliance: robot '{}' has no mass properties (mass/com keys of its [[module]]s in the robot TOML,              or <inertial> in the URDF) and no --payload: no gravity load can deflect a joint",
            robot.name
        ));
    }
    let compliances = chain
        .links
        .iter()
        .zip(&loaded)
        .filter(|(link, carries)| link.joint.has_compliance() && **carries)
        .map(|(link, _)| space.compliance_index(link.module))
        .collect();
    let multi: Vec<String> = robot
        .modules
        .iter()
        .enumerate()
        .filter(|(_, m)| m.joint.variables().len() > 1)
        .map(|(i, m)| {
            let name = m
                .names
                .name
                .as_deref()
                .map(|n| format!(" ({n})"))
                .unwrap_or_default();
            format!("m{}{name}, {}", i + 1, m.joint.as_str())
        })
        .collect();
    let note = (!multi.is_empty()).then(|| {
        format!(
            "--compliance: no compliance for multi-variable joints (only revolute and prismatic joints have one): {}",
            multi.join("; ")
        )
    });
    Ok((compliances, note))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mrrcal_problems::builtin;
    use mrrcal_problems::robot::Module;

    fn names(layout: &ParameterLayout) -> Vec<String> {
        layout.parameters().into_iter().map(|p| p.name).collect()
    }

    fn with_tool(mut robot: Robot) -> Robot {
        robot.modules.push(Module::default());
        robot
    }

    #[test]
    fn presets_choose_their_parameters() {
        let robot = with_tool(builtin::mrr1());
        let spec = |preset, frame| ModelSpec {
            preset,
            frame,
            ..ModelSpec::default()
        };
        let reg = free_parameters(&robot, &spec(ModelPreset::Registration, Knowledge::Unknown)).unwrap();
        assert_eq!(reg.tool, Knowledge::Unknown);
        assert_eq!(
            names(&reg.layout),
            [
                "base.x",
                "base.y",
                "base.z",
                "base.pitch",
                "base.roll",
                "base.yaw",
                "m4.dx",
                "m4.dy",
                "m4.dz",
                "m4.dp",
                "m4.dr",
                "m4.ds"
            ]
        );
        let offsets = free_parameters(&robot, &spec(ModelPreset::JointOffsets, Knowledge::Known)).unwrap();
        // MRR-1: revolute, revolute, prismatic, then the tool.
        assert_eq!(
            names(&offsets.layout),
            ["m1.ds", "m2.ds", "m3.dz", "m4.dx", "m4.dy", "m4.dz", "m4.dp", "m4.dr", "m4.ds"]
        );
        let full = free_parameters(&robot, &spec(ModelPreset::Full, Knowledge::Known)).unwrap();
        assert_eq!(full.layout.len(), 24);
        let known_tool = ModelSpec {
            tool: Some(Knowledge::Known),
            ..spec(ModelPreset::Full, Knowledge::Known)
        };
        assert_eq!(free_parameters(&robot, &known_tool).unwrap().layout.len(), 18);
    }

    #[test]
    fn fix_free_and_names() {
        let mut robot = with_tool(builtin::mrr1());
        robot.modules[1].names.name = Some("elbow".into());
        let spec = ModelSpec {
            preset: ModelPreset::JointOffsets,
            tool: Some(Knowledge::Known),
            fix: vec!["m1.ds".into()],
            free: vec!["elbow.dx".into()],
            ..ModelSpec::default()
        };
        let free = free_parameters(&robot, &spec).unwrap();
        assert_eq!(
            names(&free.layout),
            ["m2.dx (elbow.dx)", "m2.ds (elbow.ds)", "m3.dz"]
        );
        assert_eq!(free.layout.label(0), "m2.dx (elbow.dx)");
        let base_without_frame = ModelSpec {
            free: vec!["base.x".into()],
            ..ModelSpec::default()
        };
        assert!(free_parameters(&robot, &base_without_frame)
            .unwrap_err()
            .contains("--frame unknown"));
        let nothing = ModelSpec {
            preset: ModelPreset::Registration,
            tool: Some(Knowledge::Known),
            ..ModelSpec::default()
        };
        assert!(free_parameters(&robot, &nothing)
            .unwrap_err()
            .contains("no parameter"));
        let no_tool = ModelSpec {
            tool: Some(Knowledge::Unknown),
            ..ModelSpec::default()
        };
        assert!(free_parameters(&builtin::mrr1(), &no_tool)
            .unwrap_err()
            .contains("not a fixed tool module"));
    }
}
