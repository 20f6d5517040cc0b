//! Fixed-joint folding: the chain's URDF joints become six-parameter modules (the
//! conventions are in the module documentation of [`crate::urdf`]).

use super::chain::Walk;
use super::reader::{Description, Joint, Kind, Limit};
use super::{quarter_turn_for, rpy_matrix, tidy_angles, tidy_lengths, z_onto, Imported, Rigid, TOOL};
use crate::io::InputError;
use crate::joint::JointType;
use crate::robot::{Base, Drive, Inertial, Module, ModuleNames, Robot};
use crate::rotation::{pry_from_matrix, PryInverse};
use nalgebra::{Matrix3, Vector3};
use std::collections::BTreeMap;

/// Where the modules sit in the URDF, for patching the file (see [`super::patch`]).
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// Per moving joint: its index in the description, and the product of the fixed
    /// joints' origins between the previous moving joint (or the base) and it.
    pub moving: Vec<(usize, Rigid)>,
    /// Per moving joint k: the rotation from the URDF child frame of joint k to
    /// module k's frame after its joint (the axis alignment and the free quarter turn).
    pub after: Vec<Matrix3<f64>>,
    /// The fixed joints after the last moving joint (the tool transform).
    pub tail: Vec<usize>,
}

fn origin_of(j: &Joint) -> Rigid {
    Rigid {
        r: rpy_matrix(&j.origin.rpy.value),
        t: Vector3::from(j.origin.xyz.value),
    }
}

/// Significant digits of a decimal number's text (`6.28318530718` → 12).
fn significant_digits(text: &str) -> usize {
    let mantissa = text.split(['e', 'E']).next().unwrap_or("");
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    digits.trim_start_matches('0').len()
}

/// A value rounded to `digits` significant digits.
fn round_to(v: f64, digits: usize) -> f64 {
    format!("{:.*e}", digits.saturating_sub(1), v)
        .parse()
        .unwrap_or(v)
}

/// Radians of a limit written as `text` (value `rad`), taken as exact degrees when the
/// writer rounded a whole-looking degree value: when `text` has 12 or more
/// significant digits and the degree value rounded to 12 significant digits, turned
/// back to radians, reads as the same text (`6.28318530718` → 360° exactly). The
/// change is below half a unit of the text's last digit. Otherwise `rad` as written.
fn exact_limit(rad: f64, text: &str) -> f64 {
    let digits = significant_digits(text);
    if digits < 12 {
        return rad;
    }
    let degrees = round_to(rad.to_degrees(), 12);
    let back = degrees.to_radians();
    if round_to(back, digits) == rad {
        back
    } else {
        rad
    }
}

/// The module limits of a movable joint (radians, metres), checked.
fn limits(
    d: &Description,
    j: &Joint,
    joint: JointType,
    notes: &mut Vec<String>,
) -> Result<Vec<[f64; 2]>, InputError> {
    let default = || Module::default_limits(joint);
    if j.kind == Kind::Continuous {
        return Ok(default());
    }
    let Some(Limit {
        lower, upper, text, ..
    }) = &j.limit
    else {
        notes.push(format!("joint '{}' has no <limit>: default range", j.name));
        return Ok(default());
    };
    let field = format!("joint '{}'.limit", j.name);
    if !(upper - lower).is_finite() {
        return Err(d.error(
            j.at,
            &field,
            format!("the range [{lower}, {upper}] has no finite width"),
        ));
    }
    if joint == JointType::Revolute {
        for v in [lower, upper] {
            if !v.to_degrees().is_finite() {
                return Err(d.error(j.at, &field, format!("{v} rad is not a finite angle in degrees")));
            }
        }
    }
    if lower >= upper {
        notes.push(format!(
            "joint '{}' has an empty range [{lower}, {upper}]: default range",
            j.name
        ));
        return Ok(default());
    }
    Ok(vec![if joint == JointType::Revolute {
        [exact_limit(*lower, &text[0]), exact_limit(*upper, &text[1])]
    } else {
        [*lower, *upper]
    }])
}

