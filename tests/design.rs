//! `mrrcal design` (issue 13): the designed postures, measured with noise and
//! calibrated, do better than random postures of the same count, and the Cramér–Rao
//! prediction matches the accuracy measured after calibration within 20 %.

mod common;

use common::{assert_bad_input, mrrcal, ok, stderr};
use mrrcal::analysis::identifiability_of;
use mrrcal::calibration_run::calibrate;
use mrrcal::commands::design::{
    candidate_tips, design_model, nominal_dataset, numbers, plan, position_jacobian, predicted_rms_position,
    random_candidates, random_postures, visiting_order, with_validation_weight,
};
use mrrcal::setup::{prepare_problem, ModelSpec};
use mrrcal_problems::builtin;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::{Dataset, Measurement, MeasurementKind, Observation};
use mrrcal_problems::robot::Robot;
use mrrcal_solvers::design::{Candidates, Criterion};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::Vector;
use nalgebra::Vector3;
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const SIGMA: f64 = 1e-5;

/// Position measurements of `truth` at `postures` with noise N(0, σ²) per coordinate.
fn measured(truth: &Robot, postures: &[Vec<f64>], sigma: f64, rng: &mut ChaCha8Rng) -> Dataset {
    let chain = Chain::new(truth);
    let normal = Normal::new(0.0, sigma).unwrap();
    let mut noise = || Vector3::new(normal.sample(rng), normal.sample(rng), normal.sample(rng));
    Dataset {
        kind: MeasurementKind::Position,
        name: "measured".into(),
        measurements: postures
            .iter()
            .enumerate()
            .map(|(i, q)| Measurement {
                line: i + 2,
                q: q.clone(),
                observation: Observation::Position(chain.tip(q).position + noise()),
                sigma: None,
            })
            .collect(),
    }
}

