//! Optimal pose selection (`mrrcal_solvers::design`), D criterion, blocks of 3 rows
//! (position measurements) × 60 parameters, K = 30, 5000 candidates (issue 13's size;
//! goal: the whole design under 2 s on a 2-core machine): greedy alone, and greedy +
//! exchange (the exchange by leverages, docs/design.md). The blocks are random: the
//! cost does not depend on where they come from.
//! Quick mode: `cargo bench --bench design -- --warm-up-time 1 --measurement-time 2`.

use criterion::{criterion_group, criterion_main, Criterion};
use mrrcal_solvers::design::{Candidates, Criterion as Optimality};
use mrrcal_solvers::problem::Matrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn candidates(n: usize) -> Candidates {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    Candidates::new(
        (0..n)
            .map(|_| Matrix::from_fn(3, 60, |_, _| rng.random_range(-1.0..1.0)))
            .collect(),
    )
    .expect("finite blocks")
}

fn design(c: &mut Criterion) {
    let large = candidates(5000);
    let mut group = c.benchmark_group("design 60 parameters K=30");
    group.sample_size(10);
    group.bench_function("greedy 5000", |b| {
        b.iter(|| black_box(large.greedy(Optimality::D, 30)))
    });
    group.bench_function("greedy+exchange 5000", |b| {
        b.iter(|| black_box(large.design(Optimality::D, 30)))
    });
    group.finish();
}

criterion_group!(benches, design);
criterion_main!(benches);
