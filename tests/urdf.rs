//! `import-urdf` and `export-urdf` through the binary, checked against an independent
//! chain product computed here from the URDF's own numbers:
//! `T = Π_j Trans(xyz_j)·Rz(yaw)·Ry(pitch)·Rx(roll)·M_j(axis_j, q_j)` with nalgebra's
//! roll-pitch-yaw (`from_euler_angles`, the URDF convention) and axis-angle rotations —
//! none of mrrcal's rotation code. The test URDFs are `tests/data/ur5_like.urdf` (axes
//! y and z, a tilted mount below the base, a camera branch, a continuous joint, two
//! tool frames), `tests/data/kuka_like.urdf` (axes −z, y, −x, a prismatic track) and
//! `tests/data/mobile_arm.urdf` (a lift, a head and a gripper beside the arm, a mimic
//! finger, a continuous wrist, nested fixed joints, π at full precision, and every
//! kind of non-kinematic content).

mod common;

use common::{assert_bad_input, mrrcal, ok, robot_file, test_data};
use mrrcal_problems::rotation::pry_matrix;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::Path;

/// One `<joint>` of a URDF, read with plain string search.
#[derive(Debug, Clone)]
struct UrdfJoint {
    kind: String,
    parent: String,
    child: String,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
    limits: Option<[f64; 2]>,
}

fn attribute(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_string())
}

fn tag<'a>(block: &'a str, name: &str) -> Option<&'a str> {
    let start = block.find(&format!("<{name} "))?;
    let end = block[start..].find('>')? + start;
    Some(&block[start..end])
}

fn numbers(text: &str) -> [f64; 3] {
    let v: Vec<f64> = text.split_whitespace().map(|s| s.parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

/// The `<joint type=…>` elements (a `<joint>` inside `<transmission>` or
/// `<ros2_control>` has no type and is not one).
fn joints(urdf: &str) -> Vec<UrdfJoint> {
    urdf.split("<joint ")
        .skip(1)
        .filter_map(|rest| {
            let block = &rest[..rest.find("</joint>").unwrap()];
            let header = format!(" {}", &block[..block.find('>').unwrap()]);
            attribute(&header, "type")?;
            let origin = tag(block, "origin");
            let get = |t: Option<&str>, a: &str, default: &str| {
                numbers(
                    &t.and_then(|t| attribute(t, a))
                        .unwrap_or_else(|| default.to_string()),
                )
            };
            let limit = tag(block, "limit");
            Some(UrdfJoint {
                kind: attribute(&header, "type").unwrap(),
                parent: attribute(tag(block, "parent").unwrap(), "link").unwrap(),
                child: attribute(tag(block, "child").unwrap(), "link").unwrap(),
                xyz: get(origin, "xyz", "0 0 0"),
                rpy: get(origin, "rpy", "0 0 0"),
                axis: get(tag(block, "axis"), "xyz", "1 0 0"),
                // A continuous joint's <limit> has only effort and velocity.
                limits: limit.and_then(|l| {
                    let v = |a| attribute(l, a).map(|v| v.parse::<f64>().unwrap());
                    Some([v("lower")?, v("upper")?])
                }),
            })
        })
        .collect()
}

/// The joints from `base` down to `tip`.
fn chain(urdf: &str, base: &str, tip: &str) -> Vec<UrdfJoint> {
    let by_child: HashMap<String, UrdfJoint> =
        joints(urdf).into_iter().map(|j| (j.child.clone(), j)).collect();
    let mut out = Vec::new();
    let mut at = tip.to_string();
    while at != base {
        let j = by_child[&at].clone();
        at = j.parent.clone();
        out.push(j);
    }
    out.reverse();
    out
}

/// The root link and the only leaf link of a URDF that is one chain.
fn root_and_leaf(urdf: &str) -> (String, String) {
    let js = joints(urdf);
    let root = js
        .iter()
        .find(|j| !js.iter().any(|k| k.child == j.parent))
        .unwrap();
    let leaf = js
        .iter()
        .find(|j| !js.iter().any(|k| k.parent == j.child))
        .unwrap();
    (root.parent.clone(), leaf.child.clone())
}

fn moving(chain: &[UrdfJoint]) -> Vec<&UrdfJoint> {
    chain.iter().filter(|j| j.kind != "fixed").collect()
}

/// T = Π origin · motion, q in chain order (radians, metres).
fn chain_product(chain: &[UrdfJoint], q: &[f64]) -> Isometry3<f64> {
    let mut t = Isometry3::identity();
    let mut next = q.iter();
    for j in chain {
        let origin = Isometry3::from_parts(
            Translation3::from(Vector3::from(j.xyz)),
            UnitQuaternion::from_euler_angles(j.rpy[0], j.rpy[1], j.rpy[2]),
        );
        let axis = Unit::new_normalize(Vector3::from(j.axis));
        let motion = match j.kind.as_str() {
            "fixed" => Isometry3::identity(),
            "prismatic" => Isometry3::from_parts(
                Translation3::from(axis.into_inner() * *next.next().unwrap()),
                UnitQuaternion::identity(),
            ),
            _ => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&axis, *next.next().unwrap()),
            ),
        };
        t = t * origin * motion;
    }
    t
}

