//! Standalone export: a robot as a URDF of its own (see the module documentation of
//! [`crate::urdf`] for the joints written per module).

use super::{rpy_from_matrix, tidy_angle, tidy_length, Rigid};
use crate::io::format_number;
use crate::joint::JointType;
use crate::kinematics::Chain;
use crate::robot::{Drive, Robot};
use nalgebra::Matrix3;
use std::collections::BTreeSet;

/// Effort and velocity written for a joint whose real ones are unknown (N·m or N,
/// rad/s or m/s): URDF readers reject 0, which would forbid any motion.
pub const PLACEHOLDER_DRIVE: Drive = Drive {
    effort: 1000.0,
    velocity: 10.0,
};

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

/// `xyz="…" rpy="…"` of a transform (rounding residue cleared).
pub(crate) fn origin_values(origin: &Rigid) -> (String, String) {
    (
        triple(&origin.t.map(tidy_length).into()),
        triple(&rpy_from_matrix(&origin.r).map(tidy_angle)),
    )
}

/// Unique names: `wanted` when given and free, else `fallback`.
struct Names(BTreeSet<String>);

impl Names {
    fn take(&mut self, wanted: Option<&str>, fallback: String) -> String {
        let name = match wanted {
            Some(w) if !self.0.contains(w) => w.to_string(),
            _ => fallback,
        };
        self.0.insert(name.clone());
        name
    }
}

/// Write `robot` as URDF, chain order. Joints and links keep the names the modules
/// carry (`name`, `child`; the first module's `parent` is the base link); modules
/// without names get `mK_joint` and `mK_link` (K as listed), the base link
/// `base_link`. A trailing fixed module (the tool of an imported chain) is one fixed
/// joint whose origin includes its body vector, to its child link (`tip` when it
/// has none); otherwise a fixed joint `tip_joint` to link `tip` carries the last body
/// vector (`mrrcal_tip…` when those names are taken). Continuous joints are written `continuous`; effort and velocity are
/// the module's own ([`crate::robot::Module::drive`]) or [`PLACEHOLDER_DRIVE`]. With
/// `include_frame`, the calibrated measurement frame (`[calibration] frame`) is
/// composed before the base: the URDF's base link is then the measurement frame.
/// The forward kinematics from the base link to the tip, with the joint variables
/// in chain order, equals mrrcal's.
pub fn export(robot: &Robot, include_frame: bool) -> String {
    let chain = Chain::new(robot);
    let mut out = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">\n",
        xml_escape(&robot.name)
    );
    out.push_str("  <!-- written by mrrcal: six-parameter model (Lin 2008) as URDF -->\n");
    let frame = robot.calibration.as_ref().and_then(|c| c.frame);
    if let Some(c) = &robot.calibration {
        out.push_str(&format!(
            "  <!-- calibrated by {} from {} on {} (mrrcal {}) -->\n",
            xml_escape(&c.solver).replace("--", "- -"),
            xml_escape(&c.dataset).replace("--", "- -"),
            xml_escape(&c.date),
            xml_escape(&c.version)
        ));
    }
    let mut offset = Rigid {
        r: chain.base_rotation,
        t: chain.base_position,
    };
    match frame {
        Some(f) if include_frame => {
            out.push_str("  <!-- the base link is the measurement frame ([calibration] frame included) -->\n");
            offset = Rigid::of_pose(&f.position, &f.orientation).then(&offset);
        }
        Some(_) => out.push_str(
            "  <!-- the measured frame \"measurement frame -> base link\" ([calibration] frame) is not included -->\n",
        ),
        None => {}
    }
    let mut links = Names(BTreeSet::new());
    let mut joints = Names(BTreeSet::new());
    let first = chain.links.first().map(|l| &robot.modules[l.module]);
    let mut parent = links.take(first.and_then(|m| m.names.parent.as_deref()), "base_link".into());
    out.push_str(&format!("  <link name=\"{}\"/>\n", xml_escape(&parent)));
    let mut joint = |out: &mut String,
                     name: &str,
                     kind: &str,
                     origin: &Rigid,
                     axis: &str,
                     limit: Option<([f64; 2], Drive)>,
                     child: &str| {
        let (xyz, rpy) = origin_values(origin);
        out.push_str(&format!("  <link name=\"{}\"/>\n", xml_escape(child)));
        out.push_str(&format!(
            "  <joint name=\"{}\" type=\"{kind}\">\n",
            xml_escape(name)
        ));
        out.push_str(&format!("    <origin xyz=\"{xyz}\" rpy=\"{rpy}\"/>\n"));
        out.push_str(&format!(
            "    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n",
            xml_escape(&parent),
            xml_escape(child)
        ));
        if kind != "fixed" {
            out.push_str(&format!("    <axis xyz=\"{axis}\"/>\n"));
        }
        if let Some(([lo, hi], drive)) = limit {
            let range = if kind == "continuous" {
                String::new()
            } else {
                format!("lower=\"{}\" upper=\"{}\" ", format_number(lo), format_number(hi))
            };
            out.push_str(&format!(
                "    <limit {range}effort=\"{}\" velocity=\"{}\"/>\n",
                format_number(drive.effort),
                format_number(drive.velocity)
            ));
        }
        out.push_str("  </joint>\n");
        parent = child.to_string();
    };
    let final_link = chain.links.len().saturating_sub(1);
    let mut tip_written = false;
    for (position, link) in chain.links.iter().enumerate() {
        let module = &robot.modules[link.module];
        let k = link.module + 1;
        let mut origin = offset.then(&Rigid::rotation(link.static_rotation));
        // A trailing fixed module (the tool) is one fixed joint to the tip, its body
        // vector included.
        let tip_module = position == final_link && link.joint == JointType::Fixed;
        if tip_module {
            origin = origin.then(&Rigid {
                r: Matrix3::identity(),
                t: link.body,
            });
            tip_written = true;
        }
        let identity = Rigid::identity();
        let revolute = if module.continuous {
            "continuous"
        } else {
            "revolute"
        };
        let parts: &[(&str, &str, &str)] = match link.joint {
            JointType::Revolute => &[("", revolute, "0 0 1")],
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
        let base_name = module.names.name.clone().unwrap_or_else(|| format!("m{k}_joint"));
        let drive = module.drive.unwrap_or(PLACEHOLDER_DRIVE);
        for (i, (suffix, kind, axis)) in parts.iter().enumerate() {
            let last = i + 1 == parts.len();
            let child = if tip_module {
                links.take(module.names.child.as_deref().or(Some("tip")), "mrrcal_tip".into())
            } else if last {
                links.take(module.names.child.as_deref(), format!("m{k}_link"))
            } else {
                links.take(None, format!("m{k}_link{suffix}"))
            };
            let name = if parts.len() == 1 {
                joints.take(Some(&base_name), format!("m{k}_joint"))
            } else {
                joints.take(
                    Some(&format!("{base_name}{suffix}")),
                    format!("m{k}_joint{suffix}"),
                )
            };
            let limit = module.limits.get(i).map(|range| (*range, drive));
            joint(
                &mut out,
                &name,
                kind,
                if i == 0 { &origin } else { &identity },
                axis,
                limit,
                &child,
            );
        }
        offset = Rigid {
            r: Matrix3::identity(),
            t: link.body,
        };
    }
    if !tip_written {
        let tip = links.take(Some("tip"), "mrrcal_tip".into());
        let tip_joint = joints.take(Some("tip_joint"), "mrrcal_tip_joint".into());
        joint(&mut out, &tip_joint, "fixed", &offset, "", None, &tip);
    }
    out.push_str("</robot>\n");
    out
}
