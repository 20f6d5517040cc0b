//! Measurement files in the shape of real tracker and motion-capture exports (docs/measurements.md):
//! joint columns by name in any order, units, orientation in every rotation format,
//! poses relative to a tracked base body, incomplete rows, unit mistakes caught, and
//! errors located by line and column. Expected values are computed here
//! independently (elementary rotations multiplied out, quaternions and rotation
//! vectors by their textbook formulas), never by the reader's own code.

use mrrcal_problems::builtin;
use mrrcal_problems::io::measurements_csv::{
    decode, parse, read, read_with_progress, AngleUnit, LengthUnit, ReadOptions, RotationFormat,
    PROGRESS_EVERY,
};
use mrrcal_problems::joint::JointType;
use mrrcal_problems::measurement::{Measurement, MeasurementKind, Observation};
use mrrcal_problems::robot::{Base, Module, ModuleNames, Robot};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// A small named arm in the TIAGo shape: a torso slide, a revolute shoulder, a
/// two-variable wrist, a continuous spin joint and a tool (K = 5).
fn robot() -> Robot {
    let module = |joint, name: &str, limits: Vec<[f64; 2]>, continuous| Module {
        joint,
        body: Vector3::new(0.0, 0.1, 0.2),
        limits,
        continuous,
        names: ModuleNames {
            name: Some(name.to_string()),
            ..ModuleNames::default()
        },
        ..Module::default()
    };
    Robot {
        name: "tiny".into(),
        base: Base {
            position: Vector3::zeros(),
            orientation: Vector3::zeros(),
        },
        modules: vec![
            module(JointType::Prismatic, "torso", vec![[0.0, 0.35]], false),
            module(JointType::Revolute, "shoulder", vec![[-2.7, 2.7]], false),
            module(
                JointType::Universal,
                "wrist",
                vec![[-1.5, 1.5], [-1.5, 1.5]],
                false,
            ),
            module(JointType::Revolute, "spin", vec![[-PI, PI]], true),
            module(JointType::Fixed, "tool", vec![], false),
        ],
        target: None,
        reconfiguration: None,
        calibration: None,
    }
}

/// Joint values (m, rad) of the test rows, in q order, all within the limits.
const Q: [[f64; 5]; 6] = [
    [0.10, 0.5, -0.3, 0.2, 1.0],
    [0.20, -1.2, 0.4, -0.7, -2.5],
    [0.05, 2.1, 1.1, 0.9, 3.0],
    [0.30, -0.4, -1.2, 0.1, 0.3],
    [0.15, 1.6, 0.0, -1.1, -1.9],
    [0.25, -2.3, 0.8, 1.3, 2.2],
];

