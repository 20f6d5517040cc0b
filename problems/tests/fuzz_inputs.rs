//! Property-based fuzzing of the readers of user files: the measurement CSV (docs/measurements.md),
//! the robot TOML (docs/robot-toml.md) and the URDF importer. Valid files are mutated (bytes
//! flipped, inserted, deleted, truncated; fields replaced by NaN, infinities, empty
//! text, numbers out of range; columns added, removed and duplicated; line ends and
//! BOM changed; semantic errors in robot files). Every reader must return, never
//! panic; every `Err` must name the file, and the line and field where the input
//! has them; every `Ok` must hold only finite, checked values.

use mrrcal_problems::builtin;
use mrrcal_problems::io::{measurements_csv, robot_toml, InputError};
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::{Dataset, MeasurementKind, Observation};
use mrrcal_problems::robot::{CalibrationInfo, Robot};
use mrrcal_problems::rotation::orthogonality_loss;
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};
use mrrcal_problems::urdf;
use proptest::prelude::*;
use proptest::sample::{select, Index};
use proptest::test_runner::RngSeed;
use std::sync::OnceLock;

const CSV: &str = "data.csv";
const TOML: &str = "robot.toml";
const URDF: &str = "robot.urdf";
const KINDS: [MeasurementKind; 5] = [
    MeasurementKind::Position,
    MeasurementKind::Pose,
    MeasurementKind::ThreePoint,
    MeasurementKind::Distance,
    MeasurementKind::RelativePose,
];

/// 256 cases per property, from a fixed seed (proptest's default seed is random),
/// with nothing written to the source tree on failure (the seed reproduces it).
fn config() -> ProptestConfig {
    ProptestConfig {
        rng_seed: RngSeed::Fixed(2008),
        failure_persistence: None,
        ..ProptestConfig::with_cases(256)
    }
}

// ---------------------------------------------------------------------------------
// Valid inputs

/// The robot the measurement files are for: MRR-1 (three joint variables, a target).
fn robot() -> &'static Robot {
    static ROBOT: OnceLock<Robot> = OnceLock::new();
    ROBOT.get_or_init(builtin::mrr1)
}

/// A valid measurement file of every kind for [`robot`], five rows each.
fn valid_csv(kind: MeasurementKind) -> &'static str {
    static FILES: OnceLock<Vec<String>> = OnceLock::new();
    let files = FILES.get_or_init(|| {
        KINDS
            .iter()
            .map(|&kind| {
                let spec = SimulationSpec {
                    kind,
                    poses: 5,
                    validation_poses: 0,
                    error_sigma: 0.003,
                    base_errors: false,
                    noise: Noise {
                        position: 1e-5,
                        rotation: 1e-5,
                    },
                    seed: 4,
                };
                measurements_csv::write(&simulate(robot(), None, &spec).unwrap().data, robot())
            })
            .collect()
    });
    &files[KINDS.iter().position(|&k| k == kind).unwrap()]
}

/// The valid reading of [`valid_csv`].
fn valid_dataset(kind: MeasurementKind) -> Dataset {
    measurements_csv::parse(valid_csv(kind), CSV, robot()).unwrap()
}

/// Valid robot files: MRR-1 with its target, the reconfigured MRR-1 (a path matrix)
/// and a calibrated arm6 (a `[calibration]` table).
fn valid_tomls() -> &'static [String] {
    static FILES: OnceLock<Vec<String>> = OnceLock::new();
    FILES.get_or_init(|| {
        let mut calibrated = builtin::arm6();
        calibrated.calibration = Some(CalibrationInfo {
            solver: "lm".into(),
            identified: [("m1.dx".to_string(), -1.25e-3)].into_iter().collect(),
            statistics: [("final_cost".to_string(), 2.5e-9)].into_iter().collect(),
            date: "2026-12-13".into(),
            dataset: "data.csv".into(),
            version: "0.1.0".into(),
            frame: None,
        });
        [builtin::mrr1(), builtin::mrr1_reconfigured(), calibrated]
            .iter()
            .map(robot_toml::write)
            .collect()
    })
}

/// The URDF test files with a base and tip link whose chain spans all their joints
/// (the UR5-like camera branch and ee frame aside).
fn valid_urdfs() -> &'static [(String, &'static str, &'static str)] {
    static FILES: OnceLock<Vec<(String, &str, &str)>> = OnceLock::new();
    FILES.get_or_init(|| {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/data");
        [
            ("ur5_like.urdf", "world", "tool0"),
            ("kuka_like.urdf", "floor", "tool0"),
        ]
        .iter()
        .map(|&(name, base, tip)| {
            let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
            (text, base, tip)
        })
        .collect()
    })
}