/// Random joint values within the URDF limits (±π for continuous joints).
fn random_q(chain: &[UrdfJoint], rng: &mut ChaCha8Rng) -> Vec<f64> {
    moving(chain)
        .iter()
        .map(|j| {
            let [lo, hi] = j.limits.unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
            rng.random_range(lo..hi)
        })
        .collect()
}

/// `mrrcal fk` of a robot file at q (radians/metres, converted to the CLI's degrees
/// for the joints `angles` marks).
fn fk(robot: &str, q: &[f64], angles: &[bool]) -> Isometry3<f64> {
    let text: Vec<String> = q
        .iter()
        .zip(angles)
        .map(|(v, &a)| format!("{}", if a { v.to_degrees() } else { *v }))
        .collect();
    let out = ok(mrrcal(&["fk", "--robot", robot, "--q", &text.join(",")]));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let p: Vec<f64> = v["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let r: Vec<f64> = v["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| {
            row.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect::<Vec<_>>()
        })
        .collect();
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_row_slice(&r));
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

fn assert_same_pose(a: &Isometry3<f64>, b: &Isometry3<f64>, tolerance: f64, what: &str) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.to_rotation_matrix().matrix() - b.rotation.to_rotation_matrix().matrix()).amax();
    assert!(
        dp < tolerance && dr < tolerance,
        "{what}: |Δp| = {dp:e}, max |ΔR| = {dr:e}"
    );
}

/// Import `file` from `base` to `tip` and compare mrrcal's FK of the result with the
/// URDF chain product at random joint values.
fn import_and_compare(file: &str, base: &str, tip: &str, dir: &Path) -> String {
    let out = dir.join(format!("{base}-{tip}.toml"));
    let out = out.to_str().unwrap().to_string();
    ok(mrrcal(&[
        "import-urdf",
        &test_data(file),
        "--base",
        base,
        "--tip",
        tip,
        "--out",
        &out,
    ]));
    let urdf = std::fs::read_to_string(test_data(file)).unwrap();
    let c = chain(&urdf, base, tip);
    let angles: Vec<bool> = moving(&c).iter().map(|j| j.kind != "prismatic").collect();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for trial in 0..12 {
        let q = random_q(&c, &mut rng);
        assert_same_pose(
            &fk(&out, &q, &angles),
            &chain_product(&c, &q),
            1e-12,
            &format!("{file} {base}→{tip} trial {trial}"),
        );
    }
    out
}

#[test]
fn imported_ur5_like_chains_have_the_urdf_forward_kinematics() {
    let dir = tempfile::tempdir().unwrap();
    // Through the tilted mount, past the camera branch, to either tool frame.
    let full = import_and_compare("ur5_like.urdf", "world", "tool0", dir.path());
    let ee = import_and_compare("ur5_like.urdf", "base_link", "ee_link", dir.path());
    import_and_compare("ur5_like.urdf", "shoulder_link", "wrist_2_link", dir.path());
    let robot = robot_file(&full);
    // Six joints and the tool module, also where tool0's z axis is the last joint's
    // axis (no rotation is left after the last module) ...
    assert_eq!(robot.num_joint_variables(), 6);
    assert_eq!(robot.modules.len(), 7);
    // ... and where ee_link is turned about the last axis' normal.
    let with_tool = robot_file(&ee);
    assert_eq!(with_tool.modules.len(), 7);
    for r in [&robot, &with_tool] {
        assert_eq!(r.modules[6].joint.as_str(), "fixed");
        assert_eq!(r.modules[6].names.name.as_deref(), Some("tool"));
    }
    // Limits carry over in radians (degrees in the file); continuous gets ±180°.
    assert!(
        (robot.modules[1].limits[0][0] + 3.05).abs() < 1e-12
            && (robot.modules[1].limits[0][1] - 0.5).abs() < 1e-12
    );
    assert!((robot.modules[5].limits[0][1] - std::f64::consts::PI).abs() < 1e-12);
}

