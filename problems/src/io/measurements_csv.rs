//! Measurement CSV (docs/measurements.md). The kind is told by the columns present (a kind only
//! when all of its columns are); joint columns are `q1..qK` (degrees for angles,
//! metres for slides), the robot's joint names (radians) or those of `--joints`, K the
//! robot's joint variables in listed module order; extra columns are ignored.
//! [`read`] takes the options of docs/measurements.md ([`ReadOptions`]) and says what it assumed;
//! [`parse`] reads with the defaults.

mod checks;
mod layout;
mod options;
mod orientation;

pub use options::{AngleUnit, LengthUnit, ReadOptions, RotationFormat, UnknownValue};
pub use orientation::{
    mean_rotation, nearest_rotation, project, rotation, ReadRotation, PROJECTION_TOLERANCE,
    QUATERNION_TOLERANCE, ROUNDING_TOLERANCE,
};

use super::{format_number, InputError};
use crate::joint::VariableKind;
use crate::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use crate::robot::Robot;
use layout::{Layout, Measured};
use nalgebra::{Matrix3, Vector3};

const POSE_COLUMNS: [&str; 12] = [
    "x", "y", "z", "r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33",
];
/// The relative pose of the relative-pose kind: the position of target B in A's
/// frame, then its rotation (row-major), as the pose kind's `r11..r33`.
const RELATIVE_POSE_COLUMNS: [&str; 12] = [
    "dx", "dy", "dz", "r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33",
];
const THREE_POINT_COLUMNS: [&str; 9] = ["p1x", "p1y", "p1z", "p2x", "p2y", "p2z", "p3x", "p3y", "p3z"];

fn joint_columns(prefix: &str, k: usize) -> Vec<String> {
    (1..=k).map(|i| format!("{prefix}q{i}")).collect()
}

/// The columns of a measurement file of `kind` for a robot with `k` joint variables
/// (docs/measurements.md, as [`write()`] writes them).
pub fn columns(kind: MeasurementKind, k: usize) -> Vec<String> {
    let mut out = match kind {
        MeasurementKind::Distance | MeasurementKind::RelativePose => {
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
        MeasurementKind::RelativePose => &RELATIVE_POSE_COLUMNS,
    };
    out.extend(tail.iter().map(|s| s.to_string()));
    out
}

/// A measurement file as read: the data, and what the reader has to say about it.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadResult {
    /// The measurements (radians, metres, in the frame of `--relative-to` if given).
    pub dataset: Dataset,
    /// What a user should know: columns used and ignored, rows skipped, rotations
    /// projected, rows without a body pose, joint values outside the limits.
    pub notes: Vec<String>,
    /// What is probably wrong although the file was read as told (a unit given
    /// explicitly that the joint limits contradict): to be said loudly.
    pub warnings: Vec<String>,
    /// The defaults that were assumed (column style and units), for the run record.
    pub assumed: Vec<String>,
}

/// Read a measurement CSV for `robot` with the defaults of docs/measurements.md. `name` is the
/// file name used in messages.
pub fn parse(text: &str, name: &str, robot: &Robot) -> Result<Dataset, InputError> {
    read(text, name, robot, &ReadOptions::default()).map(|r| r.dataset)
}

/// The text of a file's bytes, or an error naming the line and byte column (1-based)
/// of the first byte that is not UTF-8.
pub fn decode<'a>(bytes: &'a [u8], name: &str) -> Result<&'a str, InputError> {
    std::str::from_utf8(bytes).map_err(|e| {
        let at = e.valid_up_to();
        let mut lines = LineCounter::new(bytes);
        let line = lines.line_at(at, false);
        let column = at - lines.at_start_of_line + 1;
        InputError::at(
            name,
            line,
            None,
            format!(
                "byte {column} of the line (0x{:02x}) is not UTF-8 text; save the file as UTF-8",
                bytes[at]
            ),
        )
    })
}

/// Line numbers of byte offsets, counted once through the text (offsets asked in
/// increasing order): line ends are `\n`, `\r\n` or a lone `\r`.
struct LineCounter<'a> {
    bytes: &'a [u8],
    /// Offset counted up to.
    at: usize,
    /// Line of `at` (1-based).
    line: usize,
    /// Offset where the line of `at` starts.
    at_start_of_line: usize,
}

