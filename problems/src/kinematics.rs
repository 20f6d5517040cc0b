//! Forward kinematics of the serial chain (thesis Eq. 3.41–3.46, docs/model.md) and snap
//! points (Eq. 7.1–7.2).
//!
//! `R₀ = R_pry(base)`, `p = p_base`; for each module i in chain order:
//! `Rᵢ = Rᵢ₋₁·R_s,i·R_m,i(qᵢ)`, `p += Rᵢ·(b_s,i + b_m,i(qᵢ))`; the tip pose is `(p, Rₙ)`.

use crate::gravity::{deflect, gravity_torques, is_compliant, Gravity};
use crate::joint::JointType;
use crate::params::ModelErrors;
use crate::robot::{Inertial, Robot};
use crate::rotation::pry_matrix;
use nalgebra::{Matrix3, Vector3};

/// A tip pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Rotation matrix.
    pub rotation: Matrix3<f64>,
}

impl Pose {
    /// This pose in the frame of the pose `a`, X_a⁻¹X: (R_aᵀ(p − p_a), R_aᵀR) — the
    /// relative pose of the second Eq. 7.12 (thesis §7.4).
    pub fn in_frame_of(&self, a: &Pose) -> Pose {
        let r_t = a.rotation.transpose();
        Pose {
            position: r_t * (self.position - a.position),
            rotation: r_t * self.rotation,
        }
    }
}

/// One module of a [`Chain`], in chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Listed index of the module (0-based): its joint variables and error parameters.
    pub module: usize,
    /// Joint type.
    pub joint: JointType,
    /// Offset of its joint variables in q.
    pub q_offset: usize,
    /// Static body vector b_s.
    pub body: Vector3<f64>,
    /// Static rotation R_s (a PRY rotation, or any matrix the linear method's
    /// Eq. 4.30 update made of it).
    pub static_rotation: Matrix3<f64>,
    /// The PRY angles θ_s behind R_s (for Φ(θ_s) in Jacobians).
    pub pry: Vector3<f64>,
    /// The joint's compliance ([`crate::robot::Module::compliance`]).
    pub compliance: f64,
    /// The module's mass properties, for the gravity loads ([`crate::gravity`]).
    pub inertial: Option<Inertial>,
}

/// The chain prepared for evaluation: static rotations computed once.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Base position.
    pub base_position: Vector3<f64>,
    /// Base rotation R₀.
    pub base_rotation: Matrix3<f64>,
    /// The base PRY angles behind R₀ (for Φ in Jacobians).
    pub base_pry: Vector3<f64>,
    /// Links from the base to the tip.
    pub links: Vec<Link>,
}

/// Frame data of link i along the chain, for Jacobians (Eq. 4.3b–c).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFrame {
    /// Rotation before the link's static rotation, Rᵢ₋₁.
    pub parent_rotation: Matrix3<f64>,
    /// Position before the link's body vector, pᵢ₋₁ (the joint's position).
    pub origin: Vector3<f64>,
    /// Rotation after the joint, Rᵢ (the frame b_s,i is expressed in).
    pub rotation: Matrix3<f64>,
}

/// The motion (R_m, b_m) of one link's joint at its joint values (Table 3.3), in the
/// form [`Chain::tip_with_motions`] uses: the trigonometry of the joints done once, for
/// evaluating many chains of one robot (corrected by different parameters) at the same
/// joint values, as a calibration does at every evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointMotion {
    /// R_m = Rz(θ) given as (sin θ, cos θ); b_m = `slide`·ẑ (cylindrical) or 0 (revolute).
    RotZ {
        /// sin θ.
        sin: f64,
        /// cos θ.
        cos: f64,
        /// The slide s of a cylindrical joint.
        slide: Option<f64>,
    },
    /// R_m = I, b_m = s·ẑ (prismatic).
    Slide(f64),
    /// R_m = I, b_m = 0 (fixed).
    Rigid,
    /// Any other (R_m, b_m) (universal, spherical).
    General(Matrix3<f64>, Vector3<f64>),
}