#[test]
fn imported_kuka_like_chain_on_a_track_has_the_urdf_forward_kinematics() {
    let dir = tempfile::tempdir().unwrap();
    let full = import_and_compare("kuka_like.urdf", "floor", "tool0", dir.path());
    import_and_compare("kuka_like.urdf", "base_link", "flange", dir.path());
    let robot = robot_file(&full);
    assert_eq!(robot.modules[0].joint.as_str(), "prismatic");
    assert_eq!(robot.modules[0].limits, vec![[0.0, 2.5]]);
    assert!((robot.modules[2].limits[0][0] + 3.3161255787892263).abs() < 1e-12);
    // The −x axes would put PRY angles at the gimbal lock (θy = ±90°, where a module's
    // three angle errors span only two directions); the free quarter turns avoid it.
    for (i, m) in robot.modules.iter().enumerate() {
        assert!(
            m.pry.y.abs() < 45f64.to_radians() + 1e-9,
            "module {} θy = {}°",
            i + 1,
            m.pry.y.to_degrees()
        );
    }
    // Defaults: the only root and the only leaf.
    let out = dir.path().join("default.toml");
    ok(mrrcal(&[
        "import-urdf",
        &test_data("kuka_like.urdf"),
        "--out",
        out.to_str().unwrap(),
    ]));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&full).unwrap()
    );
}

/// A robot with every joint type, for the export round trip.
const ALL_JOINTS: &str = r#"
name = "all joints"
[base]
position = [0.1, -0.2, 0.5]
orientation = [5.0, -10.0, 30.0]
[[module]]
joint = "revolute"
body = [0.3, 0.01, 0.1]
pry = [2.0, 3.0, -4.0]
limits = [[-170.0, 170.0]]
[[module]]
joint = "cylindrical"
body = [0.2, 0.0, 0.05]
pry = [90.0, 0.5, 0.0]
limits = [[-90.0, 90.0], [0.0, 0.2]]
[[module]]
joint = "universal"
body = [0.0, 0.1, 0.15]
pry = [0.0, 89.0, 10.0]
[[module]]
joint = "spherical"
body = [0.05, 0.0, 0.1]
pry = [-30.0, 20.0, 170.0]
[[module]]
joint = "fixed"
body = [0.0, 0.0, 0.08]
pry = [0.0, 180.0, 0.0]
"#;

#[test]
fn export_equals_mrrcal_fk_and_import_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    std::fs::write(path("all.toml"), ALL_JOINTS).unwrap();
    // A calibrated arm6 (the truth of a simulation carries a [calibration] table).
    common::simulate(
        "arm6",
        &dir.path().join("sim"),
        &["--kind", "position", "--poses", "2", "--seed", "3"],
    );
    let imported = import_and_compare("ur5_like.urdf", "world", "tool0", dir.path());
    let robots = [
        path("all.toml"),
        path("sim/truth.toml"),
        "mrr1".to_string(),
        imported,
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (n, robot) in robots.iter().enumerate() {
        let urdf_path = path(&format!("r{n}.urdf"));
        let back = path(&format!("r{n}.toml"));
        ok(mrrcal(&["export-urdf", robot, "--out", &urdf_path]));
        // The exported chain's root and only leaf are the defaults.
        ok(mrrcal(&["import-urdf", &urdf_path, "--out", &back]));
        let urdf = std::fs::read_to_string(&urdf_path).unwrap();
        let (root, leaf) = root_and_leaf(&urdf);
        let c = chain(&urdf, &root, &leaf);
        let angles: Vec<bool> = moving(&c).iter().map(|j| j.kind != "prismatic").collect();
        for trial in 0..8 {
            let q = random_q(&c, &mut rng);
            let original = fk(robot, &q, &angles);
            // The exported URDF's own chain product is mrrcal's FK of the robot ...
            assert_same_pose(
                &chain_product(&c, &q),
                &original,
                1e-12,
                &format!("export of {robot}, trial {trial}"),
            );
            // ... and importing it back gives the same FK again.
            assert_same_pose(
                &fk(&back, &q, &angles),
                &original,
                1e-12,
                &format!("round trip of {robot}, trial {trial}"),
            );
        }
    }
    // The calibration provenance is kept as a comment.
    assert!(std::fs::read_to_string(path("r1.urdf"))
        .unwrap()
        .contains("<!-- calibrated by simulate"));
}

