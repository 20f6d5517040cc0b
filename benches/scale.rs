//! Scaling with the size of the robot: chains of 3 to 200 modules (18 to 1200
//! parameters, [`common::chain_problem`]) from 50 and 500 pose measurements (300 and
//! 3000 residual rows). Numbers and the choices they made: docs/performance.md.
//!
//! - `decomposition`: the one factorisation of a Jacobian every consumer shares
//!   (`linalg::Decomposition`: faer's Householder QR, the SVD of R), beside the
//!   hand-written one-sided Jacobi (`linalg::svd`, which the linear method keeps) and
//!   nalgebra's bidiagonal SVD, at the sizes where they take seconds or less;
//! - `lm`: the default back end from the nominal model, 18, 72 and 288 parameters × 50
//!   and 500 poses;
//! - `analyze`: `mrrcal analyze`'s computation (decomposition, O1–O4, Cramér–Rao
//!   bound) at 1200 parameters × 500 poses.
//!
//! Quick mode (as CI runs it): `cargo bench --bench scale -- --warm-up-time 1 --measurement-time 2`.
//! Criterion takes at least 10 samples, so the largest cases take 10 times their run.

mod common;

use common::chain_problem;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode};
use mrrcal::analysis::identifiability_of;
use mrrcal_solvers::identifiability::DEFAULT_RANK_TOLERANCE;
use mrrcal_solvers::linalg::{self, Decomposition};
use mrrcal_solvers::options::OptionMap;
use mrrcal_solvers::problem::{Jacobian, Matrix, Residuals, Vector};
use mrrcal_solvers::registry;
use std::hint::black_box;

/// The Jacobian at the nominal model of a chain of `modules` from `poses` poses.
fn jacobian(modules: usize, poses: usize) -> Matrix {
    let problem = chain_problem(modules, poses);
    problem
        .jacobian(&Vector::zeros(problem.num_params()))
        .expect("evaluates")
}

fn decomposition(c: &mut Criterion) {
    let mut group = c.benchmark_group("decomposition");
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    for (modules, poses) in [
        (3, 50),
        (3, 500),
        (12, 50),
        (12, 500),
        (48, 50),
        (48, 500),
        (200, 500),
    ] {
        let j = jacobian(modules, poses);
        let size = format!("{}x{}", j.ncols(), j.nrows());
        group.bench_with_input(BenchmarkId::new("faer qr + svd of R", &size), &j, |b, j| {
            b.iter(|| {
                black_box(
                    Decomposition::of(j, DEFAULT_RANK_TOLERANCE)
                        .expect("finite")
                        .rank(),
                )
            })
        });
        if j.ncols() <= 72 {
            group.bench_with_input(BenchmarkId::new("jacobi", &size), &j, |b, j| {
                b.iter(|| black_box(linalg::svd(j.clone()).expect("converges").singular_values[0]))
            });
        }
        if j.ncols() <= 18 {
            group.bench_with_input(BenchmarkId::new("nalgebra svd", &size), &j, |b, j| {
                b.iter(|| black_box(j.clone().svd(false, true).singular_values[0]))
            });
        }
    }
    group.finish();
}

fn lm(c: &mut Criterion) {
    let mut group = c.benchmark_group("lm");
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    let options = OptionMap::new();
    for (modules, poses) in [(3, 50), (3, 500), (12, 50), (12, 500), (48, 50), (48, 500)] {
        let problem = chain_problem(modules, poses);
        let x0 = Vector::zeros(problem.num_params());
        let size = format!("{}x{}", problem.num_params(), problem.num_residuals());
        group.bench_with_input(BenchmarkId::from_parameter(&size), &problem, |b, problem| {
            b.iter(|| {
                let record = registry::run("lm", &options, problem, black_box(&x0), 1).expect("runs");
                black_box(record.final_cost)
            })
        });
    }
    group.finish();
}

fn analyze(c: &mut Criterion) {
    let mut group = c.benchmark_group("analyze");
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    let problem = chain_problem(200, 500);
    let size = format!("{}x{}", problem.num_params(), problem.num_residuals());
    group.bench_with_input(BenchmarkId::from_parameter(&size), &problem, |b, problem| {
        b.iter(|| black_box(identifiability_of(problem, 1e-4, 1e-4, None).identifiability.rank))
    });
    group.finish();
}

criterion_group!(benches, decomposition, lm, analyze);
criterion_main!(benches);