impl JointMotion {
    /// The motion of `joint` at its joint variables `q` (`joint.variables().len()` of them).
    pub fn of(joint: JointType, q: &[f64]) -> JointMotion {
        match joint {
            JointType::Revolute | JointType::Cylindrical => {
                let (sin, cos) = q[0].sin_cos();
                let slide = (joint == JointType::Cylindrical).then(|| q[1]);
                JointMotion::RotZ { sin, cos, slide }
            }
            JointType::Prismatic => JointMotion::Slide(q[0]),
            JointType::Fixed => JointMotion::Rigid,
            JointType::Universal | JointType::Spherical => {
                let (rm, bm) = joint.motion(q);
                JointMotion::General(rm, bm)
            }
        }
    }
}

impl Link {
    /// This link's joint motion at the robot's joint values `q`.
    #[inline(always)]
    fn motion(&self, q: &[f64]) -> JointMotion {
        JointMotion::of(
            self.joint,
            &q[self.q_offset..self.q_offset + self.joint.variables().len()],
        )
    }

    /// One step of Eq. 3.41–3.46 from the frame before the link: `(Rᵢ, b_s + b_m)` with
    /// `Rᵢ = parent·R_s·R_m`.
    ///
    /// The same products as with [`JointType::motion`], in the same order, without the
    /// multiplications by 0 and 1 that R_m = I (prismatic, fixed) and R_m = Rz(θ)
    /// (revolute, cylindrical) hold: the result is the same (up to the sign of a zero)
    /// for less work — forward kinematics is the inner loop of every solver. A static
    /// rotation that is the identity (every module of MRR-1 but the last) is not
    /// multiplied by either.
    #[inline(always)]
    fn advance(&self, parent: &Matrix3<f64>, motion: &JointMotion) -> (Matrix3<f64>, Vector3<f64>) {
        let before = if self.static_rotation == Matrix3::identity() {
            *parent
        } else {
            parent * self.static_rotation
        };
        match *motion {
            JointMotion::RotZ { sin, cos, slide } => (
                times_rot_z(&before, sin, cos),
                match slide {
                    Some(s) => self.body + Vector3::new(0.0, 0.0, s),
                    None => self.body,
                },
            ),
            JointMotion::Slide(s) => (before, self.body + Vector3::new(0.0, 0.0, s)),
            JointMotion::Rigid => (before, self.body),
            JointMotion::General(rm, bm) => (before * rm, self.body + bm),
        }
    }
}

/// `a·Rz(θ)` (Eq. 3.14) for s = sin θ, c = cos θ: columns (a₀c + a₁s, a₀(−s) + a₁c,
/// a₂), the terms of the full product in its order, without those multiplied by 0.
#[inline(always)]
fn times_rot_z(a: &Matrix3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let (a0, a1) = (a.column(0), a.column(1));
    Matrix3::from_columns(&[a0 * c + a1 * s, a0 * (-s) + a1 * c, a.column(2).into_owned()])
}

impl Chain {
    /// The chain of `robot` (chain order from its path matrix, if any).
    pub fn new(robot: &Robot) -> Chain {
        let offsets = robot.joint_offsets();
        Chain {
            base_position: robot.base.position,
            base_rotation: pry_matrix(&robot.base.orientation),
            base_pry: robot.base.orientation,
            links: robot
                .chain_order()
                .into_iter()
                .map(|i| {
                    let m = &robot.modules[i];
                    Link {
                        module: i,
                        joint: m.joint,
                        q_offset: offsets[i],
                        body: m.body,
                        static_rotation: pry_matrix(&m.pry),
                        pry: m.pry,
                        compliance: m.compliance,
                        inertial: m.inertial,
                    }
                })
                .collect(),
        }
    }

