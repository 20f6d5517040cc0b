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
    for (label, &value) in &calibration.identified {
        // A label is `m4.ds`, or `m4.ds (arm_3_joint.ds)` for a named module.
        let parameter = label.split(' ').next().unwrap_or(label);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::CalibrationInfo;

    /// Two revolute joints `j1`, `j2` and a prismatic `s3`, then the tool.
    fn robot(identified: &[(&str, f64)]) -> Robot {
        let text = "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/><link name=\"d\"/>\n\
            <joint name=\"j1\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\"/></joint>\n\
            <joint name=\"j2\" type=\"continuous\"><origin xyz=\"0.3 0 0\"/><parent link=\"b\"/><child link=\"c\"/><axis xyz=\"0 1 0\"/></joint>\n\
            <joint name=\"s3\" type=\"prismatic\"><origin xyz=\"0.2 0 0\"/><parent link=\"c\"/><child link=\"d\"/><axis xyz=\"1 0 0\"/><limit lower=\"0\" upper=\"0.1\"/></joint>\n</robot>\n";
        let mut robot = crate::urdf::import(text, "r.urdf", None, None).unwrap().robot;
        robot.calibration = Some(CalibrationInfo {
            solver: "lm".into(),
            identified: identified.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
            ..Default::default()
        });
        robot
    }

    #[test]
    fn offsets_are_read_by_module_number_or_joint_name() {
        let yaml = joint_offsets(
            &robot(&[
                ("m1.ds", 0.02),
                ("j2.ds", -0.01),
                ("s3.dz", 0.003),
                ("j1.dx", 1e-13),
                ("tool.dx", 0.001),
                ("base.x", 0.5),
            ]),
            "cal.toml",
        )
        .unwrap();
        assert!(
            yaml.ends_with("joint_offsets:\n  j1: 0.02\n  j2: -0.01\n  s3: 0.003\n"),
            "{yaml}"
        );
        assert!(
            yaml.contains("# tool frame (not a joint offset): tool.dx = 0.001\n"),
            "{yaml}"
        );
        assert!(
            yaml.contains("# measurement frame (not a joint offset): base.x = 0.5\n"),
            "{yaml}"
        );
    }

    #[test]
    fn corrections_that_are_not_offsets_are_named() {
        let e = joint_offsets(
            &robot(&[("m2.dx", 1e-3), ("s3.ds", 0.1), ("j1.ds", 0.2)]),
            "cal.toml",
        )
        .unwrap_err();
        assert!(e.message.contains("j2.dx = 0.001, s3.ds = 0.1"), "{e}");
        let e = joint_offsets(&robot(&[("m9.ds", 0.1)]), "cal.toml").unwrap_err();
        assert!(e.message.contains("'m9.ds': no such module"), "{e}");
        let mut uncalibrated = robot(&[]);
        uncalibrated.calibration = None;
        assert!(joint_offsets(&uncalibrated, "cal.toml").is_err());
    }
}
