//! Patch export: the original URDF file with only the `<origin xyz rpy>` attribute
//! values of the chain's joints changed, so that its forward kinematics from the base
//! to the tip is the calibrated robot's; every other byte stays as it was.

use super::export::origin_values;
use super::fold::{fold, Layout};
use super::reader::{read, Joint, Kind};
use super::{chain, rpy_matrix, Rigid, TOOL};
use crate::io::InputError;
use crate::robot::Robot;
use nalgebra::Vector3;
use std::ops::Range;

/// A patched URDF and what the patch did.
#[derive(Debug, Clone, PartialEq)]
pub struct Patched {
    /// The file's new text.
    pub text: String,
    /// One sentence per decision (which origins changed, where corrections went).
    pub notes: Vec<String>,
}

/// An origin within this (m, and per rotation-matrix entry) of the original keeps its
/// text: above the rounding residue the import clears (1e-14), far below any
/// calibration's correction.
const UNCHANGED: f64 = 1e-13;

/// Text edits: replace `range` with `text` (an empty range inserts).
type Edit = (Range<usize>, String);

/// The edits that give `joint` the origin `new` (none when it already has it).
fn set_origin(joint: &Joint, new: &Rigid) -> Vec<Edit> {
    let old = Rigid {
        r: rpy_matrix(&joint.origin.rpy.value),
        t: Vector3::from(joint.origin.xyz.value),
    };
    if (old.t - new.t).amax() <= UNCHANGED && (old.r - new.r).amax() <= UNCHANGED {
        return Vec::new();
    }
    let (xyz, rpy) = origin_values(new);
    let Some(element) = joint.origin.element else {
        return vec![(
            joint.insert_at..joint.insert_at,
            format!("<origin xyz=\"{xyz}\" rpy=\"{rpy}\"/>\n{}", joint.indent),
        )];
    };
    let after_name = element + "<origin".len();
    [
        (&joint.origin.xyz.range, "xyz", xyz),
        (&joint.origin.rpy.range, "rpy", rpy),
    ]
    .into_iter()
    .map(|(range, name, value)| match range {
        Some(r) => (r.clone(), value),
        None => (after_name..after_name, format!(" {name}=\"{value}\"")),
    })
    .collect()
}

