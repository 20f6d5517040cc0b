//! The calibration residual as a generic problem of `mrrcal-solvers`.
//!
//! Parameters x are the free error parameters Δg ([`ParameterLayout`]); x = 0 is the
//! model being corrected. Residual rows per measurement, model minus measured:
//!
//! | kind | rows |
//! |---|---|
//! | position | w₁(p − p_m) |
//! | pose | w₁(p − p_m), w₂·log(R R_mᵀ) (rotation vector of the orientation error) |
//! | three-point | w₁(p + R t_k − m_k), k = 1..3 (the nine measured coordinates) |
//! | distance | w₁(‖p(q_a) − p(q_b)‖ − d) (Eq. 7.12) |
//! | relative-pose | w₁(R_aᵀ(p_b − p_a) − d), w₂·log(R_aᵀR_b R_Pᵀ) (the second Eq. 7.12) |
//!
//! w₁, w₂ are the weights of Eq. 5.4. The analytic Jacobian generalises Eq. 4.3b to
//! every joint type, to PRY angles that are not zero (through Φ, Eq. 4.25) and to the
//! base group: a change of parameter j moves every point P after it by
//! `t_j + ω_j × (P − o_j)` and turns the tip by `ω_j`, where for Δb of module i
//! `t_j = Rᵢ e_c, ω_j = 0`, and for Δθ `t_j = 0, ω_j = Rᵢ₋₁ Φ(θ_s,i) e_c` about the
//! joint's origin `o_j = pᵢ₋₁`. The rotation rows use the inverse left Jacobian of
//! SO(3), so the Jacobian is exact, not a small-error approximation.
//!
//! Relative pose (thesis §7.4, the second Eq. 7.12): the modelled pose of tip B in the
//! frame of tip A, X_a⁻¹X_b = (R_aᵀR_b, R_aᵀ(p_b − p_a)), is compared with the known
//! P = (R_P, d), the rotation as for the pose kind. A parameter moving the tips by
//! δp_a, δp_b and turning them by ω_a, ω_b changes the relative position by
//! `R_aᵀ(δp_b − δp_a − ω_a × (p_b − p_a))` and turns the relative rotation (on the
//! left) by `R_aᵀ(ω_b − ω_a)`: a base error, the same motion of both tips, cancels.
//!
//! Joint compliance (docs/model.md, [`crate::gravity`]): when a compliance is free or
//! the robot has one, every configuration q is evaluated at q + C(x)·τ(q), with the
//! gravity loads τ computed once, from the model being corrected (x = 0) at the
//! measured q, and held fixed. A compliance c_j then moves the chain as its joint
//! does, scaled by τ_j: `ω_j = τ_j z_j` about the joint's origin (revolute) or
//! `t_j = τ_j z_j` (prismatic), z_j its world axis — exact for the residual.
//!
//! The merit function is the thesis's GA fitness (Eq. 5.3–5.4): the sum over
//! measurements of w₁‖Δp‖₂ + w₂‖R − R_m‖₂ (spectral norm), with the distance error
//! |Δd| (distance kind), the relative position error and rotation R_aᵀR_b against
//! R_P (relative-pose kind) and the mean centre error (three-point kind) for Δp.

use crate::gravity::{deflect, gravity_torques, Gravity};
use crate::joint::JointType;
use crate::kinematics::{Chain, JointMotion, LinkFrame, Pose};
use crate::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use crate::params::ParameterLayout;
use crate::robot::{Robot, Target};
use crate::rotation::{left_jacobian_inverse, log_so3, pry_rate_matrix, rotation_difference_spectral_norm};
use mrrcal_solvers::problem::{
    Blocks, Jacobian, Matrix, Merit, ParameterInfo, ProblemError, Residuals, Vector,
};
use nalgebra::{Matrix3, Vector3};