/// Mass and centre of mass (in the frame of `link`) of `link` and the links rigidly
/// attached to it by fixed joints (any branch).
fn carried(d: &Description, link: &str, children: &BTreeMap<&str, Vec<usize>>) -> (f64, Vector3<f64>) {
    let inertial: BTreeMap<&str, (f64, [f64; 3])> = d
        .links
        .iter()
        .filter_map(|l| l.inertial.map(|i| (l.name.as_str(), i)))
        .collect();
    let (mut mass, mut moment) = (0.0, Vector3::zeros());
    let mut stack = vec![(link, Rigid::identity())];
    let mut visited = 0;
    while let Some((name, frame)) = stack.pop() {
        visited += 1;
        if visited > d.links.len() {
            break;
        }
        if let Some((m, com)) = inertial.get(name) {
            mass += m;
            moment += (frame.r * Vector3::from(*com) + frame.t) * *m;
        }
        for &j in children.get(name).map(Vec::as_slice).unwrap_or(&[]) {
            let joint = &d.joints[j];
            if joint.kind == Kind::Fixed {
                stack.push((joint.child.as_str(), frame.then(&origin_of(joint))));
            }
        }
    }
    (
        mass,
        if mass > 0.0 {
            moment / mass
        } else {
            Vector3::zeros()
        },
    )
}

