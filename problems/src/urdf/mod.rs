//! URDF import and export: a serial chain of a URDF tree as the six-parameter model
//! (docs/model.md), and a robot as a URDF whose forward kinematics equals mrrcal's.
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
//! Names: each module is named after its URDF joint, with its parent link (where
//! its transform starts: the previous module's child, or the base link for the
//! first) and its child link; the tool module is named `tool` (parent: the last moving joint's child,
//! child: the tip). The fixed joints folded into module k's transform are those
//! between joint k−1 and joint k (listed with module k in [`Imported::folded`]); the
//! tool module folds those after the last moving joint.
//!
//! Mass properties ([`crate::robot::Inertial`]): module k carries the child link of
//! its joint and every link attached to it through fixed joints (on any branch): their
//! masses are summed and their centres of mass combined, expressed in module k's
//! frame after its joint (the URDF child frame turned by `A_k` and the quarter turn).
//!
//! The reader (`reader.rs`) keeps only the kinematic subset and counts what it
//! skips; `chain.rs` walks the tree; `fold.rs` builds the modules; [`export`] writes
//! a standalone URDF, [`patch`] the original file with calibrated origins, and
//! [`joint_offsets`] the joint zero offsets of a calibration.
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

pub use export::{export, PLACEHOLDER_DRIVE};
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;
    use crate::kinematics::Chain;

    #[test]
    fn rpy_is_fixed_axis_xyz_and_inverts_everywhere_including_gimbal_lock() {
        for rpy in [
            [0.3, -0.2, 1.1],
            [2.9, 1.2, -3.0],
            [0.4, std::f64::consts::FRAC_PI_2, -0.7],
            [0.0, -std::f64::consts::FRAC_PI_2, 0.2],
        ] {
            let r = rpy_matrix(&rpy);
            // Fixed axes X, Y, Z: roll about x first, then pitch about the fixed y, then yaw about fixed z.
            assert!((r - rot_z(rpy[2]) * rot_y(rpy[1]) * rot_x(rpy[0])).norm() < 1e-15);
            assert!((rpy_matrix(&rpy_from_matrix(&r)) - r).norm() < 1e-14, "{rpy:?}");
        }
    }

    #[test]
    fn z_onto_maps_z_onto_the_axis() {
        for a in [
            Vector3::x(),
            Vector3::y(),
            -Vector3::z(),
            Vector3::z(),
            Vector3::new(0.3, -0.5, 0.2).normalize(),
        ] {
            let r = z_onto(&a);
            assert!(
                (r * Vector3::z() - a).norm() < 1e-15 && (r.determinant() - 1.0).abs() < 1e-14,
                "{a}"
            );
        }
    }

    /// A two-link URDF with `joint` as the joint element's body.
    fn two_links(joint: &str) -> String {
        format!(
            "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\"/>\n  <joint name=\"j\" type=\"revolute\">\n{joint}\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n  </joint>\n</robot>\n"
        )
    }

    #[test]
    fn bad_values_are_errors_at_their_element() {
        assert!(import(&two_links("    <origin xyz=\"0 0 1\"/>"), "x.urdf", None, None).is_ok());
        for bad in ["0 0 abc", "0 0", "1,2,3", "0 0 inf"] {
            let e = import(
                &two_links(&format!("    <origin xyz=\"{bad}\"/>")),
                "x.urdf",
                None,
                None,
            )
            .unwrap_err();
            assert_eq!(
                (e.line, e.field.as_deref()),
                (Some(5), Some("joint 'j'.origin.xyz")),
                "{e}"
            );
        }
        let e = import(
            &two_links("    <limit lower=\"-1e308\" upper=\"1e308\"/>"),
            "x.urdf",
            None,
            None,
        )
        .unwrap_err();
        assert!(e.message.contains("no finite width"), "{e}");
        let e = import(
            &two_links("    <limit lower=\"0\" upper=\"1e308\"/>"),
            "x.urdf",
            None,
            None,
        )
        .unwrap_err();
        assert!(e.message.contains("not a finite angle in degrees"), "{e}");
        let e = import(&two_links("    <axis xyz=\"0 0 0\"/>"), "x.urdf", None, None).unwrap_err();
        assert_eq!(
            (e.line, e.field.as_deref()),
            (Some(5), Some("joint 'j'.axis")),
            "{e}"
        );
        let e = import("<robot>\n  <link name=\"a\">\n</robot>\n", "x.urdf", None, None).unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.message.starts_with("malformed URDF"), "{e}");
    }

    #[test]
    fn xacro_files_are_recognised_and_located() {
        for (text, line) in [
            (
                "<robot xmlns:xacro=\"http://www.ros.org/wiki/xacro\" name=\"r\">\n  <xacro:property name=\"a\" value=\"1\"/>\n</robot>",
                2,
            ),
            (
                "<robot name=\"r\">\n  <link name=\"${prefix}base\"/>\n</robot>",
                2,
            ),
            (
                "<robot name=\"r\">\n\n  <xacro:include filename=\"$(find pkg)/a.xacro\"/>\n</robot>",
                3,
            ),
        ] {
            let e = import(text, "r.urdf.xacro", None, None).unwrap_err();
            assert_eq!(e.line, Some(line), "{e}");
            assert!(
                e.message
                    .starts_with("is a xacro file: expand it first (xacro r.urdf.xacro > robot.urdf)"),
                "{e}"
            );
        }
    }

    #[test]
    fn an_expanded_file_may_keep_the_xacro_declaration_and_marks_in_comments() {
        let text = "<robot name=\"r\" xmlns:xacro=\"http://wiki.ros.org/xacro\">\n  <!-- <link name=\"${prefix}x\"/> $(arg y) -->\n  <link name=\"a\"/>\n  <link name=\"b\"/>\n  <joint name=\"j\" type=\"continuous\">\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n  </joint>\n</robot>\n";
        assert!(import(text, "r.urdf", None, None).is_ok());
    }

    #[test]
    fn deep_nesting_is_no_crash() {
        let deep = format!(
            "<robot name=\"r\">\n<link name=\"a\">\n{}{}</link>\n</robot>\n",
            "<visual>".repeat(100_000),
            "</visual>".repeat(100_000)
        );
        // Refused or read; never a stack overflow.
        let _ = import(&deep, "x.urdf", None, None);
    }

    #[test]
    // The truncated π and τ literals are the point: they are what URDF files hold.
    #[allow(clippy::approx_constant)]
    fn limits_written_to_twelve_digits_are_whole_degrees() {
        let limit = |lower: &str, upper: &str| {
            import(
                &two_links(&format!("    <limit lower=\"{lower}\" upper=\"{upper}\"/>")),
                "x.urdf",
                None,
                None,
            )
            .unwrap()
            .robot
            .modules[0]
                .limits[0]
        };
        let two_pi = 360f64.to_radians();
        assert_eq!(limit("-6.28318530718", "6.28318530718"), [-two_pi, two_pi]);
        assert_eq!(
            limit("-3.141592653589793", "1.5707963267949"),
            [-std::f64::consts::PI, 90f64.to_radians()]
        );
        // Fewer digits, or not a rounded degree value: as written.
        assert_eq!(limit("-3.14159", "2.0"), [-3.14159, 2.0]);
        assert_eq!(limit("-6.28318530717", "1"), [-6.28318530717, 1.0]);
    }

    #[test]
    fn export_then_import_keeps_the_kinematics_of_the_builtins() {
        for robot in [builtin::mrr1(), builtin::arm6()] {
            let back = import(&export(&robot, false), "x.urdf", Some("base_link"), Some("tip"))
                .unwrap()
                .robot;
            let (a, b) = (Chain::new(&robot), Chain::new(&back));
            for q in [
                [0.3, -0.4, 0.1, 1.0, -2.0, 0.5],
                [-2.0, 1.0, 0.25, 0.0, 0.3, -1.2],
            ] {
                let q = &q[..robot.num_joint_variables()];
                let (pa, pb) = (a.tip(q), b.tip(q));
                assert!(
                    (pa.position - pb.position).norm() < 1e-12 && (pa.rotation - pb.rotation).norm() < 1e-12
                );
            }
            for (m, n) in robot.modules.iter().zip(&back.modules) {
                assert_eq!(m.joint, n.joint);
                assert_eq!(m.limits, n.limits);
            }
            assert_eq!(back.modules.last().unwrap().names.name.as_deref(), Some(TOOL));
            // No module is left at the PRY gimbal lock.
            assert!(
                back.modules
                    .iter()
                    .all(|m| m.pry.y.abs() < 45f64.to_radians() + 1e-12),
                "{back:?}"
            );
        }
    }
}
