//! Robot description TOML (docs/robot-toml.md): read with every value checked and located
//! (line and field), written in the same schema (a calibrated robot round-trips).

use super::{line_of, InputError};
use crate::io::measurements_csv::collinear;
use crate::joint::{JointType, VariableKind};
use crate::reconfiguration::PathMatrix;
use crate::robot::{
    Base, CalibrationInfo, Drive, FrameTransform, Inertial, Module, ModuleNames, Robot, Target,
};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: Option<String>,
    base: BaseFile,
    #[serde(default)]
    module: Vec<Spanned<ModuleFile>>,
    target: Option<TargetFile>,
    reconfiguration: Option<ReconfigurationFile>,
    calibration: Option<CalibrationFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseFile {
    position: Spanned<Vec<f64>>,
    orientation: Option<Spanned<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModuleFile {
    joint: Spanned<JointType>,
    body: Spanned<Vec<f64>>,
    pry: Option<Spanned<Vec<f64>>>,
    limits: Option<Spanned<Vec<Vec<f64>>>>,
    name: Option<Spanned<String>>,
    parent: Option<String>,
    child: Option<String>,
    continuous: Option<Spanned<bool>>,
    mass: Option<Spanned<f64>>,
    com: Option<Spanned<Vec<f64>>>,
    effort: Option<Spanned<f64>>,
    velocity: Option<Spanned<f64>>,
    compliance: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    points: Spanned<Vec<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReconfigurationFile {
    path_matrix: Spanned<Vec<Vec<i64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameFile {
    position: Spanned<Vec<f64>>,
    orientation: Option<Spanned<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    frame: Option<FrameFile>,
    #[serde(default)]
    solver: String,
    #[serde(default)]
    date: String,
    #[serde(default)]
    dataset: String,
    #[serde(default)]
    version: String,
    #[serde(default)]
    identified: BTreeMap<String, f64>,
    #[serde(default)]
    statistics: BTreeMap<String, f64>,
}

struct Checker<'a> {
    text: &'a str,
    file: &'a str,
}

impl Checker<'_> {
    fn error(&self, span: Range<usize>, field: &str, message: impl Into<String>) -> InputError {
        InputError::at(self.file, line_of(self.text, span.start), Some(field), message)
    }

    /// Exactly `N` finite numbers. (Arrays are read at any length and counted here: the
    /// TOML reader fills a fixed-size array from the first `N` values and drops the rest.)
    fn numbers<const N: usize>(
        &self,
        values: &[f64],
        span: Range<usize>,
        field: &str,
    ) -> Result<[f64; N], InputError> {
        let array: [f64; N] = values.try_into().map_err(|_| {
            self.error(
                span.clone(),
                field,
                format!("{} numbers, expected {N}", values.len()),
            )
        })?;
        if let Some(bad) = array.iter().find(|x| !x.is_finite()) {
            return Err(self.error(span, field, format!("{bad} is not a finite number")));
        }
        Ok(array)
    }

    fn finite<const N: usize>(&self, v: &Spanned<Vec<f64>>, field: &str) -> Result<[f64; N], InputError> {
        self.numbers(v.get_ref(), v.span(), field)
    }

    fn degrees(&self, v: &Option<Spanned<Vec<f64>>>, field: &str) -> Result<Vector3<f64>, InputError> {
        Ok(match v {
            Some(v) => Vector3::from(self.finite(v, field)?.map(f64::to_radians)),
            None => Vector3::zeros(),
        })
    }
}

/// Read a robot TOML. `file` names it in messages.
pub fn parse(text: &str, file: &str) -> Result<Robot, InputError> {
    let parsed: RobotFile = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
        let message = match e.message().trim() {
            // The TOML parser has no words for some characters (a lone carriage return).
            "" => match e.span().and_then(|s| text.get(s)) {
                Some(bad) if !bad.is_empty() => format!("unexpected {bad:?}: not valid TOML here"),
                _ => "not valid TOML here".to_string(),
            },
            message => message.lines().map(str::trim).collect::<Vec<_>>().join("; "),
        };
        InputError::at(file, line, None, message)
    })?;
    let check = Checker { text, file };
    if parsed.module.is_empty() {
        return Err(InputError::file(
            file,
            "no [[module]]: a robot needs at least one module",
        ));
    }
    let base = Base {
        position: Vector3::from(check.finite(&parsed.base.position, "base.position")?),
        orientation: check.degrees(&parsed.base.orientation, "base.orientation")?,
    };
    let mut modules = Vec::with_capacity(parsed.module.len());
    let mut names = BTreeMap::new();
    for (i, spanned) in parsed.module.iter().enumerate() {
        let m = spanned.get_ref();
        let joint = *m.joint.get_ref();
        let field = |f: &str| format!("module[{}].{f}", i + 1);
        let body = Vector3::from(check.finite(&m.body, &field("body"))?);
        let pry = check.degrees(&m.pry, &field("pry"))?;
        let limits = match &m.limits {
            None => Module::default_limits(joint),
            Some(spanned_limits) => {
                let given = spanned_limits.get_ref();
                let kinds = joint.variables();
                if given.len() != kinds.len() {
                    return Err(check.error(
                        spanned_limits.span(),
                        &field("limits"),
                        format!(
                            "{} [min, max] pairs, a {} joint has {} variable(s)",
                            given.len(),
                            joint.as_str(),
                            kinds.len()
                        ),
                    ));
                }
                let mut out = Vec::with_capacity(given.len());
                for (pair, kind) in given.iter().zip(kinds) {
                    let [lo, hi] = check.numbers(pair, spanned_limits.span(), &field("limits"))?;
                    if lo > hi {
                        return Err(check.error(
                            spanned_limits.span(),
                            &field("limits"),
                            format!("[{lo}, {hi}] is not a range with min <= max"),
                        ));
                    }
                    out.push(match kind {
                        VariableKind::Angle => [lo.to_radians(), hi.to_radians()],
                        VariableKind::Length => [lo, hi],
                    });
                }
                out
            }
        };
        let continuous = match &m.continuous {
            Some(c) if *c.get_ref() && joint != JointType::Revolute => {
                return Err(check.error(
                    c.span(),
                    &field("continuous"),
                    format!(
                        "only a revolute joint can be continuous, not a {} joint",
                        joint.as_str()
                    ),
                ))
            }
            Some(c) => *c.get_ref(),
            None => false,
        };
        let positive = |v: &Option<Spanned<f64>>, f: &str| -> Result<Option<f64>, InputError> {
            match v {
                Some(x) if !(x.get_ref().is_finite() && *x.get_ref() >= 0.0) => Err(check.error(
                    x.span(),
                    &field(f),
                    format!("{} is not a finite number >= 0", x.get_ref()),
                )),
                Some(x) => Ok(Some(*x.get_ref())),
                None => Ok(None),
            }
        };
        let inertial = match (positive(&m.mass, "mass")?, &m.com) {
            (Some(mass), com) => Some(Inertial {
                mass,
                com: match com {
                    Some(c) => Vector3::from(check.finite(c, &field("com"))?),
                    None => Vector3::zeros(),
                },
            }),
            (None, Some(c)) => return Err(check.error(c.span(), &field("com"), "com without mass")),
            (None, None) => None,
        };
        let drive = match (positive(&m.effort, "effort")?, positive(&m.velocity, "velocity")?) {
            (Some(effort), Some(velocity)) => Some(Drive { effort, velocity }),
            (None, None) => None,
            (Some(_), None) => {
                return Err(check.error(
                    m.effort.as_ref().map_or(spanned.span(), |e| e.span()),
                    &field("velocity"),
                    "velocity is missing: effort and velocity go together",
                ))
            }
            (None, Some(_)) => {
                return Err(check.error(
                    m.velocity.as_ref().map_or(spanned.span(), |v| v.span()),
                    &field("effort"),
                    "effort is missing: effort and velocity go together",
                ))
            }
        };
        let compliance = positive(&m.compliance, "compliance")?.unwrap_or(0.0);
        if compliance != 0.0 && !joint.has_compliance() {
            let span = m.compliance.as_ref().map_or(spanned.span(), |c| c.span());
            return Err(check.error(
                span,
                &field("compliance"),
                format!(
                    "a {} joint has no compliance (only revolute and prismatic joints do)",
                    joint.as_str()
                ),
            ));
        }
        if let Some(name) = &m.name {
            if let Some(before) = names.insert(name.get_ref().clone(), i + 1) {
                return Err(check.error(
                    name.span(),
                    &field("name"),
                    format!(
                        "module name '{}' is also module {before}'s: names are unique",
                        name.get_ref()
                    ),
                ));
            }
        }
        modules.push(Module {
            joint,
            body,
            pry,
            limits,
            continuous,
            names: ModuleNames {
                name: m.name.as_ref().map(|n| n.get_ref().clone()),
                parent: m.parent.clone(),
                child: m.child.clone(),
            },
            inertial,
            drive,
            compliance,
        });
    }
    let target = match &parsed.target {
        None => None,
        Some(t) => {
            let rows = t.points.get_ref();
            if rows.len() != 3 {
                return Err(check.error(
                    t.points.span(),
                    "target.points",
                    format!("{} points, expected 3", rows.len()),
                ));
            }
            let mut points = [Vector3::zeros(); 3];
            for (point, row) in points.iter_mut().zip(rows) {
                *point = Vector3::from(check.numbers(row, t.points.span(), "target.points")?);
            }
            if collinear(&points) {
                return Err(check.error(
                    t.points.span(),
                    "target.points",
                    "the three target points are collinear",
                ));
            }
            Some(Target { points })
        }
    };
    let reconfiguration = match &parsed.reconfiguration {
        None => None,
        Some(r) => Some(
            PathMatrix::new(r.path_matrix.get_ref().clone(), modules.len()).map_err(|e| {
                check.error(
                    r.path_matrix.span(),
                    "reconfiguration.path_matrix",
                    format!("path matrix {e}"),
                )
            })?,
        ),
    };
    let calibration = match parsed.calibration {
        None => None,
        Some(c) => Some(CalibrationInfo {
            frame: match &c.frame {
                None => None,
                Some(f) => Some(FrameTransform {
                    position: Vector3::from(check.finite(&f.position, "calibration.frame.position")?),
                    orientation: check.degrees(&f.orientation, "calibration.frame.orientation")?,
                }),
            },
            solver: c.solver,
            identified: c.identified,
            statistics: c.statistics,
            date: c.date,
            dataset: c.dataset,
            version: c.version,
        }),
    };
    Ok(Robot {
        name: parsed.name.unwrap_or_else(|| "robot".into()),
        base,
        modules,
        target,
        reconfiguration,
        calibration,
    })
}

