//! The robot's linearised model for back end `linear` (thesis ch. 4, Fig. 4.1).
//!
//! [`RobotLinearModel`] is the conventional calibration's model: it owns the chain's
//! static body vectors b_s and static rotation *matrices* R_s (and the base's), starts
//! from the problem's robot corrected by x0, and is changed only by the identified
//! corrections Δg (Eq. 4.28–4.30). Its variant is a [`LinearConfig`] (Table 4.1).
//!
//! # Pose error ΔX = measured − model (Eq. 4.7)
//! Per measurement, weighted as in the calibration residual (w₁ on position rows, w₂
//! on orientation rows, Eq. 5.4):
//! - Δp = p_m − p_n (position rows, [`RowKind::Position`]);
//! - full pose only, Δβ ([`RowKind::Orientation`]) by the configured
//!   [`ErrorCalculation`]: `Differential`, Δβ = vect(R_m R_nᵀ − I) (Eq. 4.15b, 4.20);
//!   `AngleInversion`, Δβ = Φ(θ_n)(θ_m − θ_n) (Eq. 4.23–4.25) with θ from the
//!   arc-cosine inversion of Eq. 4.22 ([`PryInverse::ArcCos`]), valid only for
//!   0 ≤ θy ≤ 90°, 0 ≤ θx, θz ≤ 180°: outside it Δθ is not the orientation error
//!   (the quadrant sensitivity of §3.1.3), and the diagnostic
//!   `pry-inversion-mismatches` counts the measurements where that happened.
//!
//! [`ErrorModel::Position`] keeps the position rows only (Eq. 4.5–4.6), also on pose
//! data. Other data: three-point data gives nine position rows (the sphere centres
//! p_n + R_n t_k against the measured ones) under the position model, and under the
//! full-pose model the measured pose of Eq. 3.50–3.53, R_m = D_f D_o⁻¹ with
//! p_m the mean of m_k − R_m t_k (our choice: the thesis does not say how p_m is
//! formed); distance data (§7.4) gives one row ([`RowKind::Other`]), d_m − ‖p_a − p_b‖,
//! under the position model; relative-pose data (§7.4, the second Eq. 7.12) give the
//! relative position d − R_aᵀ(p_b − p_a) and, under the full-pose model, Δβ of the
//! measured R_P against the model's R_aᵀR_b, by the same error calculation, with
//! Jacobian rows R_aᵀ(δp_b − δp_a − ω_a × (p_b − p_a)) and R_aᵀ(ω_b − ω_a). The full-pose model on data without orientation
//! (position or distance) cannot be built: a [`ProblemError`] (a `Setup` error of the
//! back end).
//!
//! # Error-mapping matrix J (Eq. 4.3a–c)
//! Columns for the free parameters of the layout only. For module i with frame data
//! of the *current state* (Rᵢ₋₁ before the module, pᵢ₋₁ its joint, Rᵢ after the
//! joint, b_s,i expressed in Rᵢ): Δx, Δy, Δz move every later point by the axes of
//! Rᵢ, the thesis's Xᵢ, Yᵢ, Zᵢ; Δp, Δr, Δs turn everything after the joint about pᵢ₋₁
//! by ωᵢ,c, moving a point P by ωᵢ,c × (P − pᵢ₋₁) (the thesis's Xᵢ × Pᵢⁿ⁺¹, Eq. 4.3c)
//! and the tip by ωᵢ,c (orientation rows). The axes ω are those the configured
//! compensation turns about, so that J is the derivative of the model along the
//! corrections the iteration applies:
//! - [`Compensation::SkewUpdate`] (Eq. 4.30): R_s(I + δ̃) turns about the frame axes
//!   after the static rotation, ωᵢ,c = Rᵢ₋₁ R_s,i e_c — the thesis's form, small
//!   rotations about the frame axes; once R_s is not orthogonal these axes are not
//!   orthonormal either (the ill-conditioning the thesis warns of);
//! - [`Compensation::AngleUpdate`] (Eq. 4.29): R_pry(θ_s + Δθ) turns by
//!   ωᵢ,c = Rᵢ₋₁ Φ(θ_s,i) e_c (Eq. 4.25), the exact derivative of the PRY
//!   parametrisation (as in the calibration residual's Jacobian).
//!
//! With θ_s = 0 (MRR-1's first two modules) the two coincide. The orientation rows
//! are ω itself, for both error calculations: the derivative of Δβ at ΔX = 0; the
//! exact residual Jacobian's inverse left Jacobian of SO(3) is not part of Eq. 4.3.
//! The base's parameters (when free) are handled alike, with Rᵢ₋₁ = I, pivot p₀, and
//! translations along the world axes.
//!
//! # Compensation (Eq. 4.28–4.30) and the parameter vector
//! b_s ← b_s + Δb (Eq. 4.28); the orientation by the configured [`Compensation`]:
//! `AngleUpdate`, θ_s ← θ_s + Δθ, R_s = R_pry(θ_s) (Eq. 4.29, θ_s kept as state);
//! `SkewUpdate`, R_s ← R_s(I + δ̃), δ̃ of Eq. 4.30b from the free Δp, Δr, Δs (fixed
//! ones zero), with no re-orthonormalisation (what the thesis found to lose
//! orthogonality). [`LinearModel::parameters`] is the state as the generic problem's
//! x, what a calibrated robot file (which holds PRY angles only) would contain: the
//! body vectors minus nominal, and the PRY angles minus nominal — for `AngleUpdate`
//! exactly θ_s − θ_nominal (x0 plus every Δθ), for `SkewUpdate` the angles read back
//! from R_s by Eq. 3.19 with θy from Eq. 3.21 ([`PryInverse::Atan2PositiveRoot`]),
//! taking of the two PRY solutions (θ and (θx + π, π − θy, θz + π)) the one nearest
//! the previous angles, each wrapped to within π of them (so that a nominal
//! θy = 180° reads back as 180° + ε, not as −ε with θx, θz turned by π). The
//! framework's cost at x is therefore honest about the calibrated robot file; the
//! model's own ΔX may be smaller when R_s is not a rotation.
//!
//! Diagnostics: `orthogonality-loss`, the largest ‖R_sᵀR_s − I‖ (Frobenius) over
//! the modules' and the base's static rotations, and, with `AngleInversion`,
//! `pry-inversion-mismatches`, the number of measurements at the last linearisation
//! where R_pry(θ) of Eq. 4.22 differs from the inverted matrix (model's or measured)
//! by more than [`INVERSION_MISMATCH`] (Frobenius).

