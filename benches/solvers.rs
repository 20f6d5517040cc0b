//! Every back end, through `mrrcal_solvers::registry::run`, calibrating MRR-1 from 50
//! noise-free pose measurements of the Table 6.3 errors (thesis §6).
//!
//! Goals: `lm` ≤ 1 ms, `linear` ≤ 1 ms, `qp` ≤ 5 ms, `nelder-mead` ≤ 50 ms,
//! `ga` (population 50 × 250 generations) ≤ 50 ms, `ga-lm` (to the noise floor) ≤ 20 ms;
//! `pso` (40 particles × 1000 iterations) has no goal.
//!
//! MRR-1's 18 parameters have rank 12 from pose data (`mrrcal analyze`). `lm` steps in
//! the identifiable subspace by default; `lm subspace=full` is plain MINPACK, which
//! converges only linearly along the six unidentifiable directions. The `well-posed`
//! cases fix the parameters that `select_identifiable` leaves out, as `calibrate
//! --auto-fix` does.
//! Quick mode (as CI runs it): `cargo bench --workspace -- --warm-up-time 1 --measurement-time 2`.

mod common;

use common::{mrr1_problem, mrr1_problem_fixing};
use criterion::{criterion_group, criterion_main, Criterion};
use mrrcal_problems::calibration::CalibrationProblem;
use mrrcal_solvers::identifiability::{select_identifiable, DEFAULT_RANK_TOLERANCE};
use mrrcal_solvers::options::{parse_assignments, OptionMap};
use mrrcal_solvers::problem::{Jacobian, Residuals, Vector};
use mrrcal_solvers::registry;
use std::hint::black_box;
use std::time::Duration;

/// The same with the parameters outside `select_identifiable` fixed.
fn well_posed(problem: &CalibrationProblem) -> CalibrationProblem {
    let jacobian = problem
        .jacobian(&Vector::zeros(problem.num_params()))
        .expect("evaluates");
    let kept = select_identifiable(&jacobian, DEFAULT_RANK_TOLERANCE, None)
        .expect("a finite Jacobian")
        .kept;
    let fixed: Vec<String> = problem
        .parameters()
        .into_iter()
        .enumerate()
        .filter(|(k, _)| !kept.contains(k))
        .map(|(_, p)| p.name)
        .collect();
    mrr1_problem_fixing(&fixed)
}

/// The back ends and their options (the GA as the goal states: 50 × 250).
const CASES: &[(&str, &[&str])] = &[
    ("lm", &[]),
    ("lm", &["subspace=full"]),
    ("linear", &[]),
    ("qp", &[]),
    ("nelder-mead", &[]),
    ("ga", &["population=50", "generations=250"]),
    ("ga-lm", &[]),
    ("pso", &[]),
];

fn solvers(c: &mut Criterion) {
    let problem = mrr1_problem();
    let x0 = Vector::zeros(problem.num_params());
    let mut group = c.benchmark_group("solvers/mrr1 50 poses");
    group.sample_size(10);
    for (name, assignments) in CASES {
        let options: OptionMap = parse_assignments(assignments).expect("valid assignments");
        registry::validate(name, &options).expect("valid options");
        let id = std::iter::once(*name)
            .chain(assignments.iter().copied())
            .collect::<Vec<_>>();
        group.bench_function(id.join(" "), |b| {
            b.iter(|| {
                let record = registry::run(name, &options, &problem, black_box(&x0), 1).expect("runs");
                black_box(record.final_cost)
            })
        });
    }
    let reduced = well_posed(&problem);
    let x0 = Vector::zeros(reduced.num_params());
    for name in ["lm", "linear"] {
        let options = OptionMap::new();
        group.bench_function(
            format!("{name} well-posed ({} parameters)", reduced.num_params()),
            |b| {
                b.iter(|| {
                    let record = registry::run(name, &options, &reduced, black_box(&x0), 1).expect("runs");
                    black_box(record.final_cost)
                })
            },
        );
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = solvers
}
criterion_main!(benches);
