//! Reconfiguration (thesis ch. 7) through the binary: the path matrices of Eq. 7.3
//! and 7.4 give the chain orders (B1, B2, B3) and (B2, B3, B1); MRR-1 reassembled
//! (Fig. 7.2b) calibrates as in §7.3 (Fig. 7.5); and `calibrate --from` carries the
//! modules' corrections into the new assembly and reports how much accuracy survives.

mod common;

use common::{json, mrrcal, ok};

/// `mrrcal fk` as 12 numbers (position, then the rotation row by row).
fn fk(robot: &str, q: &str) -> Vec<f64> {
    let v: serde_json::Value =
        serde_json::from_str(&ok(mrrcal(&["fk", "--robot", robot, "--q", q]))).unwrap();
    let mut out: Vec<f64> = v["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for row in v["rotation"].as_array().unwrap() {
        out.extend(row.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()));
    }
    out
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
}

/// MRR-1's modules B1, B2, B3 (Table 6.1), listed in `order`, with an optional path matrix.
fn mrr1_file(order: [usize; 3], path_matrix: Option<&str>) -> String {
    let modules = [
        "joint = \"revolute\"\nbody = [0.5, 0.0, -0.15]\n",
        "joint = \"revolute\"\nbody = [0.4, 0.0, 0.0]\n",
        "joint = \"prismatic\"\nbody = [0.0, 0.0, 0.2]\npry = [0.0, 180.0, 0.0]\nlimits = [[0.0, 0.3]]\n",
    ];
    let mut text = String::from("name = \"MRR-1\"\n[base]\nposition = [0.0, 0.0, 0.8]\n");
    for i in order {
        text.push_str("[[module]]\n");
        text.push_str(modules[i]);
    }
    if let Some(p) = path_matrix {
        text.push_str(&format!("[reconfiguration]\npath_matrix = {p}\n"));
    }
    text
}

#[test]
fn path_matrices_of_eq_7_3_and_7_4_give_the_thesis_chain_orders() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let eq_7_3 = write(
        "eq7_3.toml",
        mrr1_file([0, 1, 2], Some("[[1,1,1],[0,1,1],[0,0,1]]")),
    );
    let eq_7_4 = write(
        "eq7_4.toml",
        mrr1_file([0, 1, 2], Some("[[1,0,0],[1,1,1],[1,0,1]]")),
    );
    // The same modules listed in chain order B2, B3, B1, no path matrix.
    let listed_b2_b3_b1 = write("b2b3b1.toml", mrr1_file([1, 2, 0], None));
    for (q1, q2, q3) in [(30.0, 60.0, 0.2), (-100.0, 45.0, 0.05), (170.0, -20.0, 0.3)] {
        // Joint i stays module i's: q = (q1, q2, q3) whatever the chain order.
        let q = format!("{q1},{q2},{q3}");
        // Eq. 7.3 is the original order (B1, B2, B3): MRR-1 itself.
        assert!(close(&fk(&eq_7_3, &q), &fk("mrr1", &q)), "Eq. 7.3 at {q}");
        // Eq. 7.4 is (B2, B3, B1): the modules listed in that order, with their joint
        // values in that order too.
        let permuted = format!("{q2},{q3},{q1}");
        let expected = fk(&listed_b2_b3_b1, &permuted);
        assert!(close(&fk(&eq_7_4, &q), &expected), "Eq. 7.4 at {q}");
        assert!(
            close(&fk("mrr1-reconfigured", &q), &expected),
            "mrr1-reconfigured at {q}"
        );
        assert!(!close(&expected, &fk("mrr1", &q)));
    }
}