    /// The chain of `errors.apply(robot)` (Eq. 4.28–4.29) when `self` is the chain of
    /// `robot`: equal to `Chain::new(&errors.apply(robot))` (the same sums and PRY
    /// matrices), without cloning the robot — the calibration residual builds one per
    /// evaluation. `errors` has one entry per module of the robot. (A compliance is
    /// added as it is here; [`ModelErrors::apply`] clamps the robot's at 0.)
    pub fn corrected(&self, errors: &ModelErrors) -> Chain {
        let split = |e: &[f64; 6]| (Vector3::new(e[0], e[1], e[2]), Vector3::new(e[3], e[4], e[5]));
        let mut chain = self.clone();
        let (dp, dt) = split(&errors.base);
        chain.base_position += dp;
        chain.base_pry += dt;
        chain.base_rotation = pry_matrix(&chain.base_pry);
        for link in &mut chain.links {
            let (db, dt) = split(&errors.modules[link.module]);
            link.body += db;
            link.pry += dt;
            link.static_rotation = pry_matrix(&link.pry);
            link.compliance += errors.compliance[link.module];
        }
        chain
    }

    /// Tip pose at joint values q (radians, metres; listed-module order).
    /// `q` must have the robot's number of joint variables.
    pub fn tip(&self, q: &[f64]) -> Pose {
        self.walk(|link, _| link.motion(q), |_| ())
    }

    /// The tip pose at measured joint values q of the robot loaded by `gravity`: at
    /// q + C·τ(q) ([`crate::gravity`]), the loads τ those of this chain; [`Self::tip`]
    /// when no joint is compliant.
    pub fn loaded_tip(&self, q: &[f64], gravity: &Gravity) -> Pose {
        if is_compliant(self) {
            self.tip(&deflect(self, q, &gravity_torques(self, q, gravity)))
        } else {
            self.tip(q)
        }
    }

    /// The joint motions of every link (chain order) at joint values q, for
    /// [`Self::tip_with_motions`] on this chain or any [`Self::corrected`] one.
    pub fn motions(&self, q: &[f64]) -> Vec<JointMotion> {
        self.links.iter().map(|link| link.motion(q)).collect()
    }

    /// Tip pose for precomputed joint motions (from [`Self::motions`]): equal to
    /// [`Self::tip`] at the joint values they were computed for.
    pub fn tip_with_motions(&self, motions: &[JointMotion]) -> Pose {
        self.walk(|_, k| motions[k], |_| ())
    }

    /// Tip pose and each link's frame (chain order), written into `frames`.
    pub fn tip_with_frames(&self, q: &[f64], frames: &mut Vec<LinkFrame>) -> Pose {
        frames.clear();
        self.walk(|link, _| link.motion(q), |frame| frames.push(frame))
    }

    /// [`Self::tip_with_frames`] for precomputed joint motions (from [`Self::motions`]).
    pub fn tip_with_frames_and_motions(&self, motions: &[JointMotion], frames: &mut Vec<LinkFrame>) -> Pose {
        frames.clear();
        self.walk(|_, k| motions[k], |frame| frames.push(frame))
    }

    /// Eq. 3.41–3.46 along the chain with link k's motion from `motion(link, k)`,
    /// handing each link's frame to `visit`.
    #[inline(always)]
    fn walk(&self, motion: impl Fn(&Link, usize) -> JointMotion, mut visit: impl FnMut(LinkFrame)) -> Pose {
        let mut rotation = self.base_rotation;
        let mut position = self.base_position;
        for (k, link) in self.links.iter().enumerate() {
            let parent_rotation = rotation;
            let origin = position;
            let body;
            (rotation, body) = link.advance(&rotation, &motion(link, k));
            position += rotation * body;
            visit(LinkFrame {
                parent_rotation,
                origin,
                rotation,
            });
        }
        Pose { position, rotation }
    }

