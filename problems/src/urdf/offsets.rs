//! Joint zero offsets of a calibrated robot by joint name, for controllers that take
//! per-joint offsets.
//!
//! A revolute module's static rotation is `R_s = Rx(θx)·Ry(θy)·Rz(θz)` followed by
//! the joint's `Rz(q)` (Eq. 3.45), so a correction Δs of θz gives
//! `Rz(θz + Δs)·Rz(q) = Rz(θz)·Rz(q + Δs)`: exactly a zero offset of the joint. A
//! prismatic module's body vector is expressed after the slide along z, so a
//! correction Δz is exactly a zero offset along the axis. The offset is what the
//! nominal model must add to the reported joint value: `q_model = q_reported + offset`.

use super::TOOL;
use crate::io::{format_number, InputError};
use crate::joint::JointType;
use crate::robot::Robot;

/// Corrections below this (m, rad) count as none.
const NEGLIGIBLE: f64 = 1e-12;

/// The module a parameter prefix names: `mK` (1-based) or a module's name.
fn module_of(robot: &Robot, prefix: &str) -> Option<usize> {
    if let Some(k) = prefix.strip_prefix('m').and_then(|k| k.parse::<usize>().ok()) {
        if (1..=robot.modules.len()).contains(&k) {
            return Some(k - 1);
        }
    }
    robot
        .modules
        .iter()
        .position(|m| m.names.name.as_deref() == Some(prefix))
}

/// The joint zero offsets of `robot` (named `file` in messages) from its
/// `[calibration] identified` table, as YAML: `joint_offsets:` with one `NAME: value`
/// per movable joint (radians for revolute, metres for prismatic joints; unnamed
/// modules as `mK`). The measurement frame's corrections (`base.*`) and the tool's
/// (`tool.*`, a marker or flange offset) are listed as comments. An error names every
/// other correction above 1e-12, which a joint offset cannot carry.
pub fn joint_offsets(robot: &Robot, file: &str) -> Result<String, InputError> {
    let calibration = robot
        .calibration
        .as_ref()
        .filter(|c| !c.identified.is_empty())
        .ok_or_else(|| InputError::file(file, "no [calibration] identified table: not a calibrated robot"))?;
    let name = |k: usize| {
        robot.modules[k]
            .names
            .name
            .clone()
            .unwrap_or_else(|| format!("m{}", k + 1))
    };
    let mut offsets = vec![0.0; robot.modules.len()];
    let (mut base, mut tool, mut other) = (Vec::new(), Vec::new(), Vec::new());
    for (parameter, &value) in &calibration.identified {
        let (prefix, suffix) = parameter.split_once('.').unwrap_or((parameter, ""));
        let shown = format!("{parameter} = {}", format_number(value));
        if prefix == "base" {
            base.push(shown);
            continue;
        }
        let Some(k) = module_of(robot, prefix) else {
            return Err(InputError::file(
                file,
                format!("[calibration] identified names '{parameter}': no such module"),
            ));
        };
        let module = &robot.modules[k];
        let full = format!("{}.{suffix} = {}", name(k), format_number(value));
        match (module.joint, suffix) {
            (JointType::Revolute, "ds") | (JointType::Prismatic, "dz") => offsets[k] += value,
            _ if module.joint == JointType::Fixed
                && (module.names.name.as_deref() == Some(TOOL) || k + 1 == robot.modules.len()) =>
            {
                tool.push(full)
            }
            _ if value.abs() > NEGLIGIBLE => other.push(full),
            _ => {}
        }
    }
    if !other.is_empty() {
        return Err(InputError::file(
            file,
            format!(
                "the calibration corrected more than joint offsets: {} (calibrate with only the joint offsets free)",
                other.join(", ")
            ),
        ));
    }
    let mut out = format!(
        "# Joint zero offsets identified by mrrcal ({} on {}, {}): q_model = q_reported + offset\n# radians for revolute joints, metres for prismatic joints\n",
        calibration.solver, calibration.dataset, calibration.date
    );
    for (what, list) in [
        ("measurement frame (not a joint offset)", &base),
        ("tool frame (not a joint offset)", &tool),
    ] {
        if !list.is_empty() {
            out.push_str(&format!("# {what}: {}\n", list.join(", ")));
        }
    }
    out.push_str("joint_offsets:\n");
    for (k, m) in robot.modules.iter().enumerate() {
        if matches!(m.joint, JointType::Revolute | JointType::Prismatic) {
            out.push_str(&format!(
                "  {}: {}\n",
                yaml_key(&name(k)),
                format_number(offsets[k])
            ));
        }
    }
    Ok(out)
}

/// A YAML mapping key: plain when it is a simple name, double-quoted otherwise.
fn yaml_key(name: &str) -> String {
    let plain = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
        && name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    if plain {
        name.to_string()
    } else {
        format!("\"{}\"", name.replace('\\', "\\\\").replace('"', "\\\""))
    }
}
