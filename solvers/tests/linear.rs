//! The `linear` back end (thesis ch. 4): the pseudo-inverse against Eq. 4.26/4.27 and
//! hand-solved cases, the Fig. 4.1 iteration on problems with known answers, its
//! stopping rules on scripted models, its counts and history, and its options.
mod common;

use common::{log_relative_error, Misra1a, Rosenbrock};
use mrrcal_solvers::backend::{option_specs, read_options, run_backend, Solvable, SolverOutcome, Start};
use mrrcal_solvers::error::SolverError;
use mrrcal_solvers::evaluation::{CountedLinearModel, Counters, Evaluator};
use mrrcal_solvers::linear::{
    identify, iterate, pseudo_inverse_solve, ErrorModel, JacobianModel, Linear, LinearConfig, LinearModel,
    LinearModelSource, Linearization, Options, RowKind, DIVERGENCE_FACTOR,
};
use mrrcal_solvers::options::{OptionMap, OptionReader};
use mrrcal_solvers::problem::{Jacobian, Matrix, ProblemError, Residuals, Vector};
use mrrcal_solvers::record::{IterationRecord, RunRecord, TerminationStatus};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_matrix(rng: &mut ChaCha8Rng, rows: usize, columns: usize) -> Matrix {
    Matrix::from_fn(rows, columns, |_, _| rng.random_range(-1.0..1.0))
}

fn random_vector(rng: &mut ChaCha8Rng, len: usize) -> Vector {
    Vector::from_fn(len, |_, _| rng.random_range(-1.0..1.0))
}

fn options(pairs: &[(&str, &str)]) -> OptionMap {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn relative_difference(a: &Vector, b: &Vector) -> f64 {
    (a - b).norm() / b.norm()
}

// ---------------------------------------------------------------- pseudo-inverse

#[test]
fn tall_full_rank_equals_eq_4_27() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        let j = random_matrix(&mut rng, 12, 4);
        let dx = random_vector(&mut rng, 12);
        let jtj = j.transpose() * &j;
        let expected = jtj.clone().try_inverse().unwrap() * j.transpose() * &dx;
        let s = pseudo_inverse_solve(&j, &dx, 1e-10);
        assert!(relative_difference(&s.delta, &expected) < 1e-12);
        assert_eq!(s.rank, 4);
        // κ(JᵀJ) from the eigenvalues of JᵀJ itself.
        let eigen = jtj.symmetric_eigenvalues();
        let kappa = eigen.max() / eigen.min();
        assert!((s.condition_number_jtj - kappa).abs() < 1e-9 * kappa);
        assert!(s.singular_values.windows(2).all(|w| w[0] >= w[1]));
    }
}

#[test]
fn wide_full_rank_equals_eq_4_26_and_solves_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..20 {
        let j = random_matrix(&mut rng, 3, 8);
        let dx = random_vector(&mut rng, 3);
        let expected = j.transpose() * (&j * j.transpose()).try_inverse().unwrap() * &dx;
        let s = pseudo_inverse_solve(&j, &dx, 1e-10);
        assert!(relative_difference(&s.delta, &expected) < 1e-12);
        assert!((&j * &s.delta - &dx).norm() < 1e-13 * dx.norm());
        assert_eq!(s.rank, 3);
        assert_eq!(s.singular_values.len(), 3);
        assert!(
            s.condition_number_jtj.is_infinite(),
            "JᵀJ of a wide J is singular"
        );
    }
}