use crate::calibration::{CalibrationProblem, Sensitivity};
use crate::kinematics::{Chain, LinkFrame, Pose};
use crate::measurement::Observation;
use crate::rotation::{
    orthogonality_loss, pry_from_matrix, pry_matrix, pry_rate_matrix, skew, vect, PryInverse,
};
use mrrcal_solvers::linear::{
    Compensation, ErrorCalculation, ErrorModel, LinearConfig, LinearModel, LinearModelSource, Linearization,
    RowKind,
};
use mrrcal_solvers::problem::{Matrix, ProblemError, Vector};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// ‖R_pry(θ) − R‖ (Frobenius) above which an Eq. 4.22 inversion θ of R counts as a
/// mismatch in the diagnostic `pry-inversion-mismatches`.
pub const INVERSION_MISMATCH: f64 = 1e-6;

impl LinearModelSource for CalibrationProblem {
    type Model<'a> = RobotLinearModel<'a>;

    fn linear_model<'a>(
        &'a self,
        x0: &Vector,
        config: LinearConfig,
    ) -> Result<RobotLinearModel<'a>, ProblemError> {
        RobotLinearModel::new(self, x0, config)
    }
}

/// Which group of static parameters a free parameter belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    /// The base (p₀, R₀).
    Base,
    /// The link at this chain index.
    Link(usize),
}

/// A free parameter: its group and component (0–2 body vector, 3–5 rotation).
#[derive(Debug, Clone, Copy)]
struct Slot {
    group: Group,
    component: usize,
}

