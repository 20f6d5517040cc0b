//! Static gravity loads on the joints, for the joint-compliance model (docs/model.md).
//!
//! A compliant joint j deflects under the static load of everything it carries:
//! `δq_j = c_j·τ_j(q)`, and the robot's pose at measured joint values q is
//! `FK(q + C·τ(q))` (C = diag(c)), the model of the elasticity options of calibration
//! toolboxes (e.g. FIGAROH's joint elasticity). The load is the static case of the recursive Newton–Euler
//! equations: with link i's mass mᵢ at its world centre of mass cᵢ, gravity g, joint
//! j's world axis z_j through its origin o_j,
//!
//! - revolute: `τ_j = z_jᵀ Σ_{i ≥ j} (cᵢ − o_j) × (mᵢ g)` (the torque of gravity about the axis),
//! - prismatic: `τ_j = z_jᵀ Σ_{i ≥ j} mᵢ g` (the force along the axis),
//!
//! the sums over the links from j to the tip (chain order), link j's own mass and the
//! payload (in the tip frame) included. The sign is that of gravity's pull: a positive
//! c lets the joint give way in the direction gravity does work.

use crate::joint::JointType;
use crate::kinematics::{Chain, LinkFrame};
use crate::robot::Inertial;
use nalgebra::Vector3;

/// Standard gravity (m/s²).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// The gravity field and the payload of a run (`--gravity`, `--payload`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Gravity {
    /// Gravitational acceleration in the robot's base frame (m/s²); (0, 0, −9.81) by default.
    #[serde(serialize_with = "vector_out")]
    pub vector: Vector3<f64>,
    /// A payload: its mass (kg) and centre of mass in the tip frame (m).
    #[serde(serialize_with = "payload_out")]
    pub payload: Option<Inertial>,
}

fn vector_out<S: serde::Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[v.x, v.y, v.z], s)
}

fn payload_out<S: serde::Serializer>(p: &Option<Inertial>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&p.map(|p| (p.mass, [p.com.x, p.com.y, p.com.z])), s)
}

impl Default for Gravity {
    /// g along −z of the base frame, no payload.
    fn default() -> Self {
        Gravity {
            vector: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
            payload: None,
        }
    }
}

/// The static gravity load on every joint variable of `chain` at joint values `q`
/// (q order; see the module's formula): torques (N·m) about revolute axes, forces (N)
/// along prismatic ones, 0 for the variables of joints without compliance
/// ([`crate::joint::JointType::has_compliance`]). The masses are the links'
/// [`Inertial`]s (centre of mass in the module's frame after its joint) and the payload.
pub fn gravity_torques(chain: &Chain, q: &[f64], gravity: &Gravity) -> Vec<f64> {
    let mut frames: Vec<LinkFrame> = Vec::with_capacity(chain.links.len());
    let tip = chain.tip_with_frames(q, &mut frames);
    let g = gravity.vector;
    // Running totals from the tip down: mass M and first moment S = Σ mᵢ cᵢ.
    let (mut mass, mut moment) = match gravity.payload {
        Some(p) => (p.mass, (tip.position + tip.rotation * p.com) * p.mass),
        None => (0.0, Vector3::zeros()),
    };
    let mut torques = vec![0.0; q.len()];
    for (link, frame) in chain.links.iter().zip(&frames).rev() {
        let n = link.joint.variables().len();
        let values = &q[link.q_offset..link.q_offset + n];
        if let Some(i) = link.inertial {
            let (_, slide) = link.joint.motion(values);
            mass += i.mass;
            moment += (frame.origin + frame.rotation * (slide + i.com)) * i.mass;
        }
        if link.joint.has_compliance() {
            let axis = frame.rotation.column(2).into_owned();
            torques[link.q_offset] = if link.joint == JointType::Revolute {
                // Σ (cᵢ − o) × (mᵢ g) = (S − M o) × g.
                axis.dot(&(moment - frame.origin * mass).cross(&g))
            } else {
                axis.dot(&(g * mass))
            };
        }
    }
    torques
}

/// The joint values `q` deflected by the chain's compliances under the loads `torques`
/// ([`gravity_torques`]): `q_k + c·τ_k` for the variable of every compliant joint.
pub fn deflect(chain: &Chain, q: &[f64], torques: &[f64]) -> Vec<f64> {
    let mut out = q.to_vec();
    for link in &chain.links {
        if link.compliance != 0.0 {
            out[link.q_offset] += link.compliance * torques[link.q_offset];
        }
    }
    out
}

/// Whether any link of `chain` has a non-zero compliance.
pub fn is_compliant(chain: &Chain) -> bool {
    chain.links.iter().any(|l| l.compliance != 0.0)
}

/// Whether the masses of `chain` or the payload load any of its compliance-capable
/// joints: for each link, whether any mass lies at or after it.
pub fn loaded_links(chain: &Chain, gravity: &Gravity) -> Vec<bool> {
    let mut carried = gravity.payload.is_some_and(|p| p.mass > 0.0);
    let mut out = vec![false; chain.links.len()];
    for (k, link) in chain.links.iter().enumerate().rev() {
        carried |= link.inertial.is_some_and(|i| i.mass > 0.0);
        out[k] = carried;
    }
    out
}