#[test]
fn rank_deficient_gives_hand_computed_minimum_norm_solution() {
    // Columns 1 and 2 are equal: null space (1, −1, 0). min (a+b−1)² + (a+b−3)² + (2c−4)² + 5²
    // gives a + b = 2, c = 2; the minimum-norm minimiser is (1, 1, 2).
    let j = Matrix::from_row_slice(4, 3, &[1., 1., 0., 1., 1., 0., 0., 0., 2., 0., 0., 0.]);
    let dx = Vector::from_vec(vec![1., 3., 4., 5.]);
    let s = pseudo_inverse_solve(&j, &dx, 1e-10);
    assert!((&s.delta - Vector::from_vec(vec![1., 1., 2.])).norm() < 1e-14);
    assert_eq!(s.rank, 2);
    assert!(s.condition_number_jtj.is_infinite());
    assert!(s.delta.dot(&Vector::from_vec(vec![1., -1., 0.])).abs() < 1e-14);

    // Numerically rank-deficient: a 1e-13 perturbation is below the relative rank
    // tolerance and dropped; without dropping it, Δg would be of order 1e13.
    let mut near = j.clone();
    near[(0, 1)] += 1e-13;
    let s = pseudo_inverse_solve(&near, &dx, 1e-10);
    assert_eq!(s.rank, 2);
    assert!((&s.delta - Vector::from_vec(vec![1., 1., 2.])).norm() < 1e-9);
    let kept = pseudo_inverse_solve(&near, &dx, 0.0);
    assert_eq!(kept.rank, 3);
    assert!(kept.delta.norm() > 1e10);
    assert!(kept.condition_number_jtj.is_finite() && kept.condition_number_jtj > 1e24);
}

#[test]
fn random_rank_deficient_is_least_squares_and_orthogonal_to_null_space() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..20 {
        // J = A B has rank 2 with null space = null(B); row space = span of B's rows.
        let a = random_matrix(&mut rng, 10, 2);
        let b = random_matrix(&mut rng, 2, 5);
        let j = &a * &b;
        let dx = random_vector(&mut rng, 10);
        let s = pseudo_inverse_solve(&j, &dx, 1e-10);
        assert_eq!(s.rank, 2);
        // Least squares: normal equations Jᵀ(JΔg − ΔX) = 0.
        assert!((j.transpose() * (&j * &s.delta - &dx)).norm() < 1e-12 * dx.norm());
        // Minimum norm: no component in null(B).
        let row_space_part = b.transpose() * (&b * b.transpose()).try_inverse().unwrap() * &b * &s.delta;
        assert!((&s.delta - row_space_part).norm() < 1e-12 * s.delta.norm());
    }
}

#[test]
fn pseudo_inverse_is_scale_safe_and_handles_degenerate_matrices() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let j = random_matrix(&mut rng, 6, 3);
    let dx = random_vector(&mut rng, 6);
    let reference = pseudo_inverse_solve(&j, &dx, 1e-10);
    for scale in [1e200, 1e-200] {
        let s = pseudo_inverse_solve(&(&j * scale), &dx, 1e-10);
        assert!(relative_difference(&(s.delta * scale), &reference.delta) < 1e-12);
        assert_eq!(s.rank, 3);
        let kappa = reference.condition_number_jtj;
        assert!((s.condition_number_jtj - kappa).abs() < 1e-9 * kappa);
    }
    let zero = pseudo_inverse_solve(&Matrix::zeros(4, 2), &Vector::from_element(4, 1.0), 1e-10);
    assert_eq!((zero.delta, zero.rank), (Vector::zeros(2), 0));
    assert!(zero.condition_number_jtj.is_infinite());
    let empty = pseudo_inverse_solve(&Matrix::zeros(0, 2), &Vector::zeros(0), 1e-10);
    assert_eq!((empty.delta, empty.rank), (Vector::zeros(2), 0));
}