fn rx(a: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos())
}
fn ry(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
}
fn rz(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
}
/// URDF fixed-axis roll-pitch-yaw: Rz(z)·Ry(y)·Rx(x).
fn rpy(v: [f64; 3]) -> Matrix3<f64> {
    rz(v[2]) * ry(v[1]) * rx(v[0])
}
/// The rotation of unit quaternion (w, x, y, z), the textbook expansion.
fn quaternion_matrix(w: f64, x: f64, y: f64, z: f64) -> Matrix3<f64> {
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// Orientations of the test rows as (axis, angle), axis not normalised.
fn axis_angle(i: usize) -> (Vector3<f64>, f64) {
    let axes = [
        Vector3::new(1.0, 2.0, 3.0),
        Vector3::new(-1.0, 0.5, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(0.3, -0.2, 0.9),
        Vector3::new(-0.5, -0.5, 0.1),
        Vector3::new(1.0, 0.0, 0.0),
    ];
    (axes[i].normalize(), 0.4 + 0.45 * i as f64)
}

fn csv(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = header.join(",") + "\n";
    for r in rows {
        out += &(r.join(",") + "\n");
    }
    out
}

fn assert_close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64, what: &str) {
    assert!((a - b).amax() < tol, "{what}: {a} vs {b}");
}

fn opts() -> ReadOptions {
    ReadOptions::default()
}

#[test]
fn joint_columns_by_name_in_any_order_are_radians_and_listed() {
    let header = [
        "id", "wrist.2", "x", "torso", "y", "spin", "z", "shoulder", "wrist.1", "note",
    ];
    let rows: Vec<Vec<String>> = Q
        .iter()
        .enumerate()
        .map(|(i, q)| {
            [i as f64, q[3], 1.0, q[0], 2.0, q[4], 3.0, q[1], q[2]]
                .iter()
                .map(f64::to_string)
                .chain(["".to_string()])
                .collect()
        })
        .collect();
    let result = read(&csv(&header, &rows), "m.csv", &robot(), &opts()).unwrap();
    assert_eq!(result.dataset.kind, MeasurementKind::Position);
    for (m, q) in result.dataset.measurements.iter().zip(&Q) {
        assert_eq!(m.q, q.to_vec());
    }
    assert!(
        result
            .assumed
            .iter()
            .any(|a| a.contains("by joint name") && a.contains("radians")),
        "{:?}",
        result.assumed
    );
    let note = &result.notes[0];
    assert!(
        note.contains("used: wrist.1") || note.contains("used: torso"),
        "{note}"
    );
    assert!(note.ends_with("ignored: id,note"), "{note}");
    // With --angles deg the same columns are degrees.
    let options = ReadOptions {
        angles: Some(AngleUnit::Degrees),
        ..opts()
    };
    let deg_rows: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut r = r.clone();
            for c in [1, 5, 7, 8] {
                r[c] = (r[c].parse::<f64>().unwrap() * 180.0 / PI).to_string();
            }
            r
        })
        .collect();
    let result = read(&csv(&header, &deg_rows), "m.csv", &robot(), &options).unwrap();
    for (m, q) in result.dataset.measurements.iter().zip(&Q) {
        for (a, b) in m.q.iter().zip(q) {
            assert!((a - b).abs() < 1e-14);
        }
    }
    assert!(!result.assumed.iter().any(|a| a.contains("angles")));
}

#[test]
fn joints_option_maps_other_names_and_numbered_columns_stay_degrees() {
    let header = ["j_torso", "j_sh", "j_w1", "j_w2", "j_spin", "x", "y", "z"];
    let rows: Vec<Vec<String>> = Q
        .iter()
        .map(|q| q.iter().chain(&[1.0, 2.0, 3.0]).map(f64::to_string).collect())
        .collect();
    let options = ReadOptions {
        joints: Some(header[..5].iter().map(|s| s.to_string()).collect()),
        ..opts()
    };
    let data = read(&csv(&header, &rows), "m.csv", &robot(), &options)
        .unwrap()
        .dataset;
    assert_eq!(data.measurements[2].q, Q[2].to_vec());
    // Without the mapping the columns are not found: the error names q1.
    let e = read(&csv(&header, &rows), "m.csv", &robot(), &opts()).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("q1")), "{e}");
    // q1..qK: degrees.
    let header = ["q1", "q2", "q3", "q4", "q5", "x", "y", "z"];
    let rows: Vec<Vec<String>> = Q
        .iter()
        .map(|q| {
            let mut r: Vec<f64> = q.iter().map(|v| v * 180.0 / PI).collect();
            r[0] = q[0];
            r.iter().chain(&[1.0, 2.0, 3.0]).map(f64::to_string).collect()
        })
        .collect();
    let result = read(&csv(&header, &rows), "m.csv", &robot(), &opts()).unwrap();
    for (a, b) in result.dataset.measurements[1].q.iter().zip(&Q[1]) {
        assert!((a - b).abs() < 1e-14);
    }
    assert!(result.assumed[0].contains("degrees"), "{:?}", result.assumed);
    // A wrong number of --joints columns is refused.
    let options = ReadOptions {
        joints: Some(vec!["q1".into()]),
        ..opts()
    };
    let e = read(&csv(&header, &rows), "m.csv", &robot(), &options).unwrap_err();
    assert!(e.to_string().contains("--joints names 1 columns"), "{e}");
}

