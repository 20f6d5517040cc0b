//! Forward kinematics and the calibration residual + Jacobian on MRR-1 (Table 6.1).
//!
//! Goals: one forward kinematics ≤ 100 ns; residual + Jacobian of 50 pose
//! measurements ≤ 20 µs. The merit (the GA's fitness, Eq. 5.3–5.4) is the GA's inner loop. Quick mode (as CI runs it):
//! `cargo bench --workspace -- --warm-up-time 1 --measurement-time 2`.

mod common;

use common::mrr1_problem;
use criterion::{criterion_group, criterion_main, Criterion};
use mrrcal_problems::kinematics::Chain;
use mrrcal_solvers::problem::{Jacobian, Merit, Residuals, Vector};
use std::hint::black_box;
use std::time::Duration;

fn kinematics(c: &mut Criterion) {
    let problem = mrr1_problem();
    let chain = Chain::new(problem.robot());
    let poses: Vec<Vec<f64>> = problem
        .dataset()
        .measurements
        .iter()
        .map(|m| m.q.clone())
        .collect();
    let mut next = 0;
    c.bench_function("fk/mrr1 one pose", |b| {
        b.iter(|| {
            next = (next + 1) % poses.len();
            black_box(chain.tip(black_box(&poses[next])))
        })
    });
    let x = Vector::zeros(problem.num_params());
    c.bench_function("calibration/mrr1 50 poses residual + jacobian", |b| {
        b.iter(|| {
            let r = problem.residuals(black_box(&x)).expect("evaluates");
            let j = problem.jacobian(black_box(&x)).expect("evaluates");
            black_box((r, j))
        })
    });
    c.bench_function("calibration/mrr1 50 poses merit", |b| {
        b.iter(|| black_box(problem.merit(black_box(&x)).expect("evaluates")))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = kinematics
}
criterion_main!(benches);