/// Fig. 7.5: the GA on the reconfigured MRR-1, one measured configuration, the thesis's
/// panel (population 50, fitness limit 1e-5, bounds ±0.005): the best fitness falls
/// from the order of 0.005–0.01 to below 1e-5 (the thesis: 9.49e-6 after about 150
/// generations). One configuration does not calibrate the robot, however (6 equations
/// for 18 parameters): the validation accuracy barely improves.
#[test]
fn ga_on_the_reconfigured_mrr1_reaches_the_fitness_of_fig_7_5() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let one = common::simulate(
        "mrr1-reconfigured",
        &dir.path().join("one"),
        &[
            "--errors",
            "table6.3",
            "--poses",
            "1",
            "--validation-poses",
            "30",
            "--seed",
            "1",
        ],
    );
    ok(mrrcal(&[
        "calibrate",
        "--frame",
        "known",
        "--robot",
        "mrr1-reconfigured",
        "--data",
        &one.data,
        "--validation",
        &one.validation,
        "--solver",
        "ga",
        // Fig. 7.5 searches all 18 parameters, seen or not.
        "--unseen",
        "free",
        // The thesis's box (Fig. 6.8); the default box (±0.05 m, ±0.1 rad) is for real robots.
        "--opt",
        "lower=-0.005",
        "--opt",
        "upper=0.005",
        "--out",
        &d("ga.toml"),
        "--json",
        &d("ga.json"),
    ]));
    let run = json(d("ga.json"));
    let history = run["record"]["history"].as_array().unwrap();
    let best = |i: usize| history[i]["extra"]["best-fitness"].as_f64().unwrap();
    let (first, last) = (best(0), best(history.len() - 1));
    eprintln!(
        "best fitness {first:.3e} -> {last:.3e} in {} generations",
        history.len() - 1
    );
    assert_eq!(run["record"]["termination"]["status"], "converged");
    assert!((2e-3..3e-2).contains(&first), "{first}");
    assert!(last <= 1e-5, "{last}");
    assert!(history.len() <= 1501);
}

/// §7.3 with enough data: 20 poses of the reconfigured MRR-1. LM reaches the noise
/// level; the GA (400 generations) improves the validation accuracy at least 10-fold.
#[test]
fn reconfigured_mrr1_calibrates_with_lm_and_ga() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    common::simulate(
        "mrr1-reconfigured",
        &dir.path().join("sim"),
        &[
            "--errors",
            "table6.3",
            "--poses",
            "20",
            "--noise-pos",
            "1e-5",
            "--noise-rot",
            "1e-5",
            "--seed",
            "1",
        ],
    );
    let calibrate = |solver: &str, extra: &[&str]| {
        let (data, validation, out, record) = (
            d("sim/data.csv"),
            d("sim/validation.csv"),
            d(&format!("{solver}.toml")),
            d(&format!("{solver}.json")),
        );
        let mut args = vec![
            "calibrate",
            "--frame",
            "known",
            "--robot",
            "mrr1-reconfigured",
            "--data",
            &data,
            "--validation",
            &validation,
            "--solver",
            solver,
            "--out",
            &out,
            "--json",
            &record,
        ];
        args.extend_from_slice(extra);
        ok(mrrcal(&args));
        let v = json(&record)["validation"].clone();
        (
            v["before"]["rms_position"].as_f64().unwrap(),
            v["after"]["rms_position"].as_f64().unwrap(),
        )
    };
    let (before, lm) = calibrate("lm", &[]);
    // The thesis's box, on all 18 parameters as in §7.3 (held to the seen ones, their
    // values absorb the unseen ones' and may leave the box).
    let thesis_box = [
        "--opt",
        "lower=-0.005",
        "--opt",
        "upper=0.005",
        "--unseen",
        "free",
    ];
    let (_, ga) = calibrate("ga", &[&["--opt", "generations=400"][..], &thesis_box].concat());
    eprintln!("validation RMS position: nominal {before:.3e}, lm {lm:.3e}, ga {ga:.3e} m");
    assert!(lm < 3e-5, "{lm}");
    assert!(ga < before / 10.0, "{ga} vs {before}");
}