/// Calibrate the nominal `robot` (model `spec`) on `data` with lm; the RMS position
/// error on `validation` after.
fn calibrated_rms(robot: &Robot, spec: &ModelSpec, data: &Dataset, validation: &Dataset) -> f64 {
    let (problem, _) = prepare_problem(robot.clone(), data, spec).unwrap();
    let x0 = Vector::zeros(problem.layout().len());
    let run = calibrate(&problem, "lm", &OptionMap::new(), &x0, 1, Some(validation)).unwrap();
    run.validation.unwrap().after.rms_position
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn designed_postures_beat_random_ones_and_the_prediction_holds() {
    let robot = builtin::arm6();
    let spec = ModelSpec::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let candidates = random_postures(&robot, 1000, &mut rng);
    let validation_postures = random_postures(&robot, 200, &mut rng);
    let model = design_model(
        robot.clone(),
        MeasurementKind::Position,
        &candidates,
        &spec,
        SIGMA,
        SIGMA,
    )
    .unwrap();
    let validation_rows = position_jacobian(&model.problem, &validation_postures).unwrap();
    let model = with_validation_weight(model, &validation_rows).unwrap();
    let k = model.candidates.params().div_ceil(3) + 3;
    let design = model.candidates.design(Criterion::I, k);
    let d_design = model.candidates.design(Criterion::D, k);

    // Exchange ≥ greedy ≥ the median of random sets, by log det.
    let (exchanged, greedy) = (d_design.value.unwrap(), d_design.greedy_value.unwrap());
    let random_log_det = median(
        (0..21)
            .map(|_| {
                let set = sample(&mut rng, candidates.len(), k).into_vec();
                model
                    .candidates
                    .value(Criterion::D, &set)
                    .unwrap_or(f64::NEG_INFINITY)
            })
            .collect(),
    );
    assert!(exchanged >= greedy, "exchange {exchanged} < greedy {greedy}");
    // The convex relaxation's certificate bounds every set of k, its rounded and
    // exchanged set included.
    let relaxed = model.candidates.relaxation(Criterion::D, k).unwrap();
    let rounded = relaxed.exchanged_value.unwrap();
    assert!(relaxed.bound >= exchanged && relaxed.bound >= rounded);
    assert!(rounded >= relaxed.rounded_value.unwrap());
    assert!(
        greedy > random_log_det,
        "greedy {greedy} <= random {random_log_det}"
    );

    let chosen: Vec<Vec<f64>> = design.chosen.iter().map(|&i| candidates[i].clone()).collect();
    let info = model.candidates.information(&design.chosen);
    let predicted = predicted_rms_position(&info, &validation_rows).unwrap();
    // The I criterion is the predicted mean square error.
    assert!((design.value.unwrap() - predicted * predicted).abs() <= 1e-9 * predicted * predicted);

    // The same prediction from the analysis's independent (SVD) route.
    let designed_data = nominal_dataset(&robot, MeasurementKind::Position, &chosen, "designed");
    let validation_nominal = nominal_dataset(&robot, MeasurementKind::Position, &validation_postures, "v");
    let (designed_problem, _) = prepare_problem(robot.clone(), &designed_data, &spec).unwrap();
    assert_eq!(designed_problem.layout().len(), model.candidates.params());
    let analysis = identifiability_of(&designed_problem, SIGMA, SIGMA, Some(&validation_nominal));
    let svd = analysis.predicted_validation_rms_position.unwrap();
    assert!(
        (svd - predicted).abs() <= 1e-6 * predicted,
        "{svd} vs {predicted}"
    );
    // κ and O1–O4 of the report are those of `analyze` on the designed set (the column
    // scaling makes them independent of the rows' common σ).
    let row = numbers(&model, Criterion::I, &design.chosen, &validation_rows);
    let id = &analysis.identifiability;
    let o = (row.observability, id.observability);
    for (a, b) in [
        (row.condition, id.condition_number),
        (o.0.o1, o.1.o1),
        (o.0.o2, o.1.o2),
        (o.0.o3, o.1.o3),
        (o.0.o4, o.1.o4),
    ] {
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{a} vs {b}");
    }
    assert_eq!(row.rms, Some(predicted));

    let (mut designed_sq, mut designed_rms, mut random_rms, mut random_same_rms) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for seed in 1..=7u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        // Errors N(0, 3 mm or mrad) in the model's parameters: the parameters held fixed
        // as unseen would leave a model error of their own (second order, ~0.1 mm), which
        // no choice of postures removes.
        let normal = Normal::new(0.0, 0.003).unwrap();
        let x = Vector::from_fn(model.candidates.params(), |_, _| normal.sample(&mut rng));
        let truth = model.problem.corrected_robot(&x);
        let validation = measured(&truth, &validation_postures, 0.0, &mut rng);
        let designed = calibrated_rms(
            &robot,
            &spec,
            &measured(&truth, &chosen, SIGMA, &mut rng),
            &validation,
        );
        let random_set = random_postures(&robot, 2 * k, &mut rng);
        let random = calibrated_rms(
            &robot,
            &spec,
            &measured(&truth, &random_set, SIGMA, &mut rng),
            &validation,
        );
        let random_same = calibrated_rms(
            &robot,
            &spec,
            &measured(&truth, &random_set[..k], SIGMA, &mut rng),
            &validation,
        );
        random_same_rms.push(random_same);
        designed_sq.push(designed * designed);
        designed_rms.push(designed);
        random_rms.push(random);
    }
    let (d, r, r2) = (median(designed_rms), median(random_same_rms), median(random_rms));
    // Measured on this case: designed 1.6e-5 m, random K 2.4e-5 m, random 2K 1.3e-5 m —
    // the "no worse than 2K random" does not hold on arm6 (docs/design.md);
    // the designed set must beat random sets of its own size by a clear margin.
    assert!(
        d <= 0.8 * r,
        "designed K = {k}: median RMS {d:e} m, random K: {r:e} m"
    );
    assert!(
        d <= 1.5 * r2,
        "designed K = {k}: median RMS {d:e} m, random 2K: {r2:e} m"
    );
    let measured_rms = (designed_sq.iter().sum::<f64>() / designed_sq.len() as f64).sqrt();
    assert!(
        (measured_rms / predicted - 1.0).abs() <= 0.2,
        "measured RMS {measured_rms:e} m, predicted {predicted:e} m"
    );
}