/// Weights of position and orientation errors (Eq. 5.4's w₁, w₂), with optional
/// per-axis factors: the residual's x, y, z position rows are weighted w₁·aₓ, w₁·a_y,
/// w₁·a_z (axes of the measurement frame) and its rotation-vector rows w₂·bₓ, … —
/// `--sigma-pos σx,σy,σz` gives w₁ = 1/σ̄ (σ̄ their geometric mean) and a = σ̄/σ, so the
/// rows are weighted 1/σₓ, 1/σ_y, 1/σ_z. The GA's fitness (Eq. 5.3–5.4) uses the
/// factors on the position error, ‖a ∘ Δp‖, and w₂ alone on the spectral norm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// w₁, per metre.
    pub position: f64,
    /// w₂, per radian.
    pub orientation: f64,
    /// Per-axis factors of w₁ (ones: isotropic).
    pub position_axes: Vector3<f64>,
    /// Per-axis factors of w₂ (ones: isotropic).
    pub orientation_axes: Vector3<f64>,
}

impl Weights {
    /// Isotropic weights w₁, w₂.
    pub fn new(position: f64, orientation: f64) -> Self {
        Weights {
            position,
            orientation,
            position_axes: Vector3::repeat(1.0),
            orientation_axes: Vector3::repeat(1.0),
        }
    }

    /// Whether some axis is weighted differently from another.
    pub fn is_anisotropic(&self) -> bool {
        let uneven = |a: &Vector3<f64>| a.iter().any(|&v| v != a.x);
        uneven(&self.position_axes) || uneven(&self.orientation_axes)
    }
}

impl Default for Weights {
    /// w₁ = w₂ = 1, as in the thesis's GA panel (Fig. 6.8).
    fn default() -> Self {
        Weights::new(1.0, 1.0)
    }
}

/// The six-parameter sensitivity kernel shared by the residual Jacobian and the
/// thesis's linear model (`linear_model.rs`): the first-order effect of one error
/// parameter of a frame on the chain (Lin 2008, Eq. 4.3b). A translation error moves
/// every point after the frame by `translation`; a rotation error turns them about the
/// world axis `rotation` through `pivot`, so a point P moves by
/// `translation + rotation × (P − pivot)` and the tip turns by `rotation`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sensitivity {
    translation: Vector3<f64>,
    pub(crate) rotation: Vector3<f64>,
    pivot: Vector3<f64>,
}

impl Sensitivity {
    /// A translation error along the world direction `axis` (a column of the frame's
    /// rotation for Δx, Δy, Δz of a link; a unit vector for the base).
    pub(crate) fn translation(axis: Vector3<f64>) -> Self {
        Sensitivity {
            translation: axis,
            rotation: Vector3::zeros(),
            pivot: Vector3::zeros(),
        }
    }

    /// A rotation error about the world axis `axis` (the frame's rate axis of Δp, Δr
    /// or Δs, Eq. 4.25) through the frame's origin `pivot`.
    pub(crate) fn rotation(axis: Vector3<f64>, pivot: Vector3<f64>) -> Self {
        Sensitivity {
            translation: Vector3::zeros(),
            rotation: axis,
            pivot,
        }
    }

    /// The first-order motion of the point `p` (world) per unit of the parameter.
    pub(crate) fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.translation + self.rotation.cross(&(p - self.pivot))
    }
}

/// Where a free parameter acts (see [`CalibrationProblem::slots`]).
#[derive(Debug, Clone, Copy)]
enum Slot {
    /// Base position component c.
    BaseTranslation(usize),
    /// A base PRY angle: its column of Φ(θ_base).
    BaseRotation(Vector3<f64>),
    /// Body-vector component c of the module at this link.
    LinkTranslation(usize, usize),
    /// A static PRY angle of the module at this link: its column of Φ(θ_s).
    LinkRotation(usize, Vector3<f64>),
    /// The compliance of the joint at this link.
    Compliance(usize),
}

/// The calibration problem: a robot model to correct, which parameters are free,
/// and the measurements.
#[derive(Debug, Clone)]
pub struct CalibrationProblem {
    robot: Robot,
    layout: ParameterLayout,
    dataset: Dataset,
    weights: Weights,
    rows_per_measurement: usize,
    /// The chain of `robot` (x = 0), corrected per evaluation by [`Chain::corrected`].
    nominal: Chain,
    /// The joint motions of every measurement (x changes the chain, never q), and
    /// its gravity loads when the model is compliant.
    motions: Vec<MeasurementMotions>,
    /// The gravity field and payload of the compliance model.
    gravity: Gravity,
    /// Whether the model deflects (a compliance free or non-zero): then the motions
    /// are those of q + C(x)·τ, made at every evaluation.
    compliant: bool,
}