/// The modules of the chain `walk` of `d`.
pub(crate) fn fold(d: &Description, walk: &Walk) -> Result<(Imported, Layout), InputError> {
    let mut notes = walk.notes.clone();
    let mut moving: Vec<(usize, Rigid)> = Vec::new();
    let mut folded: Vec<Vec<String>> = Vec::new();
    let mut pending = Rigid::identity();
    let mut pending_names = Vec::new();
    for &i in &walk.joints {
        let j = &d.joints[i];
        if j.kind == Kind::Fixed {
            pending = pending.then(&origin_of(j));
            pending_names.push(i);
            continue;
        }
        let axis = Vector3::from(j.axis);
        let norm = axis.norm();
        if !norm.is_finite() || norm < 1e-12 {
            return Err(d.error(
                j.axis_at,
                &format!("joint '{}'.axis", j.name),
                format!("axis ({}, {}, {}) is not a direction", axis.x, axis.y, axis.z),
            ));
        }
        if j.name == TOOL {
            return Err(d.error(
                j.at,
                &format!("joint '{}'.name", j.name),
                format!("a movable joint named '{TOOL}' would clash with the tool module's name"),
            ));
        }
        moving.push((i, pending));
        folded.push(pending_names.iter().map(|&f| d.joints[f].name.clone()).collect());
        pending = Rigid::identity();
        pending_names.clear();
    }
    if moving.is_empty() {
        return Err(InputError::file(
            d.file,
            format!(
                "no revolute, continuous or prismatic joint between --base '{}' and --tip '{}': nothing to calibrate",
                walk.base, walk.tip
            ),
        ));
    }
    folded.push(pending_names.iter().map(|&f| d.joints[f].name.clone()).collect());
    let tail = pending;
    let n = moving.len();
    let joint_of = |k: usize| &d.joints[moving[k].0];
    let origin = |k: usize| moving[k].1.then(&origin_of(joint_of(k)));
    let axis = |k: usize| Vector3::from(joint_of(k).axis).normalize();
    let align: Vec<Matrix3<f64>> = (0..n).map(|k| z_onto(&axis(k))).collect();
    // Module frame k (after the joint) = URDF child frame of joint k · A_k · G_{k+1};
    // the base frame is the base link's · G_0.
    let tail_rotation = align[n - 1].transpose() * tail.r;
    let mut turns = Vec::with_capacity(n + 1);
    turns.push(quarter_turn_for(&(origin(0).r * axis(0))));
    for (k, a) in align.iter().enumerate() {
        let next = if k + 1 < n {
            a.transpose() * origin(k + 1).r * axis(k + 1)
        } else {
            tail_rotation.column(2).into_owned()
        };
        turns.push(quarter_turn_for(&next));
    }
    let after: Vec<Matrix3<f64>> = (0..n).map(|k| align[k] * turns[k + 1]).collect();
    // From the URDF frame before joint k (the base link for k = 0) to module frames.
    let frame_in = |k: usize| Rigid::rotation(if k == 0 { turns[0] } else { after[k - 1] }.transpose());
    let pry = |r: &Matrix3<f64>| tidy_angles(pry_from_matrix(r, PryInverse::Atan2PositiveRoot));
    let mut children: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, j) in d.joints.iter().enumerate() {
        children.entry(j.parent.as_str()).or_default().push(i);
    }
    let mut modules: Vec<Module> = Vec::with_capacity(n + 1);
    let mut base_position = Vector3::zeros();
    for k in 0..n {
        let j = joint_of(k);
        let s = frame_in(k).then(&origin(k)).then(&Rigid::rotation(after[k]));
        if k == 0 {
            // In the base link's frame: the quarter turn G_0 is the base orientation.
            base_position = tidy_lengths(origin(0).t);
        } else {
            modules[k - 1].body = tidy_lengths(s.t);
        }
        let joint = if j.kind == Kind::Prismatic {
            JointType::Prismatic
        } else {
            JointType::Revolute
        };
        let (mass, com) = carried(d, &j.child, &children);
        modules.push(Module {
            joint,
            body: Vector3::zeros(),
            pry: pry(&s.r),
            limits: limits(d, j, joint, &mut notes)?,
            continuous: j.kind == Kind::Continuous,
            names: ModuleNames {
                name: Some(j.name.clone()),
                // The link the module's transform starts from (folded joints included).
                parent: Some(if k == 0 {
                    walk.base.clone()
                } else {
                    joint_of(k - 1).child.clone()
                }),
                child: Some(j.child.clone()),
            },
            inertial: (mass > 0.0).then(|| Inertial {
                mass,
                com: after[k].transpose() * com,
            }),
            drive: j.limit.as_ref().and_then(|l| match (l.effort, l.velocity) {
                (Some(effort), Some(velocity)) if effort > 0.0 && velocity > 0.0 => {
                    Some(Drive { effort, velocity })
                }
                _ => None,
            }),
            compliance: 0.0,
        });
    }
    let s_tail = frame_in(n).then(&tail);
    modules[n - 1].body = tidy_lengths(s_tail.t);
    modules.push(Module {
        joint: JointType::Fixed,
        pry: pry(&s_tail.r),
        names: ModuleNames {
            name: Some(TOOL.to_string()),
            parent: Some(joint_of(n - 1).child.clone()),
            child: Some(walk.tip.clone()),
        },
        ..Default::default()
    });
    let folded: Vec<(usize, Vec<String>)> = folded
        .into_iter()
        .enumerate()
        .filter(|(_, f)| !f.is_empty())
        .collect();
    for (k, names) in &folded {
        let module = k + 1;
        let on = if *k < n {
            format!("joint '{}'", joint_of(*k).name)
        } else {
            format!("fixed joint '{}'", names.last().expect("not empty"))
        };
        notes.push(format!(
            "module {module} ({}) folds fixed joint(s) {}; export-urdf --urdf puts its correction on {on}",
            modules[*k].names.name.as_deref().unwrap_or(TOOL),
            names.join(", ")
        ));
    }
    notes.extend(d.skipped_note());
    let robot = Robot {
        name: if d.name.is_empty() {
            "robot".into()
        } else {
            d.name.clone()
        },
        base: Base {
            position: base_position,
            orientation: pry(&turns[0]),
        },
        modules,
        target: None,
        reconfiguration: None,
        calibration: None,
    };
    let last = moving[n - 1].0;
    let layout = Layout {
        tail: walk
            .joints
            .iter()
            .copied()
            .skip_while(|&i| i != last)
            .skip(1)
            .collect(),
        moving,
        after,
    };
    Ok((Imported { robot, notes, folded }, layout))
}