/// What calibrating on designed and on random postures gives (medians over seeds).
#[derive(Debug)]
struct Measured {
    k: usize,
    /// Median validation RMS after calibrating on the K designed postures.
    designed: f64,
    /// On K random postures.
    random_k: f64,
    /// On 2K random postures.
    random_2k: f64,
    /// RMS over the seeds of the designed set's validation RMS.
    measured: f64,
    /// The Cramér–Rao prediction for the designed set.
    predicted: f64,
}

/// On `robot` (full model, frame known): plan K = ⌈p/3⌉ + `extra` of 1000 random
/// candidates by `criterion` (as the command does, relaxation included for D); for each
/// seed, inject errors N(0, 3 mm or mrad) in the model's parameters, measure the
/// designed set, K and 2K random postures with noise σ = 10 µm, calibrate each with lm
/// and validate on 200 noise-free random postures.
fn measured_check(
    robot: &Robot,
    criterion: Criterion,
    extra: usize,
    seeds: std::ops::RangeInclusive<u64>,
) -> Measured {
    let spec = ModelSpec::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let candidates = random_postures(robot, 1000, &mut rng);
    let validation_postures = random_postures(robot, 200, &mut rng);
    let model = design_model(
        robot.clone(),
        MeasurementKind::Position,
        &candidates,
        &spec,
        SIGMA,
        SIGMA,
    )
    .unwrap();
    let validation_rows = position_jacobian(&model.problem, &validation_postures).unwrap();
    let model = with_validation_weight(model, &validation_rows).unwrap();
    let k = model.candidates.params().div_ceil(3) + extra;
    let set = plan(&model.candidates, criterion, k).chosen;
    let predicted = predicted_rms_position(&model.candidates.information(&set), &validation_rows).unwrap();
    let chosen: Vec<Vec<f64>> = set.iter().map(|&i| candidates[i].clone()).collect();
    let (mut designed, mut random_k, mut random_2k) = (Vec::new(), Vec::new(), Vec::new());
    for seed in seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        // The parameters held fixed as unseen would leave a model error of their own
        // (second order, ~0.1 mm) that no choice of postures removes: errors go into
        // the model's parameters only.
        let normal = Normal::new(0.0, 0.003).unwrap();
        let x = Vector::from_fn(model.candidates.params(), |_, _| normal.sample(&mut rng));
        let truth = model.problem.corrected_robot(&x);
        let validation = measured(&truth, &validation_postures, 0.0, &mut rng);
        let rms = |postures: &[Vec<f64>], rng: &mut ChaCha8Rng| {
            calibrated_rms(robot, &spec, &measured(&truth, postures, SIGMA, rng), &validation)
        };
        designed.push(rms(&chosen, &mut rng));
        let random_set = random_postures(robot, 2 * k, &mut rng);
        random_2k.push(rms(&random_set, &mut rng));
        random_k.push(rms(&random_set[..k], &mut rng));
    }
    let measured = (designed.iter().map(|d| d * d).sum::<f64>() / designed.len() as f64).sqrt();
    Measured {
        k,
        designed: median(designed),
        random_k: median(random_k),
        random_2k: median(random_2k),
        measured,
        predicted,
    }
}

/// mrr1, D plan (the command's default), K = ⌈p/3⌉ (the fewest postures that identify
/// the model), a few seeds: the designed K beat random K by far and come within 15 %
/// of random 2K (issue 13 hoped for "no worse": over 50 seeds they are 8 % worse,
/// over 30 seeds 9 % better — a tie within the seeds' scatter, docs/design.md), and
/// the prediction holds within 20 %.
#[test]
fn on_mrr1_designed_postures_do_about_as_well_as_twice_as_many_random_ones() {
    let m = measured_check(&builtin::mrr1(), Criterion::D, 0, 1..=9);
    assert!(m.designed <= 0.5 * m.random_k, "{m:?}");
    assert!(m.designed <= 1.15 * m.random_2k, "{m:?}");
    assert!((m.measured / m.predicted - 1.0).abs() <= 0.2, "{m:?}");
}

