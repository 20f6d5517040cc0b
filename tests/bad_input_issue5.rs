//! Bad input to the measurement-kind, reconfiguration and URDF options (issue 5):
//! every one is answered with exit status 2, one `error:` line naming the file (and
//! line and field, where the input has them) or the option, no panic, and no output
//! left behind.

mod common;

use common::{assert_one_line_error, files_in, mrrcal, test_data};
use std::path::Path;

/// Runs `args` (with `DIR/` standing for a fresh directory holding the `setup` files)
/// and checks the
/// error and that the directory is left as it was.
fn fails_cleanly(args: &[&str], needles: &[&str], setup: &[(&str, &str)]) {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in setup {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    let before = files_in(dir.path());
    let root = format!("{}/", dir.path().to_str().unwrap());
    let resolve = |a: &str| a.replace("DIR/", &root);
    let args: Vec<String> = args.iter().map(|a| resolve(a)).collect();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let needles: Vec<String> = needles.iter().map(|n| resolve(n)).collect();
    let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
    assert_one_line_error(&mrrcal(&args), &needles, 0);
    assert_eq!(
        files_in(dir.path()),
        before,
        "a failed command left output behind"
    );
}

const ONE_JOINT: &str = "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\"/>\n";

fn urdf_with(joint: &str) -> String {
    format!("{ONE_JOINT}{joint}</robot>\n")
}

#[test]
fn malformed_urdf_is_located() {
    let text = "<robot name=\"r\">\n  <link name=\"a\">\n  <joint name=\"j\" type=\"fixed\">\n  </joint>\n</robot>\n";
    fails_cleanly(
        &["import-urdf", "DIR/bad.urdf", "--out", "DIR/out.toml"],
        &[
            "DIR/bad.urdf",
            "line 5",
            "malformed URDF",
            "expected 'link' tag, not 'robot'",
        ],
        &[("bad.urdf", text)],
    );
    fails_cleanly(
        &["import-urdf", "DIR/empty.urdf", "--out", "DIR/out.toml"],
        &["DIR/empty.urdf", "malformed URDF"],
        &[("empty.urdf", "")],
    );
    fails_cleanly(
        &["import-urdf", "DIR/none.urdf", "--out", "DIR/out.toml"],
        &["DIR/none.urdf", "cannot read"],
        &[],
    );
}

#[test]
fn urdf_joints_with_missing_links_or_unsupported_types_are_located() {
    let missing = urdf_with(
        "  <joint name=\"j\" type=\"revolute\">\n    <parent link=\"a\"/>\n    <child link=\"c\"/>\n  </joint>\n",
    );
    fails_cleanly(
        &["import-urdf", "DIR/r.urdf", "--out", "DIR/out.toml"],
        &[
            "DIR/r.urdf: line 4: field 'joint 'j'.child'",
            "link 'c' is not declared",
        ],
        &[("r.urdf", &missing)],
    );
    let floating = urdf_with("  <joint name=\"f\" type=\"floating\">\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n  </joint>\n");
    fails_cleanly(
        &["import-urdf", "DIR/r.urdf", "--out", "DIR/out.toml"],
        &[
            "line 4",
            "joint 'f'.type",
            "a floating joint has 6 free variables",
        ],
        &[("r.urdf", &floating)],
    );
    let zero_axis = urdf_with(
        "  <joint name=\"z\" type=\"prismatic\">\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n    <axis xyz=\"0 0 0\"/>\n  </joint>\n",
    );
    fails_cleanly(
        &["import-urdf", "DIR/r.urdf", "--out", "DIR/out.toml"],
        &["line 7", "joint 'z'.axis", "is not a direction"],
        &[("r.urdf", &zero_axis)],
    );
    let twice = format!(
        "{ONE_JOINT}  <link name=\"c\"/>\n  <joint name=\"j1\" type=\"fixed\">\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n  </joint>\n  \
         <joint name=\"j2\" type=\"fixed\">\n    <parent link=\"c\"/>\n    <child link=\"b\"/>\n  </joint>\n</robot>\n"
    );
    fails_cleanly(
        &["import-urdf", "DIR/r.urdf", "--out", "DIR/out.toml"],
        &["line 9", "joint 'j2'.child", "child of two joints"],
        &[("r.urdf", &twice)],
    );
}

#[test]
fn unknown_base_or_tip_links_and_broken_chains_are_refused() {
    let ur5 = test_data("ur5_like.urdf");
    let import = |extra: &[&str], needles: &[&str]| {
        let mut args = vec!["import-urdf", ur5.as_str(), "--out", "DIR/out.toml"];
        args.extend_from_slice(extra);
        fails_cleanly(&args, needles, &[]);
    };
    import(
        &["--base", "nope", "--tip", "tool0"],
        &["ur5_like.urdf", "--base 'nope': no such link", "shoulder_link"],
    );
    import(&["--tip", "nope"], &["--tip 'nope': no such link"]);
    import(
        &["--base", "wrist_1_link", "--tip", "shoulder_link"],
        &["--tip 'shoulder_link' is not below --base 'wrist_1_link'"],
    );
    // The camera branch hangs off the forearm: not below the wrist.
    import(
        &["--base", "wrist_1_link", "--tip", "camera_link"],
        &["is not below"],
    );
    // Three leaves (camera_link, ee_link, tool0): the tip must be chosen.
    import(&[], &["3 leaf links", "choose one with --tip"]);
    import(
        &["--base", "ee_link", "--tip", "ee_link"],
        &["nothing to calibrate"],
    );
    import(
        &["--base", "wrist_3_link", "--tip", "tool0"],
        &["no revolute, continuous or prismatic joint"],
    );
}

#[test]
fn export_urdf_refuses_unknown_robots_and_unwritable_paths() {
    fails_cleanly(
        &["export-urdf", "DIR/none.toml", "--out", "DIR/r.urdf"],
        &["DIR/none.toml", "not a built-in robot"],
        &[],
    );
    fails_cleanly(
        &["export-urdf", "mrr1", "--out", "DIR/file/dir/r.urdf"],
        &["DIR/file is not a directory"],
        &[("file", "")],
    );
}

#[test]
fn three_point_option_values_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    common::simulate(
        "mrr1",
        &dir.path().join("tp"),
        &["--kind", "three-point", "--poses", "5"],
    );
    common::simulate(
        "mrr1",
        &dir.path().join("pos"),
        &["--kind", "position", "--poses", "5"],
    );
    let calibrate = |data: &str, method: &str, needles: &[&str]| {
        let out = d("cal.toml");
        let o = mrrcal(&[
            "calibrate",
            "--robot",
            "mrr1",
            "--data",
            data,
            "--three-point",
            method,
            "--out",
            &out,
        ]);
        assert_one_line_error(&o, needles, 0);
        assert!(!Path::new(&out).exists());
    };
    calibrate(
        &d("tp/data.csv"),
        "svd",
        &["--three-point: 'svd' is not one of points, kabsch, line-vectors"],
    );
    calibrate(&d("tp/data.csv"), "", &["--three-point: '' is not one of"]);
    calibrate(
        &d("pos/data.csv"),
        "kabsch",
        &[
            "--three-point applies to three-point data",
            "pos/data.csv holds position",
        ],
    );
    // Three-point data on a robot file without a [target].
    let robot = d("no-target.toml");
    std::fs::write(
        &robot,
        "[base]\nposition = [0.0, 0.0, 0.8]\n[[module]]\njoint = \"revolute\"\nbody = [0.5, 0.0, -0.15]\n\
         [[module]]\njoint = \"revolute\"\nbody = [0.4, 0.0, 0.0]\n[[module]]\njoint = \"prismatic\"\nbody = [0.0, 0.0, 0.2]\n",
    )
    .unwrap();
    let o = mrrcal(&[
        "calibrate",
        "--robot",
        &robot,
        "--data",
        &d("tp/data.csv"),
        "--three-point",
        "kabsch",
        "--out",
        &d("cal.toml"),
    ]);
    assert_one_line_error(&o, &["need a [target]"], 0);
}