/// The joint motions of one measurement's configurations ([`Chain::motions`]): the
/// trigonometry of its joint values, done once instead of at every evaluation; and,
/// for a compliant model, the gravity loads τ at each configuration.
#[derive(Debug, Clone)]
struct MeasurementMotions {
    /// At q.
    a: Vec<JointMotion>,
    /// At the second configuration q_b of a paired measurement (empty otherwise).
    b: Vec<JointMotion>,
    /// Gravity loads at q (one per joint variable; empty when the model is rigid).
    load_a: Vec<f64>,
    /// Gravity loads at q_b (paired measurements of a compliant model).
    load_b: Vec<f64>,
}

impl MeasurementMotions {
    /// The motions at `m`'s joint values, with the loads on `chain` under `gravity`
    /// when `gravity` is given (a compliant model).
    fn of(chain: &Chain, m: &Measurement, gravity: Option<&Gravity>) -> Self {
        let q_b = m.observation.second_configuration();
        let loads = |q: &[f64]| gravity.map_or_else(Vec::new, |g| gravity_torques(chain, q, g));
        MeasurementMotions {
            a: chain.motions(&m.q),
            b: q_b.map_or_else(Vec::new, |q| chain.motions(q)),
            load_a: loads(&m.q),
            load_b: q_b.map_or_else(Vec::new, loads),
        }
    }

    /// The motions of a compliant `chain` (corrected) at the deflected joint values of `m`.
    fn deflected(&self, chain: &Chain, m: &Measurement) -> Self {
        MeasurementMotions {
            a: chain.motions(&deflect(chain, &m.q, &self.load_a)),
            b: m.observation
                .second_configuration()
                .map_or_else(Vec::new, |q_b| chain.motions(&deflect(chain, q_b, &self.load_b))),
            load_a: self.load_a.clone(),
            load_b: self.load_b.clone(),
        }
    }
}

impl CalibrationProblem {
    /// The problem of correcting `robot` with the free parameters of `layout` from
    /// `dataset`. Fails when the data do not fit the robot (joint counts, a
    /// three-point set without `[target]`, no data).
    pub fn new(
        robot: Robot,
        layout: ParameterLayout,
        dataset: Dataset,
        weights: Weights,
    ) -> Result<Self, String> {
        if layout.modules() != robot.modules.len() {
            return Err(format!(
                "parameter layout is for {} modules, the robot has {}",
                layout.modules(),
                robot.modules.len()
            ));
        }
        if dataset.measurements.is_empty() {
            return Err(format!("{}: no measurements", dataset.name));
        }
        let k = robot.num_joint_variables();
        for m in &dataset.measurements {
            let second = m.observation.second_configuration().map_or(k, <[f64]>::len);
            if m.q.len() != k || second != k {
                return Err(format!(
                    "{}: line {}: {} joint values, the robot has {k}",
                    dataset.name,
                    m.line,
                    m.q.len()
                ));
            }
        }
        if dataset.kind == MeasurementKind::ThreePoint && robot.target.is_none() {
            return Err(format!(
                "{}: three-point measurements need a [target] in the robot file",
                dataset.name
            ));
        }
        let axes_ok = |a: &Vector3<f64>| a.iter().all(|v| v.is_finite() && *v > 0.0);
        if !(axes_ok(&weights.position_axes) && axes_ok(&weights.orientation_axes)) {
            return Err("per-axis weight factors must be finite and > 0".into());
        }
        if weights.is_anisotropic() && dataset.kind.is_paired() {
            return Err(format!(
                "{}: per-axis σ applies to positions, poses and three-point data, not to {}",
                dataset.name,
                if dataset.kind == MeasurementKind::Distance {
                    "distances"
                } else {
                    "relative poses"
                }
            ));
        }
        if !(weights.position.is_finite() && weights.orientation.is_finite())
            || weights.position < 0.0
            || weights.orientation < 0.0
        {
            return Err("weights must be finite and non-negative".into());
        }
        let rows_per_measurement = match dataset.kind {
            MeasurementKind::Position => 3,
            MeasurementKind::Pose | MeasurementKind::RelativePose => 6,
            MeasurementKind::ThreePoint => 9,
            MeasurementKind::Distance => 1,
        };
        let nominal = Chain::new(&robot);
        let problem = CalibrationProblem {
            motions: Vec::new(),
            compliant: layout.has_compliance() || robot.is_compliant(),
            gravity: Gravity::default(),
            nominal,
            robot,
            layout,
            dataset,
            weights,
            rows_per_measurement,
        };
        Ok(problem.with_gravity(Gravity::default()))
    }