/// A pose file whose orientation is written in `format`, with the expected matrices.
fn pose_file(format: RotationFormat) -> (String, Vec<String>, Vec<Matrix3<f64>>) {
    let rotation_columns: Vec<String> = match format {
        RotationFormat::Matrix => (1..=3)
            .flat_map(|i| (1..=3).map(move |j| format!("m{i}{j}")))
            .collect(),
        RotationFormat::QuatXyzw => ["qx", "qy", "qz", "qw"].map(String::from).to_vec(),
        RotationFormat::QuatWxyz => ["qw", "qx", "qy", "qz"].map(String::from).to_vec(),
        _ => ["phix1", "phiy1", "phiz1"].map(String::from).to_vec(),
    };
    let mut header: Vec<String> = ["x1", "y1", "z1"].map(String::from).to_vec();
    header.extend(rotation_columns.iter().cloned());
    header.extend(["torso", "shoulder", "wrist.1", "wrist.2", "spin"].map(String::from));
    let mut rows = Vec::new();
    let mut expected = Vec::new();
    for (i, q) in Q.iter().enumerate() {
        let (u, angle) = axis_angle(i);
        let (s, c) = (angle / 2.0).sin_cos();
        let (w, x, y, z) = (c, s * u.x, s * u.y, s * u.z);
        let euler = [0.3 * i as f64 - 0.8, 0.2 * i as f64 - 0.5, 0.5 * i as f64 - 1.2];
        let (values, r): (Vec<f64>, Matrix3<f64>) = match format {
            RotationFormat::Rpy => (euler.to_vec(), rpy(euler)),
            RotationFormat::Matrix => {
                let r = rpy(euler);
                (r.transpose().iter().copied().collect(), r)
            }
            RotationFormat::RotationVector => (
                (u * angle).iter().copied().collect(),
                quaternion_matrix(w, x, y, z),
            ),
            RotationFormat::QuatXyzw => (vec![x, y, z, w], quaternion_matrix(w, x, y, z)),
            RotationFormat::QuatWxyz => (vec![w, x, y, z], quaternion_matrix(w, x, y, z)),
        };
        let mut row = vec![0.1 * i as f64, -0.2, 0.3];
        row.extend(values);
        row.extend(q);
        rows.push(row.iter().map(f64::to_string).collect());
        expected.push(r);
    }
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    (csv(&header, &rows), rotation_columns, expected)
}

#[test]
fn every_rotation_format_reads_to_the_independently_computed_matrix() {
    for format in RotationFormat::ALL {
        let (text, columns, expected) = pose_file(format);
        let options = ReadOptions {
            point: Some(["x1", "y1", "z1"].map(String::from)),
            rotation: Some(columns),
            rotation_format: format,
            ..opts()
        };
        let data = read(&text, "m.csv", &robot(), &options).unwrap().dataset;
        assert_eq!(data.kind, MeasurementKind::Pose);
        for (i, (m, r)) in data.measurements.iter().zip(&expected).enumerate() {
            let Observation::Pose { position, rotation } = &m.observation else {
                panic!("not a pose")
            };
            assert_close(rotation, r, 1e-12, &format!("{format:?} row {i}"));
            assert_eq!(*position, Vector3::new(0.1 * i as f64, -0.2, 0.3));
            assert_eq!(m.line, i + 2);
        }
    }
    // The wrong number of columns for the format is refused before reading.
    let (text, columns, _) = pose_file(RotationFormat::Rpy);
    let options = ReadOptions {
        point: Some(["x1", "y1", "z1"].map(String::from)),
        rotation: Some(columns),
        rotation_format: RotationFormat::QuatWxyz,
        ..opts()
    };
    let e = read(&text, "m.csv", &robot(), &options).unwrap_err();
    assert!(e.to_string().contains("takes 4"), "{e}");
}