// ---------------------------------------------------------------------------------
// Mutations

/// Hostile text to insert or to put in a field.
fn hostile_token() -> impl Strategy<Value = String> {
    prop_oneof![
        select(vec![
            "nan", "NaN", "-nan", "inf", "-inf", "infinity", "1e400", "-1e400", "1e-400", "-0", "", " ", ",",
            ",,", "\n", "\r\n", "\r", "\"", "\"\"", "'", "\u{feff}", "\u{fffd}", "\0", "é", "0x10", "1.0.0",
            "1,5", "[", "]", "[[", "=", "#", "<", ">", "/>", "</", "&amp;", "<!--", "-->",
        ])
        .prop_map(str::to_string),
        (1usize..400).prop_map(|n| "9".repeat(n)),
        (1usize..400).prop_map(|n| format!("0.{}1", "0".repeat(n))),
        "[ -~]{1,12}",
    ]
}

/// One edit of a file's bytes.
#[derive(Debug, Clone)]
enum Edit {
    /// Flip one bit.
    Flip(Index, u8),
    /// Insert bytes (any, including ones that are not UTF-8).
    Insert(Index, Vec<u8>),
    /// Delete a run of bytes.
    Delete(Index, usize),
    /// Cut the file.
    Truncate(Index),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        2 => (any::<Index>(), 0u8..8).prop_map(|(at, bit)| Edit::Flip(at, bit)),
        2 => (any::<Index>(), prop::collection::vec(any::<u8>(), 1..4)).prop_map(|(at, b)| Edit::Insert(at, b)),
        3 => (any::<Index>(), hostile_token()).prop_map(|(at, t)| Edit::Insert(at, t.into_bytes())),
        2 => (any::<Index>(), 1usize..16).prop_map(|(at, n)| Edit::Delete(at, n)),
        1 => any::<Index>().prop_map(Edit::Truncate),
    ]
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..5)
}