    /// The problem with the compliance model's gravity field and payload `gravity`
    /// (the default: g along −z of the base, no payload). The loads are computed here,
    /// once, when the model is compliant.
    pub fn with_gravity(mut self, gravity: Gravity) -> Self {
        let loads = self.compliant.then_some(&gravity);
        self.motions = self
            .dataset
            .measurements
            .iter()
            .map(|m| MeasurementMotions::of(&self.nominal, m, loads))
            .collect();
        self.gravity = gravity;
        self
    }

    /// The gravity field and payload of the compliance model.
    pub fn gravity(&self) -> &Gravity {
        &self.gravity
    }

    /// The motions of measurement `m` for the corrected `chain`: the cached ones of a
    /// rigid model, those at the deflected joint values of a compliant one.
    fn motions_of<'a>(
        &self,
        chain: &Chain,
        m: &Measurement,
        cached: &'a MeasurementMotions,
    ) -> std::borrow::Cow<'a, MeasurementMotions> {
        if self.compliant {
            std::borrow::Cow::Owned(cached.deflected(chain, m))
        } else {
            std::borrow::Cow::Borrowed(cached)
        }
    }

    /// The model being corrected (x = 0).
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The free parameters.
    pub fn layout(&self) -> &ParameterLayout {
        &self.layout
    }

    /// The measurements.
    pub fn dataset(&self) -> &Dataset {
        &self.dataset
    }

    /// The weights.
    pub fn weights(&self) -> Weights {
        self.weights
    }

    /// Residual rows per measurement.
    pub fn rows_per_measurement(&self) -> usize {
        self.rows_per_measurement
    }

    /// The robot corrected by x (Eq. 4.28–4.29).
    pub fn corrected_robot(&self, x: &Vector) -> Robot {
        self.layout.errors(x).apply(&self.robot)
    }

    fn check(&self, x: &Vector) -> Result<(), ProblemError> {
        if x.len() != self.layout.len() {
            return Err(ProblemError::Dimension {
                expected: self.layout.len(),
                got: x.len(),
            });
        }
        Ok(())
    }

    /// The chain of [`Self::corrected_robot`], made without cloning the robot.
    fn chain(&self, x: &Vector) -> Chain {
        self.nominal.corrected(&self.layout.errors(x))
    }

    /// Where each free parameter acts on `chain`: computed once per Jacobian, not per
    /// measurement (the PRY rate matrices Φ, Eq. 4.25, and the link of each module).
    fn slots(&self, chain: &Chain) -> Vec<Slot> {
        let mut link_of = vec![0; chain.links.len()];
        for (link, l) in chain.links.iter().enumerate() {
            link_of[l.module] = link;
        }
        (0..self.layout.len())
            .map(|k| match self.layout.slot(k) {
                (None, c) if c < 3 => Slot::BaseTranslation(c),
                (None, c) => Slot::BaseRotation(pry_rate_matrix(&chain.base_pry).column(c - 3).into()),
                (Some(m), 6) => Slot::Compliance(link_of[m]),
                (Some(m), c) if c < 3 => Slot::LinkTranslation(link_of[m], c),
                (Some(m), c) => {
                    let link = link_of[m];
                    Slot::LinkRotation(link, pry_rate_matrix(&chain.links[link].pry).column(c - 3).into())
                }
            })
            .collect()
    }

    fn target(&self) -> [Vector3<f64>; 3] {
        self.robot
            .target
            .as_ref()
            .map(|t: &Target| t.points)
            .unwrap_or([Vector3::zeros(); 3])
    }

    /// The weight of measurement m's position rows: 1/σ of its row when the file gave
    /// one (`--weight-column`, in metres), else w₁ (Eq. 5.4).
    fn position_weight(&self, m: &Measurement) -> f64 {
        m.sigma.map_or(self.weights.position, |sigma| 1.0 / sigma)
    }

    /// The weights of measurement m's x, y, z position rows: its
    /// [`Self::position_weight`] times the per-axis factors.
    fn position_weights(&self, m: &Measurement) -> Vector3<f64> {
        self.weights.position_axes * self.position_weight(m)
    }

    /// The weights of the three rotation-vector rows: w₂ times the per-axis factors.
    fn orientation_weights(&self) -> Vector3<f64> {
        self.weights.orientation_axes * self.weights.orientation
    }

    /// Residual rows of one measurement, written into `out`.
    fn measurement_residual(
        &self,
        chain: &Chain,
        m: &Measurement,
        motions: &MeasurementMotions,
        out: &mut [f64],
    ) {
        let w1 = self.position_weights(m);
        let w2 = self.orientation_weights();
        let tip = chain.tip_with_motions(&motions.a);
        match &m.observation {
            Observation::Position(p) => write3(out, 0, &(tip.position - p).component_mul(&w1)),
            Observation::Pose { position, rotation } => {
                write3(out, 0, &(tip.position - position).component_mul(&w1));
                write3(
                    out,
                    3,
                    &log_so3(&(tip.rotation * rotation.transpose())).component_mul(&w2),
                );
            }
            Observation::ThreePoint(points) => {
                for (k, t) in self.target().iter().enumerate() {
                    write3(
                        out,
                        3 * k,
                        &(tip.position + tip.rotation * t - points[k]).component_mul(&w1),
                    );
                }
            }
            Observation::Distance { distance, .. } => {
                let b = chain.tip_with_motions(&motions.b);
                // Distances are isotropic (checked in `new`): every factor is 1.
                out[0] = w1.x * ((tip.position - b.position).norm() - distance);
            }
            Observation::RelativePose {
                position, rotation, ..
            } => {
                let b = chain.tip_with_motions(&motions.b);
                // Relative poses are isotropic (checked in `new`): w1 = w₁·(1, 1, 1).
                let relative = b.in_frame_of(&tip);
                write3(out, 0, &((relative.position - position) * w1.x));
                write3(
                    out,
                    3,
                    &(log_so3(&(relative.rotation * rotation.transpose())) * w2.x),
                );
            }
        }
    }

    /// The sensitivities of all free parameters (their [`Self::slots`]) at joint values q
    /// (given by their `motions`), with the gravity `loads` at q for the compliances.
    fn sensitivities(
        &self,
        chain: &Chain,
        slots: &[Slot],
        (motions, loads): (&[JointMotion], &[f64]),
        frames: &mut Vec<LinkFrame>,
        out: &mut Vec<Sensitivity>,
    ) -> Pose {
        let tip = chain.tip_with_frames_and_motions(motions, frames);
        out.clear();
        // Each built whole rather than zeroed and then patched field by field, which
        // stalls on store forwarding when it is copied (Jacobian 17 → 11 µs, MRR-1).
        out.extend(slots.iter().map(|slot| match *slot {
            Slot::BaseTranslation(c) => Sensitivity::translation(Vector3::ith(c, 1.0)),
            Slot::BaseRotation(axis) => Sensitivity::rotation(axis, chain.base_position),
            Slot::LinkTranslation(link, c) => {
                Sensitivity::translation(frames[link].rotation.column(c).into())
            }
            Slot::LinkRotation(link, axis) => {
                Sensitivity::rotation(frames[link].parent_rotation * axis, frames[link].origin)
            }
            Slot::Compliance(link) => {
                // ∂FK/∂c_j = τ_j ∂FK/∂q_j: the joint's own motion, scaled by its load.
                let l = &chain.links[link];
                let axis: Vector3<f64> = frames[link].rotation.column(2) * loads[l.q_offset];
                match l.joint {
                    JointType::Prismatic => Sensitivity::translation(axis),
                    _ => Sensitivity::rotation(axis, frames[link].origin),
                }
            }
        }));
        tip
    }
}