/// The full measured check of issue 13: 50 seeds, arm6 and mrr1, D plans of
/// K = ⌈p/3⌉ and ⌈p/3⌉ + 3 postures; the numbers are recorded in docs/design.md.
/// `cargo test --release --test design -- --ignored --nocapture`.
#[test]
#[ignore]
fn measured_check_50_seeds() {
    for (name, robot) in [("arm6", builtin::arm6()), ("mrr1", builtin::mrr1())] {
        for extra in [0, 3] {
            let m = measured_check(&robot, Criterion::D, extra, 1..=50);
            println!("{name} K = {}: {m:?}", m.k);
            assert!((m.measured / m.predicted - 1.0).abs() <= 0.2, "{name}: {m:?}");
            assert!(m.designed <= 0.8 * m.random_k, "{name}: {m:?}");
            // Measured: designed K against random 2K, 1.08 (mrr1, K = 4) to 1.36 (arm6, K = 8).
            let ratio = if name == "mrr1" && extra == 0 { 1.15 } else { 1.5 };
            assert!(m.designed <= ratio * m.random_2k, "{name}: {m:?}");
        }
    }
}

/// How the candidate pool of [`bounds_against_random`] is drawn.
#[derive(Debug, Clone, Copy)]
enum Pool {
    /// Uniform within the joint limits.
    Uniform,
    /// Each joint variable at its lower limit, at its upper limit or uniform between,
    /// with probability 1/3 each: the extremes of the joint box are well represented.
    Extremes,
}

fn pool_postures(robot: &Robot, pool: Pool, count: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    match pool {
        Pool::Uniform => random_postures(robot, count, rng),
        Pool::Extremes => (0..count)
            .map(|_| {
                robot
                    .variable_limits()
                    .iter()
                    .map(|&[lo, hi]| match rng.random_range(0..3) {
                        0 => lo,
                        1 => hi,
                        _ => rng.random_range(lo..=hi),
                    })
                    .collect()
            })
            .collect(),
    }
}

/// What K postures chosen from a pool can reach, against random sets of 2K, all in
/// the Cramér–Rao prediction (which the measured check matches within 1 %). RMS in m.
#[derive(Debug)]
struct Bounds {
    k: usize,
    /// Predicted RMS of the D plan and of the I plan (greedy + exchange, relaxation).
    d_plan: f64,
    i_plan: f64,
    /// The I relaxation's certificate: no K of the pool predicts a smaller RMS.
    i_bound: f64,
    /// The median predicted RMS of random sets of K and of 2K postures.
    random_k: f64,
    random_2k: f64,
    /// log det of the D plan, the D relaxation's upper bound for any K of the pool,
    /// and the median log det of the random 2K sets.
    d_log_det: f64,
    d_bound: f64,
    random_2k_log_det: f64,
}

