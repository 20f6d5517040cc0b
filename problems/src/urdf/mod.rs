//! URDF import and export: a serial chain of a URDF tree as the six-parameter model
//! (SPEC §1), and a robot as a URDF whose forward kinematics equals mrrcal's.
//!
//! # Frames
//!
//! URDF: each joint is its origin transform `O = Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll)`
//! (fixed-axis X-Y-Z, *not* the thesis's PRY `Rx·Ry·Rz`) followed by the motion about
//! or along its axis `a`; the child link's frame is the frame after the motion, so the
//! chain from `--base` to `--tip` is `T = Π_j O_j·M_j(a_j, q_j)`.
//!
//! mrrcal: module i is its static rotation `R_s,i`, then the joint motion about or
//! along the *z* axis, then the body vector `b_s,i` in the frame after the joint
//! (`p += Rᵢ (b_s,i + b_m,i)`). So on import:
//!
//! - fixed joints are multiplied into the origin of the next moving joint (or into
//!   the tail after the last one);
//! - a moving joint whose axis is not z is given the rotation `A` (the smallest
//!   rotation taking z onto the axis): `M(a, q) = A·M(z, q)·Aᵀ`, so the module's frame
//!   is the URDF child frame turned by `A`, and the `Aᵀ` is carried into the next
//!   origin;
//! - URDF joint j's origin translation, expressed in module j−1's frame, becomes
//!   module j−1's body vector `b_s`; its rotation (with `Aⱼ₋₁ᵀ` before and `Aⱼ` after)
//!   becomes module j's `R_s`, converted to PRY angles with the Eq. 3.21 inverse;
//! - the first moving joint's origin translation is the base position; the base
//!   orientation stays the base link's, so `base.*` errors are errors of the
//!   measurement frame (see the quarter turn below);
//! - the offset from the last moving joint to `--tip` becomes the last module's body
//!   vector, and its rotation (including the last `Aᵀ`) the rotation of a trailing
//!   `fixed` module named `tool`, always present, even when that rotation is the
//!   identity: its six errors (`tool.dx` … `tool.ds`) are the tool calibration (a
//!   flange tilt, a marker offset). The tool module's frame is the tip link's frame.
//!
//! A frame's rotation about its own z axis is free (it commutes with the joint's
//! motion). It is used for one thing: PRY angles are gimbal-locked at θy = ±90°,
//! where the three angle errors of a module span only two directions (Φ of Eq. 4.25
//! is singular) and one orientation error of the module could not be identified.
//! θy = asin of the x component of the module's joint axis in the previous frame, so
//! when that component exceeds sin 45° the previous frame (the base, for module 1) is
//! turned a quarter turn about its z axis, which makes |θy| < 45°.
//!
//! Joint types: revolute → `revolute`, continuous → `revolute` with
//! `continuous = true`, prismatic → `prismatic`, fixed → folded as above. Floating
//! and planar joints and mimic joints are refused inside the chain only (elsewhere in
//! the tree they are fine). Limits carry over (radians and metres in URDF; degrees
//! and metres in the TOML, see [`crate::io::robot_toml`] for the printing rule); a
//! limit with no finite width or no finite value in degrees is an error; a movable
//! joint without `<limit>` or with an empty range, and continuous joints, sample the
//! default range. Effort and velocity limits are kept ([`crate::robot::Drive`]).
//!
//! Names: each module is named after its URDF joint, with its parent and child
//! links; the tool module is named `tool` (parent: the last moving joint's child,
//! child: the tip). The fixed joints folded into module k's transform are those
//! between joint k−1 and joint k (listed with module k in [`Imported::folded`]); the
//! tool module folds those after the last moving joint.
//!
//! Mass properties ([`crate::robot::Inertial`]): module k carries the child link of
//! its joint and every link attached to it through fixed joints (on any branch): their
//! masses are summed and their centres of mass combined, expressed in module k's
//! frame after its joint (the URDF child frame turned by `A_k` and the quarter turn).
//!
//! The reader ([`reader`]) keeps only the kinematic subset and counts what it skips;
//! [`chain`] walks the tree; [`fold`] builds the modules; [`export`] writes a
//! standalone URDF and [`patch`] writes the original file with calibrated origins.
//!
//! Standalone export ([`export`]) writes, per module in chain order, a joint whose
//! origin is `Trans(b_s of the previous module)·R_s` (the base pose for the first) and
//! whose axis is z; cylindrical, universal and spherical modules become two or three
//! joints about/along z, y, x with zero-length links between them (same joint
//! variables in the same order); a fixed joint to link `tip` carries the last body
//! vector.


mod chain;
mod export;
mod fold;
mod offsets;
mod patch;
mod reader;

pub use export::export;
pub use offsets::joint_offsets;
pub use patch::{patch, Patched};

use crate::io::InputError;
use crate::robot::Robot;
use crate::rotation::{exp_so3, pry_from_matrix, rot_x, rot_y, rot_z, PryInverse};
use nalgebra::{Matrix3, Vector3};

