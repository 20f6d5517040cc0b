//! The test problems' own Jacobians are right (finite differences) and the
//! certified Misra1a values are a stationary point with the certified RSS.
mod common;

use common::{Misra1a, Rosenbrock};
use mrrcal_solvers::problem::{finite_difference_jacobian, Jacobian, Residuals};

#[test]
fn test_problem_jacobians_match_finite_differences() {
    let r = Rosenbrock;
    let x = Rosenbrock::start();
    let fd = finite_difference_jacobian(&r, &x, 1e-6).unwrap();
    assert!((r.jacobian(&x).unwrap() - fd).norm() < 1e-6);

    let m = Misra1a::new();
    let b = Misra1a::start2();
    let analytic = m.jacobian(&b).unwrap();
    let fd = finite_difference_jacobian(&m, &b, 1e-7).unwrap();
    for j in 0..2 {
        let col = analytic.column(j);
        assert!((col - fd.column(j)).norm() <= 1e-6 * col.norm(), "column {j}");
    }
}

#[test]
fn misra1a_certified_values_give_certified_rss() {
    let m = Misra1a::new();
    let r = m.residuals(&Misra1a::certified()).unwrap();
    let rss = r.norm_squared();
    assert!((rss - Misra1a::CERTIFIED_RSS).abs() < 1e-8, "rss {rss}");
    let gradient = m.jacobian(&Misra1a::certified()).unwrap().transpose() * r;
    assert!(
        gradient[0].abs() < 1e-6 && gradient[1].abs() < 1e-1,
        "gradient {gradient}"
    );
}
