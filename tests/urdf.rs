//! `import-urdf` and `export-urdf` through the binary, checked against an independent
//! chain product computed here from the URDF's own numbers:
//! `T = Π_j Trans(xyz_j)·Rz(yaw)·Ry(pitch)·Rx(roll)·M_j(axis_j, q_j)` with nalgebra's
//! roll-pitch-yaw (`from_euler_angles`, the URDF convention) and axis-angle rotations —
//! none of mrrcal's rotation code. The test URDFs are `tests/data/ur5_like.urdf` (axes
//! y and z, a tilted mount below the base, a camera branch, a continuous joint, two
//! tool frames) and `tests/data/kuka_like.urdf` (axes −z, y, −x, a prismatic track).

mod common;

use common::{mrrcal, ok};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::Path;

fn data(name: &str) -> String {
    format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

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

fn joints(urdf: &str) -> Vec<UrdfJoint> {
    urdf.split("<joint ")
        .skip(1)
        .map(|rest| {
            let block = &rest[..rest.find("</joint>").unwrap()];
            let header = format!(" {}", &block[..block.find('>').unwrap()]);
            let origin = tag(block, "origin");
            let get = |t: Option<&str>, a: &str, default: &str| {
                numbers(
                    &t.and_then(|t| attribute(t, a))
                        .unwrap_or_else(|| default.to_string()),
                )
            };
            let limit = tag(block, "limit");
            UrdfJoint {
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
            }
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
        &data(file),
        "--base",
        base,
        "--tip",
        tip,
        "--out",
        &out,
    ]));
    let urdf = std::fs::read_to_string(data(file)).unwrap();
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

fn robot_file(path: &str) -> mrrcal_problems::robot::Robot {
    mrrcal_problems::io::robot_toml::parse(&std::fs::read_to_string(path).unwrap(), path).unwrap()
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
        &data("kuka_like.urdf"),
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
    ok(mrrcal(&[
        "simulate",
        "--robot",
        "arm6",
        "--kind",
        "position",
        "--poses",
        "2",
        "--seed",
        "3",
        "--out",
        &path("sim"),
    ]));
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