fn robot_text(path: &str) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn mobile_arm_imports_leniently_with_names_masses_limits_and_a_tool_module() {
    let dir = tempfile::tempdir().unwrap();
    let arm = import_and_compare("mobile_arm.urdf", "world", "tool_link", dir.path());
    import_and_compare("mobile_arm.urdf", "torso_base", "camera_optical", dir.path());
    import_and_compare("mobile_arm.urdf", "arm_2_link", "finger_left", dir.path());
    let out = ok(mrrcal(&[
        "import-urdf",
        &test_data("mobile_arm.urdf"),
        "--base",
        "world",
        "--tip",
        "tool_link",
        "--out",
        &arm,
    ]));
    // The table: joint names, types, limits, the folded fixed joints; what was skipped.
    for needle in [
        "m5      q5   arm_4_joint               continuous",
        "[-360, 360]°",
        "m6      -    tool                      fixed",
        "flange_joint, tool_mount_joint",
        "1 <ros2_control>",
        "2 <gazebo>",
        "1 <transmission>",
        "4 <material>",
    ] {
        assert!(out.contains(needle), "{needle}: {out}");
    }
    let robot = robot_file(&arm);
    let names: Vec<&str> = robot
        .modules
        .iter()
        .map(|m| m.names.name.as_deref().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "torso_lift_joint",
            "arm_1_joint",
            "arm_2_joint",
            "arm_3_joint",
            "arm_4_joint",
            "tool"
        ]
    );
    // Parent: where the module's transform starts (the base link for the first).
    assert_eq!(robot.modules[0].names.parent.as_deref(), Some("world"));
    assert_eq!(robot.modules[5].names.parent.as_deref(), Some("arm_4_link"));
    assert_eq!(robot.modules[5].names.child.as_deref(), Some("tool_link"));
    // Continuous: no limits key, sampled over ±180°; limits in whole degrees.
    assert!(robot.modules[4].continuous && !robot.modules[3].continuous);
    let text = robot_text(&arm);
    assert_eq!(text.matches("continuous = true").count(), 1);
    assert!(
        text.contains("limits = [[-180.0, 180.0]]") && text.contains("limits = [[-360.0, 360.0]]"),
        "{text}"
    );
    assert_eq!(
        robot.modules[4].limits,
        vec![[-std::f64::consts::PI, std::f64::consts::PI]]
    );
    let drive = robot.modules[1].drive.unwrap();
    assert_eq!((drive.effort, drive.velocity), (50.0, 1.5));
    // Masses: arm_4_link 1.0 kg at (0, 0, 0.05); flange 0.5 kg at (0, 0.01, 0.01),
    // which flange_joint (x 0.3, pitch 90°) puts at (0.31, 0.01, 0); tool_link 0.2 kg
    // at (0, 0, 0.1), put at (0.28, 0, 0) by tool_mount_joint (z 0.08, roll 180°) and
    // flange_joint. The finger is beyond a prismatic joint: not carried. The module
    // frame shares the child link's origin, so |com| is frame-independent.
    let wrist = robot.modules[4].inertial.unwrap();
    let com: Vector3<f64> = Vector3::new(0.155 + 0.056, 0.005, 0.05) / 1.7;
    assert!(
        (wrist.mass - 1.7).abs() < 1e-12 && (wrist.com.norm() - com.norm()).abs() < 1e-12,
        "{wrist:?}"
    );
    let torso = robot.modules[0].inertial.unwrap();
    assert!((torso.mass - 12.0).abs() < 1e-12 && (torso.com.norm() - 0.3).abs() < 1e-12);
    assert_eq!(robot.modules[5].inertial, None);
    // The defaults cannot choose among the arm, the head and a finger.
    assert_bad_input(
        &mrrcal(&["import-urdf", &test_data("mobile_arm.urdf"), "--out", &arm]),
        &["camera_optical, tool_link, finger_left", "--tip"],
    );
    // A mimic joint or a floating joint inside the chain is refused, by name.
    assert_bad_input(
        &mrrcal(&[
            "import-urdf",
            &test_data("mobile_arm.urdf"),
            "--tip",
            "finger_right",
            "--out",
            &arm,
        ]),
        &[
            "line 133",
            "finger_right_joint",
            "mimics joint 'finger_left_joint'",
        ],
    );
    assert_bad_input(
        &mrrcal(&[
            "import-urdf",
            &test_data("mobile_arm.urdf"),
            "--tip",
            "pallet",
            "--out",
            &arm,
        ]),
        &["pallet_joint", "floating"],
    );
    assert_bad_input(
        &mrrcal(&[
            "import-urdf",
            &test_data("mobile_arm.urdf"),
            "--base",
            "head",
            "--tip",
            "tool_link",
            "--out",
            &arm,
        ]),
        &["'tool_link' is not below --base 'head'"],
    );
    let xacro = dir.path().join("arm.urdf.xacro");
    std::fs::write(
        &xacro,
        "<robot name=\"r\">\n  <link name=\"${prefix}base\"/>\n</robot>\n",
    )
    .unwrap();
    assert_bad_input(
        &mrrcal(&["import-urdf", xacro.to_str().unwrap(), "--out", &arm]),
        &["line 2", "is a xacro file: expand it first (xacro "],
    );
}

