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
//!   vector; when that offset also rotates (including the last `Aᵀ`), a trailing
//!   `fixed` module carries the rotation (its six errors are the tool calibration).
//!
//! A frame's rotation about its own z axis is free (it commutes with the joint's
//! motion). It is used for one thing: PRY angles are gimbal-locked at θy = ±90°,
//! where the three angle errors of a module span only two directions (Φ of Eq. 4.25
//! is singular) and one orientation error of the module could not be identified.
//! θy = asin of the x component of the module's joint axis in the previous frame, so
//! when that component exceeds sin 45° the previous frame (the base, for module 1) is
//! turned a quarter turn about its z axis, which makes |θy| < 45°.
//!
//! Joint types: revolute and continuous → `revolute`, prismatic → `prismatic`,
//! fixed → folded as above; floating, planar and spherical URDF joints, and mimic
//! joints, are refused. Limits carry over (radians and metres in URDF; degrees and
//! metres in the TOML); a revolute or prismatic joint without a usable range
//! (missing, infinite or empty) and continuous joints get the default limits.
//!
//! Export writes, per module in chain order, a joint whose origin is
//! `Trans(b_s of the previous module)·R_s` (the base pose for the first) and whose
//! axis is z; cylindrical, universal and spherical modules become two or three
//! joints about/along z, y, x with zero-length links between them (same joint
//! variables in the same order); a fixed joint to link `tip` carries the last body
//! vector. Joint `mK_joint` is module K as listed.

use crate::io::{format_number, InputError};
use crate::joint::JointType;
use crate::kinematics::Chain;
use crate::robot::{Base, Module, Robot};
use crate::rotation::{exp_so3, pry_from_matrix, rot_x, rot_y, rot_z, PryInverse};
use nalgebra::{Matrix3, Vector3};
use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;

/// A rigid transform `x ↦ r·x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rigid {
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

/// Line (1-based) of the `<tag … name="name" …>` element in `text`, when found.
fn element_line(text: &str, tag: &str, name: &str) -> Option<usize> {
    let open = format!("<{tag}");
    let wanted = [format!("name=\"{name}\""), format!("name='{name}'")];
    let mut from = 0;
    while let Some(found) = text[from..].find(&open) {
        let start = from + found;
        let end = text[start..].find('>').map(|e| start + e).unwrap_or(text.len());
        let element = &text[start..end];
        let normalised: String = element
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
            .replace(" = ", "=");
        if wanted.iter().any(|w| normalised.contains(w.as_str())) {
            return Some(text[..start].matches('\n').count() + 1);
        }
        from = start + open.len();
    }
    None
}

/// The URDF parser recurses once per level of element nesting: deeper files are
/// refused before it sees them (they would overflow the stack). URDFs nest 5 or 6.
const MAX_NESTING: usize = 100;

/// The outline of an XML text, for messages (the URDF parser does not say where).
/// Comments, processing instructions, declarations and CDATA are skipped; attribute
/// values are not parsed.
#[derive(Debug, Default, PartialEq)]
struct Outline {
    /// Where the element nesting first breaks: the line and what is wrong.
    broken: Option<(usize, String)>,
    /// The line where the nesting goes deeper than [`MAX_NESTING`].
    too_deep: Option<usize>,
    /// Byte ranges of the root element's children (up to where the nesting breaks).
    children: Vec<Range<usize>>,
}