/// What one measurement supplies to ΔX.
#[derive(Debug, Clone)]
enum Measured<'a> {
    /// Tip position p_m: three position rows.
    Position(Vector3<f64>),
    /// Tip pose (p_m, R_m) with θ_m = Eq. 4.22 of R_m: three position and three
    /// orientation rows.
    Pose {
        position: Vector3<f64>,
        rotation: Matrix3<f64>,
        angles: Vector3<f64>,
    },
    /// Three sphere centres: nine position rows.
    Points([Vector3<f64>; 3]),
    /// A second joint reading and the distance between the two tips: one row.
    Distance { q_b: &'a [f64], distance: f64 },
    /// A second joint reading and the pose of its tip in the first tip's frame:
    /// three relative-position rows, and under the full-pose model the measured
    /// rotation R_P with its Eq. 4.22 angles for three orientation rows.
    RelativePose {
        q_b: &'a [f64],
        position: Vector3<f64>,
        rotation: Option<(Matrix3<f64>, Vector3<f64>)>,
    },
}

/// The rows of a pose: three of position, then three of orientation.
const POSE_ROWS: [RowKind; 6] = [
    RowKind::Position,
    RowKind::Position,
    RowKind::Position,
    RowKind::Orientation,
    RowKind::Orientation,
    RowKind::Orientation,
];

impl Measured<'_> {
    fn row_kinds(&self) -> &'static [RowKind] {
        use RowKind::{Other, Position};
        match self {
            Measured::Position(_) => &[Position; 3],
            Measured::Pose { .. } => &POSE_ROWS,
            Measured::Points(_) => &[Position; 9],
            Measured::Distance { .. } => &[Other],
            Measured::RelativePose { rotation: None, .. } => &[Position; 3],
            Measured::RelativePose {
                rotation: Some(_), ..
            } => &POSE_ROWS,
        }
    }
}

/// One measurement: joint values, what it supplies, and its first row in ΔX.
#[derive(Debug, Clone)]
struct Row<'a> {
    q: &'a [f64],
    measured: Measured<'a>,
    offset: usize,
}

/// The linearised model of thesis ch. 4 for a [`CalibrationProblem`]: the chain's
/// static body vectors and rotation matrices, linearised by Eq. 4.1–4.25 and
/// compensated by Eq. 4.28–4.30 (see the module docs).
#[derive(Debug, Clone)]
pub struct RobotLinearModel<'a> {
    problem: &'a CalibrationProblem,
    config: LinearConfig,
    /// The problem's robot (x = 0), for reading angles back as x.
    nominal: Chain,
    /// The current state: body vectors, static rotation matrices (and their PRY angles).
    chain: Chain,
    /// The state as the generic problem's x (see [`LinearModel::parameters`]).
    x: Vector,
    slots: Vec<Slot>,
    rows: Vec<Row<'a>>,
    row_kinds: Vec<RowKind>,
    /// Eq. 4.22 mismatches at the last linearisation.
    inversion_mismatches: usize,
}

impl<'a> RobotLinearModel<'a> {
    /// The model of `problem` started at its robot corrected by `x0`, in variant
    /// `config`. Fails when `x0` has the wrong length, when the full-pose error
    /// model is asked of data without orientation (position or distance data), or
    /// when three-point data cannot give a pose (no target, collinear target points),
    /// and for a model with joint compliance (free or in the robot): the thesis's
    /// method is geometric (ch. 4), and its corrections of the static rotations
    /// (Eq. 4.30) have no counterpart for a compliance.
    pub fn new(
        problem: &'a CalibrationProblem,
        x0: &Vector,
        config: LinearConfig,
    ) -> Result<Self, ProblemError> {
        let layout = problem.layout();
        if x0.len() != layout.len() {
            return Err(ProblemError::Dimension {
                expected: layout.len(),
                got: x0.len(),
            });
        }
        if problem.weights().is_anisotropic() {
            return Err(ProblemError::Evaluation(
                "the thesis's linear model weighs positions and rotations by w1, w2 alone: it cannot use per-axis σ; \
                 use lm or another back end"
                    .into(),
            ));
        }
        if layout.has_compliance() || problem.robot().is_compliant() {
            return Err(ProblemError::Evaluation(
                "the thesis's linear method (pseudo-inverse, ch. 4) is geometric: it cannot identify joint \
                 compliances or evaluate a compliant robot; use lm or another back end"
                    .into(),
            ));
        }
        let nominal = Chain::new(problem.robot());
        let chain = Chain::new(&problem.corrected_robot(x0));
        let link_of_module: Vec<usize> = {
            let mut index = vec![0; nominal.links.len()];
            for (j, link) in nominal.links.iter().enumerate() {
                index[link.module] = j;
            }
            index
        };
        let slots = (0..layout.len())
            .map(|k| {
                let (module, component) = layout.slot(k);
                let group = module.map_or(Group::Base, |m| Group::Link(link_of_module[m]));
                Slot { group, component }
            })
            .collect();
        let mut rows = Vec::with_capacity(problem.dataset().measurements.len());
        let mut row_kinds = Vec::new();
        for m in &problem.dataset().measurements {
            let measured = measured(problem, &m.observation, config.error_model).map_err(|reason| {
                ProblemError::Evaluation(format!("{}: line {}: {reason}", problem.dataset().name, m.line))
            })?;
            let offset = row_kinds.len();
            row_kinds.extend_from_slice(measured.row_kinds());
            rows.push(Row {
                q: &m.q,
                measured,
                offset,
            });
        }
        Ok(RobotLinearModel {
            problem,
            config,
            nominal,
            chain,
            x: x0.clone(),
            slots,
            rows,
            row_kinds,
            inversion_mismatches: 0,
        })
    }