#[test]
fn graded_singular_values_are_accurate() {
    // J = Q₁ diag(σ) Q₂ᵀ with σ from 1 down to 1e-14: singular values and J⁺ΔX = Q₂ diag(1/σ) Q₁ᵀΔX
    // are known exactly; the SVD must resolve the smallest (nalgebra's loses it, see the source).
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let q1 = random_matrix(&mut rng, 9, 5).qr().q();
    let q2 = random_matrix(&mut rng, 5, 5).qr().q();
    let sigma = [1.0, 1e-2, 1e-5, 1e-9, 1e-14];
    let j = &q1 * Matrix::from_diagonal(&Vector::from_row_slice(&sigma)) * q2.transpose();
    let dx = &q1 * random_vector(&mut rng, 5);
    let s = pseudo_inverse_solve(&j, &dx, 0.0);
    for (computed, exact) in s.singular_values.iter().zip(sigma) {
        assert!((computed - exact).abs() < 1e-15, "{computed} vs {exact}");
    }
    assert_eq!(s.rank, 5);
    let inverse_sigma = Vector::from_iterator(5, sigma.iter().map(|v| 1.0 / v));
    let expected = &q2 * Matrix::from_diagonal(&inverse_sigma) * q1.transpose() * &dx;
    assert!(
        relative_difference(&s.delta, &expected) < 1e-2,
        "the σ = 1e-14 direction dominates"
    );
    // With the default relative tolerance the 1e-14 direction is dropped, the rest kept.
    let truncated = pseudo_inverse_solve(&j, &dx, 1e-10);
    assert_eq!(truncated.rank, 4);
    let mut kept = inverse_sigma.clone();
    kept[4] = 0.0;
    let expected = &q2 * Matrix::from_diagonal(&kept) * q1.transpose() * &dx;
    assert!(relative_difference(&truncated.delta, &expected) < 1e-6);
}

// ---------------------------------------------------------------- iteration on known answers

/// The exact relation of the module docs, and the per-iteration extras.
fn assert_counts_and_history(record: &RunRecord) {
    assert_eq!(record.residual_evaluations, record.iterations + 1);
    assert_eq!(record.jacobian_evaluations, record.iterations + 1);
    assert_eq!(record.history.len(), record.iterations + 1);
    for (k, h) in record.history.iter().enumerate() {
        assert_eq!(h.iteration, k);
        assert_eq!((h.residual_evaluations, h.jacobian_evaluations), (k + 1, k + 1));
        for name in ["rmse", "rank", "condition-number", "correction-norm"] {
            assert!(h.extra.contains_key(name), "iteration {k} lacks {name}");
        }
    }
    let last = record.history.last().unwrap();
    assert_eq!(record.diagnostics, last.extra);
    assert_eq!(record.final_cost, last.cost);
}

#[test]
fn misra1a_from_nist_start_2_reaches_certified_values() {
    let problem = Misra1a::new();
    let record =
        run_backend::<Linear, _>(&OptionMap::new(), &problem, Start::new(&Misra1a::start2(), 0)).unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        record.termination
    );
    assert!(
        record.termination.message.contains("stationary"),
        "{}",
        record.termination.message
    );
    for (estimate, certified) in record.parameters.iter().zip(Misra1a::CERTIFIED) {
        let lre = log_relative_error(*estimate, certified);
        assert!(lre >= 6.0, "LRE {lre} for {estimate} vs {certified}");
    }
    assert!((2.0 * record.final_cost - Misra1a::CERTIFIED_RSS).abs() < 1e-9);
    assert!(record.iterations < 20, "{} iterations", record.iterations);
    assert_counts_and_history(&record);
    // For Jacobian rows (RowKind::Other) the cost is ½‖ΔX‖² = ½·m·RMSE²; no RMSPE/RMSOE.
    let m = problem.num_residuals() as f64;
    for h in &record.history {
        let rmse = h.extra["rmse"];
        assert!((h.cost - 0.5 * m * rmse * rmse).abs() <= 1e-12 * h.cost);
        assert!(!h.extra.contains_key("rmspe") && !h.extra.contains_key("rmsoe"));
        assert_eq!(h.extra["rank"], 2.0);
    }
}