fn outline(text: &str) -> Outline {
    let line_at = |i: usize| text[..i].matches('\n').count() + 1;
    let mut out = Outline::default();
    // Open elements: name and byte offset (lines are counted only for a message).
    let mut open: Vec<(String, usize)> = Vec::new();
    let mut i = 0;
    while let Some(found) = text[i..].find('<') {
        let start = i + found;
        let rest = &text[start..];
        let skip = [("<!--", "-->"), ("<![CDATA[", "]]>"), ("<?", "?>"), ("<!", ">")]
            .iter()
            .find(|(opening, _)| rest.starts_with(opening));
        if let Some((_, closing)) = skip {
            match rest.find(closing) {
                Some(end) => {
                    i = start + end + closing.len();
                    continue;
                }
                None => {
                    out.broken = Some((line_at(start), "unterminated comment or declaration".into()));
                    return out;
                }
            }
        }
        let Some(end) = rest.find('>') else {
            out.broken = Some((line_at(start), "a tag is not closed with '>'".into()));
            return out;
        };
        let tag = &rest[1..end];
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '/')
            .collect();
        let element_start = if tag.starts_with('/') {
            match open.pop() {
                Some((opened, from)) if opened == name => Some(from),
                Some((opened, from)) => {
                    let why = format!("</{name}> closes <{opened}> of line {}", line_at(from));
                    out.broken = Some((line_at(start), why));
                    return out;
                }
                None => {
                    out.broken = Some((line_at(start), format!("</{name}> closes nothing")));
                    return out;
                }
            }
        } else if tag.ends_with('/') {
            Some(start)
        } else if open.len() == MAX_NESTING {
            out.too_deep = Some(line_at(start));
            return out;
        } else {
            open.push((name, start));
            None
        };
        i = start + end + 1;
        if let (Some(from), 1) = (element_start, open.len()) {
            out.children.push(from..i);
        }
    }
    if let Some((name, from)) = open.pop() {
        out.broken = Some((line_at(from), format!("<{name}> is never closed")));
    }
    out
}

/// The first child of the root element that the URDF parser refuses as the root's
/// only child, for messages (the parser's errors do not say which element is wrong):
/// its line and `joint 'name'`, `link 'name'` (its tag when it has no name).
fn refused_element(text: &str, children: &[Range<usize>]) -> Option<(usize, String)> {
    let (first, last) = (children.first()?, children.last()?);
    let (head, tail) = (&text[..first.start], &text[last.end..]);
    // A root element refused without its children: no child is to blame.
    urdf_rs::read_from_string(&format!("{head}{tail}")).ok()?;
    children.iter().find_map(|child| {
        let element = &text[child.clone()];
        urdf_rs::read_from_string(&format!("{head}{element}{tail}")).err()?;
        let tag: String = element[1..]
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '/' && *c != '>')
            .collect();
        let opening = &element[..element.find('>').unwrap_or(element.len())];
        let name = opening.match_indices("name").find_map(|(at, _)| {
            if !opening[..at].ends_with(char::is_whitespace) {
                return None;
            }
            let value = opening[at + 4..].trim_start().strip_prefix('=')?.trim_start();
            let quote = value.chars().next().filter(|q| matches!(q, '"' | '\''))?;
            value[1..].split(quote).next()
        });
        let field = match name {
            Some(name) => format!("{tag} '{name}'"),
            None => tag,
        };
        Some((text[..child.start].matches('\n').count() + 1, field))
    })
}

/// One moving joint of the chain, in URDF terms.
struct MovingJoint {
    joint: JointType,
    /// Fixed joints since the previous moving joint, times this joint's origin.
    origin: Rigid,
    /// Unit axis in the joint frame.
    axis: Vector3<f64>,
    limits: Vec<[f64; 2]>,
}

