//! Which columns of a measurement file hold what (docs/measurements.md): the joint column style,
//! the measurement kind (chosen only when all of its columns are present), the
//! measured, body and weight columns, and the units.

use super::options::{AngleUnit, LengthUnit, ReadOptions, RotationFormat};
use super::{columns, POSE_COLUMNS, RELATIVE_POSE_COLUMNS, THREE_POINT_COLUMNS};
use crate::io::InputError;
use crate::joint::VariableKind;
use crate::measurement::MeasurementKind;
use crate::robot::Robot;
use std::collections::HashMap;
use std::ops::Range;

/// What a row measured, and in how many columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Measured {
    /// Three position columns.
    Position,
    /// Three position columns, then the orientation in its format.
    Pose(RotationFormat),
    /// Nine sphere-centre columns.
    ThreePoint,
    /// The distance column.
    Distance,
    /// The relative pose `dx,dy,dz,r11..r33`.
    RelativePose,
}

impl Measured {
    /// Number of columns.
    pub(super) fn columns(self) -> usize {
        match self {
            Measured::Position => 3,
            Measured::Pose(format) => 3 + format.columns(),
            Measured::ThreePoint => 9,
            Measured::Distance => 1,
            Measured::RelativePose => RELATIVE_POSE_COLUMNS.len(),
        }
    }
}

/// How the joint columns are named.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum JointStyle {
    /// `q1..qK` (docs/measurements.md).
    Numbered,
    /// The robot's joint names (`name`, or `name.1`, `name.2` for a module with several
    /// variables).
    Named,
    /// The columns of `--joints`.
    Mapped,
}

/// The columns a file is read from, in the order of a row's values: the joints (for
/// the paired kinds, `a_` then `b_`), the measured quantity, the body, the weight.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    pub(super) kind: MeasurementKind,
    /// Used columns: (name, index in the record), in value order.
    pub(super) used: Vec<(String, usize)>,
    /// The joint columns, in q order (without the paired kinds' `a_`/`b_`).
    pub(super) joints: Vec<String>,
    /// Kind of each joint variable, in q order.
    pub(super) variable_kinds: Vec<VariableKind>,
    pub(super) angles: AngleUnit,
    /// Whether `angles` is a default (no `--angles`).
    pub(super) angles_assumed: bool,
    pub(super) lengths: LengthUnit,
    /// Whether `lengths` is a default (no `--lengths`).
    pub(super) lengths_assumed: bool,
    /// Metres per file length unit.
    pub(super) metres: f64,
    /// Metres per unit of the weight column.
    pub(super) weight_metres: f64,
    pub(super) measured: Measured,
    /// The rotation columns as messages name them (`r11..r33`).
    pub(super) rotation_label: String,
    /// The columns of `--relative-to`, and their orientation format.
    pub(super) body_columns: Option<(Vec<String>, RotationFormat)>,
    /// Index in `used` of the weight column.
    pub(super) weight: Option<usize>,
    /// The defaults assumed, for the run record.
    pub(super) assumed: Vec<String>,
    style: JointStyle,
}

/// The joint columns of a paired kind: `a_` then `b_` before each joint column.
fn paired_joint_columns(joints: &[String]) -> Vec<String> {
    let mut c: Vec<String> = joints.iter().map(|j| format!("a_{j}")).collect();
    c.extend(joints.iter().map(|j| format!("b_{j}")));
    c
}

/// The columns that tell a kind (its own, beyond the joints and, for the pose,
/// beyond the position's `x,y,z`), in the order messages name the first missing one.
fn telling_columns(kind: MeasurementKind, joints: &[String]) -> Vec<String> {
    match kind {
        MeasurementKind::RelativePose => {
            let mut c = paired_joint_columns(joints);
            c.extend(RELATIVE_POSE_COLUMNS.iter().map(|s| s.to_string()));
            c
        }
        MeasurementKind::Distance => {
            let mut c = paired_joint_columns(joints);
            c.push("d".into());
            c
        }
        MeasurementKind::ThreePoint => THREE_POINT_COLUMNS.iter().map(|s| s.to_string()).collect(),
        MeasurementKind::Pose => POSE_COLUMNS[3..].iter().map(|s| s.to_string()).collect(),
        MeasurementKind::Position => POSE_COLUMNS[..3].iter().map(|s| s.to_string()).collect(),
    }
}