/// [`Bounds`] on `robot` (full model, frame known, position, σ = 10 µm) for K = ⌈p/3⌉ +
/// `extra` of `count` candidates drawn as `pool`, against 50 random sets of 2K (and
/// of K) uniform postures, 200 random validation postures.
fn bounds_against_random(robot: &Robot, pool: Pool, count: usize, extra: usize) -> Bounds {
    const SETS: usize = 50;
    let spec = ModelSpec::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut postures = pool_postures(robot, pool, count, &mut rng);
    let validation_postures = random_postures(robot, 200, &mut rng);
    // The random sets' postures join the pool's in one model (the same parameters),
    // enough for the largest K (⌈p/3⌉ + extra ≤ 6 + p/3 for p ≤ 40).
    let most = 2 * (40usize.div_ceil(3) + extra);
    postures.extend(random_postures(robot, SETS * most, &mut rng));
    let model = design_model(
        robot.clone(),
        MeasurementKind::Position,
        &postures,
        &spec,
        SIGMA,
        SIGMA,
    )
    .unwrap();
    let validation = position_jacobian(&model.problem, &validation_postures).unwrap();
    let p = model.candidates.params();
    let k = p.div_ceil(3) + extra;
    assert!(2 * k <= most, "p = {p}");
    let blocks = |range: std::ops::Range<usize>| range.map(|i| model.candidates.block(i).clone()).collect();
    let points = (validation.nrows() / 3) as f64;
    let candidates = Candidates::new(blocks(0..count))
        .unwrap()
        .with_weight(&(&validation / points.sqrt()))
        .unwrap();
    let rms = |c: &Candidates, set: &[usize]| {
        predicted_rms_position(&c.information(set), &validation).unwrap_or(f64::INFINITY)
    };
    let (d, i) = (
        plan(&candidates, Criterion::D, k),
        plan(&candidates, Criterion::I, k),
    );
    let (d_set, i_set) = (&d.chosen, &i.chosen);
    let randoms = Candidates::new(blocks(count..count + SETS * most)).unwrap();
    let sets = |size: usize| (0..SETS).map(move |s| (s * most..s * most + size).collect::<Vec<_>>());
    Bounds {
        k,
        d_plan: rms(&candidates, d_set),
        i_plan: rms(&candidates, i_set),
        i_bound: i.relaxation.as_ref().unwrap().bound.max(0.0).sqrt(),
        random_k: median(sets(k).map(|s| rms(&randoms, &s)).collect()),
        random_2k: median(sets(2 * k).map(|s| rms(&randoms, &s)).collect()),
        d_log_det: candidates.value(Criterion::D, d_set).unwrap(),
        d_bound: d.relaxation.as_ref().unwrap().bound,
        random_2k_log_det: median(
            sets(2 * k)
                .map(|s| randoms.value(Criterion::D, &s).unwrap_or(f64::NEG_INFINITY))
                .collect(),
        ),
    }
}

/// The bound of docs/design.md §"K designed against 2K random", fast: on mrr1 no 4 of
/// 1000 candidates have the information (log det) of the median set of 8 random
/// postures — the relaxation's certificate says so for every 4-subset — and the
/// plans respect both certificates.
#[test]
fn on_mrr1_no_k_candidates_have_the_information_of_2k_random_postures() {
    let b = bounds_against_random(&builtin::mrr1(), Pool::Uniform, 1000, 0);
    assert!(
        b.d_log_det <= b.d_bound && b.d_bound < b.random_2k_log_det,
        "{b:?}"
    );
    assert!(
        b.i_bound <= b.i_plan * (1.0 + 1e-9) && b.i_plan < b.random_k,
        "{b:?}"
    );
}

/// Can K designed postures do as well as 2K random ones? The I relaxation's
/// certificate bounds the predicted RMS of every K of the pool from below; the table
/// of docs/design.md §"K designed against 2K random". Larger and extreme pools, D and
/// I plans. `cargo test --release --test design -- --ignored bounds --nocapture`.
#[test]
#[ignore]
fn bounds_of_k_designed_against_2k_random() {
    for (name, robot) in [("arm6", builtin::arm6()), ("mrr1", builtin::mrr1())] {
        for extra in [0, 3] {
            for (pool, count) in [
                (Pool::Uniform, 1000),
                (Pool::Uniform, 5000),
                (Pool::Uniform, 20000),
                (Pool::Extremes, 5000),
            ] {
                let b = bounds_against_random(&robot, pool, count, extra);
                println!(
                    "| {name} | {} | {pool:?} {count} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} |",
                    b.k,
                    b.d_plan * 1e6,
                    b.i_plan * 1e6,
                    b.i_bound * 1e6,
                    b.random_k * 1e6,
                    b.random_2k * 1e6,
                    b.d_log_det,
                    b.d_bound,
                    b.random_2k_log_det
                );
                // The certificates: no plan beats its relaxation's bound.
                assert!(b.i_bound <= b.i_plan * (1.0 + 1e-9), "{name}: {b:?}");
                assert!(b.d_bound >= b.d_log_det - 1e-9, "{name}: {b:?}");
                // What the table shows: no K of the pool have the information (log det)
                // of the median set of 2K random postures.
                assert!(b.d_bound < b.random_2k_log_det, "{name}: {b:?}");
            }
        }
    }
}

