//! Forward kinematics of the serial chain (thesis Eq. 3.41–3.46, SPEC §1) and snap
//! points (Eq. 7.1–7.2).
//!
//! `R₀ = R_pry(base)`, `p = p_base`; for each module i in chain order:
//! `Rᵢ = Rᵢ₋₁·R_s,i·R_m,i(qᵢ)`, `p += Rᵢ·(b_s,i + b_m,i(qᵢ))`; the tip pose is `(p, Rₙ)`.

use crate::joint::JointType;
use crate::rotation::pry_matrix;
use crate::robot::Robot;
use nalgebra::{Matrix3, Vector3};

/// A tip pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Rotation matrix.
    pub rotation: Matrix3<f64>,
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
                    }
                })
                .collect(),
        }
    }

    /// Tip pose at joint values q (radians, metres; listed-module order).
    /// `q` must have the robot's number of joint variables.
    pub fn tip(&self, q: &[f64]) -> Pose {
        let mut rotation = self.base_rotation;
        let mut position = self.base_position;
        for link in &self.links {
            let n = link.joint.variables().len();
            let (rm, bm) = link.joint.motion(&q[link.q_offset..link.q_offset + n]);
            rotation = rotation * link.static_rotation * rm;
            position += rotation * (link.body + bm);
        }
        Pose { position, rotation }
    }

    /// Tip pose and each link's frame (chain order), written into `frames`.
    pub fn tip_with_frames(&self, q: &[f64], frames: &mut Vec<LinkFrame>) -> Pose {
        frames.clear();
        let mut rotation = self.base_rotation;
        let mut position = self.base_position;
        for link in &self.links {
            let n = link.joint.variables().len();
            let (rm, bm) = link.joint.motion(&q[link.q_offset..link.q_offset + n]);
            let parent_rotation = rotation;
            let origin = position;
            rotation = rotation * link.static_rotation * rm;
            position += rotation * (link.body + bm);
            frames.push(LinkFrame {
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