#[test]
fn a_quaternion_far_from_unit_norm_is_refused_at_its_row() {
    let (text, columns, _) = pose_file(RotationFormat::QuatXyzw);
    let options = ReadOptions {
        point: Some(["x1", "y1", "z1"].map(String::from)),
        rotation: Some(columns),
        rotation_format: RotationFormat::QuatXyzw,
        ..opts()
    };
    // Scale row 3's quaternion by 1.0005 (accepted, normalised) and row 4's by 1.01.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for (line, factor) in [(3, 1.0005), (4, 1.01)] {
        let mut fields: Vec<String> = lines[line - 1].split(',').map(String::from).collect();
        for f in &mut fields[3..7] {
            *f = (f.parse::<f64>().unwrap() * factor).to_string();
        }
        lines[line - 1] = fields.join(",");
    }
    let e = read(&(lines[..3].join("\n") + "\n"), "m.csv", &robot(), &options);
    let Observation::Pose { rotation, .. } = &e.unwrap().dataset.measurements[1].observation else {
        panic!()
    };
    let (u, angle) = axis_angle(1);
    let (s, c) = (angle / 2.0).sin_cos();
    assert_close(
        rotation,
        &quaternion_matrix(c, s * u.x, s * u.y, s * u.z),
        1e-12,
        "normalised",
    );
    let e = read(&(lines.join("\n") + "\n"), "m.csv", &robot(), &options).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(4), Some("qx..qw")), "{e}");
    assert!(e.message.contains("quaternion norm"), "{e}");
}

#[test]
fn a_stray_column_of_another_kind_does_not_switch_the_kind() {
    let header = [
        "torso", "shoulder", "wrist.1", "wrist.2", "spin", "x", "y", "z", "d", "p1x", "r11",
    ];
    let rows: Vec<Vec<String>> = Q
        .iter()
        .map(|q| {
            q.iter()
                .chain(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
                .map(f64::to_string)
                .collect()
        })
        .collect();
    let result = read(&csv(&header, &rows), "m.csv", &robot(), &opts()).unwrap();
    assert_eq!(result.dataset.kind, MeasurementKind::Position);
    assert!(
        result.notes[0].ends_with("ignored: d,p1x,r11"),
        "{}",
        result.notes[0]
    );
    // A pose file with one rotation column missing is an error naming it, not a position file.
    let mrr1 = builtin::mrr1();
    let text = "q1,q2,q3,x,y,z,r11,r13,r21,r22,r23,r31,r32,r33\n0,0,0.1,1,2,3,1,0,0,1,0,0,0,1\n";
    let e = parse(text, "m.csv", &mrr1).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("r12")), "{e}");
}

