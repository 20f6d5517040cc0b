//! Sanity checks of the joint values read (docs/measurements.md): values outside the robot's
//! limits are noted by row and column, and a file whose values fit the limits only in
//! the other unit is refused when its unit was assumed ("angles look like radians").

use super::layout::Layout;
use super::options::AngleUnit;
use super::plural;
use crate::io::InputError;
use crate::joint::VariableKind;
use crate::measurement::Dataset;
use crate::robot::Robot;

/// A value is out of range when beyond a limit by more than this plus
/// [`RANGE_MARGIN_FRACTION`] of the range (rad or m).
pub const RANGE_MARGIN: f64 = 1e-6;
/// See [`RANGE_MARGIN`].
pub const RANGE_MARGIN_FRACTION: f64 = 0.02;

/// One joint reading: the row's line, the column, the variable's index in q.
struct Reading<'a> {
    line: usize,
    column: String,
    q: &'a [f64],
}

/// The joint readings of the dataset (two per row for the paired kinds).
fn readings(dataset: &Dataset) -> Vec<Reading<'_>> {
    let mut out = Vec::new();
    for m in &dataset.measurements {
        if dataset.kind.is_paired() {
            out.push(Reading {
                line: m.line,
                column: "a_".into(),
                q: &m.q,
            });
            if let Some(q_b) = m.observation.second_configuration() {
                out.push(Reading {
                    line: m.line,
                    column: "b_".into(),
                    q: q_b,
                });
            }
        } else {
            out.push(Reading {
                line: m.line,
                column: String::new(),
                q: &m.q,
            });
        }
    }
    out
}

/// What the joint-range check found: notes, and a warning when the unit a user gave
/// explicitly looks wrong.
#[derive(Debug, Default)]
pub(super) struct RangeFindings {
    pub(super) notes: Vec<String>,
    pub(super) warning: Option<String>,
}