#[test]
fn rosenbrock_gauss_newton_converges_to_one_one() {
    let record = run_backend::<Linear, _>(
        &OptionMap::new(),
        &Rosenbrock,
        Start::new(&Rosenbrock::start(), 0),
    )
    .unwrap();
    assert_eq!(
        record.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        record.termination
    );
    assert!(
        record.termination.message.contains("<= tolerance"),
        "{}",
        record.termination.message
    );
    let x = Vector::from_vec(record.parameters.clone());
    assert!((x - Rosenbrock::solution()).norm() < 1e-12);
    assert!(record.iterations <= 5, "{} iterations", record.iterations);
    assert!(record.history.last().unwrap().extra["rmse"] <= 1e-12);
    assert_counts_and_history(&record);
}

/// Relaxation 0.5 on `problem` from `x0` converges to `solution`, in more iterations than 1.
fn check_relaxation<P: Solvable>(name: &str, problem: &P, x0: &Vector, solution: &Vector) {
    let full = run_backend::<Linear, _>(&OptionMap::new(), problem, Start::new(x0, 0)).unwrap();
    let half =
        run_backend::<Linear, _>(&options(&[("relaxation", "0.5")]), problem, Start::new(x0, 0)).unwrap();
    for record in [&full, &half] {
        assert_eq!(record.termination.status, TerminationStatus::Converged, "{name}");
        let x = Vector::from_vec(record.parameters.clone());
        assert!(relative_difference(&x, solution) < 1e-8, "{name}: {x}");
        assert_counts_and_history(record);
    }
    assert!(
        half.iterations > full.iterations,
        "{name}: {} vs {}",
        half.iterations,
        full.iterations
    );
}

#[test]
fn relaxation_slows_but_still_converges() {
    check_relaxation(
        "rosenbrock",
        &Rosenbrock,
        &Rosenbrock::start(),
        &Rosenbrock::solution(),
    );
    check_relaxation(
        "misra1a",
        &Misra1a::new(),
        &Misra1a::start2(),
        &Misra1a::certified(),
    );
}

#[test]
fn forgetting_changes_the_path_but_converges() {
    let plain = run_backend::<Linear, _>(
        &OptionMap::new(),
        &Rosenbrock,
        Start::new(&Rosenbrock::start(), 0),
    )
    .unwrap();
    let given = options(&[("forgetting", "0.5"), ("max-iterations", "200")]);
    let memory = run_backend::<Linear, _>(&given, &Rosenbrock, Start::new(&Rosenbrock::start(), 0)).unwrap();
    assert_eq!(
        memory.termination.status,
        TerminationStatus::Converged,
        "{:?}",
        memory.termination
    );
    let x = Vector::from_vec(memory.parameters.clone());
    assert!((x - Rosenbrock::solution()).norm() < 1e-8);
    // Same start, same first correction; the second iterate differs by the remembered step.
    assert_eq!(plain.history[0].cost, memory.history[0].cost);
    assert_eq!(plain.history[1].cost, memory.history[1].cost);
    assert_ne!(plain.history[2].cost, memory.history[2].cost);
    assert_counts_and_history(&memory);

    let misra = run_backend::<Linear, _>(&given, &Misra1a::new(), Start::new(&Misra1a::start2(), 0)).unwrap();
    assert_eq!(misra.termination.status, TerminationStatus::Converged);
    assert!(relative_difference(&Vector::from_vec(misra.parameters), &Misra1a::certified()) < 1e-8);
}

#[test]
fn runs_are_deterministic() {
    let given = options(&[("forgetting", "0.3"), ("relaxation", "0.8")]);
    let a = run_backend::<Linear, _>(&given, &Misra1a::new(), Start::new(&Misra1a::start1(), 7)).unwrap();
    let b = run_backend::<Linear, _>(&given, &Misra1a::new(), Start::new(&Misra1a::start1(), 7)).unwrap();
    assert_eq!(a.without_timing(), b.without_timing());
}

// ---------------------------------------------------------------- pose rows, Eq. 4.26/4.27 in the loop

/// r(g) = A g − t, with the rows' kinds given.
struct Affine {
    a: Matrix,
    t: Vector,
    kinds: Vec<RowKind>,
}