#[test]
fn standalone_export_keeps_names_continuous_joints_and_drives() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let arm = import_and_compare("mobile_arm.urdf", "world", "tool_link", dir.path());
    ok(mrrcal(&["export-urdf", &arm, "--out", &path("a.urdf")]));
    let urdf = robot_text(&path("a.urdf"));
    for needle in [
        "<link name=\"world\"/>",
        "<joint name=\"arm_4_joint\" type=\"continuous\">",
        "<limit effort=\"10\" velocity=\"3\"/>",
        "<joint name=\"arm_1_joint\" type=\"revolute\">",
        "effort=\"50\" velocity=\"1.5\"",
        "<joint name=\"tool\" type=\"fixed\">",
        "<child link=\"tool_link\"/>",
    ] {
        assert!(urdf.contains(needle), "{needle}: {urdf}");
    }
    assert!(
        !urdf.contains("effort=\"0\"") && !urdf.contains("\"tip\""),
        "{urdf}"
    );
    // TOML → URDF → TOML: the same names, types, limits, drives and kinematics.
    ok(mrrcal(&[
        "import-urdf",
        &path("a.urdf"),
        "--out",
        &path("b.toml"),
    ]));
    let (a, b) = (robot_file(&arm), robot_file(path("b.toml")));
    assert_eq!(a.modules.len(), b.modules.len());
    for (m, n) in a.modules.iter().zip(&b.modules) {
        assert_eq!(
            (&m.names, m.joint, m.continuous, &m.limits, m.drive),
            (&n.names, n.joint, n.continuous, &n.limits, n.drive)
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let c = chain(&urdf, "world", "tool_link");
    let angles: Vec<bool> = moving(&c).iter().map(|j| j.kind != "prismatic").collect();
    for trial in 0..6 {
        let q = random_q(&c, &mut rng);
        assert_same_pose(
            &fk(&arm, &q, &angles),
            &fk(&path("b.toml"), &q, &angles),
            1e-12,
            &format!("trial {trial}"),
        );
    }
    // Without known drives, a placeholder that lets the joint move.
    ok(mrrcal(&["export-urdf", "mrr1", "--out", &path("mrr1.urdf")]));
    assert!(robot_text(&path("mrr1.urdf")).contains("effort=\"1000\" velocity=\"10\""));
}

/// The text of `patched` is that of `original` but for the values of `xyz="…"` and
/// `rpy="…"` attributes of `<origin>` elements, attributes added to them, and whole
/// `<origin …/>` lines inserted.
fn assert_only_origins_differ(original: &str, patched: &str) {
    let strip = |line: &str| {
        let mut out = String::new();
        let mut rest = line;
        while let Some(at) = rest.find("=\"") {
            out.push_str(&rest[..at + 2]);
            rest = &rest[at + 2..];
            rest = &rest[rest.find('"').unwrap()..];
        }
        out.push_str(rest);
        out
    };
    let (mut a, b) = (
        original.split_inclusive('\n').peekable(),
        patched.split_inclusive('\n'),
    );
    let mut changed = 0;
    for new in b {
        match a.peek() {
            Some(old) if *old == new => {
                a.next();
            }
            Some(old)
                if old.trim_start().starts_with("<origin") && new.trim_start().starts_with("<origin") =>
            {
                // Same element; only values changed, or xyz/rpy added.
                let (so, sn) = (strip(old), strip(new));
                assert!(
                    so == sn
                        || sn.replace(" rpy=\"\"", "").replace(" xyz=\"\"", "")
                            == so.replace(" rpy=\"\"", "").replace(" xyz=\"\"", ""),
                    "{old} → {new}"
                );
                a.next();
                changed += 1;
            }
            _ => {
                assert!(
                    new.trim_start().starts_with("<origin xyz=\""),
                    "inserted line: {new}"
                );
                changed += 1;
            }
        }
    }
    assert!(a.next().is_none(), "lines lost");
    assert!(changed > 0);
}

#[test]
fn patched_urdf_differs_only_in_origins_and_has_the_calibrated_kinematics() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    for (file, base, tip, seed) in [
        ("mobile_arm.urdf", "world", "tool_link", "2"),
        ("ur5_like.urdf", "world", "tool0", "3"),
        ("ur5_like.urdf", "base_link", "wrist_3_link", "4"),
        ("kuka_like.urdf", "floor", "flange", "5"),
    ] {
        let nominal = import_and_compare(file, base, tip, dir.path());
        // The uncalibrated import patches nothing: the same bytes.
        let same = path(&format!("{tip}-same.urdf"));
        ok(mrrcal(&[
            "export-urdf",
            &nominal,
            "--urdf",
            &test_data(file),
            "--out",
            &same,
        ]));
        assert_eq!(robot_text(&same), robot_text(&test_data(file)), "{file} {tip}");
        // A "calibrated" robot: the truth of a simulation, every parameter changed.
        let sim = path(&format!("sim-{tip}"));
        common::simulate(&nominal, Path::new(&sim), &["--poses", "2", "--seed", seed]);
        let calibrated = format!("{sim}/truth.toml");
        let patched = path(&format!("{tip}.urdf"));
        ok(mrrcal(&[
            "export-urdf",
            &calibrated,
            "--urdf",
            &test_data(file),
            "--out",
            &patched,
        ]));
        let (original, new) = (robot_text(&test_data(file)), robot_text(&patched));
        if tip == "wrist_3_link" {
            // The tip is the last joint's child: the tool frame is a new link.
            let at = new
                .find("  <joint name=\"wrist_3_link_calibrated_joint\"")
                .unwrap();
            let end = new.find("</robot>").unwrap();
            assert!(new[end..] == original[original.find("</robot>").unwrap()..]);
            assert_only_origins_differ(&original, &format!("{}{}", &new[..at], &new[end..]));
        } else {
            assert_only_origins_differ(&original, &new);
        }
        // The patched file's chain has the calibrated forward kinematics.
        let tip_link = if tip == "wrist_3_link" {
            "wrist_3_link_calibrated"
        } else {
            tip
        };
        let back = path(&format!("{tip}-back.toml"));
        ok(mrrcal(&[
            "import-urdf",
            &patched,
            "--base",
            base,
            "--tip",
            tip_link,
            "--out",
            &back,
        ]));
        let c = chain(&original, base, tip);
        let angles: Vec<bool> = moving(&c).iter().map(|j| j.kind != "prismatic").collect();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for trial in 0..6 {
            let q = random_q(&c, &mut rng);
            assert_same_pose(
                &fk(&back, &q, &angles),
                &fk(&calibrated, &q, &angles),
                1e-9,
                &format!("{file} {tip} trial {trial}"),
            );
        }
    }
    // Modules are matched by joint name.
    let nominal = import_and_compare("ur5_like.urdf", "world", "tool0", dir.path());
    let renamed = path("renamed.toml");
    std::fs::write(
        &renamed,
        robot_text(&nominal).replace("\"elbow_joint\"", "\"knee\""),
    )
    .unwrap();
    assert_bad_input(
        &mrrcal(&[
            "export-urdf",
            &renamed,
            "--urdf",
            &test_data("ur5_like.urdf"),
            "--out",
            &path("x.urdf"),
        ]),
        &["no module named 'elbow_joint'"],
    );
}