/// Notes on joint values outside the limits, or the error "angles look like …"
/// (slides: "slides look like …") when more than half the rows are out of range in
/// the assumed unit and at most a tenth in the other; and, for `q1..qK` in assumed
/// degrees, when at least five rows have every angle within ±2π (radians read as
/// degrees would be within ±6.3°) and radians fit the limits. Continuous joints have
/// no range. A unit given explicitly is obeyed: the same finding is then a warning.
pub(super) fn joint_ranges(
    robot: &Robot,
    layout: &Layout,
    dataset: &Dataset,
    file: &str,
) -> Result<RangeFindings, InputError> {
    let limits = robot.variable_limits();
    let continuous: Vec<bool> = robot
        .modules
        .iter()
        .flat_map(|m| std::iter::repeat_n(m.continuous, m.joint.variables().len()))
        .collect();
    let kinds = &layout.variable_kinds;
    let readings = readings(dataset);
    let out_of_range = |i: usize, v: f64| {
        let [lo, hi] = limits[i];
        let margin = RANGE_MARGIN + RANGE_MARGIN_FRACTION * (hi - lo);
        !continuous[i] && (v < lo - margin || v > hi + margin)
    };
    let n = dataset.measurements.len();
    let column = |r: &Reading, i: usize| format!("{}{}", r.column, layout.joints[i]);
    for kind in [VariableKind::Angle, VariableKind::Length] {
        let vars: Vec<usize> = (0..kinds.len()).filter(|&i| kinds[i] == kind).collect();
        if vars.is_empty() {
            continue;
        }
        let unit = Unit::of(kind, layout);
        // The first variable out of range of each reading out of range, and the rows
        // (not readings: a paired row has two) with a value out of range.
        let out = |factor: f64| -> Vec<(&Reading, usize)> {
            readings
                .iter()
                .filter_map(|r| {
                    vars.iter()
                        .find(|&&i| out_of_range(i, r.q[i] * factor))
                        .map(|&i| (r, i))
                })
                .collect()
        };
        let rows_out = |out: &[(&Reading, usize)]| {
            let mut lines: Vec<usize> = out.iter().map(|(r, _)| r.line).collect();
            lines.dedup();
            lines.len()
        };
        let out_now = out(1.0);
        let (now, other) = (rows_out(&out_now), rows_out(&out(unit.to_other)));
        let mut verdict = None;
        if let Some(&(r, i)) = out_now.first().filter(|_| 2 * now > n && 10 * other <= n) {
            verdict = Some((
                r.line,
                column(r, i),
                format!(
                    "{} look like {}: {now} of {n} rows are outside the joint limits read as {}, {other} read as {}; use {} {}",
                    unit.quantity, unit.other, unit.now, unit.other, unit.option, unit.other_option
                ),
            ));
        } else if kind == VariableKind::Angle
            && layout.angles == AngleUnit::Degrees
            && n >= 5
            && 10 * other <= n
        {
            let largest = readings
                .iter()
                .flat_map(|r| vars.iter().map(|&i| r.q[i].abs()))
                .fold(0.0, f64::max)
                / layout.angles.to_radians();
            if largest > 0.0 && largest <= std::f64::consts::TAU + 1e-9 {
                let r = &readings[0];
                verdict = Some((
                    r.line,
                    column(r, vars[0]),
                    format!(
                        "angles look like radians: every joint angle of the {n} rows is within ±{largest:.3}, which as degrees is a motion of a few degrees at most; use --angles rad"
                    ),
                ));
            }
        }
        if let Some((line, column, message)) = verdict {
            if unit.assumed {
                return Err(InputError::at(file, line, Some(&column), message));
            }
            return Ok(RangeFindings {
                notes: Vec::new(),
                warning: Some(format!("{message} (line {line}, column {column})")),
            });
        }
    }
    let mut outside = Vec::new();
    let mut lines = Vec::new();
    for r in &readings {
        for (i, &v) in r.q.iter().enumerate() {
            if out_of_range(i, v) {
                if lines.len() < 5 {
                    let f = Unit::of(kinds[i], layout).per_file_unit;
                    let [lo, hi] = limits[i];
                    outside.push(format!(
                        "line {} {} = {} (limits {}..{})",
                        r.line,
                        column(r, i),
                        v / f,
                        lo / f,
                        hi / f
                    ));
                }
                lines.push(r.line);
            }
        }
    }
    let values = lines.len();
    lines.dedup();
    let rows = lines.len();
    Ok(RangeFindings {
        warning: None,
        notes: if rows == 0 {
            Vec::new()
        } else {
            vec![format!(
            "joint values outside the robot's limits (by more than {}% of the range) in {rows} row{}: {}{}",
            RANGE_MARGIN_FRACTION * 100.0,
            plural(rows),
            outside.join("; "),
            if values > outside.len() {
                format!(" and {} more", values - outside.len())
            } else {
                String::new()
            }
        )]
        },
    })
}

/// A unit of the joint values, and the other one it may have been confused with.
struct Unit {
    /// "angles" or "slides".
    quantity: &'static str,
    /// The unit read in, and the other, in words.
    now: &'static str,
    other: &'static str,
    /// The option that changes it, and its value for the other unit.
    option: &'static str,
    other_option: &'static str,
    /// Whether the unit read in is a default.
    assumed: bool,
    /// Internal units (rad, m) per file unit.
    per_file_unit: f64,
    /// The factor from internal values to the values of the other unit.
    to_other: f64,
}

impl Unit {
    fn of(kind: VariableKind, layout: &Layout) -> Self {
        match kind {
            VariableKind::Angle => {
                let (now, other) = (layout.angles, layout.angles.other());
                Unit {
                    quantity: "angles",
                    now: now.word(),
                    other: other.word(),
                    option: "--angles",
                    other_option: other.as_str(),
                    assumed: layout.angles_assumed,
                    per_file_unit: now.to_radians(),
                    to_other: other.to_radians() / now.to_radians(),
                }
            }
            VariableKind::Length => {
                let (now, other) = (layout.lengths, layout.lengths.other());
                Unit {
                    quantity: "slides",
                    now: now.word(),
                    other: other.word(),
                    option: "--lengths",
                    other_option: other.as_str(),
                    assumed: layout.lengths_assumed,
                    per_file_unit: now.to_metres(),
                    to_other: other.to_metres() / now.to_metres(),
                }
            }
        }
    }
}
