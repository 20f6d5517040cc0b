//! Which of two exactly redundant parameters is kept (docs/model.md, "The calibration
//! model", issue 11): a joint's zero offset rather than the less meaningful angle the
//! column-pivoted QR happens to keep, for a robot of named joints (a URDF chain). Truth
//! is known: a UR5-like arm whose only errors are the zero offsets of its three
//! parallel joints, measured without noise by positions in an unknown frame.

mod common;

use common::{json, mrrcal, ok, simulate, test_data};
use std::path::Path;

/// The injected zero offsets (degrees) of modules 2..4 (shoulder_lift, elbow, wrist_1:
/// parallel axes, so each offset is exactly redundant with angles and lengths of its
/// neighbours at the nominal geometry).
const OFFSETS_DEG: [(usize, f64); 3] = [(2, 0.5), (3, -0.3), (4, 0.4)];

/// The arm as robot TOML, with the `name`, `parent` and `child` keys of its modules
/// (`named`) or without them (an unnamed module chain).
fn nominal(named: bool) -> String {
    let text = ok(mrrcal(&[
        "show",
        "--urdf",
        &test_data("ur5_like.urdf"),
        "--tip",
        "tool0",
    ]));
    text.lines()
        .filter(|l| {
            named || !(l.starts_with("name = ") || l.starts_with("parent = ") || l.starts_with("child = "))
        })
        .map(|l| l.to_string() + "\n")
        .collect::<String>()
        .replacen("\n", "\nname = \"ur5_like\"\n", usize::from(!named))
}

/// The named arm with the offsets of [`OFFSETS_DEG`] added to the modules' static
/// z angles (the third PRY angle, followed by the joint's Rz(q): an exact zero offset).
fn truth() -> String {
    let mut module = 0;
    nominal(true)
        .lines()
        .map(|line| {
            if line.starts_with("[[module]]") {
                module += 1;
            }
            let shift = OFFSETS_DEG.iter().find(|(m, _)| *m == module).map(|x| x.1);
            match (line.strip_prefix("pry = ["), shift) {
                (Some(rest), Some(shift)) => {
                    let v: Vec<f64> = rest
                        .trim_end_matches(']')
                        .split(',')
                        .map(|v| v.trim().parse().unwrap())
                        .collect();
                    format!("pry = [{}, {}, {}]\n", v[0], v[1], v[2] + shift)
                }
                _ => line.to_string() + "\n",
            }
        })
        .collect()
}

/// `calibrate --model full` of `robot` on `data`: identified parameters by name (the
/// record's labels without the joint name), the fit's RMS position error (m) and the
/// console output.
fn calibrate(robot: &str, data: &str, dir: &Path, tag: &str) -> (Vec<(String, f64)>, f64, String) {
    let run = dir.join(format!("{tag}.json"));
    let out = mrrcal(&[
        "calibrate",
        "--robot",
        robot,
        "--data",
        data,
        "--model",
        "full",
        "--out",
        dir.join(format!("{tag}-calibrated.toml")).to_str().unwrap(),
        "--json",
        run.to_str().unwrap(),
    ]);
    let notes = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    ok(out);
    let record = json(&run);
    let names = record["record"]["parameter_names"].as_array().unwrap();
    let values = record["record"]["parameters"].as_array().unwrap();
    let parameters = names
        .iter()
        .zip(values)
        .map(|(n, v)| {
            (
                n.as_str().unwrap().split(' ').next().unwrap().to_string(),
                v.as_f64().unwrap(),
            )
        })
        .collect();
    let rms = record["data"]["after"]["rms_position"].as_f64().unwrap();
    (parameters, rms, notes)
}

#[test]
fn exact_redundancy_keeps_the_joint_offset_of_a_named_chain() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let truth = write("truth.toml", &truth());
    let named = write("named.toml", &nominal(true));
    let unnamed = write("unnamed.toml", &nominal(false));
    let sim = simulate(
        &truth,
        &dir.path().join("sim"),
        &[
            "--kind",
            "position",
            "--error-sigma",
            "0",
            "--poses",
            "40",
            "--seed",
            "5",
        ],
    );

    let (kept_by_qr, rms_qr, notes_qr) = calibrate(&unnamed, &sim.data, dir.path(), "unnamed");
    let (kept, rms, notes) = calibrate(&named, &sim.data, dir.path(), "named");
    let offset =
        |ps: &[(String, f64)], m: usize| ps.iter().find(|(n, _)| *n == format!("m{m}.ds")).map(|x| x.1);

    // The pivoted QR alone (unnamed modules): some middle joint's offset is fixed as
    // redundant with kept angles and lengths, so it does not read the injected value.
    assert!(
        OFFSETS_DEG.iter().any(|&(m, _)| offset(&kept_by_qr, m).is_none()),
        "the QR kept every offset: {kept_by_qr:?}\n{notes_qr}"
    );
    // Named joints: every middle offset is kept and recovers the injected error.
    for (m, deg) in OFFSETS_DEG {
        let got = offset(&kept, m).unwrap_or_else(|| panic!("m{m}.ds fixed:\n{notes}"));
        assert!(
            (got - deg.to_radians()).abs() < 1e-7,
            "m{m}.ds = {got}, injected {}",
            deg.to_radians()
        );
    }
    // The same number of parameters and the same (exact) fit: the exchange changes
    // names, not the model.
    assert_eq!(kept.len(), kept_by_qr.len());
    assert!(rms < 1e-9 && rms_qr < 1e-9, "{rms} {rms_qr}");
    assert!(
        notes.contains("redundant with m2.ds") || notes.contains("redundant with m3.ds"),
        "{notes}"
    );
}