/// The observed quantities of `data` as one vector (positions, sphere centres, distances).
fn observed(data: &Dataset) -> Vec<f64> {
    data.measurements
        .iter()
        .flat_map(|m| match &m.observation {
            Observation::Position(p) => p.iter().copied().collect::<Vec<_>>(),
            Observation::ThreePoint(points) => points.iter().flat_map(|p| p.iter().copied()).collect(),
            Observation::Distance { distance, .. } => vec![*distance],
            Observation::Pose { .. } | Observation::RelativePose { .. } => unreachable!("not used here"),
        })
        .collect()
}

/// For the position, three-point and distance kinds (distance candidates are pairs),
/// a candidate's information block is the derivative of what it observes, divided by
/// σ: central differences of the nominal observations of the corrected robot.
#[test]
fn candidate_blocks_are_the_derivatives_of_the_observations() {
    let robot = builtin::mrr1();
    let spec = ModelSpec::default();
    for kind in [
        MeasurementKind::Position,
        MeasurementKind::ThreePoint,
        MeasurementKind::Distance,
    ] {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let postures = random_candidates(&robot, kind, 4, &mut rng);
        let per = if kind == MeasurementKind::Distance { 2 } else { 1 };
        assert!(postures
            .iter()
            .all(|q| q.len() == per * robot.num_joint_variables()));
        let model = design_model(robot.clone(), kind, &postures, &spec, SIGMA, SIGMA).unwrap();
        let n = model.candidates.params();
        let rows = model.problem.rows_per_measurement();
        let expected_rows = match kind {
            MeasurementKind::Position => 3,
            MeasurementKind::ThreePoint => 9,
            _ => 1,
        };
        assert_eq!(rows, expected_rows);
        let h = 1e-6;
        for c in 0..n {
            let mut step = Vector::zeros(n);
            step[c] = h;
            let at = |x: &Vector| {
                observed(&nominal_dataset(
                    &model.problem.corrected_robot(x),
                    kind,
                    &postures,
                    "fd",
                ))
            };
            let (plus, minus) = (at(&step), at(&(-&step)));
            for i in 0..postures.len() {
                for r in 0..rows {
                    let fd = (plus[i * rows + r] - minus[i * rows + r]) / (2.0 * h) / SIGMA;
                    let analytic = model.candidates.block(i)[(r, c)];
                    assert!(
                        (fd - analytic).abs() <= 1e-5 * analytic.abs().max(1.0 / SIGMA),
                        "{kind:?} candidate {i} row {r} column {c}: {analytic} vs {fd}"
                    );
                }
            }
        }
    }
}