    /// The world axes the configured compensation turns a static rotation about
    /// (columns: Δp, Δr, Δs), for a static rotation `r_s` with PRY angles `pry`
    /// after the rotation `parent`.
    fn rotation_axes(&self, parent: &Matrix3<f64>, r_s: &Matrix3<f64>, pry: &Vector3<f64>) -> Matrix3<f64> {
        match self.config.compensation {
            Compensation::SkewUpdate => parent * r_s,
            Compensation::AngleUpdate => parent * pry_rate_matrix(pry),
        }
    }

    /// The tip pose at `q` and the sensitivity of every free parameter (Eq. 4.3b).
    fn sensitivities(&self, q: &[f64], frames: &mut Vec<LinkFrame>, out: &mut Vec<Sensitivity>) -> Pose {
        let tip = self.chain.tip_with_frames(q, frames);
        out.clear();
        for slot in &self.slots {
            let c = slot.component;
            out.push(match slot.group {
                Group::Base if c < 3 => Sensitivity::translation(Vector3::ith(c, 1.0)),
                Group::Base => {
                    let axes = self.rotation_axes(
                        &Matrix3::identity(),
                        &self.chain.base_rotation,
                        &self.chain.base_pry,
                    );
                    Sensitivity::rotation(axes.column(c - 3).into(), self.chain.base_position)
                }
                Group::Link(j) if c < 3 => Sensitivity::translation(frames[j].rotation.column(c).into()),
                Group::Link(j) => {
                    let link = &self.chain.links[j];
                    let axes =
                        self.rotation_axes(&frames[j].parent_rotation, &link.static_rotation, &link.pry);
                    Sensitivity::rotation(axes.column(c - 3).into(), frames[j].origin)
                }
            });
        }
        tip
    }

    /// Δβ of measured rotation `r_m` (Eq. 4.22 angles `angles_m`) against the
    /// model's `r_n` by the configured calculation, and whether an Eq. 4.22
    /// inversion mismatched.
    fn orientation_error(
        &self,
        r_m: &Matrix3<f64>,
        angles_m: &Vector3<f64>,
        r_n: &Matrix3<f64>,
    ) -> (Vector3<f64>, bool) {
        match self.config.error_calculation {
            ErrorCalculation::Differential => (vect(&(r_m * r_n.transpose() - Matrix3::identity())), false),
            ErrorCalculation::AngleInversion => {
                let angles_n = pry_from_matrix(r_n, PryInverse::ArcCos);
                let mismatch = inversion_mismatch(r_n, &angles_n) || inversion_mismatch(r_m, angles_m);
                (pry_rate_matrix(&angles_n) * (angles_m - angles_n), mismatch)
            }
        }
    }

