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
        let line = e.span().map(|s| line_of(text, s)).unwrap_or(1);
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
        modules.push(Module {
            joint,
            body,
            pry,
            limits,
            ..Default::default()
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
}