impl Residuals for Affine {
    fn num_params(&self) -> usize {
        self.a.ncols()
    }
    fn num_residuals(&self) -> usize {
        self.a.nrows()
    }
    fn residuals(&self, g: &Vector) -> Result<Vector, ProblemError> {
        Ok(&self.a * g - &self.t)
    }
}

/// ΔX = t − A g, J = A, compensation g ← g + Δg.
struct AffineModel<'a> {
    problem: &'a Affine,
    g: Vector,
}

impl LinearModel for AffineModel<'_> {
    fn num_params(&self) -> usize {
        self.problem.a.ncols()
    }
    fn linearize(&mut self) -> Result<Linearization, ProblemError> {
        Ok(Linearization {
            error: &self.problem.t - &self.problem.a * &self.g,
            jacobian: self.problem.a.clone(),
            row_kinds: self.problem.kinds.clone(),
        })
    }
    fn compensate(&mut self, delta: &Vector) -> Result<(), ProblemError> {
        self.g += delta;
        Ok(())
    }
    fn parameters(&self) -> Vector {
        self.g.clone()
    }
    fn diagnostics(&self) -> Vec<(String, f64)> {
        vec![("model-norm".into(), self.g.norm())]
    }
}

/// Iterate on `problem` from g = 0; the outcome, the number of linearisations, the history.
fn run_affine(problem: &Affine) -> (SolverOutcome, usize, Vec<IterationRecord>) {
    let counters = Counters::default();
    let evaluator = Evaluator::new(problem, &counters);
    let model = AffineModel {
        problem,
        g: Vector::zeros(problem.a.ncols()),
    };
    let mut counted = CountedLinearModel::new(model, &counters);
    let outcome = iterate(&evaluator, &mut counted, &Options::default()).unwrap();
    let history = evaluator.take_history();
    (outcome, counters.residual_evaluations(), history)
}

#[test]
fn over_determined_pose_rows_reach_eq_4_27_in_one_compensation() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let kinds = [RowKind::Position; 3]
        .into_iter()
        .chain([RowKind::Orientation; 3])
        .cycle()
        .take(12)
        .collect();
    let problem = Affine {
        a: random_matrix(&mut rng, 12, 4),
        t: random_vector(&mut rng, 12),
        kinds,
    };
    let (outcome, linearizations, history) = run_affine(&problem);
    let first = &history[0].extra;
    // At g = 0, ΔX = t: RMS per component over the position and orientation rows (Eq. 4.31).
    let rms =
        |rows: &[usize]| (rows.iter().map(|&i| problem.t[i].powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
    let position: Vec<usize> = (0..12).filter(|i| i % 6 < 3).collect();
    let orientation: Vec<usize> = (0..12).filter(|i| i % 6 >= 3).collect();
    assert!((first["rmspe"] - rms(&position)).abs() < 1e-15);
    assert!((first["rmsoe"] - rms(&orientation)).abs() < 1e-15);
    assert!((first["rmse"] - problem.t.norm() / 12f64.sqrt()).abs() < 1e-15);
    assert_eq!(first["model-norm"], 0.0, "the model's diagnostics are recorded");
    assert!(history[1].extra["model-norm"] > 0.0);
    // A linear model is solved by one step; the next correction is zero (stationary).
    assert_eq!(outcome.termination.status, TerminationStatus::Converged);
    assert_eq!(outcome.iterations, 1);
    assert_eq!(linearizations, 2);
    let a = &problem.a;
    let expected = (a.transpose() * a).try_inverse().unwrap() * a.transpose() * &problem.t;
    assert!(relative_difference(&outcome.x, &expected) < 1e-12);
    assert!(outcome.notes.is_empty());
    assert!(outcome.diagnostics["condition-number"].is_finite());
}

#[test]
fn under_determined_rows_reach_eq_4_26_minimum_norm_solution() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let problem = Affine {
        a: random_matrix(&mut rng, 3, 6),
        t: random_vector(&mut rng, 3),
        kinds: vec![RowKind::Position; 3],
    };
    let (outcome, _, _) = run_affine(&problem);
    assert_eq!(outcome.termination.status, TerminationStatus::Converged);
    assert!(outcome.termination.message.contains("<= tolerance"));
    let a = &problem.a;
    let expected = a.transpose() * (a * a.transpose()).try_inverse().unwrap() * &problem.t;
    assert!(relative_difference(&outcome.x, &expected) < 1e-12);
    assert_eq!(outcome.diagnostics["rank"], 3.0);
    assert!(outcome.diagnostics["condition-number"].is_infinite());
    assert!(!outcome.diagnostics.contains_key("rmsoe"));
    assert!(outcome.notes[0].contains("rank-deficient"), "{:?}", outcome.notes);
}