/// `text` with the `edits` applied, read back as UTF-8 the way a lossy reader would
/// (bytes that are not UTF-8 become U+FFFD: the readers take text).
fn mutate(text: &str, edits: &[Edit]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for e in edits {
        let at = |i: &Index, extra: usize| i.index(bytes.len() + extra);
        match e {
            Edit::Flip(i, bit) if !bytes.is_empty() => {
                let k = at(i, 0);
                bytes[k] ^= 1 << bit;
            }
            Edit::Insert(i, b) => {
                let k = at(i, 1);
                bytes.splice(k..k, b.iter().copied());
            }
            Edit::Delete(i, n) if !bytes.is_empty() => {
                let k = at(i, 0);
                bytes.drain(k..(k + n).min(bytes.len()));
            }
            Edit::Truncate(i) => {
                let k = at(i, 1);
                bytes.truncate(k);
            }
            _ => {}
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// The (1-based) line of the first line of `text` from line `after` on that `matches`.
fn find_line(text: &str, after: usize, matches: impl Fn(&str) -> bool) -> usize {
    text.lines()
        .enumerate()
        .skip(after.saturating_sub(1))
        .find(|(_, l)| matches(l))
        .map(|(i, _)| i + 1)
        .unwrap()
}

/// `text` with its (1-based) line `line` replaced by `with`.
fn replace_line(text: &str, line: usize, with: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    lines[line - 1] = with;
    lines.join("\n") + "\n"
}

// ---------------------------------------------------------------------------------
// What every answer must be

/// The highest line a reader can name: lines end at `\n`, `\r\n` or a lone `\r`.
fn last_line(text: &str) -> usize {
    text.replace("\r\n", "\n").matches(['\n', '\r']).count() + 1
}

/// An error names `file`, a line inside the text when it names one, and its field;
/// its message is not empty and fits on the one `error:` line of the command line.
fn assert_located(e: &InputError, file: &str, text: &str) -> Result<(), TestCaseError> {
    let shown = e.to_string();
    prop_assert_eq!(&e.file, file);
    prop_assert!(shown.starts_with(file), "{shown}");
    prop_assert!(!e.message.trim().is_empty(), "{e:?}");
    prop_assert!(
        !shown.contains(['\n', '\r']),
        "an error of several lines: {shown:?}"
    );
    if let Some(line) = e.line {
        prop_assert!(
            line >= 1 && line <= last_line(text),
            "{shown}: the text has {} lines",
            last_line(text)
        );
        prop_assert!(shown.contains(&format!("line {line}")), "{shown}");
    }
    if let Some(field) = &e.field {
        // (Control characters in a field, e.g. a quoted header with a line end, are shown escaped.)
        let plain = !field.contains(char::is_control);
        prop_assert!(
            shown.contains(": field '") && (!plain || shown.contains(&format!("field '{field}'"))),
            "{shown}"
        );
    }
    Ok(())
}

/// Whether `text` has no data row: nothing but blank records after the header.
fn csv_has_no_rows(text: &str) -> bool {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    reader
        .records()
        .all(|r| r.is_ok_and(|r| r.len() == 1 && r.get(0) == Some("")))
}

/// Read `text` as a measurement file of [`robot`]: an `Err` is located (a line,
/// unless the file has no data row at all); an `Ok` holds only finite values, checked
/// rotations and distances, and the lines of real rows.
fn check_csv(text: &str) -> Result<Result<Dataset, InputError>, TestCaseError> {
    let result = measurements_csv::parse(text, CSV, robot());
    match &result {
        Err(e) => {
            assert_located(e, CSV, text)?;
            prop_assert!(
                e.line.is_some() || csv_has_no_rows(text),
                "{e}: the file has rows"
            );
        }
        Ok(data) => {
            let k = robot().num_joint_variables();
            prop_assert!(!data.measurements.is_empty());
            for m in &data.measurements {
                prop_assert!(m.line >= 2 && m.line <= last_line(text), "{m:?}");
                prop_assert!(m.q.len() == k && m.q.iter().all(|v| v.is_finite()), "{m:?}");
                let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
                match &m.observation {
                    Observation::Position(p) => prop_assert!(finite(p.as_slice())),
                    Observation::Pose { position, rotation } => {
                        prop_assert!(finite(position.as_slice()) && finite(rotation.as_slice()));
                        prop_assert!(orthogonality_loss(rotation) < 1e-5 && rotation.determinant() > 0.0);
                    }
                    Observation::ThreePoint(points) => {
                        prop_assert!(points.iter().all(|p| finite(p.as_slice())));
                        let (a, b) = (points[1] - points[0], points[2] - points[0]);
                        prop_assert!(a.cross(&b).norm() > 0.0, "collinear points accepted: {points:?}");
                    }
                    Observation::Distance { q_b, distance } => {
                        prop_assert!(q_b.len() == k && finite(q_b));
                        prop_assert!(distance.is_finite() && *distance > 0.0);
                    }
                    Observation::RelativePose {
                        q_b,
                        position,
                        rotation,
                    } => {
                        prop_assert!(q_b.len() == k && finite(q_b) && finite(position.as_slice()));
                        prop_assert!(orthogonality_loss(rotation) < 1e-5 && rotation.determinant() > 0.0);
                    }
                }
            }
        }
    }
    Ok(result)
}

/// Read `text` as a robot file: an `Err` is located (a line, unless the file has no
/// module); an `Ok` robot has finite values and ordered limits, writes out and reads
/// back, and has a forward kinematics.
fn check_toml(text: &str) -> Result<Result<Robot, InputError>, TestCaseError> {
    let result = robot_toml::parse(text, TOML);
    match &result {
        Err(e) => {
            assert_located(e, TOML, text)?;
            let no_module = || {
                toml::from_str::<toml::Table>(text).is_ok_and(|t| {
                    t.get("module")
                        .and_then(|m| m.as_array())
                        .is_none_or(|m| m.is_empty())
                })
            };
            prop_assert!(e.line.is_some() || no_module(), "{e}: the file has modules");
        }
        Ok(robot) => check_robot(robot)?,
    }
    Ok(result)
}

/// A robot read from a file: finite numbers, one ordered range per joint variable, a
/// forward kinematics, and (for the TOML reader) a file that reads back.
fn check_robot(robot: &Robot) -> Result<(), TestCaseError> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    prop_assert!(!robot.modules.is_empty());
    prop_assert!(finite(robot.base.position.as_slice()) && finite(robot.base.orientation.as_slice()));
    for m in &robot.modules {
        prop_assert!(finite(m.body.as_slice()) && finite(m.pry.as_slice()), "{m:?}");
        prop_assert_eq!(m.limits.len(), m.joint.variables().len());
        prop_assert!(
            m.limits
                .iter()
                .all(|[lo, hi]| lo.is_finite() && hi.is_finite() && lo <= hi),
            "{m:?}"
        );
    }
    let q: Vec<f64> = robot
        .variable_limits()
        .iter()
        .map(|[lo, hi]| 0.5 * lo + 0.5 * hi)
        .collect();
    Chain::new(robot).tip(&q);
    let back = robot_toml::parse(&robot_toml::write(robot), "written.toml");
    prop_assert!(
        back.is_ok(),
        "a robot that was read does not read back: {:?}",
        back.err()
    );
    prop_assert_eq!(back.unwrap().chain_order(), robot.chain_order());
    Ok(())
}

/// Import `text` as a URDF: an `Err` names the file (and a line inside the text when
/// it names one); an `Ok` robot is a [`check_robot`] robot.
fn check_urdf(text: &str, base: &str, tip: &str) -> Result<Result<Robot, InputError>, TestCaseError> {
    let result = urdf::import(text, URDF, Some(base), Some(tip)).map(|i| i.robot);
    match &result {
        Err(e) => assert_located(e, URDF, text)?,
        Ok(robot) => check_robot(robot)?,
    }
    Ok(result)
}

// ---------------------------------------------------------------------------------
// Measurement CSV

fn kind() -> impl Strategy<Value = MeasurementKind> {
    select(KINDS.to_vec())
}

/// The header names and data rows of a valid file.
fn csv_table(kind: MeasurementKind) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = valid_csv(kind).lines();
    let split = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    let header = split(lines.next().unwrap());
    (header, lines.map(split).collect())
}

fn csv_text(header: &[String], rows: &[Vec<String>]) -> String {
    let mut out = header.join(",") + "\n";
    for r in rows {
        out += &(r.join(",") + "\n");
    }
    out
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn csv_byte_mutations_never_panic_and_errors_are_located(kind in kind(), edits in edits()) {
        let _ = check_csv(&mutate(valid_csv(kind), &edits))?;
    }

    #[test]
    fn csv_random_text_never_panics(
        kind in kind(),
        header in any::<bool>(),
        bytes in prop::collection::vec(any::<u8>(), 0..300),
        csvish in "[-0-9a-z_.,+\" \r\n]{0,300}",
    ) {
        // Fully random bytes, and CSV-like text under a valid header (to reach the rows).
        let _ = check_csv(&String::from_utf8_lossy(&bytes))?;
        let head = if header { valid_csv(kind).lines().next().unwrap().to_string() + "\n" } else { String::new() };
        let _ = check_csv(&(head + &csvish))?;
    }

    #[test]
    fn csv_bad_number_in_a_row_is_reported_at_its_line_and_column(
        kind in kind(),
        row in any::<Index>(),
        column in any::<Index>(),
        value in select(vec![
            "nan", "NaN", "-nan", "inf", "-inf", "+infinity", "1e400", "-1e400", "", "abc", "1.0.0",
            "0x10", "1_000", "--1", "1e", ".", "\"\"", "\u{fffd}", "1 2", "\"1\n2\"", "\"1\r\n2\"",
        ]),
        long in any::<bool>(),
    ) {
        // Rows before the mutated one are valid, so the error is that field's.
        let (header, mut rows) = csv_table(kind);
        let (r, c) = (row.index(rows.len()), column.index(header.len()));
        rows[r][c] = if long { "9".repeat(400) } else { value.to_string() };
        let e = check_csv(&csv_text(&header, &rows))?.expect_err("a bad number was read");
        prop_assert_eq!(e.line, Some(r + 2), "{}", e);
        prop_assert_eq!(e.field.as_deref(), Some(header[c].as_str()), "{}", e);
    }

    #[test]
    fn csv_odd_but_finite_numbers_are_read_or_refused_at_their_line(
        kind in kind(),
        row in any::<Index>(),
        column in any::<Index>(),
        value in prop_oneof![
            select(vec!["-0", "+0", "0", "1e-400", "-1e-320", "1e308", "-1.7976931348623157e308", "1E2", "1.", " 7 ", "+3"])
                .prop_map(str::to_string),
            (1usize..400).prop_map(|n| format!("0.{}1", "0".repeat(n))),
            (1usize..300).prop_map(|n| "9".repeat(n)),
        ],
    ) {
        let (header, mut rows) = csv_table(kind);
        let (r, c) = (row.index(rows.len()), column.index(header.len()));
        rows[r][c] = value;
        if let Err(e) = check_csv(&csv_text(&header, &rows))? {
            prop_assert_eq!(e.line, Some(r + 2), "{}", e);
        }
    }

    #[test]
    fn csv_rows_with_a_field_too_many_or_too_few_are_reported_at_their_line(
        kind in kind(),
        row in any::<Index>(),
        column in any::<Index>(),
        extra in any::<bool>(),
    ) {
        let (header, mut rows) = csv_table(kind);
        let r = row.index(rows.len());
        if extra {
            rows[r].insert(column.index(header.len() + 1), "1".into());
        } else {
            rows[r].remove(column.index(header.len()));
        }
        let e = check_csv(&csv_text(&header, &rows))?.expect_err("a row of the wrong length was read");
        prop_assert_eq!(e.line, Some(r + 2), "{}", e);
    }

    #[test]
    fn csv_extra_columns_are_ignored(
        kind in kind(),
        name in select(vec!["id", "time", "operator", "temperature_c", "note"]),
        column in any::<Index>(),
        values in prop::collection::vec("[a-zA-Z0-9 ._:-]{0,12}", 5),
    ) {
        let (mut header, mut rows) = csv_table(kind);
        let c = column.index(header.len() + 1);
        header.insert(c, name.to_string());
        for (r, v) in rows.iter_mut().zip(values) {
            r.insert(c, v);
        }
        let data = check_csv(&csv_text(&header, &rows))?.expect("extra columns are refused");
        prop_assert_eq!(data, valid_dataset(kind));
    }

    #[test]
    fn csv_header_errors_are_reported_on_line_1(kind in kind(), column in any::<Index>(), what in 0..3u8) {
        let (mut header, mut rows) = csv_table(kind);
        let c = column.index(header.len());
        let name = header[c].clone();
        let expected_field = match what {
            // A column twice.
            0 => {
                header.push(name.clone());
                rows.iter_mut().for_each(|r| r.push("0".into()));
                Some(name.clone())
            }
            // A column missing (the field is that column, or none when the kind is lost).
            1 => {
                header.remove(c);
                rows.iter_mut().for_each(|r| { r.remove(c); });
                None
            }
            // A joint column the robot does not have.
            _ => {
                let prefix = if kind.is_paired() { "a_" } else { "" };
                let extra = format!("{prefix}q{}", robot().num_joint_variables() + 1);
                header.push(extra.clone());
                rows.iter_mut().for_each(|r| r.push("0".into()));
                Some(extra)
            }
        };
        // (A kind with a column missing is an error naming it, not another kind.)
        let e = check_csv(&csv_text(&header, &rows))?.expect_err("a bad header was read");
        prop_assert_eq!(e.line, Some(1), "{}", e);
        if let Some(field) = expected_field {
            prop_assert_eq!(e.field, Some(field));
        } else if let Some(field) = &e.field {
            prop_assert_eq!(field, &name);
        }
    }

    #[test]
    fn csv_line_ends_bom_padding_and_blank_tail_do_not_change_the_reading(
        kind in kind(),
        crlf in any::<bool>(),
        bom in any::<bool>(),
        pad in "[ \t]{0,3}",
        blank in 0usize..3,
    ) {
        let (header, rows) = csv_table(kind);
        let end = if crlf { "\r\n" } else { "\n" };
        let line = |fields: &[String]| {
            fields.iter().map(|f| format!("{pad}{f}{pad}")).collect::<Vec<_>>().join(",") + end
        };
        let mut text = if bom { "\u{feff}".to_string() } else { String::new() };
        text += &line(&header);
        rows.iter().for_each(|r| text += &line(r));
        text += &end.repeat(blank);
        let data = check_csv(&text)?.expect("a valid file was refused");
        prop_assert_eq!(data, valid_dataset(kind));
    }
}

// ---------------------------------------------------------------------------------
// Robot TOML

/// Where a semantic error goes in the reconfigured MRR-1's file: the line of `place`
/// ("name", "table.key", "moduleK.key"), replaced by `text` (or, with `insert`, `text`
/// put after it), and the field the reader must name (None: an error of the TOML
/// parser, which names the line only).
#[derive(Debug, Clone)]
struct TomlMutation {
    place: String,
    text: String,
    insert: bool,
    field: Option<String>,
}

fn replace(place: String, text: String, field: Option<String>) -> TomlMutation {
    TomlMutation {
        place,
        text,
        insert: false,
        field,
    }
}

const JOINT_TYPES: &[&str] = &["\"hinge\"", "\"\"", "\"Revolute\"", "\"revolute \"", "3", "[]"];
const NON_FINITE: &[&str] = &["nan", "+nan", "inf", "-inf"];
/// Not TOML numbers, or numbers TOML cannot hold.
const NOT_NUMBERS: &[&str] = &[
    "1e400",
    "-1e400",
    "99999999999999999999",
    "0x",
    "1e",
    "--1",
    "\"1\"",
    "true",
];
const BAD_LIMITS: &[&str] = &[
    "[]",
    "[[0.0, 0.1], [0.0, 0.1]]",
    "[[0.1]]",
    "[[0.0, 0.1, 0.2]]",
    "[[nan, 1.0]]",
    "[[0.0, inf]]",
];
const BAD_POINTS: &[&str] = &[
    "[[0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.0, 0.0]]",
    "[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.05, 0.0]]",
    "[[nan, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]]",
    "[[0.05, 0.0, 0.0], [0.0, 0.05, 0.0]]",
    "[[0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05], [0.1, 0.1, 0.1]]",
    "[[0.05, 0.0, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]]",
    "[[0.05, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]]",
];
/// Integer matrices that are not the path matrix of a serial chain of three modules.
const BAD_PATH_MATRICES: &[&str] = &[
    "[]",
    "[[1, 0, 0], [1, 1, 1]]",
    "[[1, 0], [1, 1], [1, 0]]",
    "[[1, 0, 0], [1, 1, 1], [1, 0, 2]]",
    "[[1, 0, 0], [1, 1, 1], [1, 0, -1]]",
    "[[0, 0, 0], [1, 1, 1], [1, 0, 1]]",
    "[[1, 1, 0], [0, 1, 0], [0, 0, 1]]",
    "[[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 1, 1]]",
];
/// Path matrices that are not integer matrices.
const UNTYPED_PATH_MATRICES: &[&str] = &[
    "[[1, 0, 0], [1, 1, 1], [1, 0, 0.5]]",
    "[[1, 0, 0], [1, 1, 1], [1, 0, 99999999999999999999]]",
    "[[1, 0, 0], [1, 1, 1], [1, 0, \"1\"]]",
    "[[1, 0, 0], [1, 1, 1], 1]",
    "7",
];
/// Places where a key does not belong (or is already given), and such keys.
const STRAY_PLACES: &[&str] = &["base.position", "module2.body", "target.points"];
// (`name` is a module key since modules carry names: `label` is unknown everywhere.)
const STRAY_KEYS: &[&str] = &["foo = 1", "label = \"x\"", "body = [0.1, 0.2, 0.3]"];
const BAD_NAMES: &[&str] = &["name = 5", "name = [\"a\"]", "name = \"unterminated"];

/// Three numbers, the one `at` being `v`.
fn three(v: &str, at: usize) -> String {
    let mut values = ["0.1"; 3];
    values[at] = v;
    values.join(", ")
}

/// `n` numbers (never 3).
fn wrong_count() -> impl Strategy<Value = String> {
    prop_oneof![Just(0usize), Just(1), Just(2), 4usize..7].prop_map(|n| vec!["0.5"; n].join(", "))
}

/// An error the reader itself finds, in `field`.
fn ours(place: &str, text: String, field: &str) -> TomlMutation {
    replace(place.into(), text, Some(field.into()))
}

fn module_field(m: usize, key: &str, text: String) -> TomlMutation {
    ours(&format!("module{m}.{key}"), text, &format!("module[{m}].{key}"))
}

fn toml_mutation() -> impl Strategy<Value = TomlMutation> {
    let module = 1usize..=3;
    let vector = || select(&["body", "pry"][..]);
    let base = || select(&["position", "orientation"][..]);
    prop_oneof![
        (module.clone(), select(JOINT_TYPES)).prop_map(|(m, j)| replace(
            format!("module{m}.joint"),
            format!("joint = {j}"),
            None
        )),
        (module.clone(), vector(), wrong_count()).prop_map(|(m, key, v)| module_field(
            m,
            key,
            format!("{key} = [{v}]")
        )),
        (module.clone(), vector(), select(NON_FINITE), 0usize..3).prop_map(|(m, key, v, at)| module_field(
            m,
            key,
            format!("{key} = [{}]", three(v, at))
        )),
        (module.clone(), select(NOT_NUMBERS), 0usize..3).prop_map(|(m, v, at)| replace(
            format!("module{m}.body"),
            format!("body = [{}]", three(v, at)),
            None
        )),
        (module.clone(), 1.0f64..90.0).prop_map(|(m, a)| module_field(
            m,
            "limits",
            format!("limits = [[{a}, {}]]", -a)
        )),
        (module.clone(), select(BAD_LIMITS)).prop_map(|(m, l)| module_field(
            m,
            "limits",
            format!("limits = {l}")
        )),
        (base(), wrong_count()).prop_map(|(key, v)| ours(
            &format!("base.{key}"),
            format!("{key} = [{v}]"),
            &format!("base.{key}")
        )),
        (base(), select(NON_FINITE), 0usize..3).prop_map(|(key, v, at)| {
            ours(
                &format!("base.{key}"),
                format!("{key} = [{}]", three(v, at)),
                &format!("base.{key}"),
            )
        }),
        select(BAD_POINTS).prop_map(|p| ours("target.points", format!("points = {p}"), "target.points")),
        select(BAD_PATH_MATRICES).prop_map(|p| {
            let place = "reconfiguration.path_matrix";
            ours(place, format!("path_matrix = {p}"), place)
        }),
        select(UNTYPED_PATH_MATRICES).prop_map(|p| replace(
            "reconfiguration.path_matrix".into(),
            format!("path_matrix = {p}"),
            None
        )),
        (select(STRAY_PLACES), select(STRAY_KEYS)).prop_map(|(at, key)| TomlMutation {
            place: at.to_string(),
            text: key.to_string(),
            insert: true,
            field: None,
        }),
        select(BAD_NAMES).prop_map(|line| replace("name".into(), line.to_string(), None)),
    ]
}

/// The (1-based) line of `place` ("name", "table.key", "moduleK.key") in `text`.
fn toml_line(text: &str, place: &str) -> usize {
    if place == "name" {
        return 1;
    }
    let (table, key) = place.split_once('.').unwrap();
    let at = match table.strip_prefix("module") {
        Some(k) => {
            (0..k.parse::<usize>().unwrap()).fold(0, |at, _| find_line(text, at + 1, |l| l == "[[module]]"))
        }
        None => find_line(text, 1, |l| l == format!("[{table}]")),
    };
    find_line(text, at, |l| l.starts_with(&format!("{key} =")))
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn toml_byte_mutations_never_panic_and_errors_are_located(file in 0usize..3, edits in edits()) {
        let _ = check_toml(&mutate(&valid_tomls()[file], &edits))?;
    }

    #[test]
    fn toml_random_text_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..300),
        tomlish in "[a-z_.=\\[\\]{}\"', 0-9\n#+-]{0,300}",
    ) {
        let _ = check_toml(&String::from_utf8_lossy(&bytes))?;
        let _ = check_toml(&tomlish)?;
        let _ = check_toml(&format!("[base]\nposition = [0.0, 0.0, 0.8]\n[[module]]\n{tomlish}"))?;
    }

    #[test]
    fn toml_semantic_errors_are_reported_at_their_line_and_field(m in toml_mutation()) {
        let valid = &valid_tomls()[1];
        let line = toml_line(valid, &m.place);
        let (text, line) = if m.insert {
            let original = valid.lines().nth(line - 1).unwrap();
            (replace_line(valid, line, &format!("{original}\n{}", m.text)), line + 1)
        } else {
            (replace_line(valid, line, &m.text), line)
        };
        let e = check_toml(&text)?.expect_err("a bad robot file was read");
        prop_assert_eq!(e.line, Some(line), "{}", e);
        if m.field.is_some() {
            prop_assert_eq!(&e.field, &m.field, "{}", e);
        }
    }

    #[test]
    fn toml_huge_finite_numbers_are_read_or_refused_at_their_line(
        module in 1usize..=3,
        key in select(vec!["body", "pry"]),
        value in select(vec!["1e308", "-1.7976931348623157e308", "1e-320", "-0.0", "0.0"]),
    ) {
        let valid = &valid_tomls()[1];
        let line = toml_line(valid, &format!("module{module}.{key}"));
        let text = replace_line(valid, line, &format!("{key} = [{value}, {value}, {value}]"));
        if let Err(e) = check_toml(&text)? {
            prop_assert_eq!(e.line, Some(line), "{}", e);
        }
    }
}

