//! The serial chain from a base link down to a tip link of a URDF tree: the tree is
//! checked (links declared once, one parent per link, no cycle), the base defaults
//! to the root link and the tip to the only leaf reached through movable joints, and
//! the joints of the chain are checked to be ones a module can represent.

use super::reader::{Description, Joint, Kind};
use crate::io::InputError;
use std::collections::{BTreeMap, BTreeSet};

/// The chain: indices into `Description::joints`, from the base down to the tip.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Walk {
    pub base: String,
    pub tip: String,
    pub joints: Vec<usize>,
    /// How the base and tip were chosen, when by default.
    pub notes: Vec<String>,
}

/// Why a joint cannot be a module of the chain, if it cannot.
fn unrepresentable(j: &Joint) -> Option<String> {
    if let Kind::Other(kind) = &j.kind {
        return Some(match kind.as_str() {
            "floating" | "planar" => format!(
                "a {kind} joint has {} free variables and no axis: a chain module cannot represent it",
                if kind == "floating" { 6 } else { 3 }
            ),
            "" => "the joint has no type=\"…\"".to_string(),
            other => {
                format!("type '{other}' is not a URDF joint type (revolute, continuous, prismatic, fixed)")
            }
        });
    }
    j.mimic.as_ref().map(|m| {
        format!("mimics joint '{m}': a coupled joint has no variable of its own, so it cannot be a module of the chain")
    })
}

/// Walk `d` from `base` to `tip` (`None`: the defaults above).
pub(crate) fn walk(d: &Description, base: Option<&str>, tip: Option<&str>) -> Result<Walk, InputError> {
    let mut links = BTreeMap::new();
    for link in &d.links {
        if links.insert(link.name.as_str(), link.at).is_some() {
            return Err(d.error(link.at, "link", format!("link '{}' is declared twice", link.name)));
        }
    }
    if links.is_empty() {
        return Err(InputError::file(d.file, "the URDF has no <link>"));
    }
    let mut parent_joint: BTreeMap<&str, usize> = BTreeMap::new();
    let mut children: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    let mut names = BTreeSet::new();
    for (i, j) in d.joints.iter().enumerate() {
        let field = |f: &str| format!("joint '{}'.{f}", j.name);
        if !names.insert(j.name.as_str()) {
            return Err(d.error(j.at, &field("name"), "joint declared twice"));
        }
        for (f, link) in [("parent", &j.parent), ("child", &j.child)] {
            if !links.contains_key(link.as_str()) {
                return Err(d.error(
                    j.at,
                    &field(f),
                    format!("link '{link}' is not declared (missing <link name=\"{link}\">)"),
                ));
            }
        }
        if parent_joint.insert(j.child.as_str(), i).is_some() {
            return Err(d.error(
                j.at,
                &field("child"),
                format!("link '{}' is the child of two joints: not a tree", j.child),
            ));
        }
        children.entry(j.parent.as_str()).or_default().push(i);
    }
    let mut notes = Vec::new();
    let known = |option: &str, name: &str| -> Result<(), InputError> {
        if links.contains_key(name) {
            Ok(())
        } else {
            let all: Vec<&str> = links.keys().copied().collect();
            Err(InputError::file(
                d.file,
                format!("{option} '{name}': no such link (links: {})", all.join(", ")),
            ))
        }
    };
    let base = match base {
        Some(b) => {
            known("--base", b)?;
            b.to_string()
        }
        None => {
            let roots: Vec<&str> = links
                .keys()
                .copied()
                .filter(|l| !parent_joint.contains_key(l))
                .collect();
            match roots.as_slice() {
                [only] => {
                    notes.push(format!("base: the root link '{only}'"));
                    only.to_string()
                }
                _ => {
                    return Err(InputError::file(
                        d.file,
                        format!(
                            "the URDF has {} root links ({}): choose one with --base",
                            roots.len(),
                            roots.join(", ")
                        ),
                    ))
                }
            }
        }
    };
    let tip = match tip {
        Some(t) => {
            known("--tip", t)?;
            t.to_string()
        }
        None => {
            let (candidates, leaves) = tips(d, &base, &children);
            match (candidates.as_slice(), leaves.as_slice()) {
                ([only], _) => {
                    notes.push(format!("tip: '{only}', the only leaf link reached through movable joints"));
                    only.clone()
                }
                // The only leaf, to say below which joint stands in its way.
                ([], [only]) => only.clone(),
                ([], _) => {
                    return Err(InputError::file(
                        d.file,
                        format!("no leaf link below '{base}' is reached through a revolute, continuous or prismatic joint: nothing to calibrate"),
                    ))
                }
                (_, _) => {
                    return Err(InputError::file(
                        d.file,
                        format!(
                            "{} leaf links below '{base}' are reached through movable joints ({}): choose one with --tip",
                            candidates.len(),
                            candidates.join(", ")
                        ),
                    ))
                }
            }
        }
    };
    let mut joints = Vec::new();
    let mut at = tip.as_str();
    while at != base {
        let Some(&j) = parent_joint.get(at) else {
            return Err(InputError::file(
                d.file,
                format!("--tip '{tip}' is not below --base '{base}': the chain up from '{tip}' ends at root link '{at}'"),
            ));
        };
        if joints.len() > d.joints.len() {
            return Err(InputError::file(d.file, "the joints form a cycle"));
        }
        joints.push(j);
        at = d.joints[j].parent.as_str();
    }
    joints.reverse();
    for &j in &joints {
        let joint = &d.joints[j];
        if let Some(why) = unrepresentable(joint) {
            let field = if joint.mimic.is_some() && joint.kind.movable() {
                "mimic"
            } else {
                "type"
            };
            return Err(d.error(
                joint.at,
                &format!("joint '{}'.{field}", joint.name),
                format!(
                    "joint '{}' is in the chain from '{base}' to '{tip}': {why}",
                    joint.name
                ),
            ));
        }
    }
    Ok(Walk {
        base,
        tip,
        joints,
        notes,
    })
}

/// Leaf links below `base`, in file order: those whose path from it has a movable
/// joint and only joints a module can represent (the candidate tips), and all.
fn tips(d: &Description, base: &str, children: &BTreeMap<&str, Vec<usize>>) -> (Vec<String>, Vec<String>) {
    let (mut candidates, mut leaves) = (Vec::new(), Vec::new());
    // (link, a movable joint on the way, only representable joints on the way); a
    // tree (checked above): no link twice.
    let mut stack = vec![(base, false, true)];
    let mut visited = 0;
    while let Some((link, moved, representable)) = stack.pop() {
        visited += 1;
        if visited > d.links.len() {
            break;
        }
        match children.get(link) {
            None => {
                if moved && representable {
                    candidates.push(link.to_string());
                }
                leaves.push(link.to_string());
            }
            Some(js) => {
                for &j in js.iter().rev() {
                    let joint = &d.joints[j];
                    stack.push((
                        joint.child.as_str(),
                        moved || joint.kind.movable(),
                        representable && unrepresentable(joint).is_none(),
                    ));
                }
            }
        }
    }
    (candidates, leaves)
}