/// T⁻¹ of the body pose applied to a world pose, computed by hand.
#[test]
fn poses_relative_to_a_tracked_base_body_and_empty_base_rows_use_the_mean() {
    let body_rpy = [PI - 0.01, 0.02, 1.2];
    let body_p = Vector3::new(1.06, 0.384, 0.05);
    let r_b = rpy(body_rpy);
    let header = [
        "x1",
        "y1",
        "z1",
        "phix1",
        "phiy1",
        "phiz1",
        "torso",
        "shoulder",
        "wrist.1",
        "wrist.2",
        "spin",
        "xb",
        "yb",
        "zb",
        "phixb",
        "phiyb",
        "phizb",
        "n_base_live",
    ];
    let mut rows = Vec::new();
    let mut expected = Vec::new();
    for (i, q) in Q.iter().enumerate() {
        // The pose in the body's frame, and in the world: T_w = T_b·T_local.
        let local_p = Vector3::new(0.3 + 0.01 * i as f64, -0.1, 0.5);
        let local_euler = [0.1 * i as f64, -0.2, 0.3];
        let world_p = body_p + r_b * local_p;
        let world_r = r_b * rpy(local_euler);
        // The world orientation as rpy angles (inverse of Rz·Ry·Rx).
        let phiy = (-world_r[(2, 0)]).asin();
        let phix = world_r[(2, 1)].atan2(world_r[(2, 2)]);
        let phiz = world_r[(1, 0)].atan2(world_r[(0, 0)]);
        let mut row: Vec<String> = [world_p.x, world_p.y, world_p.z, phix, phiy, phiz]
            .iter()
            .chain(q)
            .map(f64::to_string)
            .collect();
        if i == 3 {
            row.extend(std::iter::repeat_n(String::new(), 6));
            row.push("0".into());
        } else {
            row.extend(body_p.iter().chain(&body_rpy).map(f64::to_string));
            row.push("100".into());
        }
        rows.push(row);
        expected.push((local_p, rpy(local_euler)));
    }
    let options = ReadOptions {
        point: Some(["x1", "y1", "z1"].map(String::from)),
        rotation: Some(["phix1", "phiy1", "phiz1"].map(String::from).to_vec()),
        rotation_format: RotationFormat::Rpy,
        relative_to: Some(
            ["xb", "yb", "zb", "phixb", "phiyb", "phizb"]
                .map(String::from)
                .to_vec(),
        ),
        ..opts()
    };
    let result = read(&csv(&header, &rows), "m.csv", &robot(), &options).unwrap();
    for (m, (p, r)) in result.dataset.measurements.iter().zip(&expected) {
        let Observation::Pose { position, rotation } = &m.observation else {
            panic!()
        };
        assert!((position - p).amax() < 1e-12, "{position} vs {p}");
        assert_close(rotation, r, 1e-12, "relative rotation");
    }
    assert!(
        result
            .notes
            .iter()
            .any(|n| n.contains("1 row without the pose of xb..phizb") && n.contains("line 5")),
        "{:?}",
        result.notes
    );
    // Position only: the same points relative to the base.
    let options = ReadOptions {
        rotation: None,
        ..options
    };
    let data = read(&csv(&header, &rows), "m.csv", &robot(), &options)
        .unwrap()
        .dataset;
    assert_eq!(data.kind, MeasurementKind::Position);
    let Observation::Position(p) = &data.measurements[2].observation else {
        panic!()
    };
    assert!((p - expected[2].0).amax() < 1e-12);
    // A base with some but not all cells empty is an incomplete row.
    rows[1][13] = String::new();
    let e = read(&csv(&header, &rows), "m.csv", &robot(), &options).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("zb")), "{e}");
}

#[test]
fn millimetres_scale_slides_positions_body_and_weights() {
    let header = [
        "torso",
        "shoulder",
        "wrist.1",
        "wrist.2",
        "spin",
        "x",
        "y",
        "z",
        "pose_std_mm",
    ];
    let rows: Vec<Vec<String>> = Q
        .iter()
        .map(|q| {
            let mut r = q.to_vec();
            r[0] *= 1000.0;
            r.extend([1234.5, -20.0, 300.25, 0.5]);
            r.iter().map(f64::to_string).collect()
        })
        .collect();
    let options = ReadOptions {
        lengths: Some(LengthUnit::Millimetres),
        weight_column: Some("pose_std_mm".into()),
        ..opts()
    };
    let result = read(&csv(&header, &rows), "m.csv", &robot(), &options).unwrap();
    let m = &result.dataset.measurements[4];
    assert!((m.q[0] - Q[4][0]).abs() < 1e-15);
    assert_eq!(m.q[1..], Q[4][1..]);
    assert_eq!(
        m.observation,
        Observation::Position(Vector3::new(1.2345, -0.02, 0.30025))
    );
    assert_eq!(m.sigma, Some(0.0005));
    assert!(!result.assumed.iter().any(|a| a.contains("lengths in")));
    assert!(
        result
            .assumed
            .iter()
            .any(|a| a.starts_with("weight column pose_std_mm in millimetres")),
        "{:?}",
        result.assumed
    );
    // Metres with the spread in mm (the motion-capture shape): --weight-unit.
    let metres: Vec<Vec<String>> = Q
        .iter()
        .map(|q| {
            q.iter()
                .chain(&[1.2345, -0.02, 0.30025, 0.5])
                .map(f64::to_string)
                .collect()
        })
        .collect();
    let options = ReadOptions {
        weight_column: Some("pose_std_mm".into()),
        weight_unit: Some(LengthUnit::Millimetres),
        ..opts()
    };
    let result = read(&csv(&header, &metres), "m.csv", &robot(), &options).unwrap();
    assert_eq!(
        result.dataset.measurements[4],
        Measurement {
            q: Q[4].to_vec(),
            ..m.clone()
        }
    );
    // Read as metres, the slides are out of range in most rows and fit as mm.
    let e = read(&csv(&header, &rows), "m.csv", &robot(), &opts()).unwrap_err();
    assert!(
        e.message.contains("slides look like millimetres") && e.message.contains("--lengths mm"),
        "{e}"
    );
    assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("torso")), "{e}");
    // A non-positive σ is refused.
    let mut bad = rows.clone();
    bad[2][8] = "0".into();
    let e = read(&csv(&header, &bad), "m.csv", &robot(), &options).unwrap_err();
    assert_eq!(
        (e.line, e.field.as_deref()),
        (Some(4), Some("pose_std_mm")),
        "{e}"
    );
}