// ---------------------------------------------------------------- stopping rules on scripted models

/// r(x) = x, one parameter: the evaluator's problem for the scripted models, and a
/// problem whose full-pose linear model cannot be built.
struct Line;

impl Residuals for Line {
    fn num_params(&self) -> usize {
        1
    }
    fn num_residuals(&self) -> usize {
        1
    }
    fn residuals(&self, x: &Vector) -> Result<Vector, ProblemError> {
        Ok(x.clone())
    }
}

impl Jacobian for Line {
    fn jacobian(&self, _x: &Vector) -> Result<Matrix, ProblemError> {
        Ok(Matrix::identity(1, 1))
    }
}

impl LinearModelSource for Line {
    type Model<'a> = JacobianModel<'a, Line>;
    fn linear_model<'a>(
        &'a self,
        x0: &Vector,
        config: LinearConfig,
    ) -> Result<Self::Model<'a>, ProblemError> {
        match config.error_model {
            ErrorModel::FullPose => Err(ProblemError::Evaluation("the data have no orientations".into())),
            ErrorModel::Position | ErrorModel::Auto => Ok(JacobianModel::new(self, x0)),
        }
    }
}

/// A one-parameter model, started at x = 1, whose linearisation number `call` is
/// `script(call)`; compensation adds Δg to x.
struct Scripted {
    x: f64,
    calls: usize,
    script: fn(usize) -> Result<Linearization, ProblemError>,
    compensation_fails: bool,
}

fn one_row(error: f64) -> Result<Linearization, ProblemError> {
    Ok(Linearization {
        error: Vector::from_element(1, error),
        jacobian: Matrix::identity(1, 1),
        row_kinds: vec![RowKind::Other],
    })
}

impl LinearModel for Scripted {
    fn num_params(&self) -> usize {
        1
    }
    fn linearize(&mut self) -> Result<Linearization, ProblemError> {
        self.calls += 1;
        (self.script)(self.calls - 1)
    }
    fn compensate(&mut self, delta: &Vector) -> Result<(), ProblemError> {
        if self.compensation_fails {
            return Err(ProblemError::Evaluation("cannot apply".into()));
        }
        self.x += delta[0];
        Ok(())
    }
    fn parameters(&self) -> Vector {
        Vector::from_element(1, self.x)
    }
    fn diagnostics(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

fn run_scripted(
    script: fn(usize) -> Result<Linearization, ProblemError>,
    compensation_fails: bool,
    options: &Options,
) -> (Result<SolverOutcome, SolverError>, usize, usize) {
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Line, &counters);
    let model = Scripted {
        x: 1.0,
        calls: 0,
        script,
        compensation_fails,
    };
    let mut counted = CountedLinearModel::new(model, &counters);
    let outcome = iterate(&evaluator, &mut counted, options);
    assert_eq!(counters.residual_evaluations(), counters.jacobian_evaluations());
    (
        outcome,
        counters.residual_evaluations(),
        evaluator.take_history().len(),
    )
}

#[test]
fn nan_linearisation_is_diverged_not_a_panic() {
    let script = |call| one_row(if call == 2 { f64::NAN } else { 1.0 });
    let (outcome, linearizations, records) = run_scripted(script, false, &Options::default());
    let outcome = outcome.unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::Diverged);
    assert!(
        outcome.termination.message.contains("not finite"),
        "{}",
        outcome.termination.message
    );
    assert_eq!((outcome.iterations, linearizations, records), (2, 3, 3));
    assert!(outcome.diagnostics["rmse"].is_nan());