/// `--tool-box` keeps only the candidates whose tool the tracker sees: every planned
/// posture's nominal tip lies in the box; the distance kind plans pairs; a box that no
/// candidate reaches is one error line.
#[test]
fn the_tool_box_filters_the_candidates_and_distance_plans_pairs() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.csv");
    let run = |kind: &str, bounds: &str| {
        mrrcal(&[
            "design",
            "--robot",
            "mrr1",
            "--kind",
            kind,
            "--candidates",
            "400",
            "--poses",
            "9",
            "--tool-box",
            bounds,
            "--out",
            plan.to_str().unwrap(),
        ])
    };
    // mrr1's base is at z = 0.8 m; the box keeps the tool in front of the robot (x > 0).
    let printed = ok(run("distance", "0,2,-2,2,0,2"));
    assert!(printed.contains("--tool-box kept"), "{printed}");
    let text = std::fs::read_to_string(&plan).unwrap();
    assert_eq!(text.lines().next(), Some("a_q1,a_q2,a_q3,b_q1,b_q2,b_q3"));
    let robot = builtin::mrr1();
    let chain = Chain::new(&robot);
    let kinds = robot.variable_kinds();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 9);
    for row in &rows {
        for half in row.chunks(3) {
            let q: Vec<f64> = half
                .iter()
                .zip(&kinds)
                .map(|(v, k)| match k {
                    mrrcal_problems::joint::VariableKind::Angle => v.to_radians(),
                    mrrcal_problems::joint::VariableKind::Length => *v,
                })
                .collect();
            let tip = chain.tip(&q).position;
            assert!(tip.x >= 0.0 && tip.z >= 0.0, "tip {tip:?} outside the box");
        }
    }
    // The box matters: unfiltered, a good share of the candidates puts the tool at x < 0.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let behind = random_candidates(&robot, MeasurementKind::Position, 400, &mut rng)
        .iter()
        .filter(|q| candidate_tips(&robot, q)[0].x < 0.0)
        .count();
    assert!(behind > 50, "{behind} of 400 behind");
    let printed = ok(run("three-point", "0,2,-2,2,0,2"));
    assert!(printed.contains("--tool-box kept"), "{printed}");
    let o = run("position", "10,11,-2,2,0,2");
    assert_bad_input(&o, &["--tool-box: none of the 400 candidates"]);
    let o = run("position", "0,1,2,-2,0,2");
    assert_bad_input(&o, &["--tool-box: the y range"]);
}

#[test]
fn nearest_neighbour_order_is_hand_checked() {
    let postures = vec![vec![3.0], vec![1.0], vec![2.5], vec![0.2], vec![-1.0]];
    // From the posture nearest 0 (0.2): 1.0 (0.8 away; -1.0 is 1.2), 2.5, 3.0, then -1.0.
    assert_eq!(visiting_order(&postures), vec![3, 1, 2, 0, 4]);
}

#[test]
fn the_command_writes_a_plan_and_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.csv");
    let report = dir.path().join("design.md");
    ok(mrrcal(&[
        "design",
        "--robot",
        "arm6",
        "--candidates",
        "300",
        "--poses",
        "11",
        "--out",
        plan.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&plan).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("q1,q2,q3,q4,q5,q6"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 11);
    let limits = builtin::arm6().variable_limits();
    for row in &rows {
        for (v, [lo, hi]) in row.iter().zip(&limits) {
            assert!(*v >= lo.to_degrees() - 1e-9 && *v <= hi.to_degrees() + 1e-9);
        }
    }
    let md = std::fs::read_to_string(&report).unwrap();
    // K from ⌈25/3⌉ = 9 (arm6 full, frame unknown by default: 25 identifiable parameters) to 11.
    assert!(
        md.contains("| 9 |") && md.contains("| 11 |") && !md.contains("| 12 |"),
        "{md}"
    );
    let table: Vec<Vec<String>> = md
        .lines()
        .filter(|l| l.starts_with("| ") && l.as_bytes()[2].is_ascii_digit())
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|f| f.trim().to_string())
                .collect()
        })
        .collect();
    assert_eq!(table.len(), 3);
    let svg = std::fs::read_to_string(dir.path().join("design.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.matches("<polyline").count() >= 2,
        "{svg}"
    );
    assert!(md.contains("](design.svg)"));
    // --target: the first K whose predicted RMS (column 8) reaches it, designed and random.
    let rms = |row: &Vec<String>, c: usize| row[c].parse::<f64>().unwrap_or(f64::INFINITY);
    let target = 0.5 * (rms(&table[0], 7) + rms(&table[2], 7));
    let printed = ok(mrrcal(&[
        "design",
        "--robot",
        "arm6",
        "--candidates",
        "300",
        "--poses",
        "11",
        "--target",
        &format!("{target}"),
        "--out",
        plan.to_str().unwrap(),
    ]));
    let first = table.iter().find(|r| rms(r, 7) <= target).unwrap()[0].clone();
    assert_ne!(first, "9");
    assert!(
        printed.contains(&format!(
            "designed K = {first}, random (median) not reached with K ≤ 11"
        )),
        "{printed}"
    );
    assert!(
        table.iter().all(|r| rms(r, 10) > target),
        "the random sets reach {target}"
    );

    // --evaluate: the plan's numbers are the report's row for K = 11 (same seed, so the
    // same candidates and validation postures).
    let printed = ok(mrrcal(&[
        "design",
        "--robot",
        "arm6",
        "--candidates",
        "300",
        "--evaluate",
        plan.to_str().unwrap(),
    ]));
    let row = printed.lines().find(|l| l.starts_with("| 11 |")).unwrap();
    let fields: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
    assert_eq!(
        fields[..8],
        table[2][..8].iter().map(String::as_str).collect::<Vec<_>>()[..]
    );

    // The plan, read back as candidates, designs itself: every row is chosen.
    let again = dir.path().join("again.csv");
    ok(mrrcal(&[
        "design",
        "--robot",
        "arm6",
        "--candidates-file",
        plan.to_str().unwrap(),
        "--poses",
        "11",
        "--out",
        again.to_str().unwrap(),
    ]));
    let sorted = |t: &str| {
        let mut rows: Vec<Vec<f64>> = t
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        rows.sort_by(|a, b| a[0].total_cmp(&b[0]));
        rows
    };
    for (a, b) in sorted(&std::fs::read_to_string(&again).unwrap())
        .iter()
        .zip(&sorted(&text))
    {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-9, "{x} vs {y}");
        }
    }
}