impl<'a> LineCounter<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        LineCounter {
            bytes,
            at: 0,
            line: 1,
            at_start_of_line: 0,
        }
    }

    /// The line of byte `offset`; with `skip_line_ends`, of the first byte after the
    /// line ends at `offset` (the CSV reader's record offset points at the line ends
    /// before the record, so its own line count is behind with `\r\n`, `\r` and blank
    /// lines).
    fn line_at(&mut self, offset: usize, skip_line_ends: bool) -> usize {
        let b = self.bytes;
        let mut start = offset.min(b.len());
        if skip_line_ends {
            while start < b.len() && matches!(b[start], b'\r' | b'\n') {
                start += 1;
            }
        }
        if start < self.at {
            *self = LineCounter::new(b);
        }
        for i in self.at..start {
            if b[i] == b'\n' || (b[i] == b'\r' && b.get(i + 1) != Some(&b'\n')) {
                self.line += 1;
                self.at_start_of_line = i + 1;
            }
        }
        self.at = start;
        self.line
    }
}

/// A measurement before `--relative-to`: what the row observed, and the body's pose.
struct Row {
    measurement: Measurement,
    body: Option<(Vector3<f64>, Matrix3<f64>)>,
}

/// Read a measurement CSV for `robot` as `options` say. `name` is the file name used
/// in messages. Every error names the file, the line and (where there is one) the column.
pub fn read(text: &str, name: &str, robot: &Robot, options: &ReadOptions) -> Result<ReadResult, InputError> {
    read_with_progress(text, name, robot, options, &mut |_| {})
}

/// Records between two calls of [`read_with_progress`]'s `progress`.
pub const PROGRESS_EVERY: usize = 4096;

/// [`read`], calling `progress` with the bytes of `text` read so far every
/// [`PROGRESS_EVERY`] records (a caller's progress indication on long reads).
pub fn read_with_progress(
    text: &str,
    name: &str,
    robot: &Robot,
    options: &ReadOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<ReadResult, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| InputError::at(name, 1, None, format!("cannot read the header: {e}")))?
        .clone();
    let layout = Layout::new(&header, name, robot, options)?;
    let mut notes = vec![layout.columns_note(&header)];
    let mut lines = LineCounter::new(text.as_bytes());
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    let mut projected = (0usize, 0.0f64);
    let mut record = csv::StringRecord::new();
    let mut values = vec![0.0; layout.used.len()];
    loop {
        let more = reader.read_record(&mut record).map_err(|e| {
            let line = e.position().map_or(0, |p| lines.line_at(p.byte() as usize, true));
            InputError::at(name, line, None, format!("malformed CSV: {e}"))
        })?;
        if !more {
            break;
        }
        let position = record.position();
        let offset = position.map_or(0, |p| p.byte() as usize);
        if position.is_some_and(|p| (p.record() as usize).is_multiple_of(PROGRESS_EVERY)) {
            progress(offset);
        }
        let line = lines.line_at(offset, true);
        if record.len() == 1 && record.get(0) == Some("") {
            continue; // blank line
        }
        if record.len() != header.len() {
            return Err(InputError::at(
                name,
                line,
                None,
                format!("{} fields, the header has {}", record.len(), header.len()),
            ));
        }
        match layout.values(&record, &mut values, name, line)? {
            Fields::Complete { body } => {
                let row = layout.row(&values, body, name, line)?;
                if let Some(deviation) = row.1 {
                    projected.0 += 1;
                    projected.1 = projected.1.max(deviation);
                }
                rows.push(row.0);
            }
            Fields::Incomplete(column) => {
                if !options.skip_incomplete {
                    return Err(InputError::at(
                        name,
                        line,
                        Some(column),
                        "empty field (--skip-incomplete drops rows with empty fields)",
                    ));
                }
                skipped.push(line);
            }
        }
    }
    if !skipped.is_empty() {
        notes.push(format!(
            "{} incomplete row{} skipped (empty fields in used columns): {}",
            skipped.len(),
            plural(skipped.len()),
            line_list(&skipped)
        ));
    }
    if projected.0 > 0 {
        notes.push(format!(
            "{} rotation matri{} projected onto SO(3) (worst max |RᵀR − I| = {:.1e}, accepted up to {PROJECTION_TOLERANCE:e})",
            projected.0,
            if projected.0 == 1 { "x" } else { "ces" },
            projected.1
        ));
    }
    if rows.is_empty() {
        return Err(InputError::file(
            name,
            if skipped.is_empty() {
                "no measurements: the file has a header but no rows"
            } else {
                "no measurements: every row is incomplete"
            },
        ));
    }
    let measurements = match &layout.body_columns {
        Some(columns) => {
            let (measurements, note) = relative_to_body(rows, name, columns)?;
            notes.extend(note);
            measurements
        }
        None => rows.into_iter().map(|r| r.measurement).collect(),
    };
    let dataset = Dataset {
        kind: layout.kind,
        name: name.to_string(),
        measurements,
    };
    let ranges = checks::joint_ranges(robot, &layout, &dataset, name)?;
    notes.extend(ranges.notes);
    Ok(ReadResult {
        dataset,
        notes,
        warnings: ranges.warning.into_iter().collect(),
        assumed: layout.assumed.clone(),
    })
}