#[test]
fn a_matrix_with_four_decimals_is_projected_and_one_beyond_1e_3_is_refused() {
    let mrr1 = builtin::mrr1();
    let header = "q1,q2,q3,x,y,z,r11,r12,r13,r21,r22,r23,r31,r32,r33";
    let exact = rpy([0.3, -1.1, 2.0]);
    let rounded = exact.map(|v| (v * 1e4).round() / 1e4);
    let deviation = (rounded.transpose() * rounded - Matrix3::identity()).amax();
    assert!(deviation > 1e-6, "the rounding is visible: {deviation}");
    let row = |m: &Matrix3<f64>| {
        let entries: Vec<String> = m.transpose().iter().map(|v| v.to_string()).collect();
        format!("10,20,0.1,1,2,3,{}", entries.join(","))
    };
    let text = format!("{header}\n{}\n{}\n", row(&exact), row(&rounded));
    let result = read(&text, "m.csv", &mrr1, &opts()).unwrap();
    let Observation::Pose { rotation, .. } = &result.dataset.measurements[1].observation else {
        panic!()
    };
    assert!((rotation.transpose() * rotation - Matrix3::identity()).amax() < 1e-14);
    assert!((rotation.determinant() - 1.0).abs() < 1e-14);
    assert_close(rotation, &exact, 1e-4, "the projection is near the original");
    assert!(
        result
            .notes
            .iter()
            .any(|n| n.starts_with("1 rotation matrix projected onto SO(3)")),
        "{:?}",
        result.notes
    );
    // The exact one is kept bit for bit.
    let Observation::Pose { rotation, .. } = &result.dataset.measurements[0].observation else {
        panic!()
    };
    assert_eq!(*rotation, exact);
    let far = exact * 1.002;
    let e = parse(&format!("{header}\n{}\n", row(&far)), "m.csv", &mrr1).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("r11..r33")), "{e}");
    assert!(e.message.contains("not orthonormal"), "{e}");
}