/// Import the chain from link `base` to link `tip` of URDF `text` (named `file` in
/// messages). `None` for `base` is the URDF's root link; `None` for `tip` is its only
/// leaf link (an error when there are several).
pub fn import(text: &str, file: &str, base: Option<&str>, tip: Option<&str>) -> Result<Robot, InputError> {
    let outline = outline(text);
    if let Some(line) = outline.too_deep {
        return Err(InputError::at(
            file,
            line,
            None,
            format!("malformed URDF: elements are nested deeper than {MAX_NESTING} levels"),
        ));
    }
    let urdf = urdf_rs::read_from_string(text).map_err(|e| {
        let e = e.to_string();
        let message = format!(
            "malformed URDF: {}",
            e.lines().map(str::trim).collect::<Vec<_>>().join("; ")
        );
        match &outline.broken {
            Some((line, why)) => InputError::at(file, *line, None, format!("{message} ({why})")),
            None => match refused_element(text, &outline.children) {
                Some((line, element)) => InputError::at(file, line, Some(&element), message),
                None => InputError::file(file, message),
            },
        }
    })?;
    let joint_error = |name: &str, field: &str, message: String| match element_line(text, "joint", name) {
        Some(line) => InputError::at(file, line, Some(&format!("joint '{name}'.{field}")), message),
        None => InputError::file(file, format!("joint '{name}': {field}: {message}")),
    };
    let mut links = BTreeSet::new();
    for link in &urdf.links {
        if !links.insert(link.name.as_str()) {
            return Err(match element_line(text, "link", &link.name) {
                Some(line) => InputError::at(
                    file,
                    line,
                    Some("link"),
                    format!("link '{}' is declared twice", link.name),
                ),
                None => InputError::file(file, format!("link '{}' is declared twice", link.name)),
            });
        }
    }
    if links.is_empty() {
        return Err(InputError::file(file, "the URDF has no <link>"));
    }
    // Parent joint of every child link.
    let mut parent_joint: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    let mut joint_names = BTreeSet::new();
    for j in &urdf.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(joint_error(&j.name, "name", "joint declared twice".into()));
        }
        for (field, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(joint_error(
                    &j.name,
                    field,
                    format!("link '{link}' is not declared (missing <link name=\"{link}\">)"),
                ));
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(joint_error(
                &j.name,
                "child",
                format!("link '{}' is the child of two joints: not a tree", j.child.link),
            ));
        }
    }
    let list = |names: &mut dyn Iterator<Item = &str>| names.collect::<Vec<_>>().join(", ");
    let roots: Vec<&str> = links
        .iter()
        .copied()
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let parents: BTreeSet<&str> = urdf.joints.iter().map(|j| j.parent.link.as_str()).collect();
    let leaves: Vec<&str> = links.iter().copied().filter(|l| !parents.contains(l)).collect();
    let known = |option: &str, name: &str| -> Result<(), InputError> {
        if links.contains(name) {
            Ok(())
        } else {
            Err(InputError::file(
                file,
                format!(
                    "{option} '{name}': no such link (links: {})",
                    list(&mut links.iter().copied())
                ),
            ))
        }
    };
    let base = match base {
        Some(b) => {
            known("--base", b)?;
            b
        }
        None => match roots.as_slice() {
            [only] => only,
            _ => {
                return Err(InputError::file(
                    file,
                    format!(
                        "the URDF has {} root links ({}): choose one with --base",
                        roots.len(),
                        roots.join(", ")
                    ),
                ))
            }
        },
    };
    let tip = match tip {
        Some(t) => {
            known("--tip", t)?;
            t
        }
        None => match leaves.as_slice() {
            [only] => only,
            _ => {
                return Err(InputError::file(
                    file,
                    format!(
                        "the URDF has {} leaf links ({}): choose one with --tip",
                        leaves.len(),
                        leaves.join(", ")
                    ),
                ))
            }
        },
    };
    // Walk up from the tip to the base.
    let mut chain = Vec::new();
    let mut at = tip;
    while at != base {
        match parent_joint.get(at) {
            Some(j) => {
                if chain.len() > urdf.joints.len() {
                    return Err(InputError::file(file, "the joints form a cycle"));
                }
                chain.push(*j);
                at = j.parent.link.as_str();
            }
            None => {
                return Err(InputError::file(
                    file,
                    format!("--tip '{tip}' is not below --base '{base}': the chain up from '{tip}' ends at root link '{at}'"),
                ))
            }
        }
    }
    chain.reverse();
    // Moving joints with their accumulated origins; the fixed tail.
    let mut moving = Vec::new();
    let mut pending = Rigid::identity();
    for j in &chain {
        let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        if !finite(&j.origin.xyz) || !finite(&j.origin.rpy) {
            return Err(joint_error(
                &j.name,
                "origin",
                "xyz and rpy must be finite numbers".into(),
            ));
        }
        let origin = pending.then(&Rigid {
            r: rpy_matrix(&j.origin.rpy),
            t: Vector3::from(j.origin.xyz.0),
        });
        let joint = match j.joint_type {
            urdf_rs::JointType::Fixed => {
                pending = origin;
                continue;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointType::Revolute,
            urdf_rs::JointType::Prismatic => JointType::Prismatic,
            ref other => {
                return Err(joint_error(
                    &j.name,
                    "type",
                    format!("{other:?} joints are not supported (revolute, continuous, prismatic, fixed)")
                        .to_lowercase(),
                ))
            }
        };
        if let Some(m) = &j.mimic {
            return Err(joint_error(
                &j.name,
                "mimic",
                format!("mimics joint '{}': coupled joints are not supported", m.joint),
            ));
        }
        let axis = Vector3::from(j.axis.xyz.0);
        let norm = axis.norm();
        if !norm.is_finite() || norm < 1e-12 {
            return Err(joint_error(
                &j.name,
                "axis",
                format!("axis ({}, {}, {}) is not a direction", axis.x, axis.y, axis.z),
            ));
        }
        let range = [j.limit.lower, j.limit.upper];
        let usable = j.joint_type != urdf_rs::JointType::Continuous
            && range.iter().all(|v| v.is_finite())
            && range[0] < range[1];
        moving.push(MovingJoint {
            joint,
            origin,
            axis: axis / norm,
            limits: if usable {
                vec![range]
            } else {
                Module::default_limits(joint)
            },
        });
        pending = Rigid::identity();
    }
    if moving.is_empty() {
        return Err(InputError::file(
            file,
            format!("no revolute, continuous or prismatic joint between --base '{base}' and --tip '{tip}': nothing to calibrate"),
        ));
    }
    let tail = pending;
    let n = moving.len();
    let align: Vec<Matrix3<f64>> = moving.iter().map(|m| z_onto(&m.axis)).collect();
    // Module frame k (after the joint) = URDF child frame of joint k · A_k · G_k; the
    // base frame is the base link's · G_0. S_k = G_{k−1}ᵀ A_{k−1}ᵀ O_k A_k G_k.
    let tail_rotation = align[n - 1].transpose() * tail.r;
    let trailing = (tail_rotation - Matrix3::identity()).norm() > 1e-14;
    let mut turns = Vec::with_capacity(n + 1);
    turns.push(quarter_turn_for(&(moving[0].origin.r * moving[0].axis)));
    for k in 0..n {
        let next = if k + 1 < n {
            align[k].transpose() * moving[k + 1].origin.r * moving[k + 1].axis
        } else if trailing {
            tail_rotation.column(2).into_owned()
        } else {
            Vector3::z()
        };
        turns.push(quarter_turn_for(&next));
    }
    let frame_out = |k: usize| -> Rigid {
        // From URDF frame of joint k (k = 0: base link) to module frame k.
        Rigid::rotation(if k == 0 { turns[0] } else { align[k - 1] * turns[k] })
    };
    let frame_in = |k: usize| -> Rigid {
        let f = frame_out(k);
        Rigid::rotation(f.r.transpose())
    };
    let pry = |r: &Matrix3<f64>| tidy_angles(pry_from_matrix(r, PryInverse::Atan2PositiveRoot));
    let mut modules = Vec::with_capacity(n + 1);
    let mut base_position = Vector3::zeros();
    for k in 0..n {
        let s = frame_in(k).then(&moving[k].origin).then(&frame_out(k + 1));
        if k == 0 {
            // In the base link's frame: the quarter turn G_0 is the base orientation.
            base_position = tidy_lengths(moving[0].origin.t);
        } else {
            let previous: &mut Module = &mut modules[k - 1];
            previous.body = tidy_lengths(s.t);
        }
        modules.push(Module {
            joint: moving[k].joint,
            body: Vector3::zeros(),
            pry: pry(&s.r),
            limits: moving[k].limits.clone(),
            ..Default::default()
        });
    }
    let s_tail = frame_in(n).then(&tail);
    modules[n - 1].body = tidy_lengths(s_tail.t);
    if trailing {
        modules.push(Module {
            joint: JointType::Fixed,
            body: Vector3::zeros(),
            pry: pry(&s_tail.r),
            limits: Vec::new(),
            ..Default::default()
        });
    }
    Ok(Robot {
        name: if urdf.name.is_empty() {
            "robot".into()
        } else {
            urdf.name.clone()
        },
        base: Base {
            position: base_position,
            orientation: pry(&turns[0]),
        },
        modules,
        target: None,
        reconfiguration: None,
        calibration: None,
    })
}

fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

fn triple(v: &[f64; 3]) -> String {
    v.iter().map(|x| format_number(*x)).collect::<Vec<_>>().join(" ")
}

/// Write `robot` as URDF (chain order; see the module documentation). Its forward
/// kinematics from link `base_link` to link `tip`, with the joint variables in
/// chain order, equals mrrcal's.
pub fn export(robot: &Robot) -> String {
    let chain = Chain::new(robot);
    let mut out = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">\n",
        xml_escape(&robot.name)
    );
    out.push_str(
        "  <!-- written by mrrcal: six-parameter model (Lin 2008) as URDF; joint mK_joint is module K -->\n",
    );
    if let Some(c) = &robot.calibration {
        out.push_str(&format!(
            "  <!-- calibrated by {} from {} on {} (mrrcal {}) -->\n",
            xml_escape(&c.solver).replace("--", "- -"),
            xml_escape(&c.dataset).replace("--", "- -"),
            xml_escape(&c.date),
            xml_escape(&c.version)
        ));
    }
    out.push_str("  <link name=\"base_link\"/>\n");
    let mut parent = "base_link".to_string();
    let mut offset = Rigid {
        r: chain.base_rotation,
        t: chain.base_position,
    };
    let mut joint = |out: &mut String,
                     name: &str,
                     kind: &str,
                     origin: &Rigid,
                     axis: &str,
                     limit: Option<[f64; 2]>,
                     child: &str| {
        out.push_str(&format!("  <link name=\"{child}\"/>\n"));
        out.push_str(&format!("  <joint name=\"{name}\" type=\"{kind}\">\n"));
        out.push_str(&format!(
            "    <origin xyz=\"{}\" rpy=\"{}\"/>\n",
            triple(&origin.t.map(tidy_length).into()),
            triple(&rpy_from_matrix(&origin.r).map(tidy_angle))
        ));
        out.push_str(&format!(
            "    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n"
        ));
        if kind != "fixed" {
            out.push_str(&format!("    <axis xyz=\"{axis}\"/>\n"));
        }
        if let Some([lo, hi]) = limit {
            out.push_str(&format!(
                "    <limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"0\"/>\n",
                format_number(lo),
                format_number(hi)
            ));
        }
        out.push_str("  </joint>\n");
        parent = child.to_string();
    };
    for link in &chain.links {
        let module = &robot.modules[link.module];
        let k = link.module + 1;
        let origin = offset.then(&Rigid::rotation(link.static_rotation));
        let identity = Rigid::identity();
        let parts: &[(&str, &str, &str)] = match link.joint {
            JointType::Revolute => &[("", "revolute", "0 0 1")],
            JointType::Prismatic => &[("", "prismatic", "0 0 1")],
            JointType::Cylindrical => &[("_rot", "revolute", "0 0 1"), ("_slide", "prismatic", "0 0 1")],
            JointType::Universal => &[("_z", "revolute", "0 0 1"), ("_y", "revolute", "0 1 0")],
            JointType::Spherical => &[
                ("_z", "revolute", "0 0 1"),
                ("_y", "revolute", "0 1 0"),
                ("_x", "revolute", "1 0 0"),
            ],
            JointType::Fixed => &[("", "fixed", "")],
        };
        for (i, (suffix, kind, axis)) in parts.iter().enumerate() {
            let child = if i + 1 == parts.len() {
                format!("m{k}_link")
            } else {
                format!("m{k}_link{suffix}")
            };
            joint(
                &mut out,
                &format!("m{k}_joint{suffix}"),
                kind,
                if i == 0 { &origin } else { &identity },
                axis,
                module.limits.get(i).copied(),
                &child,
            );
        }
        offset = Rigid {
            r: Matrix3::identity(),
            t: link.body,
        };
    }
    joint(&mut out, "tip_joint", "fixed", &offset, "", None, "tip");
    out.push_str("</robot>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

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

    #[test]
    fn nesting_errors_are_located() {
        let good = "<?xml version=\"1.0\"?>\n<!-- a <b> -->\n<robot>\n  <link name=\"a\"/>\n  <joint name=\"j\">\n    <x/>\n  </joint >\n</robot>\n";
        let found = outline(good);
        assert_eq!((found.broken, found.too_deep), (None, None));
        let children: Vec<&str> = found.children.iter().map(|c| &good[c.clone()]).collect();
        assert_eq!(
            children,
            ["<link name=\"a\"/>", "<joint name=\"j\">\n    <x/>\n  </joint >"]
        );
        let bad = "<robot>\n  <link name=\"a\">\n  <joint name=\"j\">\n  </joint>\n</robot>\n";
        assert_eq!(
            outline(bad).broken,
            Some((5, "</robot> closes <link> of line 2".into()))
        );
        assert_eq!(
            outline("<robot>\n<link>").broken,
            Some((2, "<link> is never closed".into()))
        );
        // Only the tag's name is quoted: the message stays on one line.
        assert_eq!(
            outline("<robot>\n<link>\n</link?\n </robot>").broken,
            Some((3, "</link?> closes <link> of line 2".into()))
        );
    }

    #[test]
    fn nesting_too_deep_for_the_parser_is_refused_before_it_overflows_the_stack() {
        let deep = |levels: usize| {
            format!(
                "<robot name=\"r\">\n<link name=\"a\">\n{}{}</link>\n</robot>\n",
                "<visual>".repeat(levels),
                "</visual>".repeat(levels)
            )
        };
        assert_eq!(outline(&deep(MAX_NESTING - 2)).too_deep, None);
        let e = import(&deep(100_000), "x.urdf", None, None).unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.message.contains("nested deeper than 100 levels"), "{e}");
    }

    #[test]
    fn values_the_parser_refuses_are_located_at_their_element() {
        let joint = |origin: &str| {
            format!(
                "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\"/>\n  <joint name='j' type=\"revolute\">\n    \
                 <origin xyz=\"{origin}\"/>\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n  </joint>\n</robot>\n"
            )
        };
        assert!(import(&joint("0 0 1"), "x.urdf", None, None).is_ok());
        for bad in ["0 0 abc", "0 0", "1,2,3"] {
            let e = import(&joint(bad), "x.urdf", None, None).unwrap_err();
            assert_eq!((e.line, e.field.as_deref()), (Some(4), Some("joint 'j'")), "{e}");
            assert!(e.message.starts_with("malformed URDF"), "{e}");
        }
        let link = "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\">\n    <inertial><mass value=\"x\"/></inertial>\n  </link>\n</robot>\n";
        let e = import(link, "x.urdf", None, None).unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("link 'b'")), "{e}");
    }

    #[test]
    fn element_lines_are_found() {
        let text = "<robot>\n  <link name=\"a\"/>\n  <joint\n    name = \"j1\" type=\"fixed\">\n</robot>";
        assert_eq!(element_line(text, "link", "a"), Some(2));
        assert_eq!(element_line(text, "joint", "j1"), Some(3));
        assert_eq!(element_line(text, "joint", "j2"), None);
    }

    #[test]
    fn export_then_import_keeps_the_kinematics_of_the_builtins() {
        for robot in [builtin::mrr1(), builtin::arm6()] {
            let back = import(&export(&robot), "x.urdf", Some("base_link"), Some("tip")).unwrap();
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