/// `calibrate --from`: identified errors belong to the physical modules. The truth
/// MRR-1 (its modules' true geometry), reassembled by the path matrix of Eq. 7.4,
/// predicts the reconfigured robot to the noise level, where the nominal model is off
/// by a centimetre. A calibration in the original order carries over only what the
/// original assembly could see: by default (the invisible combinations left at
/// nominal) the reassembled model starts well ahead of the nominal one, and
/// re-identification finishes the job. With --unseen free the share of the invisible
/// combinations (MRR-1's three parallel axes: 6 of 18) is the solver's choice (for
/// `lm`, none beyond the start: it steps in the identifiable subspace), and calibrate
/// warns that such a model's modules may not carry over.
#[test]
fn module_corrections_survive_reassembly() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let simulate = |robot: &str, seed: &str, out: &str| {
        common::simulate(
            robot,
            &dir.path().join(out),
            &[
                "--errors",
                "table6.3",
                "--poses",
                "30",
                "--noise-pos",
                "1e-5",
                "--noise-rot",
                "1e-5",
                "--seed",
                seed,
            ],
        );
    };
    simulate("mrr1", "2", "original");
    simulate("mrr1-reconfigured", "3", "reconfigured");
    ok(mrrcal(&[
        "calibrate",
        "--frame",
        "known",
        "--robot",
        "mrr1",
        "--data",
        &d("original/data.csv"),
        "--out",
        &d("original.toml"),
    ]));
    let reassembled = |from: &str, name: &str| -> (String, serde_json::Value, String) {
        let (data, validation, out, record) = (
            d("reconfigured/data.csv"),
            d("reconfigured/validation.csv"),
            d(&format!("{name}.toml")),
            d(&format!("{name}.json")),
        );
        let stdout = ok(mrrcal(&[
            "calibrate",
            "--frame",
            "known",
            "--robot",
            "mrr1-reconfigured",
            "--from",
            from,
            "--data",
            &data,
            "--validation",
            &validation,
            "--out",
            &out,
            "--json",
            &record,
        ]));
        (stdout, json(&record), std::fs::read_to_string(&out).unwrap())
    };
    let number = |v: &serde_json::Value| v.as_f64().unwrap();
    // With --unseen free the solver chooses the share of the combinations the original
    // assembly cannot see (MRR-1's parallel axes), and calibrate warns that such a
    // model's modules may not carry over.
    let warned = ok(mrrcal(&[
        "calibrate",
        "--frame",
        "known",
        "--robot",
        "mrr1",
        "--data",
        &d("original/data.csv"),
        "--unseen",
        "free",
        "--out",
        &d("free.toml"),
    ]));
    assert!(
        warned.contains("may not carry over to another assembly"),
        "{warned}"
    );
    let (_, free, _) = reassembled(&d("free.toml"), "from-free");
    eprintln!(
        "reassembled calibration with --unseen free: {:.3e} m before re-identification",
        number(&free["validation"]["before"]["rms_position"])
    );
    // The true modules.
    let (stdout, truth, written) = reassembled(&d("original/truth.toml"), "from-truth");
    let before = number(&truth["validation"]["before"]["rms_position"]);
    assert!(
        stdout.contains("started from the module corrections of") && stdout.contains("nominal model"),
        "{stdout}"
    );
    assert!(
        written.contains("from_nominal_validation_rms_position"),
        "{written}"
    );
    let nominal_rms = written
        .lines()
        .find(|l| l.starts_with("from_nominal_validation_rms_position"))
        .and_then(|l| l.split('=').nth(1))
        .map(|v| v.trim().parse::<f64>().unwrap())
        .unwrap();
    eprintln!(
        "reassembled truth: {before:.3e} m before re-identification, nominal model {nominal_rms:.3e} m"
    );
    assert!(before < 3e-5 && nominal_rms > 5e-3, "{before} {nominal_rms}");
    // The identified modules.
    let (_, identified, _) = reassembled(&d("original.toml"), "from-identified");
    let before = number(&identified["validation"]["before"]["rms_position"]);
    let after = number(&identified["validation"]["after"]["rms_position"]);
    eprintln!("reassembled calibration: {before:.3e} m before re-identification, {after:.3e} m after");
    assert!(before < nominal_rms / 2.0, "{before} vs nominal {nominal_rms}");
    assert!(after < 3e-5);
    let notes = identified["setup"]["notes"].to_string();
    assert!(notes.contains("before re-identification"), "{notes}");
}
