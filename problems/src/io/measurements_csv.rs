//! Measurement CSV (SPEC §3). The kind is told by the columns present; joint
//! columns are `q1..qK` (degrees for angles, metres for slides), K the robot's joint
//! variables in listed module order; extra columns are ignored.

use super::{format_number, InputError};
use crate::joint::VariableKind;
use crate::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use crate::robot::Robot;
use crate::rotation::orthogonality_loss;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;

/// Rotations in pose files must be orthonormal within this (max |RᵀR − I| entry).
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

const POSE_COLUMNS: [&str; 12] = [
    "x", "y", "z", "r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33",
];
const THREE_POINT_COLUMNS: [&str; 9] = ["p1x", "p1y", "p1z", "p2x", "p2y", "p2z", "p3x", "p3y", "p3z"];

fn joint_columns(prefix: &str, k: usize) -> Vec<String> {
    (1..=k).map(|i| format!("{prefix}q{i}")).collect()
}

/// The columns of a measurement file of `kind` for a robot with `k` joint variables.
pub fn columns(kind: MeasurementKind, k: usize) -> Vec<String> {
    let mut out = match kind {
        MeasurementKind::Distance => {
            let mut c = joint_columns("a_", k);
            c.extend(joint_columns("b_", k));
            c
        }
        _ => joint_columns("", k),
    };
    let tail: &[&str] = match kind {
        MeasurementKind::Position => &POSE_COLUMNS[..3],
        MeasurementKind::Pose => &POSE_COLUMNS,
        MeasurementKind::ThreePoint => &THREE_POINT_COLUMNS,
        MeasurementKind::Distance => &["d"],
    };
    out.extend(tail.iter().map(|s| s.to_string()));
    out
}

fn detect_kind(header: &HashMap<String, usize>, file: &str) -> Result<MeasurementKind, InputError> {
    let has = |c: &str| header.contains_key(c);
    Ok(if has("a_q1") || has("d") {
        MeasurementKind::Distance
    } else if has("p1x") {
        MeasurementKind::ThreePoint
    } else if has("r11") {
        MeasurementKind::Pose
    } else if has("x") {
        MeasurementKind::Position
    } else {
        return Err(InputError::at(
            file,
            1,
            None,
            "cannot tell the measurement kind: expected columns x,y,z (position), r11..r33 (pose), \
             p1x..p3z (three-point) or a_q1..,b_q1..,d (distance)",
        ));
    })
}