    /// Snap points (Eq. 7.1–7.2): the world position of the end of each module in
    /// chain order, s_i = p_base + Σ_{k≤i} R_k (b_s,k + b_m,k); the last is the tip.
    pub fn snap_points(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        let mut frames = Vec::with_capacity(self.links.len());
        let tip = self.tip_with_frames(q, &mut frames);
        let mut points: Vec<Vector3<f64>> = frames.iter().skip(1).map(|f| f.origin).collect();
        points.push(tip.position);
        points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    #[test]
    fn mrr1_nominal_row_of_tables_6_1_and_6_8() {
        let chain = Chain::new(&builtin::mrr1());
        let pose = chain.tip(&[30f64.to_radians(), 60f64.to_radians(), 0.2]);
        let expected = Vector3::new(0.4330127018922193, 0.65, 0.25);
        assert!((pose.position - expected).norm() < 1e-12, "{}", pose.position);
        let r = Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
        assert!((pose.rotation - r).norm() < 1e-12);
    }

    /// The plain Eq. 3.41–3.46 product with Table 3.3's (R_m, b_m), no shortcuts.
    fn reference_tip(chain: &Chain, q: &[f64]) -> Pose {
        let mut rotation = chain.base_rotation;
        let mut position = chain.base_position;
        for link in &chain.links {
            let n = link.joint.variables().len();
            let (rm, bm) = link.joint.motion(&q[link.q_offset..link.q_offset + n]);
            rotation = rotation * link.static_rotation * rm;
            position += rotation * (link.body + bm);
        }
        Pose { position, rotation }
    }

    #[test]
    fn tip_equals_the_table_3_3_product_for_every_joint_type() {
        use crate::robot::{Base, Module};
        let joints = [
            JointType::Revolute,
            JointType::Prismatic,
            JointType::Cylindrical,
            JointType::Universal,
            JointType::Spherical,
            JointType::Fixed,
        ];
        let robot = Robot {
            name: "every joint".into(),
            base: Base {
                position: Vector3::new(0.1, -0.2, 0.5),
                orientation: Vector3::new(0.2, -0.3, 0.4),
            },
            modules: joints
                .iter()
                .enumerate()
                .map(|(i, &joint)| Module {
                    joint,
                    body: Vector3::new(0.1 * i as f64, 0.2, -0.05),
                    pry: Vector3::new(0.3, -0.1 * i as f64, 0.7),
                    limits: Module::default_limits(joint),
                    ..Default::default()
                })
                .collect(),
            target: None,
            reconfiguration: None,
            calibration: None,
        };
        let chain = Chain::new(&robot);
        let q: Vec<f64> = (0..robot.num_joint_variables())
            .map(|i| 0.37 * i as f64 - 1.1)
            .collect();
        // Equal, not close: the same products in the same order (== ignores the sign of zero).
        let fast = chain.tip(&q);
        assert_eq!(fast, reference_tip(&chain, &q));
        let mut frames = Vec::new();
        assert_eq!(chain.tip_with_frames(&q, &mut frames), fast);
        let motions = chain.motions(&q);
        assert_eq!(chain.tip_with_motions(&motions), fast);
        let mut again = Vec::new();
        assert_eq!(chain.tip_with_frames_and_motions(&motions, &mut again), fast);
        assert_eq!(again, frames);
    }

    #[test]
    fn corrected_chain_is_the_chain_of_the_corrected_robot() {
        let robot = builtin::mrr1_reconfigured();
        let mut errors = builtin::table_6_3_errors();
        errors.base = [1e-3, -2e-3, 3e-3, 4e-3, -5e-3, 6e-3];
        let chain = Chain::new(&robot).corrected(&errors);
        assert_eq!(chain, Chain::new(&errors.apply(&robot)));
    }

    #[test]
    fn snap_points_are_the_path_matrix_sums_of_world_body_vectors() {
        // Eq. 7.6–7.8: S = Tᵀ H, with H the world body vectors in chain order.
        for robot in [builtin::mrr1(), builtin::mrr1_reconfigured()] {
            let chain = Chain::new(&robot);
            let q = [0.3, -1.1, 0.12];
            let snaps = chain.snap_points(&q);
            let mut frames = Vec::new();
            chain.tip_with_frames(&q, &mut frames);
            let mut sum = chain.base_position;
            for (k, link) in chain.links.iter().enumerate() {
                let n = link.joint.variables().len();
                let (_, bm) = link.joint.motion(&q[link.q_offset..link.q_offset + n]);
                sum += frames[k].rotation * (link.body + bm);
                assert!((snaps[k] - sum).norm() < 1e-14);
            }
        }
    }
}