#[test]
fn a_robot_file_without_modules_is_refused_without_a_line() {
    let text = "name = \"none\"\n[base]\nposition = [0.0, 0.0, 0.8]\n";
    let e = robot_toml::parse(text, TOML).unwrap_err();
    assert_eq!((e.file.as_str(), e.line), (TOML, None));
    assert!(e.message.contains("[[module]]"), "{e}");
}

// ---------------------------------------------------------------------------------
// URDF

/// An attribute of the kinematic subset of a URDF: its line, and the name of the
/// `<link>` or `<joint>` element it is in.
#[derive(Debug, Clone)]
struct UrdfAttribute {
    line: usize,
    attribute: String,
    element: String,
}

/// Joints of the test files off their chain: the importer does not need their type.
const OFF_CHAIN: [&str; 2] = ["joint 'camera_joint'", "joint 'ee_fixed_joint'"];

/// The numeric attributes the importer reads (and joint types) of a URDF, by element.
/// Visuals, collisions, inertia tensors and the orientation of a centre of mass are
/// not kinematics: never read, so never refused.
fn urdf_attributes(text: &str) -> Vec<UrdfAttribute> {
    let mut out = Vec::new();
    let mut element = String::new();
    let mut inside = "";
    for (i, l) in text.lines().enumerate() {
        let l = l.trim();
        for tag in ["link", "joint"] {
            if let Some(rest) = l.strip_prefix(&format!("<{tag} name=\"")) {
                element = format!("{tag} '{}'", &rest[..rest.find('"').unwrap()]);
            }
        }
        for part in ["visual", "collision", "inertial"] {
            if l.starts_with(&format!("<{part}>")) {
                inside = part;
            }
            if l.contains(&format!("</{part}>")) {
                inside = "";
            }
        }
        for attribute in ["xyz", "rpy", "lower", "upper", "effort", "value", "type"] {
            let ignored = matches!(inside, "visual" | "collision")
                || (inside == "inertial" && attribute == "rpy")
                || (attribute == "type" && OFF_CHAIN.contains(&element.as_str()));
            let here = !ignored && (attribute != "type" || l.starts_with("<joint"));
            if here && l.contains(&format!(" {attribute}=\"")) {
                out.push(UrdfAttribute {
                    line: i + 1,
                    attribute: attribute.to_string(),
                    element: element.clone(),
                });
            }
        }
    }
    out
}