fn write3(out: &mut [f64], at: usize, v: &Vector3<f64>) {
    out[at] = v.x;
    out[at + 1] = v.y;
    out[at + 2] = v.z;
}

impl Residuals for CalibrationProblem {
    fn num_params(&self) -> usize {
        self.layout.len()
    }

    fn num_residuals(&self) -> usize {
        self.rows_per_measurement * self.dataset.measurements.len()
    }

    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        self.check(x)?;
        let chain = self.chain(x);
        let rows = self.rows_per_measurement;
        let mut r = Vector::zeros(self.num_residuals());
        for (i, (m, motions)) in self.dataset.measurements.iter().zip(&self.motions).enumerate() {
            self.measurement_residual(
                &chain,
                m,
                &self.motions_of(&chain, m, motions),
                &mut r.as_mut_slice()[i * rows..(i + 1) * rows],
            );
        }
        Ok(r)
    }

    fn parameters(&self) -> Vec<ParameterInfo> {
        self.layout.parameters()
    }
}

/// Entries (rows × parameters) of a Jacobian from which its measurements' blocks are
/// computed on rayon's threads. Below it (MRR-1 from 50 poses: 300 × 18 = 5 400) the
/// threads cost more than they save; above it (72 parameters × 500 poses: 216 000)
/// the blocks are independent and the speed-up is about the number of cores. Each
/// block is computed by the same code either way and written into its own rows, so
/// the Jacobian is bitwise the same (tested).
pub const PARALLEL_JACOBIAN: usize = 50_000;