#[test]
fn angles_in_the_wrong_unit_are_caught() {
    let named = ["torso", "shoulder", "wrist.1", "wrist.2", "spin", "x", "y", "z"];
    let degrees: Vec<Vec<String>> = Q
        .iter()
        .map(|q| {
            let mut r: Vec<f64> = q.iter().map(|v| v * 180.0 / PI).collect();
            r[0] = q[0];
            r.iter().chain(&[1.0, 2.0, 3.0]).map(f64::to_string).collect()
        })
        .collect();
    // Degrees in columns by name (radians assumed).
    let e = read(&csv(&named, &degrees), "m.csv", &robot(), &opts()).unwrap_err();
    assert!(
        e.message.starts_with("angles look like degrees") && e.message.ends_with("use --angles deg"),
        "{e}"
    );
    assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("shoulder")), "{e}");
    // Said explicitly, the unit is obeyed, with a warning.
    let options = ReadOptions {
        angles: Some(AngleUnit::Radians),
        ..opts()
    };
    let result = read(&csv(&named, &degrees), "m.csv", &robot(), &options).unwrap();
    assert!(
        result.warnings.len() == 1 && result.warnings[0].starts_with("angles look like degrees"),
        "{:?}",
        result.warnings
    );
    // Radians in q1..qK (degrees assumed).
    let numbered = ["q1", "q2", "q3", "q4", "q5", "x", "y", "z"];
    let radians: Vec<Vec<String>> = Q
        .iter()
        .map(|q| q.iter().chain(&[1.0, 2.0, 3.0]).map(f64::to_string).collect())
        .collect();
    let e = read(&csv(&numbered, &radians), "m.csv", &robot(), &opts()).unwrap_err();
    assert!(
        e.message.starts_with("angles look like radians") && e.message.ends_with("use --angles rad"),
        "{e}"
    );
    let options = ReadOptions {
        angles: Some(AngleUnit::Radians),
        ..opts()
    };
    let result = read(&csv(&numbered, &radians), "m.csv", &robot(), &options).unwrap();
    assert_eq!(result.dataset.measurements[0].q, Q[0].to_vec());
    assert!(
        !result.notes.iter().any(|n| n.contains("limits")),
        "{:?}",
        result.notes
    );
}

#[test]
fn joint_values_beyond_the_limits_are_noted_by_row_and_column_except_continuous_joints() {
    let header = ["torso", "shoulder", "wrist.1", "wrist.2", "spin", "x", "y", "z"];
    let mut rows: Vec<Vec<String>> = Q
        .iter()
        .map(|q| q.iter().chain(&[1.0, 2.0, 3.0]).map(f64::to_string).collect())
        .collect();
    // Within the 2 % margin: no note. Beyond: a note naming line 4, wrist.1.
    rows[0][1] = (2.7 + 0.02 * 5.4 - 1e-3).to_string();
    rows[2][2] = "1.7".into();
    rows[3][4] = "40".into(); // spin is continuous
    let result = read(&csv(&header, &rows), "m.csv", &robot(), &opts()).unwrap();
    let notes: Vec<&String> = result.notes.iter().filter(|n| n.contains("limits")).collect();
    assert_eq!(notes.len(), 1, "{:?}", result.notes);
    assert!(
        notes[0].contains("in 1 row: line 4 wrist.1 = 1.7 (limits -1.5..1.5)"),
        "{}",
        notes[0]
    );
}

#[test]
fn rows_with_empty_used_fields_are_refused_or_skipped() {
    let header = [
        "torso", "shoulder", "wrist.1", "wrist.2", "spin", "x", "y", "z", "comment",
    ];
    let mut rows: Vec<Vec<String>> = Q
        .iter()
        .map(|q| {
            q.iter()
                .chain(&[1.0, 2.0, 3.0])
                .map(f64::to_string)
                .chain([String::new()])
                .collect()
        })
        .collect();
    rows[1][6] = String::new();
    rows[4][2] = String::new();
    let text = csv(&header, &rows);
    let e = read(&text, "m.csv", &robot(), &opts()).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("y")), "{e}");
    assert!(e.message.contains("--skip-incomplete"), "{e}");
    let options = ReadOptions {
        skip_incomplete: true,
        ..opts()
    };
    let result = read(&text, "m.csv", &robot(), &options).unwrap();
    let lines: Vec<usize> = result.dataset.measurements.iter().map(|m| m.line).collect();
    assert_eq!(lines, [2, 4, 5, 7]);
    assert!(
        result
            .notes
            .iter()
            .any(|n| n == "2 incomplete rows skipped (empty fields in used columns): lines 3, 6"),
        "{:?}",
        result.notes
    );
}

