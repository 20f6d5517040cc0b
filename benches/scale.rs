//! Scaling with the size of the robot: chains of 3 to 200 modules (18 to 1200
//! parameters, [`common::chain_problem`]) from 50 and 500 pose measurements.
//!
//! - `svd`: the decompositions a calibration Jacobian can get — the hand-written
//!   one-sided Jacobi (`linalg::svd`, QR-preconditioned), faer's QR then the SVD of R,
//!   and nalgebra's bidiagonal SVD — to choose one (docs/performance.md).
//!
//! Quick mode (as CI runs it): `cargo bench --bench scale -- --warm-up-time 1 --measurement-time 2`.

mod common;

use common::chain_problem;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mrrcal_solvers::linalg;
use mrrcal_solvers::problem::{Jacobian, Matrix, Residuals, Vector};
use std::hint::black_box;

/// The column-scaled Jacobian at the nominal model of a chain.
fn scaled_jacobian(modules: usize, poses: usize) -> Matrix {
    let problem = chain_problem(modules, poses);
    let mut j = problem
        .jacobian(&Vector::zeros(problem.num_params()))
        .expect("evaluates");
    for mut c in j.column_iter_mut() {
        let norm = c.norm();
        if norm > 0.0 {
            c /= norm;
        }
    }
    j
}

fn svd(c: &mut Criterion) {
    let mut group = c.benchmark_group("svd");
    group.sample_size(10);
    for (modules, poses) in [
        (3, 50),
        (3, 500),
        (12, 50),
        (12, 500),
        (48, 50),
        (48, 500),
        (200, 500),
    ] {
        let j = scaled_jacobian(modules, poses);
        let size = format!("{}x{}", j.ncols(), j.nrows());
        if j.ncols() <= 288 {
            group.bench_with_input(BenchmarkId::new("jacobi", &size), &j, |b, j| {
                b.iter(|| black_box(linalg::svd(j.clone())))
            });
        }
        group.bench_with_input(BenchmarkId::new("faer qr + svd of R", &size), &j, |b, j| {
            b.iter(|| {
                let a = faer::MatRef::from_column_major_slice(j.as_slice(), j.nrows(), j.ncols());
                let qr = a.qr();
                black_box(qr.thin_R().svd().expect("converges"))
            })
        });
        group.bench_with_input(BenchmarkId::new("nalgebra svd", &size), &j, |b, j| {
            b.iter(|| black_box(j.clone().svd(true, true)))
        });
    }
    group.finish();
}

criterion_group!(benches, svd);
criterion_main!(benches);