/// Per-thread scratch of [`CalibrationProblem::jacobian_block`].
#[derive(Default)]
struct Scratch {
    frames: Vec<LinkFrame>,
    sens: Vec<Sensitivity>,
    sens_b: Vec<Sensitivity>,
}

impl CalibrationProblem {
    /// The Jacobian rows of one measurement (rows × n, column-major: entry (r, c) at
    /// `block[c·rows + r]`), into a zeroed `block`.
    fn jacobian_block(
        &self,
        chain: &Chain,
        slots: &[Slot],
        (m, motions): (&Measurement, &MeasurementMotions),
        scratch: &mut Scratch,
        block: &mut [f64],
    ) {
        let w1 = self.position_weights(m);
        let w2 = self.orientation_weights();
        let rows = self.rows_per_measurement;
        let mut set3 = |row: usize, column: usize, v: &Vector3<f64>| {
            let at = column * rows + row;
            block[at] = v.x;
            block[at + 1] = v.y;
            block[at + 2] = v.z;
        };
        let Scratch { frames, sens, sens_b } = scratch;
        let motions = self.motions_of(chain, m, motions);
        let tip = self.sensitivities(chain, slots, (&motions.a, &motions.load_a), frames, sens);
        match &m.observation {
            Observation::Position(_) => {
                for (column, s) in sens.iter().enumerate() {
                    set3(0, column, &s.point(&tip.position).component_mul(&w1));
                }
            }
            Observation::Pose { rotation, .. } => {
                let jinv: Matrix3<f64> =
                    left_jacobian_inverse(&log_so3(&(tip.rotation * rotation.transpose())));
                for (column, s) in sens.iter().enumerate() {
                    set3(0, column, &s.point(&tip.position).component_mul(&w1));
                    set3(3, column, &(jinv * s.rotation).component_mul(&w2));
                }
            }
            Observation::ThreePoint(_) => {
                for (k, t) in self.target().iter().enumerate() {
                    let p = tip.position + tip.rotation * t;
                    for (column, s) in sens.iter().enumerate() {
                        set3(3 * k, column, &s.point(&p).component_mul(&w1));
                    }
                }
            }
            Observation::Distance { .. } => {
                let tip_b = self.sensitivities(chain, slots, (&motions.b, &motions.load_b), frames, sens_b);
                let d = tip.position - tip_b.position;
                let n = d.norm();
                let u = if n > 0.0 { d / n } else { Vector3::zeros() };
                for (column, (a, b)) in sens.iter().zip(sens_b.iter()).enumerate() {
                    block[column * rows] = w1.x * u.dot(&(a.point(&tip.position) - b.point(&tip_b.position)));
                }
            }
            Observation::RelativePose { rotation, .. } => {
                let tip_b = self.sensitivities(chain, slots, (&motions.b, &motions.load_b), frames, sens_b);
                let relative = tip_b.in_frame_of(&tip);
                let jinv: Matrix3<f64> =
                    left_jacobian_inverse(&log_so3(&(relative.rotation * rotation.transpose())));
                let r_t = tip.rotation.transpose();
                let d = tip_b.position - tip.position;
                for (column, (a, b)) in sens.iter().zip(sens_b.iter()).enumerate() {
                    let moved = a.point(&tip.position);
                    let dp = r_t * (b.point(&tip_b.position) - moved - a.rotation.cross(&d));
                    set3(0, column, &(dp * w1.x));
                    set3(3, column, &(jinv * (r_t * (b.rotation - a.rotation)) * w2.x));
                }
            }
        }
    }