/// What the used fields of a row hold.
enum Fields<'h> {
    /// Every used field has a number (the body's may all be empty: `body` false).
    Complete {
        /// Whether the body's columns have numbers.
        body: bool,
    },
    /// The first used column that is empty.
    Incomplete(&'h str),
}

impl Layout {
    /// Parse the used fields of `record` into `values` (file units).
    fn values(
        &self,
        record: &csv::StringRecord,
        values: &mut [f64],
        name: &str,
        line: usize,
    ) -> Result<Fields<'_>, InputError> {
        let body = self.body_range();
        let empty = |u: &usize| record[self.used[*u].1].is_empty();
        let body_empty = body.clone().filter(empty).count();
        let body_present = body_empty == 0;
        if let Some(first) = body.clone().find(empty).filter(|_| body_empty < body.len()) {
            return Ok(Fields::Incomplete(&self.used[first].0));
        }
        for (u, ((column, index), value)) in self.used.iter().zip(values.iter_mut()).enumerate() {
            let text = &record[*index];
            if text.is_empty() {
                if body.contains(&u) {
                    continue;
                }
                return Ok(Fields::Incomplete(column));
            }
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
            *value = v;
        }
        Ok(Fields::Complete { body: body_present })
    }

    /// The measurement of a complete row's `values` (file units), and the deviation of
    /// a rotation matrix that was projected onto SO(3).
    fn row(
        &self,
        values: &[f64],
        body: bool,
        name: &str,
        line: usize,
    ) -> Result<(Row, Option<f64>), InputError> {
        let k = self.joints.len();
        let q_count = if self.kind.is_paired() { 2 * k } else { k };
        let (q, rest) = values.split_at(q_count);
        let to_internal = |q: &[f64]| -> Vec<f64> {
            q.iter()
                .zip(&self.variable_kinds)
                .map(|(v, kind)| match kind {
                    VariableKind::Angle => v * self.angles.to_radians(),
                    VariableKind::Length => v * self.metres,
                })
                .collect()
        };
        let metres = self.metres;
        let v3 = |s: &[f64]| Vector3::new(s[0], s[1], s[2]) * metres;
        let mut projected = None;
        let mut orientation = |format: RotationFormat, values: &[f64], label: &str| {
            rotation(format, values)
                .map(|r| {
                    if r.projected_from > 0.0 {
                        projected = Some(projected.unwrap_or(0.0f64).max(r.projected_from));
                    }
                    r.matrix
                })
                .map_err(|m| InputError::at(name, line, Some(label), m))
        };
        let measured = self.measured.columns();
        let (q, observation) = match self.measured {
            Measured::Position => (to_internal(q), Observation::Position(v3(rest))),
            Measured::Pose(format) => (
                to_internal(q),
                Observation::Pose {
                    position: v3(rest),
                    rotation: orientation(format, &rest[3..measured], &self.rotation_label)?,
                },
            ),
            Measured::ThreePoint => {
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
            Measured::Distance => {
                let distance = rest[0] * metres;
                if distance <= 0.0 {
                    return Err(InputError::at(
                        name,
                        line,
                        Some(&self.used[q_count].0),
                        format!("distance {} is not positive", rest[0]),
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
            Measured::RelativePose => {
                let (a, b) = q.split_at(k);
                (
                    to_internal(a),
                    Observation::RelativePose {
                        q_b: to_internal(b),
                        position: v3(rest),
                        rotation: orientation(
                            RotationFormat::Matrix,
                            &rest[3..measured],
                            &self.rotation_label,
                        )?,
                    },
                )
            }
        };
        let rest = &rest[measured..];
        let body = match (&self.body_columns, body) {
            (Some((_, format)), true) => {
                let label = self.body_label();
                Some((
                    v3(rest),
                    orientation(*format, &rest[3..3 + format.columns()], &label)?,
                ))
            }
            _ => None,
        };
        let sigma = match self.weight {
            Some(u) => {
                let sigma = values[u] * self.weight_metres;
                if sigma <= 0.0 {
                    return Err(InputError::at(
                        name,
                        line,
                        Some(&self.used[u].0),
                        format!("σ = {} is not positive", values[u]),
                    ));
                }
                Some(sigma)
            }
            None => None,
        };
        Ok((
            Row {
                measurement: Measurement {
                    line,
                    q,
                    observation,
                    sigma,
                },
                body,
            },
            projected,
        ))
    }
}

/// Express each row's measurement in its body's frame: p' = R_bᵀ(p − p_b),
/// R' = R_bᵀ·R (T_b⁻¹·T). Rows without the body's pose use the mean pose of the
/// others (mean position; rotation: the projection of the mean matrix onto SO(3)),
/// named in the returned note.
fn relative_to_body(
    rows: Vec<Row>,
    name: &str,
    columns: &(Vec<String>, RotationFormat),
) -> Result<(Vec<Measurement>, Option<String>), InputError> {
    let with_body: Vec<&(Vector3<f64>, Matrix3<f64>)> = rows.iter().filter_map(|r| r.body.as_ref()).collect();
    let label = format!("{}..{}", columns.0[0], columns.0[columns.0.len() - 1]);
    if with_body.is_empty() {
        return Err(InputError::at(
            name,
            1,
            Some(&label),
            "--relative-to: no row has the body's pose (its columns are empty)",
        ));
    }
    let mean_position = with_body.iter().map(|b| b.0).sum::<Vector3<f64>>() / with_body.len() as f64;
    let mean = (mean_position, mean_rotation(with_body.iter().map(|b| &b.1)));
    let without: Vec<usize> = rows
        .iter()
        .filter(|r| r.body.is_none())
        .map(|r| r.measurement.line)
        .collect();
    let note = (!without.is_empty()).then(|| {
        format!(
            "{} row{} without the pose of {label} use the mean body pose of the other {} rows: {}",
            without.len(),
            plural(without.len()),
            with_body.len(),
            line_list(&without)
        )
    });
    let measurements = rows
        .into_iter()
        .map(|row| {
            let (p_b, r_b) = row.body.unwrap_or(mean);
            let r_t = r_b.transpose();
            let to_body = |p: &Vector3<f64>| r_t * (p - p_b);
            let mut m = row.measurement;
            m.observation = match m.observation {
                Observation::Position(p) => Observation::Position(to_body(&p)),
                Observation::Pose { position, rotation } => Observation::Pose {
                    position: to_body(&position),
                    rotation: r_t * rotation,
                },
                Observation::ThreePoint(points) => Observation::ThreePoint(points.map(|p| to_body(&p))),
                paired @ (Observation::Distance { .. } | Observation::RelativePose { .. }) => paired,
            };
            m
        })
        .collect();
    Ok((measurements, note))
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// "lines 3, 7, 9" (at most 20, then "… and N more").
fn line_list(lines: &[usize]) -> String {
    let shown: Vec<String> = lines.iter().take(20).map(usize::to_string).collect();
    let more = lines.len().saturating_sub(20);
    let tail = if more > 0 {
        format!(" and {more} more")
    } else {
        String::new()
    };
    format!("line{} {}{tail}", plural(lines.len()), shown.join(", "))
}

/// Whether three points are (nearly) collinear: the triangle's area is below
/// 1e-9 of its longest side squared.
pub fn collinear(p: &[Vector3<f64>; 3]) -> bool {
    let a = p[1] - p[0];
    let b = p[2] - p[0];
    let longest = a.norm().max(b.norm()).max((p[2] - p[1]).norm());
    a.cross(&b).norm() <= 1e-9 * longest * longest
}

/// Write a dataset as CSV for `robot` (docs/measurements.md: `q1..qK`, angles in degrees, metres).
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
        let row_major =
            |r: &Matrix3<f64>| -> [String; 9] { std::array::from_fn(|i| format_number(r[(i / 3, i % 3)])) };
        match &m.observation {
            Observation::Position(p) => fields.extend(v3(p)),
            Observation::Pose { position, rotation } => {
                fields.extend(v3(position));
                fields.extend(row_major(rotation));
            }
            Observation::ThreePoint(points) => points.iter().for_each(|p| fields.extend(v3(p))),
            Observation::Distance { q_b, distance } => {
                fields.extend(external(q_b));
                fields.push(format_number(*distance));
            }
            Observation::RelativePose {
                q_b,
                position,
                rotation,
            } => {
                fields.extend(external(q_b));
                fields.extend(v3(position));
                fields.extend(row_major(rotation));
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