/// The joint columns by the robot's names, if every module with a variable has one.
fn named_joint_columns(robot: &Robot) -> Option<Vec<String>> {
    let mut out = Vec::new();
    for module in &robot.modules {
        let n = module.joint.variables().len();
        if n == 0 {
            continue;
        }
        let name = module.names.name.as_ref()?;
        if n == 1 {
            out.push(name.clone());
        } else {
            out.extend((1..=n).map(|i| format!("{name}.{i}")));
        }
    }
    Some(out)
}

impl Layout {
    /// The layout of a file with `header` for `robot`, as `options` say.
    pub(super) fn new(
        header: &csv::StringRecord,
        file: &str,
        robot: &Robot,
        options: &ReadOptions,
    ) -> Result<Self, InputError> {
        if header.iter().all(|h| h.is_empty()) {
            return Err(InputError::at(
                file,
                1,
                None,
                "empty file: a header row is required",
            ));
        }
        let mut index = HashMap::new();
        for (i, h) in header.iter().enumerate() {
            if index.insert(h, i).is_some() {
                return Err(InputError::at(file, 1, Some(h), "column appears twice"));
            }
        }
        let has = |c: &str| index.contains_key(c);
        let k = robot.num_joint_variables();
        let numbered = columns(MeasurementKind::Position, k)[..k].to_vec();
        let named = named_joint_columns(robot);
        let any_of = |names: &[String]| names.iter().any(|n| has(n) || has(&format!("a_{n}")));
        let (style, joints) = match (&options.joints, &named) {
            (Some(joints), _) => {
                if joints.len() != k {
                    return Err(InputError::file(
                        file,
                        format!(
                            "--joints names {} columns, the robot '{}' has {k} joint variables",
                            joints.len(),
                            robot.name
                        ),
                    ));
                }
                (JointStyle::Mapped, joints.clone())
            }
            (None, Some(named)) if k > 0 && !any_of(&numbered) && any_of(named) => {
                (JointStyle::Named, named.clone())
            }
            _ => (JointStyle::Numbered, numbered),
        };
        let format = options.rotation_format;
        if format != RotationFormat::Matrix && options.rotation.is_none() && options.relative_to.is_none() {
            return Err(InputError::file(
                file,
                format!(
                    "--rotation-format {} applies to the columns of --rotation or --relative-to; neither is given",
                    format.as_str()
                ),
            ));
        }
        let kind = if options.rotation.is_some() {
            MeasurementKind::Pose
        } else if options.point.is_some() {
            MeasurementKind::Position
        } else {
            detect_kind(&has, &joints, file)?
        };
        let missing = |column: &str, what: &str| {
            InputError::at(
                file,
                1,
                Some(column),
                format!(
                    "missing column for a {} file of robot '{}' ({k} joint variables{what})",
                    kind.as_str(),
                    robot.name
                ),
            )
        };
        if style == JointStyle::Numbered {
            let prefix = if kind.is_paired() { "a_" } else { "" };
            let extra = format!("{prefix}q{}", k + 1);
            if has(&extra) {
                return Err(InputError::at(
                    file,
                    1,
                    Some(&extra),
                    format!(
                        "the robot '{}' has {k} joint variables, the file has more",
                        robot.name
                    ),
                ));
            }
        }
        let mut used: Vec<String> = if kind.is_paired() {
            paired_joint_columns(&joints)
        } else {
            joints.clone()
        };
        let style_words = match style {
            JointStyle::Numbered => "",
            JointStyle::Named => ", columns by joint name",
            JointStyle::Mapped => ", columns of --joints",
        };
        let mut from_option = Vec::new(); // (first used index, option) for messages
        let mut take = |used: &mut Vec<String>, columns: &[String], option: &'static str| {
            from_option.push((used.len(), columns.len(), option));
            used.extend(columns.iter().cloned());
        };
        let defaults = |names: &[&str]| names.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let (measured, rotation_label) = match kind {
            MeasurementKind::Position | MeasurementKind::Pose => {
                match &options.point {
                    Some(point) => take(&mut used, point, "--point"),
                    None => used.extend(defaults(&POSE_COLUMNS[..3])),
                }
                if kind == MeasurementKind::Pose {
                    let (columns, format) = match &options.rotation {
                        Some(columns) => {
                            check_count(file, "--rotation", columns, format.columns(), format)?;
                            take(&mut used, columns, "--rotation");
                            (columns.clone(), format)
                        }
                        None => {
                            let columns = defaults(&POSE_COLUMNS[3..]);
                            used.extend(columns.iter().cloned());
                            (columns, RotationFormat::Matrix)
                        }
                    };
                    (
                        Measured::Pose(format),
                        format!("{}..{}", columns[0], columns[columns.len() - 1]),
                    )
                } else {
                    (Measured::Position, String::new())
                }
            }
            MeasurementKind::ThreePoint => {
                used.extend(defaults(&THREE_POINT_COLUMNS));
                (Measured::ThreePoint, String::new())
            }
            MeasurementKind::Distance => {
                used.push("d".into());
                (Measured::Distance, String::new())
            }
            MeasurementKind::RelativePose => {
                used.extend(defaults(&RELATIVE_POSE_COLUMNS));
                (Measured::RelativePose, "r11..r33".to_string())
            }
        };
        let body_columns = match &options.relative_to {
            Some(columns) => {
                if kind.is_paired() {
                    return Err(InputError::file(
                        file,
                        format!(
                            "--relative-to: {} data do not depend on the frame they are measured in",
                            kind.as_str()
                        ),
                    ));
                }
                check_count(file, "--relative-to", columns, 3 + format.columns(), format)?;
                take(&mut used, columns, "--relative-to");
                Some((columns.clone(), format))
            }
            None => None,
        };
        let weight = options.weight_column.as_ref().map(|w| {
            take(&mut used, std::slice::from_ref(w), "--weight-column");
            used.len() - 1
        });
        let used = used
            .into_iter()
            .enumerate()
            .map(|(u, column)| match index.get(column.as_str()) {
                Some(&i) => Ok((column, i)),
                None => Err(
                    match from_option
                        .iter()
                        .find(|(first, n, _)| (*first..first + n).contains(&u))
                    {
                        Some((_, _, option)) => InputError::at(
                            file,
                            1,
                            Some(&column),
                            format!("no such column (named by {option})"),
                        ),
                        None => missing(&column, style_words),
                    },
                ),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let variable_kinds = robot.variable_kinds();
        let has_angles = variable_kinds.contains(&VariableKind::Angle);
        let angles = options.angles.unwrap_or(match style {
            JointStyle::Numbered => AngleUnit::Degrees,
            JointStyle::Named | JointStyle::Mapped => AngleUnit::Radians,
        });
        let lengths = options.lengths.unwrap_or(LengthUnit::Metres);
        let mut assumed = Vec::new();
        if options.angles.is_none() && has_angles {
            assumed.push(match style {
                JointStyle::Numbered => {
                    "joint columns q1..qK: angles in degrees (docs/measurements.md); --angles rad to change"
                        .to_string()
                }
                JointStyle::Named => {
                    "joint columns by joint name: angles in radians (ROS convention); --angles deg to change"
                        .to_string()
                }
                JointStyle::Mapped => {
                    "joint columns of --joints: angles in radians; --angles deg to change".to_string()
                }
            });
        }
        if options.lengths.is_none() {
            assumed.push("lengths in metres (docs/measurements.md); --lengths mm to change".to_string());
        }
        let weight_unit = options.weight_unit.unwrap_or(lengths);
        if let (Some(column), None) = (&options.weight_column, options.weight_unit) {
            assumed.push(format!(
                "weight column {column} in {}, the unit of --lengths; --weight-unit to change",
                weight_unit.word()
            ));
        }
        Ok(Layout {
            kind,
            used,
            joints,
            variable_kinds,
            angles,
            angles_assumed: options.angles.is_none(),
            lengths,
            lengths_assumed: options.lengths.is_none(),
            metres: lengths.to_metres(),
            weight_metres: weight_unit.to_metres(),
            measured,
            rotation_label,
            body_columns,
            weight,
            assumed,
            style,
        })
    }

    /// The indices in `used` of the body's columns (empty without `--relative-to`).
    pub(super) fn body_range(&self) -> Range<usize> {
        let q = self.joints.len() * if self.kind.is_paired() { 2 } else { 1 };
        let start = q + self.measured.columns();
        let n = self.body_columns.as_ref().map_or(0, |(c, _)| c.len());
        start..start + n
    }

    /// The body's orientation columns as messages name them (`phixb..phizb`).
    pub(super) fn body_label(&self) -> String {
        let body = self.body_range();
        format!("{}..{}", self.used[body.start + 3].0, self.used[body.end - 1].0)
    }

    /// The note listing the columns used and ignored.
    pub(super) fn columns_note(&self, header: &csv::StringRecord) -> String {
        let used: Vec<&str> = self.used.iter().map(|(c, _)| c.as_str()).collect();
        let ignored: Vec<&str> = header.iter().filter(|h| !used.contains(h)).collect();
        let style = match self.style {
            JointStyle::Numbered => "q1..qK",
            JointStyle::Named => "by joint name",
            JointStyle::Mapped => "of --joints",
        };
        format!(
            "{} file, joint columns {style} ({} {}, lengths {}); columns used: {}; ignored: {}",
            self.kind.as_str(),
            if self.variable_kinds.contains(&VariableKind::Angle) {
                "angles"
            } else {
                "no angles"
            },
            if self.variable_kinds.contains(&VariableKind::Angle) {
                self.angles.as_str()
            } else {
                ""
            },
            self.lengths.as_str(),
            used.join(","),
            if ignored.is_empty() {
                "none".to_string()
            } else {
                ignored.join(",")
            }
        )
    }
}

fn check_count(
    file: &str,
    option: &str,
    columns: &[String],
    expected: usize,
    format: RotationFormat,
) -> Result<(), InputError> {
    if columns.len() == expected {
        return Ok(());
    }
    Err(InputError::file(
        file,
        format!(
            "{option} names {} columns; with --rotation-format {} it takes {expected}",
            columns.len(),
            format.as_str()
        ),
    ))
}

/// The kind whose telling columns are all present, in the order relative-pose,
/// distance, three-point, pose, position. A kind of higher rank with two or more of
/// its telling columns but not all is an error naming the first one missing (a stray
/// `d` or `p1x` is ignored); for the relative pose, whose joint and rotation columns
/// the distance and pose kinds share, two or more of `dx,dy,dz`.
fn detect_kind(
    has: &dyn Fn(&str) -> bool,
    joints: &[String],
    file: &str,
) -> Result<MeasurementKind, InputError> {
    use MeasurementKind::*;
    for kind in [RelativePose, Distance, ThreePoint, Pose, Position] {
        let telling = telling_columns(kind, joints);
        let present = telling.iter().filter(|c| has(c)).count();
        if present == telling.len() {
            return Ok(kind);
        }
        let started = if kind == RelativePose {
            RELATIVE_POSE_COLUMNS[..3].iter().filter(|c| has(c)).count()
        } else {
            present
        };
        if started >= 2 {
            let first = telling.iter().find(|c| !has(c)).expect("a missing column");
            return Err(InputError::at(
                file,
                1,
                Some(first),
                format!(
                    "missing column for a {} file: {present} of its {} columns are present",
                    kind.as_str(),
                    telling.len()
                ),
            ));
        }
    }
    Err(InputError::at(
        file,
        1,
        None,
        "cannot tell the measurement kind: expected columns x,y,z (position), r11..r33 (pose), \
         p1x..p3z (three-point), a_q1..,b_q1..,d (distance) or a_q1..,b_q1..,dx,dy,dz,r11..r33 \
         (relative-pose), or --point/--rotation",
    ))
}