/// Patch URDF `original` (named `file`) with the calibrated `robot`, an import of
/// that file's chain from `base` to `tip` (default: the names its first and last
/// modules carry). The modules are matched to the URDF joints by name, in chain
/// order, with the trailing `tool` module last. Module k's new transform (from the
/// previous joint's frame through its static rotation, see [`crate::urdf`]) goes on
/// joint k's own origin, the fixed joints folded before it unchanged; the tool
/// transform goes on the last fixed joint of the tool (the one whose child is the
/// tip), or, when the tip is the last movable joint's child, on a new fixed joint to
/// a new link `TIP_calibrated` added before `</robot>`. With `include_frame`, the
/// measurement frame (`[calibration] frame`) is composed before the first joint.
pub fn patch(
    original: &str,
    file: &str,
    robot: &Robot,
    base: Option<&str>,
    tip: Option<&str>,
    include_frame: bool,
) -> Result<Patched, InputError> {
    let d = read(original, file)?;
    let base = base.or(robot.modules.first().and_then(|m| m.names.parent.as_deref()));
    let tip = tip.or(robot.modules.last().and_then(|m| m.names.child.as_deref()));
    let walk = chain::walk(&d, base, tip)?;
    let (_, layout) = fold(&d, &walk)?;
    let Layout { moving, after, tail } = &layout;
    let n = moving.len();
    let wanted: Vec<&str> = moving
        .iter()
        .map(|(j, _)| d.joints[*j].name.as_str())
        .chain([TOOL])
        .collect();
    let calibrated = &robot.modules;
    if robot.reconfiguration.is_some() {
        return Err(InputError::file(
            file,
            "the robot has a path matrix: only an imported chain can patch its URDF",
        ));
    }
    for (k, name) in wanted.iter().enumerate() {
        let found = calibrated.get(k).and_then(|m| m.names.name.as_deref());
        if found != Some(*name) {
            let has = calibrated.iter().any(|m| m.names.name.as_deref() == Some(*name));
            return Err(InputError::file(
                file,
                if has {
                    format!("module {} of the robot is not joint '{name}': the modules are not in the chain order of {file}", k + 1)
                } else {
                    format!(
                        "the robot has no module named '{name}' (joint {} of the chain from '{}' to '{}')",
                        k + 1,
                        walk.base,
                        walk.tip
                    )
                },
            ));
        }
    }
    if calibrated.len() != n + 1 {
        return Err(InputError::file(
            file,
            format!(
                "the robot has {} modules, the chain of {file} {} (its joints and the tool)",
                calibrated.len(),
                n + 1
            ),
        ));
    }
    for (k, (j, _)) in moving.iter().enumerate() {
        let expected = if d.joints[*j].kind == Kind::Prismatic {
            "prismatic"
        } else {
            "revolute"
        };
        if calibrated[k].joint.as_str() != expected {
            return Err(InputError::file(
                file,
                format!(
                    "module {} ('{}') is {}, joint '{}' of {file} {expected}",
                    k + 1,
                    wanted[k],
                    calibrated[k].joint.as_str(),
                    wanted[k]
                ),
            ));
        }
    }
    let mut notes = Vec::new();
    let frame = robot.calibration.as_ref().and_then(|c| c.frame);
    // P_k: from the frame before module k's static rotation to module k's frame.
    let mut previous = Rigid::of_pose(&robot.base.position, &robot.base.orientation);
    if let (Some(f), true) = (frame, include_frame) {
        previous = Rigid::of_pose(&f.position, &f.orientation).then(&previous);
        notes.push(format!(
            "the measurement frame is included: '{}' is the measurement frame",
            walk.base
        ));
    }
    let mut edits: Vec<Edit> = Vec::new();
    for k in 0..=n {
        let p = previous.then(&Rigid::rotation(crate::rotation::pry_matrix(&calibrated[k].pry)));
        previous = Rigid {
            r: nalgebra::Matrix3::identity(),
            t: calibrated[k].body,
        };
        let before = if k == 0 {
            Rigid::identity()
        } else {
            Rigid::rotation(after[k - 1])
        };
        if k < n {
            // O_k = after_{k−1}·P_k·after_kᵀ, folded fixed joints F_k before: J = F_k⁻¹·O_k.
            let o = before.then(&p).then(&Rigid::rotation(after[k].transpose()));
            let (j, folded) = &moving[k];
            edits.extend(set_origin(&d.joints[*j], &folded.inverse().then(&o)));
        } else {
            let tool = before.then(&p).then(&previous);
            match tail.split_last() {
                Some((last, rest)) => {
                    let prefix = rest.iter().fold(Rigid::identity(), |acc, &i| {
                        acc.then(&Rigid {
                            r: rpy_matrix(&d.joints[i].origin.rpy.value),
                            t: Vector3::from(d.joints[i].origin.xyz.value),
                        })
                    });
                    edits.extend(set_origin(&d.joints[*last], &prefix.inverse().then(&tool)));
                }
                None => {
                    let identity = tool.t.amax() <= UNCHANGED
                        && (tool.r - nalgebra::Matrix3::identity()).amax() <= UNCHANGED;
                    if !identity {
                        let (xyz, rpy) = origin_values(&tool);
                        let link = format!("{}_calibrated", walk.tip);
                        notes.push(format!(
                            "the tip '{}' is the child of the last movable joint: the calibrated tool frame is a new link '{link}'",
                            walk.tip
                        ));
                        edits.push((
                            d.end..d.end,
                            format!(
                                "  <joint name=\"{link}_joint\" type=\"fixed\">\n    <origin xyz=\"{xyz}\" rpy=\"{rpy}\"/>\n    <parent link=\"{}\"/>\n    <child link=\"{link}\"/>\n  </joint>\n  <link name=\"{link}\"/>\n",
                                walk.tip
                            ),
                        ));
                    }
                }
            }
        }
    }
    edits.sort_by_key(|(r, _)| (r.start, r.end));
    let mut text = String::with_capacity(original.len() + 256);
    let mut at = 0;
    for (range, new) in &edits {
        text.push_str(&original[at..range.start]);
        text.push_str(new);
        at = range.end;
    }
    text.push_str(&original[at..]);
    notes.insert(0, format!("{} origin value(s) changed", edits.len()));
    Ok(Patched { text, notes })
}