/// Read a measurement CSV for `robot`. `name` is the file name used in messages.
pub fn parse(text: &str, name: &str, robot: &Robot) -> Result<Dataset, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header_record = reader
        .headers()
        .map_err(|e| InputError::at(name, 1, None, format!("cannot read the header: {e}")))?
        .clone();
    if header_record.iter().all(|h| h.is_empty()) {
        return Err(InputError::at(
            name,
            1,
            None,
            "empty file: a header row is required",
        ));
    }
    let mut header = HashMap::new();
    for (i, h) in header_record.iter().enumerate() {
        if header.insert(h.to_string(), i).is_some() {
            return Err(InputError::at(name, 1, Some(h), "column appears twice"));
        }
    }
    let kind = detect_kind(&header, name)?;
    let k = robot.num_joint_variables();
    let prefix = if kind == MeasurementKind::Distance {
        "a_"
    } else {
        ""
    };
    let extra_joint = format!("{prefix}q{}", k + 1);
    if header.contains_key(&extra_joint) {
        return Err(InputError::at(
            name,
            1,
            Some(&extra_joint),
            format!(
                "the robot '{}' has {k} joint variables, the file has more",
                robot.name
            ),
        ));
    }
    let wanted = columns(kind, k);
    let indices: Vec<usize> = wanted
        .iter()
        .map(|c| {
            header.get(c).copied().ok_or_else(|| {
                InputError::at(
                    name,
                    1,
                    Some(c),
                    format!(
                        "missing column for a {} file of robot '{}' ({k} joint variables)",
                        kind.as_str(),
                        robot.name
                    ),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let variable_kinds = robot.variable_kinds();
    let to_internal = |values: &[f64]| -> Vec<f64> {
        values
            .iter()
            .zip(&variable_kinds)
            .map(|(v, kind)| match kind {
                VariableKind::Angle => v.to_radians(),
                VariableKind::Length => *v,
            })
            .collect()
    };
    let mut measurements = Vec::new();
    let line_of = |position: Option<&csv::Position>| position.map_or(0, |p| line_at(text, p.byte() as usize));
    for record in reader.records() {
        let record = record
            .map_err(|e| InputError::at(name, line_of(e.position()), None, format!("malformed CSV: {e}")))?;
        let line = line_of(record.position());
        if record.len() == 1 && record.get(0) == Some("") {
            continue; // blank line
        }
        if record.len() != header_record.len() {
            return Err(InputError::at(
                name,
                line,
                None,
                format!("{} fields, the header has {}", record.len(), header_record.len()),
            ));
        }
        let mut values = Vec::with_capacity(wanted.len());
        for (column, &i) in wanted.iter().zip(&indices) {
            let text = &record[i];
            let v: f64 = text
                .parse()
                .map_err(|_| InputError::at(name, line, Some(column), format!("'{text}' is not a number")))?;
            if !v.is_finite() {
                return Err(InputError::at(
                    name,
                    line,
                    Some(column),
                    format!("'{text}' is not finite"),
                ));
            }
            values.push(v);
        }
        let (q, rest) = values.split_at(if kind == MeasurementKind::Distance {
            2 * k
        } else {
            k
        });
        let v3 = |s: &[f64]| Vector3::new(s[0], s[1], s[2]);
        let (q, observation) = match kind {
            MeasurementKind::Position => (to_internal(q), Observation::Position(v3(rest))),
            MeasurementKind::Pose => {
                let rotation = Matrix3::from_row_slice(&rest[3..12]);
                check_rotation(&rotation).map_err(|m| InputError::at(name, line, Some("r11..r33"), m))?;
                (
                    to_internal(q),
                    Observation::Pose {
                        position: v3(rest),
                        rotation,
                    },
                )
            }
            MeasurementKind::ThreePoint => {
                let points = [v3(&rest[0..3]), v3(&rest[3..6]), v3(&rest[6..9])];
                if collinear(&points) {
                    return Err(InputError::at(
                        name,
                        line,
                        Some("p1x..p3z"),
                        "the three target points are collinear",
                    ));
                }
                (to_internal(q), Observation::ThreePoint(points))
            }
            MeasurementKind::Distance => {
                let distance = rest[0];
                if distance <= 0.0 {
                    return Err(InputError::at(
                        name,
                        line,
                        Some("d"),
                        format!("distance {distance} is not positive"),
                    ));
                }
                let (a, b) = q.split_at(k);
                (
                    to_internal(a),
                    Observation::Distance {
                        q_b: to_internal(b),
                        distance,
                    },
                )
            }
        };
        measurements.push(Measurement { line, q, observation });
    }
    if measurements.is_empty() {
        return Err(InputError::file(
            name,
            "no measurements: the file has a header but no rows",
        ));
    }
    Ok(Dataset {
        kind,
        name: name.to_string(),
        measurements,
    })
}

/// The 1-based line of the record that starts at byte `at` of `text`, lines ending at
/// `\n`, `\r\n` or a lone `\r`. (The CSV reader's own line count is behind with `\r\n`
/// and `\r` line ends and after blank lines: its record offset points at the line
/// ends before the record.)
fn line_at(text: &str, at: usize) -> usize {
    let bytes = text.as_bytes();
    let at = at.min(bytes.len());
    let start = at
        + bytes[at..]
            .iter()
            .take_while(|b| matches!(b, b'\r' | b'\n'))
            .count();
    let before = &bytes[..start];
    let breaks = before
        .iter()
        .enumerate()
        .filter(|&(i, &b)| b == b'\n' || (b == b'\r' && before.get(i + 1) != Some(&b'\n')))
        .count();
    breaks + 1
}

/// A rotation matrix: orthonormal within [`ORTHONORMAL_TOLERANCE`], determinant +1.
pub fn check_rotation(r: &Matrix3<f64>) -> Result<(), String> {
    let worst = (r.transpose() * r - Matrix3::identity()).amax();
    if worst > ORTHONORMAL_TOLERANCE {
        return Err(format!(
            "rotation is not orthonormal: max |RᵀR − I| = {worst:.3e} > {ORTHONORMAL_TOLERANCE:e} (‖RᵀR − I‖ = {:.3e})",
            orthogonality_loss(r)
        ));
    }
    let det = r.determinant();
    if det < 0.0 {
        return Err(format!("matrix is a reflection, not a rotation (det = {det:.6})"));
    }
    Ok(())
}

/// Whether three points are (nearly) collinear: the triangle's area is below
/// 1e-9 of its longest side squared.
pub fn collinear(p: &[Vector3<f64>; 3]) -> bool {
    let a = p[1] - p[0];
    let b = p[2] - p[0];
    let longest = a.norm().max(b.norm()).max((p[2] - p[1]).norm());
    a.cross(&b).norm() <= 1e-9 * longest * longest
}

/// Write a dataset as CSV for `robot` (angles in degrees).
pub fn write(dataset: &Dataset, robot: &Robot) -> String {
    let k = robot.num_joint_variables();
    let kinds = robot.variable_kinds();
    let external = |q: &[f64]| -> Vec<String> {
        q.iter()
            .zip(&kinds)
            .map(|(v, kind)| {
                format_number(match kind {
                    VariableKind::Angle => v.to_degrees(),
                    VariableKind::Length => *v,
                })
            })
            .collect()
    };
    let mut out = columns(dataset.kind, k).join(",");
    out.push('\n');
    for m in &dataset.measurements {
        let mut fields = external(&m.q);
        let v3 = |v: &Vector3<f64>| [v.x, v.y, v.z].map(format_number);
        match &m.observation {
            Observation::Position(p) => fields.extend(v3(p)),
            Observation::Pose { position, rotation } => {
                fields.extend(v3(position));
                for i in 0..3 {
                    for j in 0..3 {
                        fields.push(format_number(rotation[(i, j)]));
                    }
                }
            }
            Observation::ThreePoint(points) => points.iter().for_each(|p| fields.extend(v3(p))),
            Observation::Distance { q_b, distance } => {
                fields.extend(external(q_b));
                fields.push(format_number(*distance));
            }
        }
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    #[test]
    fn rows_are_located_at_their_own_line_whatever_the_line_ends() {
        let robot = builtin::mrr1();
        for end in ["\n", "\r\n", "\r"] {
            // Lines 2 and 3 are good rows; the bad row is on line 6, after two blank lines.
            let text = [
                "q1,q2,q3,x,y,z",
                "0,0,0.1,1,2,3",
                "0,0,0.2,1,2,3",
                "",
                "",
                "0,0,nan,1,2,3",
                "",
            ]
            .join(end);
            let e = parse(&text, "m.csv", &robot).unwrap_err();
            assert_eq!(
                (e.line, e.field.as_deref()),
                (Some(6), Some("q3")),
                "{end:?}: {e}"
            );
            let good = text.replace("nan", "0.3");
            let lines: Vec<usize> = parse(&good, "m.csv", &robot)
                .unwrap()
                .measurements
                .iter()
                .map(|m| m.line)
                .collect();
            assert_eq!(lines, [2, 3, 6], "{end:?}");
        }
    }
}