    /// The static rotation (matrix, PRY angles) of a group.
    fn rotation_of(&mut self, group: Group) -> (&mut Matrix3<f64>, &mut Vector3<f64>) {
        match group {
            Group::Base => (&mut self.chain.base_rotation, &mut self.chain.base_pry),
            Group::Link(j) => {
                let link = &mut self.chain.links[j];
                (&mut link.static_rotation, &mut link.pry)
            }
        }
    }

    /// Eq. 4.30 for every group with a free angle: R_s ← R_s(I + δ̃), then the angles
    /// read back (module docs) into the state and x.
    fn skew_update(&mut self, delta: &Vector) {
        let mut groups: Vec<(Group, Vector3<f64>)> = Vec::new();
        for (slot, d) in self.slots.iter().zip(delta.iter()) {
            if slot.component < 3 {
                continue;
            }
            match groups.iter_mut().find(|(g, _)| *g == slot.group) {
                Some((_, v)) => v[slot.component - 3] += d,
                None => {
                    let mut v = Vector3::zeros();
                    v[slot.component - 3] = *d;
                    groups.push((slot.group, v));
                }
            }
        }
        for (group, d) in groups {
            let (r_s, pry) = self.rotation_of(group);
            *r_s *= Matrix3::identity() + skew(&d);
            *pry = pry_near(r_s, pry);
        }
        for k in 0..self.slots.len() {
            let Slot { group, component: c } = self.slots[k];
            if c >= 3 {
                let (now, nominal) = match group {
                    Group::Base => (self.chain.base_pry, self.nominal.base_pry),
                    Group::Link(j) => (self.chain.links[j].pry, self.nominal.links[j].pry),
                };
                self.x[k] = now[c - 3] - nominal[c - 3];
            }
        }
    }
}