#[test]
fn bad_input_is_one_line_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.csv");
    std::fs::write(&file, "q1,q2,q3,q4,q5,q6\n1,2,3,4,5,6\n1,2,x,4,5,6\n").unwrap();
    let out = dir.path().join("plan.csv");
    let o = mrrcal(&[
        "design",
        "--robot",
        "arm6",
        "--candidates-file",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("c.csv: line 3: column q3: 'x'"), "{e}");
    let o = mrrcal(&[
        "design",
        "--robot",
        "arm6",
        "--candidates",
        "100",
        "--poses",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--poses: 3"), "{}", stderr(&o));
}

#[test]
fn simulate_at_a_plan_measures_at_its_postures() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.csv");
    std::fs::write(&plan, "q1,q2,q3,q4,q5,q6\n10,20,30,40,50,60\n-5,0,15,0,-90,1\n").unwrap();
    let out = dir.path().join("sim");
    common::simulate(
        "arm6",
        &out,
        &[
            "--kind",
            "position",
            "--at",
            plan.to_str().unwrap(),
            "--validation-poses",
            "3",
        ],
    );
    let data = std::fs::read_to_string(out.join("data.csv")).unwrap();
    let rows: Vec<Vec<f64>> = data
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    // The joint columns are the plan's; the positions are the true robot's tip there
    // (noise-free by default), which differs from the nominal by the injected errors.
    let truth = mrrcal_problems::io::robot_toml::parse(
        &std::fs::read_to_string(out.join("truth.toml")).unwrap(),
        "truth.toml",
    )
    .unwrap();
    let chain = Chain::new(&truth);
    for (row, plan_row) in rows.iter().zip([
        [10.0, 20.0, 30.0, 40.0, 50.0, 60.0],
        [-5.0, 0.0, 15.0, 0.0, -90.0, 1.0],
    ]) {
        for (a, b) in row.iter().zip(plan_row) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        let q: Vec<f64> = plan_row.iter().map(|d: &f64| d.to_radians()).collect();
        let tip = chain.tip(&q).position;
        for c in 0..3 {
            assert!((row[6 + c] - tip[c]).abs() < 1e-9);
        }
    }
}