    let nan_jacobian = |_| {
        Ok(Linearization {
            error: Vector::from_element(1, 1.0),
            jacobian: Matrix::from_element(1, 1, f64::NAN),
            row_kinds: vec![RowKind::Other],
        })
    };
    let (outcome, _, _) = run_scripted(nan_jacobian, false, &Options::default());
    assert_eq!(outcome.unwrap().termination.status, TerminationStatus::Diverged);
}

#[test]
fn growing_error_is_diverged() {
    let script = |call| one_row(10f64.powi(call as i32));
    let (outcome, linearizations, _) = run_scripted(script, false, &Options::default());
    let outcome = outcome.unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::Diverged);
    assert!(outcome.termination.message.contains("grew"));
    // RMSE 10^k first exceeds DIVERGENCE_FACTOR = 10^6 at k = 7.
    assert_eq!(DIVERGENCE_FACTOR, 1e6);
    assert_eq!((outcome.iterations, linearizations), (7, 8));
}

#[test]
fn budget_and_stall() {
    // The error never changes: every correction is 1, nothing converges.
    let constant = |_| one_row(1.0);
    let budget = Options {
        max_iterations: 5,
        ..Options::default()
    };
    let (outcome, linearizations, records) = run_scripted(constant, false, &budget);
    let outcome = outcome.unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::BudgetExhausted);
    assert_eq!((outcome.iterations, linearizations, records), (5, 6, 6));
    assert_eq!(outcome.x[0], 6.0);

    // A relaxation so small that the step cannot move the model from x = 1.
    let tiny = Options {
        relaxation: 1e-300,
        ..Options::default()
    };
    let (outcome, linearizations, _) = run_scripted(constant, false, &tiny);
    let outcome = outcome.unwrap();
    assert_eq!(
        outcome.termination.status,
        TerminationStatus::Stalled,
        "{:?}",
        outcome.termination
    );
    assert_eq!((outcome.iterations, linearizations), (0, 1));
}

#[test]
fn evaluation_failures() {
    let fails_first = |_| Err(ProblemError::Evaluation("broken".into()));
    let (outcome, _, _) = run_scripted(fails_first, false, &Options::default());
    assert!(matches!(outcome, Err(SolverError::Problem { .. })), "{outcome:?}");

    let fails_later = |call| {
        if call == 3 {
            Err(ProblemError::Evaluation("broken".into()))
        } else {
            one_row(1.0)
        }
    };
    let (outcome, linearizations, records) = run_scripted(fails_later, false, &Options::default());
    let outcome = outcome.unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::NumericalError);
    assert_eq!((outcome.iterations, linearizations, records), (3, 4, 3));

    let (outcome, _, _) = run_scripted(|_| one_row(1.0), true, &Options::default());
    let outcome = outcome.unwrap();
    assert_eq!(outcome.termination.status, TerminationStatus::NumericalError);
    assert_eq!(outcome.iterations, 0);

    let wrong_shape = |_| {
        Ok(Linearization {
            error: Vector::from_element(1, 1.0),
            jacobian: Matrix::identity(1, 2),
            row_kinds: vec![RowKind::Other],
        })
    };
    let (outcome, _, _) = run_scripted(wrong_shape, false, &Options::default());
    assert!(matches!(outcome, Err(SolverError::Setup { .. })), "{outcome:?}");
}