impl LinearModel for RobotLinearModel<'_> {
    fn num_params(&self) -> usize {
        self.slots.len()
    }

    fn linearize(&mut self) -> Result<Linearization, ProblemError> {
        let weights = self.problem.weights();
        let (w1, w2) = (weights.position, weights.orientation);
        let n = self.slots.len();
        let total = self.row_kinds.len();
        let mut error = Vector::zeros(total);
        let mut jacobian = Matrix::zeros(total, n);
        let mut frames = Vec::with_capacity(self.chain.links.len());
        let mut sens = Vec::with_capacity(n);
        let mut sens_b = Vec::with_capacity(n);
        let target = self.problem.robot().target.as_ref().map(|t| t.points);
        let mut mismatches = 0;
        for row in &self.rows {
            let r = row.offset;
            let tip = self.sensitivities(row.q, &mut frames, &mut sens);
            match &row.measured {
                Measured::Position(p) => {
                    set_error(&mut error, r, &((p - tip.position) * w1));
                    for (k, s) in sens.iter().enumerate() {
                        set3(&mut jacobian, r, k, &(s.point(&tip.position) * w1));
                    }
                }
                Measured::Pose {
                    position,
                    rotation,
                    angles,
                } => {
                    let (d_beta, mismatch) = self.orientation_error(rotation, angles, &tip.rotation);
                    mismatches += usize::from(mismatch);
                    set_error(&mut error, r, &((position - tip.position) * w1));
                    set_error(&mut error, r + 3, &(d_beta * w2));
                    for (k, s) in sens.iter().enumerate() {
                        set3(&mut jacobian, r, k, &(s.point(&tip.position) * w1));
                        set3(&mut jacobian, r + 3, k, &(s.rotation * w2));
                    }
                }
                Measured::Points(points) => {
                    // `new` accepts three-point data only with a target.
                    let t = target.unwrap_or([Vector3::zeros(); 3]);
                    for (i, (t, m)) in t.iter().zip(points).enumerate() {
                        let p = tip.position + tip.rotation * t;
                        set_error(&mut error, r + 3 * i, &((m - p) * w1));
                        for (k, s) in sens.iter().enumerate() {
                            set3(&mut jacobian, r + 3 * i, k, &(s.point(&p) * w1));
                        }
                    }
                }
                Measured::Distance { q_b, distance } => {
                    let tip_b = self.sensitivities(q_b, &mut frames, &mut sens_b);
                    let d = tip.position - tip_b.position;
                    let norm = d.norm();
                    let u = if norm > 0.0 { d / norm } else { Vector3::zeros() };
                    error[r] = w1 * (distance - norm);
                    for (k, (a, b)) in sens.iter().zip(&sens_b).enumerate() {
                        jacobian[(r, k)] = w1 * u.dot(&(a.point(&tip.position) - b.point(&tip_b.position)));
                    }
                }
                Measured::RelativePose {
                    q_b,
                    position,
                    rotation,
                } => {
                    let tip_b = self.sensitivities(q_b, &mut frames, &mut sens_b);
                    let relative = tip_b.in_frame_of(&tip);
                    set_error(&mut error, r, &((position - relative.position) * w1));
                    if let Some((r_p, angles)) = rotation {
                        let (d_beta, mismatch) = self.orientation_error(r_p, angles, &relative.rotation);
                        mismatches += usize::from(mismatch);
                        set_error(&mut error, r + 3, &(d_beta * w2));
                    }
                    let r_t = tip.rotation.transpose();
                    let d = tip_b.position - tip.position;
                    for (k, (a, b)) in sens.iter().zip(&sens_b).enumerate() {
                        let dp =
                            r_t * (b.point(&tip_b.position) - a.point(&tip.position) - a.rotation.cross(&d));
                        set3(&mut jacobian, r, k, &(dp * w1));
                        if rotation.is_some() {
                            set3(&mut jacobian, r + 3, k, &(r_t * (b.rotation - a.rotation) * w2));
                        }
                    }
                }
            }
        }
        self.inversion_mismatches = mismatches;
        Ok(Linearization {
            error,
            jacobian,
            row_kinds: self.row_kinds.clone(),
        })
    }

    fn compensate(&mut self, delta: &Vector) -> Result<(), ProblemError> {
        if delta.len() != self.slots.len() {
            return Err(ProblemError::Dimension {
                expected: self.slots.len(),
                got: delta.len(),
            });
        }
        match self.config.compensation {
            Compensation::AngleUpdate => {
                // Eq. 4.28–4.29: nominal + x, exactly as the problem corrects its robot.
                self.x += delta;
                self.chain = Chain::new(&self.problem.corrected_robot(&self.x));
            }
            Compensation::SkewUpdate => {
                // Eq. 4.28 for the body vectors; the angles' x is read back after Eq. 4.30.
                for (k, slot) in self.slots.iter().enumerate() {
                    if slot.component < 3 {
                        self.x[k] += delta[k];
                    }
                }
                let corrected = Chain::new(&self.problem.corrected_robot(&self.x));
                self.chain.base_position = corrected.base_position;
                for (link, c) in self.chain.links.iter_mut().zip(&corrected.links) {
                    link.body = c.body;
                }
                self.skew_update(delta);
            }
        }
        Ok(())
    }

    fn parameters(&self) -> Vector {
        self.x.clone()
    }

    fn diagnostics(&self) -> Vec<(String, f64)> {
        let loss = self
            .chain
            .links
            .iter()
            .map(|l| orthogonality_loss(&l.static_rotation))
            .fold(orthogonality_loss(&self.chain.base_rotation), f64::max);
        let mut out = vec![("orthogonality-loss".to_string(), loss)];
        if self.config.error_calculation == ErrorCalculation::AngleInversion {
            out.push((
                "pry-inversion-mismatches".to_string(),
                self.inversion_mismatches as f64,
            ));
        }
        out
    }
}