#[derive(Serialize)]
struct RobotOut<'a> {
    name: &'a str,
    base: BaseOut,
    module: Vec<ModuleOut<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    target: Option<TargetOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reconfiguration: Option<ReconfigurationOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    calibration: Option<CalibrationOut>,
}

#[derive(Serialize)]
struct CalibrationOut {
    solver: String,
    date: String,
    dataset: String,
    version: String,
    identified: BTreeMap<String, f64>,
    statistics: BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    frame: Option<BaseOut>,
}

#[derive(Serialize)]
struct BaseOut {
    position: [f64; 3],
    orientation: [f64; 3],
}

#[derive(Serialize)]
struct ModuleOut<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    name: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    parent: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    child: Option<&'a str>,
    joint: JointType,
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    continuous: bool,
    body: [f64; 3],
    pry: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    limits: Option<Vec<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    effort: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    velocity: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mass: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    com: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    compliance: Option<f64>,
}

#[derive(Serialize)]
struct TargetOut {
    points: [[f64; 3]; 3],
}

#[derive(Serialize)]
struct ReconfigurationOut {
    path_matrix: Vec<Vec<u8>>,
}

fn to_degrees(v: &Vector3<f64>) -> [f64; 3] {
    [v.x.to_degrees(), v.y.to_degrees(), v.z.to_degrees()]
}