/// The chain's nominal robot with the tool module moved by `body` (m) and turned by
/// `pry` (rad), written to `path`.
fn with_tool_error(nominal: &str, body: [f64; 3], pry: [f64; 3], path: &str) {
    let mut robot = robot_file(nominal);
    let tool = robot.modules.last_mut().unwrap();
    tool.body += Vector3::from(body);
    tool.pry += Vector3::from(pry);
    std::fs::write(path, mrrcal_problems::io::robot_toml::write(&robot)).unwrap();
}

#[test]
fn a_tool_tilt_and_a_marker_offset_are_calibrated_on_every_chain_kind() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let tilt = 0.1f64.to_radians();
    let noise = 1e-6;
    for (file, base, tip) in [
        ("ur5_like.urdf", "world", "tool0"),
        ("kuka_like.urdf", "floor", "tool0"),
        ("mobile_arm.urdf", "world", "tool_link"),
    ] {
        let nominal = import_and_compare(file, base, tip, dir.path());
        let robot = robot_file(&nominal);
        let n = robot.modules.len();
        let truth = path(&format!("{file}-truth.toml"));
        // A 2 mm marker offset and a 0.1° flange tilt.
        with_tool_error(&nominal, [0.0012, -0.0016, 0.0], [tilt, 0.0, -tilt / 2.0], &truth);
        let noise_text = noise.to_string();
        let sim = common::simulate(
            &truth,
            &dir.path().join(format!("{file}-sim")),
            &[
                "--error-sigma",
                "0",
                "--kind",
                "pose",
                "--poses",
                "30",
                "--noise-pos",
                &noise_text,
                "--noise-rot",
                &noise_text,
                "--seed",
                "6",
            ],
        );
        let fixed: Vec<String> = (1..n).map(|k| format!("m{k}.*")).collect();
        let cal = path(&format!("{file}-cal.toml"));
        ok(mrrcal(&[
            "calibrate",
            "--robot",
            &nominal,
            "--data",
            &sim.data,
            "--validation",
            &sim.validation,
            "--solver",
            "lm",
            "--frame",
            "known",
            "--fix",
            &fixed.join(","),
            "--out",
            &cal,
        ]));
        let cal = robot_file(&cal);
        // The calibrated tool module is the truth's (angles compared as rotations:
        // the solver may return them shifted by whole turns).
        let (got, want) = (
            cal.modules.last().unwrap(),
            robot_file(&truth).modules.last().unwrap().clone(),
        );
        assert!(
            (got.body - want.body).amax() < 2e-5
                && (pry_matrix(&got.pry) - pry_matrix(&want.pry)).amax() < 2e-5,
            "{file}: tool {:?} {:?}, truth {:?} {:?}",
            got.body,
            got.pry,
            want.body,
            want.pry
        );
        // Validation poses at the noise level (the "before" is after the closed-form
        // registration of the tool, which already finds most of it).
        let after = cal.calibration.as_ref().unwrap().statistics["validation_rms_position_after"];
        assert!(after < 5.0 * noise, "{file}: validation RMS {after}");
    }
}