#[test]
fn from_robots_must_have_the_same_modules() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    common::simulate("mrr1-reconfigured", &dir.path().join("sim"), &["--poses", "5"]);
    let from = |robot: &str, needles: &[&str]| {
        let out = d("cal.toml");
        let o = mrrcal(&[
            "calibrate",
            "--robot",
            "mrr1-reconfigured",
            "--from",
            robot,
            "--data",
            &d("sim/data.csv"),
            "--out",
            &out,
        ]);
        assert_one_line_error(&o, needles, 0);
        assert!(!Path::new(&out).exists());
    };
    from(
        "arm6",
        &[
            "--from arm6",
            "'arm6' has 6 modules",
            "has 3",
            "matched by listed index",
        ],
    );
    let swapped = d("swapped.toml");
    std::fs::write(
        &swapped,
        "[base]\nposition = [0.0, 0.0, 0.8]\n[[module]]\njoint = \"revolute\"\nbody = [0.5, 0.0, -0.15]\n\
         [[module]]\njoint = \"prismatic\"\nbody = [0.4, 0.0, 0.0]\n[[module]]\njoint = \"revolute\"\nbody = [0.0, 0.0, 0.2]\n",
    )
    .unwrap();
    from(
        &swapped,
        &["module 2 is prismatic", "but revolute in 'MRR-1 reconfigured'"],
    );
    from(&d("none.toml"), &["none.toml", "not a built-in robot"]);
}