/// The name of the trailing fixed module of every imported chain.
pub const TOOL: &str = "tool";

/// An imported chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The robot: one module per movable joint, then the `tool` module.
    pub robot: Robot,
    /// What the import chose, folded or skipped, one sentence each.
    pub notes: Vec<String>,
    /// Per module index (0-based) with folded fixed joints: their names, base to tip.
    pub folded: Vec<(usize, Vec<String>)>,
}

/// Import the chain from link `base` to link `tip` of URDF `text` (named `file` in
/// messages). `None` for `base` is the URDF's root link; `None` for `tip` is the only
/// leaf link reached through movable joints (an error listing the candidates when
/// there are several).
pub fn import(text: &str, file: &str, base: Option<&str>, tip: Option<&str>) -> Result<Imported, InputError> {
    let description = reader::read(text, file)?;
    let walk = chain::walk(&description, base, tip)?;
    Ok(fold::fold(&description, &walk)?.0)
}

/// A rigid transform `x ↦ r·x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rigid {
    r: Matrix3<f64>,
    t: Vector3<f64>,
}

impl Rigid {
    fn identity() -> Self {
        Rigid {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
        }
    }

    fn rotation(r: Matrix3<f64>) -> Self {
        Rigid {
            r,
            t: Vector3::zeros(),
        }
    }

    fn inverse(&self) -> Rigid {
        Rigid {
            r: self.r.transpose(),
            t: -(self.r.transpose() * self.t),
        }
    }

    /// The transform of a base-like pose (position, PRY orientation).
    fn of_pose(position: &Vector3<f64>, orientation: &Vector3<f64>) -> Rigid {
        Rigid {
            r: crate::rotation::pry_matrix(orientation),
            t: *position,
        }
    }

    fn then(&self, next: &Rigid) -> Rigid {
        Rigid {
            r: self.r * next.r,
            t: self.t + self.r * next.t,
        }
    }
}

/// URDF's origin rotation: fixed-axis roll-pitch-yaw, `Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn rpy_matrix(rpy: &[f64; 3]) -> Matrix3<f64> {
    rot_z(rpy[2]) * rot_y(rpy[1]) * rot_x(rpy[0])
}

/// URDF roll-pitch-yaw of a rotation matrix, the inverse of [`rpy_matrix`], valid for
/// every rotation: `Rz(y)·Ry(p)·Rx(r) = (Rx(−r)·Ry(−p)·Rz(−y))ᵀ`, so the angles are
/// the negated PRY angles of `Rᵀ` (Eq. 3.21 inverse, −90° ≤ pitch ≤ 90°).
pub fn rpy_from_matrix(r: &Matrix3<f64>) -> [f64; 3] {
    let pry = pry_from_matrix(&r.transpose(), PryInverse::Atan2PositiveRoot);
    [-pry.x, -pry.y, -pry.z]
}

/// The smallest rotation taking ẑ onto the unit vector `axis`.
fn z_onto(axis: &Vector3<f64>) -> Matrix3<f64> {
    let z = Vector3::z();
    let cross = z.cross(axis);
    let sine = cross.norm();
    if sine < 1e-15 {
        if axis.z > 0.0 {
            Matrix3::identity()
        } else {
            rot_x(std::f64::consts::PI)
        }
    } else {
        exp_so3(&(cross * (sine.atan2(axis.z) / sine)))
    }
}

/// The free quarter turn about z of a frame in which the next joint axis (or the
/// tool's z axis) is `next`: a quarter turn when |next.x| > sin 45° (θy would be
/// beyond 45°, towards the gimbal lock of PRY angles), none otherwise.
fn quarter_turn_for(next: &Vector3<f64>) -> Matrix3<f64> {
    if next.x.abs() > std::f64::consts::FRAC_1_SQRT_2 {
        rot_z(std::f64::consts::FRAC_PI_2)
    } else {
        Matrix3::identity()
    }
}

/// Rounding residue is cleared from imported and exported numbers: lengths (m) and
/// angles (rad) within this of 0, angles within this of a multiple of 90°, become
/// exact. It changes forward kinematics by less than 1e-13.
const ROUNDING_RESIDUE: f64 = 1e-14;

/// A length with its rounding residue cleared (and no negative zero).
fn tidy_length(v: f64) -> f64 {
    if v.abs() < ROUNDING_RESIDUE {
        0.0
    } else {
        v
    }
}

/// An angle (rad) with its rounding residue cleared: snapped to the nearest multiple
/// of 90° when within [`ROUNDING_RESIDUE`] of it (and no negative zero).
fn tidy_angle(a: f64) -> f64 {
    let quarter = std::f64::consts::FRAC_PI_2;
    let k = (a / quarter).round();
    if (a - k * quarter).abs() < ROUNDING_RESIDUE {
        k * quarter + 0.0
    } else {
        a
    }
}

fn tidy_lengths(v: Vector3<f64>) -> Vector3<f64> {
    v.map(tidy_length)
}

fn tidy_angles(v: Vector3<f64>) -> Vector3<f64> {
    v.map(tidy_angle)
}