#[test]
fn joint_offsets_are_exported_by_joint_name_and_nothing_else_is_passed_off_as_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let nominal = import_and_compare("kuka_like.urdf", "floor", "tool0", dir.path());
    // Truth: joint_a2 (module 3) off by 0.01 rad, the track (module 1) by 3 mm.
    let mut truth = robot_file(&nominal);
    truth.modules[2].pry.z += 0.01;
    truth.modules[0].body.z += 0.003;
    std::fs::write(path("truth.toml"), mrrcal_problems::io::robot_toml::write(&truth)).unwrap();
    common::simulate(
        &path("truth.toml"),
        &dir.path().join("sim"),
        &[
            "--error-sigma",
            "0",
            "--kind",
            "pose",
            "--poses",
            "20",
            "--seed",
            "7",
        ],
    );
    let n = truth.modules.len();
    let mut fixed: Vec<String> = (1..n)
        .flat_map(|k| ["dx", "dy", "dp", "dr"].map(|s| format!("m{k}.{s}")))
        .collect();
    fixed.extend((2..n).map(|k| format!("m{k}.dz")));
    fixed.push("m1.ds".into());
    ok(mrrcal(&[
        "calibrate",
        "--robot",
        &nominal,
        "--data",
        &path("sim/data.csv"),
        "--solver",
        "lm",
        "--frame",
        "known",
        "--tool",
        "known",
        "--fix",
        &fixed.join(","),
        "--out",
        &path("cal.toml"),
    ]));
    // The identified table names each parameter by module and by joint.
    let calibrated = robot_text(&path("cal.toml"));
    assert!(calibrated.contains("\"m3.ds (joint_a2.ds)\" = "), "{calibrated}");
    assert!(calibrated.contains("\"m1.dz (track.dz)\" = "), "{calibrated}");
    ok(mrrcal(&[
        "export-offsets",
        &path("cal.toml"),
        "--out",
        &path("offsets.yaml"),
    ]));
    let yaml = robot_text(&path("offsets.yaml"));
    let value = |name: &str| -> f64 {
        let line = yaml
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name}:")))
            .unwrap();
        line.split(':').nth(1).unwrap().trim().parse().unwrap()
    };
    assert!((value("joint_a2") - 0.01).abs() < 1e-9, "{yaml}");
    assert!((value("track") - 0.003).abs() < 1e-9, "{yaml}");
    assert!(value("joint_a5").abs() < 1e-9, "{yaml}");
    // A calibration that corrected link lengths is not a set of joint offsets.
    let sim2 = common::simulate(&nominal, &dir.path().join("sim2"), &["--poses", "2"]);
    assert_bad_input(
        &mrrcal(&["export-offsets", &sim2.truth, "--out", &path("x.yaml")]),
        &["corrected more than joint offsets", "joint_a1.dx"],
    );
}

