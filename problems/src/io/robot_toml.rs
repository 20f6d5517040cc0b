//! Robot description TOML (SPEC §2): read with every value checked and located
//! (line and field), written in the same schema (a calibrated robot round-trips).

use super::InputError;
use crate::io::measurements_csv::collinear;
use crate::joint::{JointType, VariableKind};
use crate::reconfiguration::PathMatrix;
use crate::robot::{Base, CalibrationInfo, Module, Robot, Target};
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
    position: Spanned<[f64; 3]>,
    orientation: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModuleFile {
    joint: Spanned<JointType>,
    body: Spanned<[f64; 3]>,
    pry: Option<Spanned<[f64; 3]>>,
    limits: Option<Spanned<Vec<[f64; 2]>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    points: Spanned<[[f64; 3]; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReconfigurationFile {
    path_matrix: Spanned<Vec<Vec<i64>>>,
}

#[derive(Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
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

fn line_of(text: &str, span: Range<usize>) -> usize {
    text[..span.start.min(text.len())].matches('\n').count() + 1
}

struct Checker<'a> {
    text: &'a str,
    file: &'a str,
}

impl Checker<'_> {
    fn error(&self, span: Range<usize>, field: &str, message: impl Into<String>) -> InputError {
        InputError::at(self.file, line_of(self.text, span), Some(field), message)
    }

    fn finite<const N: usize>(&self, v: &Spanned<[f64; N]>, field: &str) -> Result<[f64; N], InputError> {
        if let Some(bad) = v.get_ref().iter().find(|x| !x.is_finite()) {
            return Err(self.error(v.span(), field, format!("{bad} is not a finite number")));
        }
        Ok(*v.get_ref())
    }

    fn degrees(&self, v: &Option<Spanned<[f64; 3]>>, field: &str) -> Result<Vector3<f64>, InputError> {
        Ok(match v {
            Some(v) => Vector3::from(self.finite(v, field)?.map(f64::to_radians)),
            None => Vector3::zeros(),
        })
    }
}

/// Read a robot TOML. `file` names it in messages.
pub fn parse(text: &str, file: &str) -> Result<Robot, InputError> {
    let parsed: RobotFile = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s)).unwrap_or(1);
        InputError::at(file, line, None, e.message().trim().to_string())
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
                for ([lo, hi], kind) in given.iter().zip(kinds) {
                    if !lo.is_finite() || !hi.is_finite() || lo > hi {
                        return Err(check.error(
                            spanned_limits.span(),
                            &field("limits"),
                            format!("[{lo}, {hi}] is not a finite range with min <= max"),
                        ));
                    }
                    out.push(match kind {
                        VariableKind::Angle => [lo.to_radians(), hi.to_radians()],
                        VariableKind::Length => [*lo, *hi],
                    });
                }
                out
            }
        };
        modules.push(Module {
            joint,
            body,
            pry,
            limits,
        });
    }
    let target = match &parsed.target {
        None => None,
        Some(t) => {
            let p = t.points.get_ref();
            if p.iter().flatten().any(|v| !v.is_finite()) {
                return Err(check.error(t.points.span(), "target.points", "not all finite numbers"));
            }
            let points = p.map(Vector3::from);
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
    let calibration = parsed.calibration.map(|c| CalibrationInfo {
        solver: c.solver,
        identified: c.identified,
        statistics: c.statistics,
        date: c.date,
        dataset: c.dataset,
        version: c.version,
    });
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
    module: Vec<ModuleOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    target: Option<TargetOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reconfiguration: Option<ReconfigurationOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    calibration: Option<CalibrationFile>,
}

#[derive(Serialize)]
struct BaseOut {
    position: [f64; 3],
    orientation: [f64; 3],
}

#[derive(Serialize)]
struct ModuleOut {
    joint: JointType,
    body: [f64; 3],
    pry: [f64; 3],
    limits: Vec<[f64; 2]>,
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
                joint: m.joint,
                body: m.body.into(),
                pry: to_degrees(&m.pry),
                limits: m
                    .limits
                    .iter()
                    .zip(m.joint.variables())
                    .map(|([lo, hi], kind)| match kind {
                        VariableKind::Angle => [lo.to_degrees(), hi.to_degrees()],
                        VariableKind::Length => [*lo, *hi],
                    })
                    .collect(),
            })
            .collect(),
        target: robot.target.as_ref().map(|t| TargetOut {
            points: t.points.map(|p| p.into()),
        }),
        reconfiguration: robot.reconfiguration.as_ref().map(|p| ReconfigurationOut {
            path_matrix: p.rows().to_vec(),
        }),
        calibration: robot.calibration.as_ref().map(|c| CalibrationFile {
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