/// `text` with the value of `attribute` on `line` replaced by `value`.
fn set_attribute(text: &str, a: &UrdfAttribute, value: &str) -> String {
    let l = text.lines().nth(a.line - 1).unwrap();
    let key = format!(" {}=\"", a.attribute);
    let start = l.find(&key).unwrap() + key.len();
    let end = start + l[start..].find('"').unwrap();
    replace_line(text, a.line, &format!("{}{value}{}", &l[..start], &l[end..]))
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn urdf_byte_mutations_never_panic_and_errors_name_the_file(file in 0usize..2, edits in edits()) {
        let (text, base, tip) = &valid_urdfs()[file];
        let _ = check_urdf(&mutate(text, &edits), base, tip)?;
    }

    #[test]
    fn urdf_random_text_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..300),
        xmlish in "[<>/a-z =\"'!?\\-\n0-9.]{0,300}",
    ) {
        let _ = check_urdf(&String::from_utf8_lossy(&bytes), "a", "b")?;
        let _ = check_urdf(&xmlish, "a", "b")?;
        let _ = check_urdf(&format!("<robot name=\"r\">\n<link name=\"a\"/>\n<link name=\"b\"/>\n{xmlish}</robot>\n"), "a", "b")?;
    }

    #[test]
    fn urdf_unreadable_attribute_values_are_reported_at_their_element(
        file in 0usize..2,
        at in any::<Index>(),
        value in select(vec!["abc", "", "1 x 2", "0x1", "1,2,3", "--1", "1e"]),
    ) {
        let (text, base, tip) = &valid_urdfs()[file];
        let attributes = urdf_attributes(text);
        let a = at.get(&attributes);
        let e = check_urdf(&set_attribute(text, a, value), base, tip)?.expect_err("a bad value was read");
        // At the line of the element that has the attribute, in the field of its link or joint.
        prop_assert_eq!(e.line, Some(a.line), "{}: {:?}", e, a);
        let field = e.field.unwrap_or_default();
        prop_assert!(field.starts_with(&a.element), "{}: {:?}", field, a);
    }

    #[test]
    fn urdf_nesting_at_any_depth_is_read_or_refused_at_its_line(depth in prop_oneof![0usize..200, 200usize..20_000]) {
        const JOINT: &str = "<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/></joint>\n";
        // Deep nesting once overflowed the URDF parser's stack (an abort, not a panic).
        // Unknown elements in a link are ignored, at any depth the parser can take.
        let text = format!(
            "<robot name=\"r\">\n<link name=\"a\">\n{}{}</link>\n<link name=\"b\"/>\n{JOINT}</robot>\n",
            "<x>".repeat(depth),
            "</x>".repeat(depth)
        );
        if let Err(e) = check_urdf(&text, "a", "b")? {
            prop_assert!(depth > 10 && e.line == Some(3), "{}", e);
        }
    }

    #[test]
    fn urdf_non_finite_chain_geometry_is_reported_at_its_joint(
        at in any::<Index>(),
        value in select(vec!["nan 0 0", "0 inf 0", "0 0 -inf", "1e400 0 0", "0 0 0"]),
    ) {
        // Every joint of the KUKA-like file is on the floor → tool0 chain.
        let (text, base, tip) = &valid_urdfs()[1];
        let attributes: Vec<UrdfAttribute> = urdf_attributes(text)
            .into_iter()
            .filter(|a| a.element.starts_with("joint") && matches!(a.attribute.as_str(), "xyz" | "rpy"))
            .collect();
        let a = at.get(&attributes);
        let is_axis = text.lines().nth(a.line - 1).unwrap().contains("<axis");
        let result = check_urdf(&set_attribute(text, a, value), base, tip)?;
        if value == "0 0 0" && !is_axis {
            // A zero origin is a valid origin.
            prop_assert!(result.is_ok(), "{:?}", result.err());
        } else {
            let e = result.expect_err("a non-finite origin or axis was read");
            prop_assert_eq!(e.line, Some(a.line), "{}: {:?}", e, a);
        }
    }
}