#[test]
fn the_measurement_frame_is_exported_only_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let nominal = import_and_compare("ur5_like.urdf", "world", "tool0", dir.path());
    let calibrated = path("framed.toml");
    let frame = "[calibration]\nsolver = \"lm\"\n\n[calibration.frame]\nposition = [0.5, -0.2, 0.1]\norientation = [1.0, -2.0, 30.0]\n";
    std::fs::write(&calibrated, format!("{}\n{frame}", robot_text(&nominal))).unwrap();
    // "measurement frame → base link": x ↦ Rx(1°)·Ry(−2°)·Rz(30°)·x + p (PRY angles).
    let axis = |v: Vector3<f64>, deg: f64| {
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(v), deg.to_radians())
    };
    let f = Isometry3::from_parts(
        Translation3::new(0.5, -0.2, 0.1),
        axis(Vector3::x(), 1.0) * axis(Vector3::y(), -2.0) * axis(Vector3::z(), 30.0),
    );
    let urdf = robot_text(&test_data("ur5_like.urdf"));
    let c = chain(&urdf, "world", "tool0");
    let angles = vec![true; 6];
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for (extra, framed) in [(None, false), (Some("--include-frame"), true)] {
        let standalone = path(&format!("s{framed}.urdf"));
        let patched = path(&format!("p{framed}.urdf"));
        let mut args = vec!["export-urdf", calibrated.as_str(), "--out", standalone.as_str()];
        args.extend(extra);
        ok(mrrcal(&args));
        let original = test_data("ur5_like.urdf");
        let mut args = vec![
            "export-urdf",
            calibrated.as_str(),
            "--urdf",
            original.as_str(),
            "--out",
            patched.as_str(),
        ];
        args.extend(extra);
        ok(mrrcal(&args));
        let s = robot_text(&standalone);
        let cs = chain(&s, "world", "tool0");
        ok(mrrcal(&[
            "import-urdf",
            &patched,
            "--base",
            "world",
            "--tip",
            "tool0",
            "--out",
            &path("back.toml"),
        ]));
        for _ in 0..4 {
            let q = random_q(&c, &mut rng);
            let robot = fk(&nominal, &q, &angles);
            let expected = if framed { f * robot } else { robot };
            assert_same_pose(
                &chain_product(&cs, &q),
                &expected,
                1e-12,
                &format!("standalone, frame {framed}"),
            );
            assert_same_pose(
                &fk(&path("back.toml"), &q, &angles),
                &expected,
                1e-9,
                &format!("patched, frame {framed}"),
            );
        }
    }
}