/// A limit angle (rad) in degrees as written: rounded to 12 significant digits when
/// that reads back to within 1e-15 (relative) of the radians, so that π is 180 and
/// not 180.00000000000003; the exact conversion otherwise.
fn limit_degrees(rad: f64) -> f64 {
    let exact = rad.to_degrees();
    let rounded: f64 = format!("{exact:.11e}").parse().unwrap_or(exact);
    if (rounded.to_radians() - rad).abs() <= 1e-15 * rad.abs() {
        rounded
    } else {
        exact
    }
}

/// Write a robot as TOML (angles in degrees), `[calibration]` included when present.
pub fn write(robot: &Robot) -> String {
    let out = RobotOut {
        name: &robot.name,
        base: BaseOut {
            position: robot.base.position.into(),
            orientation: to_degrees(&robot.base.orientation),
        },
        module: robot
            .modules
            .iter()
            .map(|m| ModuleOut {
                name: m.names.name.as_deref(),
                parent: m.names.parent.as_deref(),
                child: m.names.child.as_deref(),
                joint: m.joint,
                continuous: m.continuous,
                body: m.body.into(),
                pry: to_degrees(&m.pry),
                // A continuous joint's sampling range is implied when it is the default.
                limits: (!m.continuous || m.limits != Module::default_limits(m.joint)).then(|| {
                    m.limits
                        .iter()
                        .zip(m.joint.variables())
                        .map(|([lo, hi], kind)| match kind {
                            VariableKind::Angle => [limit_degrees(*lo), limit_degrees(*hi)],
                            VariableKind::Length => [*lo, *hi],
                        })
                        .collect()
                }),
                effort: m.drive.map(|d| d.effort),
                velocity: m.drive.map(|d| d.velocity),
                mass: m.inertial.map(|i| i.mass),
                com: m.inertial.map(|i| i.com.into()),
                compliance: (m.compliance != 0.0).then_some(m.compliance),
            })
            .collect(),
        target: robot.target.as_ref().map(|t| TargetOut {
            points: t.points.map(|p| p.into()),
        }),
        reconfiguration: robot.reconfiguration.as_ref().map(|p| ReconfigurationOut {
            path_matrix: p.rows().to_vec(),
        }),
        calibration: robot.calibration.as_ref().map(|c| CalibrationOut {
            frame: c.frame.map(|f| BaseOut {
                position: f.position.into(),
                orientation: to_degrees(&f.orientation),
            }),
            solver: c.solver.clone(),
            date: c.date.clone(),
            dataset: c.dataset.clone(),
            version: c.version.clone(),
            identified: c.identified.clone(),
            statistics: c.statistics.clone(),
        }),
    };
    toml::to_string(&out).expect("a robot always serialises to TOML")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    /// The reconfigured MRR-1's file with `from` replaced by `to`, read.
    fn read_with(from: &str, to: &str) -> Result<Robot, InputError> {
        let text = write(&builtin::mrr1_reconfigured());
        assert!(text.contains(from), "{from}");
        parse(&text.replacen(from, to, 1), "r.toml")
    }

    #[test]
    fn arrays_of_the_wrong_length_are_located_errors_not_truncated() {
        for (from, to, line, field) in [
            (
                "position = [0.0, 0.0, 0.8]",
                "position = [0.0, 0.0, 0.8, 1.0]",
                4,
                "base.position",
            ),
            (
                "body = [0.5, 0.0, -0.15]",
                "body = [0.5, 0.0, -0.15, 7.0]",
                9,
                "module[1].body",
            ),
            (
                "pry = [0.0, 180.0, 0.0]",
                "pry = [0.0, 180.0]",
                22,
                "module[3].pry",
            ),
            (
                "limits = [[0.0, 0.3]]",
                "limits = [[0.0, 0.3, 0.5]]",
                23,
                "module[3].limits",
            ),
            (
                "[0.0, 0.0, 0.05]]",
                "[0.0, 0.0, 0.05], [0.1, 0.1, 0.1]]",
                26,
                "target.points",
            ),
            ("[0.0, 0.0, 0.05]]", "[0.0, 0.0, 0.05, 0.0]]", 26, "target.points"),
        ] {
            let e = read_with(from, to).unwrap_err();
            assert_eq!(
                (e.line, e.field.as_deref()),
                (Some(line), Some(field)),
                "{to}: {e}"
            );
            assert!(
                e.message.contains("numbers, expected") || e.message.contains("points, expected"),
                "{e}"
            );
        }
    }

    #[test]
    fn toml_errors_without_words_still_say_what_is_wrong() {
        let e = read_with("[base]", "\r[base]").unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.message.contains("\\r"), "{e}");
        // The parser's messages of several lines become one line.
        let e = read_with("[base]\n", "[base] x\n").unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
        assert!(!e.message.is_empty() && !e.message.contains('\n'), "{e}");
    }

    const NAMED: &str = "name = \"arm\"\n[base]\nposition = [0.0, 0.0, 0.0]\n\n[[module]]\nname = \"j1\"\nparent = \"world\"\nchild = \"l1\"\njoint = \"revolute\"\ncontinuous = true\nbody = [0.1, 0.0, 0.0]\neffort = 50.0\nvelocity = 1.5\nmass = 2.0\ncom = [0.05, 0.0, 0.01]\n\n[[module]]\nname = \"tool\"\njoint = \"fixed\"\nbody = [0.0, 0.0, 0.1]\n";

    #[test]
    fn names_continuity_drives_masses_and_the_frame_round_trip() {
        let mut robot = parse(NAMED, "n.toml").unwrap();
        let m = &robot.modules[0];
        assert_eq!(
            (
                m.names.name.as_deref(),
                m.names.parent.as_deref(),
                m.names.child.as_deref()
            ),
            (Some("j1"), Some("world"), Some("l1"))
        );
        assert!(m.continuous && m.limits == Module::default_limits(JointType::Revolute));
        assert_eq!(
            m.drive,
            Some(Drive {
                effort: 50.0,
                velocity: 1.5
            })
        );
        assert_eq!(
            m.inertial,
            Some(Inertial {
                mass: 2.0,
                com: Vector3::new(0.05, 0.0, 0.01)
            })
        );
        robot.calibration = Some(CalibrationInfo {
            frame: Some(FrameTransform {
                position: Vector3::new(1.0, -2.0, 0.5),
                orientation: Vector3::new(0.1, -0.2, 0.3),
            }),
            ..Default::default()
        });
        let text = write(&robot);
        // A continuous joint's default sampling range is not written.
        assert!(
            !text.contains("limits = [[-180.0, 180.0]]") && text.contains("continuous = true"),
            "{text}"
        );
        let back = parse(&text, "w.toml").unwrap();
        assert_eq!(back.modules, robot.modules);
        let (f, g) = (
            robot.calibration.unwrap().frame.unwrap(),
            back.calibration.unwrap().frame.unwrap(),
        );
        assert_eq!(f.position, g.position);
        assert!((f.orientation - g.orientation).amax() < 1e-15);
    }

    #[test]
    fn bad_names_and_mass_keys_are_located() {
        for (from, to, line, field) in [
            ("name = \"tool\"", "name = \"j1\"", 18, "module[2].name"),
            ("continuous = true", "continuous = true\njoint_ = 1", 11, ""),
            ("mass = 2.0", "mass = -2.0", 14, "module[1].mass"),
            ("mass = 2.0\n", "", 14, "module[1].com"),
            ("velocity = 1.5\n", "", 12, "module[1].velocity"),
        ] {
            let e = parse(&NAMED.replacen(from, to, 1), "n.toml").unwrap_err();
            assert_eq!(e.line, Some(line), "{to}: {e}");
            if !field.is_empty() {
                assert_eq!(e.field.as_deref(), Some(field), "{to}: {e}");
            }
        }
        let e = parse(
            &NAMED.replace("joint = \"fixed\"", "joint = \"fixed\"\ncontinuous = true"),
            "n.toml",
        )
        .unwrap_err();
        assert!(
            e.message.contains("only a revolute joint can be continuous"),
            "{e}"
        );
    }

    #[test]
    // The truncated π and τ literals are the point: they are what URDF files hold.
    #[allow(clippy::approx_constant)]
    fn limit_degrees_are_whole_when_the_radians_allow() {
        assert_eq!(limit_degrees(std::f64::consts::PI), 180.0);
        assert_eq!(limit_degrees(-2.0 * std::f64::consts::PI), -360.0);
        assert_eq!(limit_degrees(170f64.to_radians()), 170.0);
        // Not a rounded degree value: the exact conversion.
        assert_eq!(limit_degrees(6.28318530718), 6.28318530718f64.to_degrees());
        assert_eq!(limit_degrees(0.5), 0.5f64.to_degrees());
    }
}