#[test]
fn named_option_columns_that_are_missing_are_located_on_the_header() {
    let (text, columns, _) = pose_file(RotationFormat::Rpy);
    let options = ReadOptions {
        point: Some(["x1", "y1", "zz"].map(String::from)),
        rotation: Some(columns),
        rotation_format: RotationFormat::Rpy,
        ..opts()
    };
    let e = read(&text, "m.csv", &robot(), &options).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("zz")), "{e}");
    assert!(e.message.contains("--point"), "{e}");
    // A rotation format with no columns to apply it to is refused.
    let options = ReadOptions {
        rotation_format: RotationFormat::Rpy,
        ..opts()
    };
    assert!(read(&text, "m.csv", &robot(), &options)
        .unwrap_err()
        .message
        .contains("--rotation-format rpy"));
}

#[test]
fn a_byte_that_is_not_utf8_is_reported_at_its_line_and_column() {
    for end in ["\n", "\r\n", "\r"] {
        let mut bytes = ["q1,q2,q3,x,y,z", "0,0,0.1,1,2,3", "0,0,0.2,1,2,3"]
            .join(end)
            .into_bytes();
        bytes.extend(end.as_bytes());
        bytes.extend(b"0,0,\xff0.3,1,2,3");
        bytes.extend(end.as_bytes());
        let e = decode(&bytes, "m.csv").unwrap_err();
        assert_eq!(e.line, Some(4), "{end:?}: {e}");
        assert!(
            e.message.starts_with("byte 5 of the line (0xff) is not UTF-8"),
            "{e}"
        );
    }
    assert_eq!(decode("q1,é\n".as_bytes(), "m.csv").unwrap(), "q1,é\n");
}

#[test]
fn line_numbers_stay_right_over_many_rows_and_mixed_line_ends() {
    let mrr1 = builtin::mrr1();
    let mut text = String::from("q1,q2,q3,x,y,z\r\n");
    for i in 0..20_000 {
        text += &format!(
            "{},{},0.1,1,2,3{}",
            i % 90,
            i % 45,
            if i % 3 == 0 { "\r\n" } else { "\n" }
        );
        if i % 1000 == 0 {
            text += "\n"; // a blank line
        }
    }
    text += "1,2,x,1,2,3\n";
    let e = parse(&text, "m.csv", &mrr1).unwrap_err();
    assert_eq!(
        (e.line, e.field.as_deref()),
        (Some(1 + 20_000 + 20 + 1), Some("q3")),
        "{e}"
    );
}

/// `read_with_progress` reports the bytes read every `PROGRESS_EVERY` records, at the
/// start of those records: increasing offsets inside the file, and the same dataset as
/// `read`.
#[test]
fn progress_is_reported_every_progress_every_records_at_their_offsets() {
    let header = ["torso", "shoulder", "wrist.1", "wrist.2", "spin", "x", "y", "z"];
    let rows: Vec<Vec<String>> = (0..2 * PROGRESS_EVERY + 10)
        .map(|i| {
            let q = Q[i % Q.len()];
            [q[0], q[1], q[2], q[3], q[4], 1.0, 2.0, i as f64]
                .iter()
                .map(f64::to_string)
                .collect()
        })
        .collect();
    let text = csv(&header, &rows);
    let mut offsets = Vec::new();
    let with = read_with_progress(&text, "m.csv", &robot(), &opts(), &mut |bytes| {
        offsets.push(bytes)
    })
    .unwrap();
    assert_eq!(with, read(&text, "m.csv", &robot(), &opts()).unwrap());
    // Records are counted from the header (record 0): data rows 4096 and 8192.
    assert_eq!(offsets.len(), 2, "{offsets:?}");
    for (k, &offset) in offsets.iter().enumerate() {
        let line = text[..offset].matches('\n').count();
        assert_eq!(
            line,
            (k + 1) * PROGRESS_EVERY,
            "offset {offset} starts line {}",
            line + 1
        );
    }
}