/// Malformed path matrices (Eq. 7.3–7.5) in a robot file: the message of the path
/// matrix check reaches the user with the file, line and field.
#[test]
fn bad_path_matrices_are_located_and_explained() {
    let robot = |matrix: &str| {
        format!(
            "name = \"MRR-1\"\n[base]\nposition = [0.0, 0.0, 0.8]\n[[module]]\njoint = \"revolute\"\nbody = [0.5, 0.0, -0.15]\n\
             [[module]]\njoint = \"revolute\"\nbody = [0.4, 0.0, 0.0]\n[[module]]\njoint = \"prismatic\"\nbody = [0.0, 0.0, 0.2]\n\
             pry = [0.0, 180.0, 0.0]\n\n[reconfiguration]\npath_matrix = {matrix}\n"
        )
    };
    let field = "line 16: field 'reconfiguration.path_matrix': path matrix";
    for (matrix, why) in [
        (
            "[[1,0,0],[1,1],[1,0,1]]",
            "is not square: row 2 has 2 entries, expected 3",
        ),
        ("[[1,0],[1,1]]", "has 2 rows but the robot has 3 modules"),
        ("[[1,0,0],[1,1,2],[1,0,1]]", "entry (2, 3) is 2, not 0 or 1"),
        ("[[0,0,0],[1,1,1],[1,0,1]]", "diagonal entry (1, 1) is 0"),
        ("[[1,0,0],[0,1,0],[1,1,1]]", "is not a serial chain"),
        ("[[1,0,1],[0,1,1],[0,1,1]]", "is not a serial chain"),
    ] {
        let text = robot(matrix);
        fails_cleanly(
            &["fk", "--robot", "DIR/r.toml", "--q", "1,2,0.1"],
            &["error: DIR/r.toml: ", field, why],
            &[("r.toml", &text)],
        );
        fails_cleanly(
            &[
                "simulate",
                "--robot",
                "DIR/r.toml",
                "--poses",
                "3",
                "--out",
                "DIR/sim",
            ],
            &[field, why],
            &[("r.toml", &text)],
        );
    }
}