    /// The Jacobian, its measurements' blocks on rayon's threads when `parallel`.
    fn jacobian_with(&self, x: &Vector, parallel: bool) -> Result<Matrix, ProblemError> {
        self.check(x)?;
        let chain = self.chain(x);
        let slots = self.slots(&chain);
        let (rows, n) = (self.rows_per_measurement, self.layout.len());
        let mut blocks = vec![0.0; self.num_residuals() * n];
        let measurements = self.dataset.measurements.iter().zip(&self.motions);
        let size = (rows * n).max(1);
        if parallel {
            use rayon::prelude::*;
            blocks
                .par_chunks_mut(size)
                .zip(self.dataset.measurements.par_iter().zip(self.motions.par_iter()))
                .for_each_init(Scratch::default, |scratch, (block, measurement)| {
                    self.jacobian_block(&chain, &slots, measurement, scratch, block)
                });
        } else {
            let mut scratch = Scratch::default();
            for (block, measurement) in blocks.chunks_mut(size).zip(measurements) {
                self.jacobian_block(&chain, &slots, measurement, &mut scratch, block);
            }
        }
        let mut jac = Matrix::zeros(self.num_residuals(), n);
        for (i, block) in blocks.chunks(size).enumerate() {
            for (c, values) in block.chunks(rows.max(1)).enumerate() {
                jac.column_mut(c).rows_mut(i * rows, rows).copy_from_slice(values);
            }
        }
        Ok(jac)
    }
}

impl Jacobian for CalibrationProblem {
    /// The calibration Jacobian, one block of rows per measurement, computed in parallel
    /// when it has at least [`PARALLEL_JACOBIAN`] entries.
    fn jacobian(&self, x: &Vector) -> Result<Matrix, ProblemError> {
        let parallel = self.num_residuals() * self.layout.len() >= PARALLEL_JACOBIAN;
        self.jacobian_with(x, parallel)
    }
}

impl Merit for CalibrationProblem {
    /// The thesis's fitness, Eq. 5.3–5.4.
    fn merit(&self, x: &Vector) -> Result<f64, ProblemError> {
        self.check(x)?;
        let chain = self.chain(x);
        let w2 = self.weights.orientation;
        let target = self.target();
        let mut total = 0.0;
        for (m, motions) in self.dataset.measurements.iter().zip(&self.motions) {
            let w1 = self.position_weights(m);
            let motions = self.motions_of(&chain, m, motions);
            let tip = chain.tip_with_motions(&motions.a);
            total += match &m.observation {
                Observation::Position(p) => (tip.position - p).component_mul(&w1).norm(),
                Observation::Pose { position, rotation } => {
                    (tip.position - position).component_mul(&w1).norm()
                        + w2 * rotation_difference_spectral_norm(&tip.rotation, rotation)
                }
                Observation::ThreePoint(points) => {
                    target
                        .iter()
                        .zip(points)
                        .map(|(t, p)| (tip.position + tip.rotation * t - p).component_mul(&w1).norm())
                        .sum::<f64>()
                        / 3.0
                }
                Observation::Distance { distance, .. } => {
                    w1.x * ((tip.position - chain.tip_with_motions(&motions.b).position).norm() - distance)
                        .abs()
                }
                Observation::RelativePose {
                    position, rotation, ..
                } => {
                    let relative = chain.tip_with_motions(&motions.b).in_frame_of(&tip);
                    w1.x * (relative.position - position).norm()
                        + w2 * rotation_difference_spectral_norm(&relative.rotation, rotation)
                }
            };
        }
        Ok(total)
    }
}