/// What observation `observation` supplies under `error_model` (module docs), or
/// why it cannot.
fn measured<'a>(
    problem: &CalibrationProblem,
    observation: &'a Observation,
    error_model: ErrorModel,
) -> Result<Measured<'a>, String> {
    let no_orientation = |what: &str| {
        format!(
            "the full-pose error model (Eq. 4.2) needs the tip orientation, and {what} data have none; \
             use the position error model (Eq. 4.5, error-model=position)"
        )
    };
    // `auto` is full pose where the observation has an orientation, position otherwise.
    use ErrorModel::{Auto, FullPose, Position};
    Ok(match (observation, error_model) {
        (Observation::Position(p), Position | Auto) => Measured::Position(*p),
        (Observation::Position(_), FullPose) => return Err(no_orientation("position")),
        (Observation::Distance { .. }, FullPose) => return Err(no_orientation("distance")),
        (Observation::Distance { q_b, distance }, Position | Auto) => Measured::Distance {
            q_b,
            distance: *distance,
        },
        (
            Observation::RelativePose {
                q_b,
                position,
                rotation,
            },
            _,
        ) => Measured::RelativePose {
            q_b,
            position: *position,
            rotation: (error_model != Position)
                .then(|| (*rotation, pry_from_matrix(rotation, PryInverse::ArcCos))),
        },
        (Observation::Pose { position, .. }, Position) => Measured::Position(*position),
        (Observation::Pose { position, rotation }, FullPose | Auto) => pose(*position, *rotation),
        (Observation::ThreePoint(points), Position) => Measured::Points(*points),
        (Observation::ThreePoint(points), FullPose | Auto) => {
            let target = problem
                .robot()
                .target
                .as_ref()
                .ok_or("three-point data need a [target] in the robot file")?;
            let (position, rotation) = three_point_pose(&target.points, points)?;
            pose(position, rotation)
        }
    })
}

fn pose(position: Vector3<f64>, rotation: Matrix3<f64>) -> Measured<'static> {
    Measured::Pose {
        position,
        rotation,
        angles: pry_from_matrix(&rotation, PryInverse::ArcCos),
    }
}

/// The measured tip pose of a three-point target (Eq. 3.50–3.53): R_m = D_f D_o⁻¹
/// with D = [l₁ l₂ l₁ × l₂], l₁ = p₁ − p₂, l₂ = p₂ − p₃, from the target points
/// `target` (tip frame) and the measured centres `measured`; p_m is the mean of
/// m_k − R_m t_k. Fails for collinear target points.
fn three_point_pose(
    target: &[Vector3<f64>; 3],
    measured: &[Vector3<f64>; 3],
) -> Result<(Vector3<f64>, Matrix3<f64>), String> {
    let frame = |p: &[Vector3<f64>; 3]| {
        let (l1, l2) = (p[0] - p[1], p[1] - p[2]);
        Matrix3::from_columns(&[l1, l2, l1.cross(&l2)])
    };
    let d_o = frame(target);
    let scale = (target[0] - target[1]).norm() * (target[1] - target[2]).norm();
    let collinear = || "the target points are collinear: Eq. 3.53 gives no rotation".to_string();
    if d_o.column(2).norm() <= 1e-9 * scale {
        return Err(collinear());
    }
    let rotation = frame(measured) * d_o.try_inverse().ok_or_else(collinear)?;
    let position = target
        .iter()
        .zip(measured)
        .map(|(t, m)| m - rotation * t)
        .sum::<Vector3<f64>>()
        / 3.0;
    Ok((position, rotation))
}

/// Whether the Eq. 4.22 angles `angles` of `r` fail to reproduce it.
fn inversion_mismatch(r: &Matrix3<f64>, angles: &Vector3<f64>) -> bool {
    (pry_matrix(angles) - r).norm() > INVERSION_MISMATCH
}

/// PRY angles of `r` by Eq. 3.19/3.21, of its two solutions the one nearest
/// `previous`, each angle wrapped to within π of `previous` (module docs).
fn pry_near(r: &Matrix3<f64>, previous: &Vector3<f64>) -> Vector3<f64> {
    let a = pry_from_matrix(r, PryInverse::Atan2PositiveRoot);
    let b = Vector3::new(a.x + PI, PI - a.y, a.z + PI);
    let wrap = |v: Vector3<f64>| v.zip_map(previous, |t, p| p + (t - p + PI).rem_euclid(2.0 * PI) - PI);
    let (a, b) = (wrap(a), wrap(b));
    if (a - previous).norm() <= (b - previous).norm() {
        a
    } else {
        b
    }
}

fn set_error(error: &mut Vector, row: usize, v: &Vector3<f64>) {
    error[row] = v.x;
    error[row + 1] = v.y;
    error[row + 2] = v.z;
}

fn set3(jac: &mut Matrix, row: usize, column: usize, v: &Vector3<f64>) {
    jac[(row, column)] = v.x;
    jac[(row + 1, column)] = v.y;
    jac[(row + 2, column)] = v.z;
}