#[test]
fn model_that_cannot_be_built_is_a_setup_error() {
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Line, &counters);
    let x0 = Vector::from_element(1, 3.0);
    let full_pose = Options {
        error_model: ErrorModel::FullPose,
        ..Options::default()
    };
    let refused = identify(&evaluator, &x0, &full_pose);
    assert!(matches!(&refused, Err(SolverError::Setup { reason, .. }) if reason.contains("orientations")));
    let record = run_backend::<Linear, _>(
        &options(&[("error-model", "position")]),
        &Line,
        Start::new(&x0, 0),
    )
    .unwrap();
    assert_eq!(record.termination.status, TerminationStatus::Converged);
    assert_eq!(record.parameters, vec![0.0]);
}

// ---------------------------------------------------------------- options

fn invalid_option(given: &[(&str, &str)]) -> String {
    match read_options::<Linear>(&options(given)) {
        Err(SolverError::InvalidOption { option, .. }) => option,
        other => panic!("{given:?}: expected InvalidOption, got {other:?}"),
    }
}

#[test]
fn invalid_options_are_rejected() {
    for (name, value) in [
        ("category", "7"),
        ("category", "0"),
        ("category", "-1"),
        ("error-model", "orientation"),
        ("tolerance", "-1"),
        ("tolerance", "nan"),
        ("max-iterations", "many"),
        ("max-iterations", "18446744073709551615"),
        ("relaxation", "0"),
        ("relaxation", "2.5"),
        ("forgetting", "1"),
        ("forgetting", "-0.1"),
        ("rank-tolerance", "1"),
        ("step-tolerance", "inf"),
    ] {
        assert_eq!(invalid_option(&[(name, value)]), name);
    }
    assert!(matches!(
        read_options::<Linear>(&options(&[("damping", "1")])),
        Err(SolverError::UnknownOption { option, .. }) if option == "damping"
    ));
    // Under a composite back end's prefix the error names the prefixed option.
    let given = options(&[("linear.relaxation", "0")]);
    let mut reader = OptionReader::new("composite", &given);
    match reader.with_prefix("linear.", Options::read) {
        Err(SolverError::InvalidOption { option, .. }) => assert_eq!(option, "linear.relaxation"),
        other => panic!("expected InvalidOption, got {other:?}"),
    }
    // Options built in code are checked too.
    let counters = Counters::default();
    let evaluator = Evaluator::new(&Rosenbrock, &counters);
    let bad = Options {
        category: 7,
        ..Options::default()
    };
    let refused = identify(&evaluator, &Rosenbrock::start(), &bad);
    assert!(matches!(refused, Err(SolverError::InvalidOption { option, .. }) if option == "category"));
    assert_eq!(counters.residual_evaluations(), 0);
}

#[test]
fn options_round_trip_and_listing() {
    let (defaults, used) = read_options::<Linear>(&OptionMap::new()).unwrap();
    assert_eq!(defaults, Options::default());
    let names: Vec<String> = option_specs::<Linear>().into_iter().map(|s| s.name).collect();
    assert_eq!(
        names,
        [
            "category",
            "error-model",
            "tolerance",
            "max-iterations",
            "relaxation",
            "forgetting",
            "rank-tolerance",
            "step-tolerance",
            "max-seconds"
        ]
    );
    assert_eq!(used["error-model"], "auto");
    assert_eq!(used["category"], "3");
    let given = options(&[
        ("category", "1"),
        ("error-model", "position"),
        ("tolerance", "1e-5"),
        ("max-iterations", "10"),
        ("relaxation", "0.7"),
        ("forgetting", "0.2"),
    ]);
    let (read, _) = read_options::<Linear>(&given).unwrap();
    assert_eq!(
        read,
        Options {
            category: 1,
            error_model: ErrorModel::Position,
            tolerance: 1e-5,
            max_iterations: 10,
            relaxation: 0.7,
            forgetting: 0.2,
            ..Options::default()
        }
    );
    assert_eq!(
        read.config().unwrap(),
        LinearConfig::category(ErrorModel::Position, 1).unwrap()
    );
}