impl Blocks for CalibrationProblem {
    /// One block per measurement.
    fn num_blocks(&self) -> usize {
        self.dataset.measurements.len()
    }

    fn restrict(&self, blocks: &[usize]) -> Self {
        let mut out = self.clone();
        out.dataset.measurements = blocks
            .iter()
            .map(|&i| self.dataset.measurements[i].clone())
            .collect();
        out.motions = blocks.iter().map(|&i| self.motions[i].clone()).collect();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;
    use crate::simulate::{simulate, Noise, SimulationSpec};

    /// The parallel Jacobian is the sequential one, bit for bit, for every kind of
    /// measurement, and agrees with central differences of the residuals.
    #[test]
    fn parallel_jacobian_is_bitwise_the_sequential_one() {
        let robot = builtin::arm6();
        for kind in [
            MeasurementKind::Position,
            MeasurementKind::Pose,
            MeasurementKind::ThreePoint,
            MeasurementKind::Distance,
            MeasurementKind::RelativePose,
        ] {
            let spec = SimulationSpec {
                kind,
                poses: 40,
                validation_poses: 0,
                error_sigma: 0.003,
                base_errors: true,
                noise: Noise::default(),
                seed: 5,
            };
            let data = simulate(&robot, None, &spec).expect("simulates").data;
            let layout = ParameterLayout::new(6, true, &[]).expect("layout");
            let problem =
                CalibrationProblem::new(robot.clone(), layout, data, Weights::default()).expect("problem");
            let x = Vector::from_fn(problem.num_params(), |i, _| 1e-3 * (i as f64 - 20.0));
            let sequential = problem.jacobian_with(&x, false).expect("evaluates");
            let parallel = problem.jacobian_with(&x, true).expect("evaluates");
            assert_eq!(sequential.as_slice(), parallel.as_slice(), "{kind:?}");
            assert!(sequential.amax() > 0.0);
            let h = 1e-6;
            for c in [0, 7, 20, 41] {
                let mut up = x.clone();
                let mut down = x.clone();
                up[c] += h;
                down[c] -= h;
                let fd = (problem.residuals(&up).expect("evaluates")
                    - problem.residuals(&down).expect("evaluates"))
                    / (2.0 * h);
                assert!((fd - sequential.column(c)).amax() < 1e-6, "{kind:?} column {c}");
            }
        }
    }

    /// The cached joint motions follow the measurements through `restrict`: a
    /// restricted problem's residuals are the full problem's rows of those blocks.
    #[test]
    fn restricted_problem_evaluates_its_own_measurements() {
        let robot = builtin::mrr1();
        for kind in [
            MeasurementKind::Pose,
            MeasurementKind::Distance,
            MeasurementKind::RelativePose,
        ] {
            let spec = SimulationSpec {
                kind,
                poses: 6,
                validation_poses: 0,
                error_sigma: 0.003,
                base_errors: false,
                noise: Noise::default(),
                seed: 3,
            };
            let data = simulate(&robot, None, &spec).expect("simulates").data;
            let layout = ParameterLayout::new(3, false, &[]).expect("layout");
            let full =
                CalibrationProblem::new(robot.clone(), layout, data, Weights::default()).expect("problem");
            let x = Vector::from_fn(full.num_params(), |i, _| 1e-3 * (i as f64 - 7.0));
            let rows = full.rows_per_measurement();
            let r = full.residuals(&x).expect("evaluates");
            let part = full.restrict(&[4, 1]);
            let rp = part.residuals(&x).expect("evaluates");
            for (k, block) in [4, 1].into_iter().enumerate() {
                assert_eq!(rp.rows(k * rows, rows), r.rows(block * rows, rows));
            }
            let j = full.jacobian(&x).expect("evaluates");
            let jp = part.jacobian(&x).expect("evaluates");
            assert_eq!(jp.rows(0, rows), j.rows(4 * rows, rows));
            let single = full.restrict(&[1]);
            let expected = CalibrationProblem::new(
                robot.clone(),
                full.layout().clone(),
                Dataset {
                    measurements: vec![full.dataset().measurements[1].clone()],
                    ..full.dataset().clone()
                },
                Weights::default(),
            )
            .expect("problem");
            assert_eq!(single.merit(&x), expected.merit(&x));
        }
    }
}
