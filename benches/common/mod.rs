//! The benchmark case shared by the benchmarks: MRR-1, 50 noise-free pose
//! measurements of the Table 6.3 errors (seed 1).
#![allow(dead_code)]

use mrrcal_problems::builtin;
use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::ParameterLayout;
use mrrcal_problems::simulate::{simulate, Noise, SimulationSpec};

/// The case with every parameter free.
pub fn mrr1_problem() -> CalibrationProblem {
    mrr1_problem_fixing(&[])
}

/// The case with the parameters `fixed` held at nominal.
pub fn mrr1_problem_fixing(fixed: &[String]) -> CalibrationProblem {
    let nominal = builtin::mrr1();
    let spec = SimulationSpec {
        kind: MeasurementKind::Pose,
        poses: 50,
        validation_poses: 0,
        error_sigma: 0.0,
        base_errors: false,
        noise: Noise::default(),
        seed: 1,
    };
    let sim = simulate(&nominal, Some(builtin::table_6_3_errors()), &spec).expect("MRR-1 simulates");
    let layout = ParameterLayout::new(nominal.modules.len(), false, fixed).expect("valid fixed parameters");
    CalibrationProblem::new(nominal, layout, sim.data, Weights::default()).expect("data fit MRR-1")
}

/// A chain of `modules` modules (arm6's six repeated, link lengths divided by the
/// number of repeats so the reach stays about arm6's) with pose measurements at
/// `poses` random postures of errors σ = 1 mm / 1 mrad (seed 1), every parameter free:
/// 6·`modules` parameters × 6·`poses` residual rows.
pub fn chain_problem(modules: usize, poses: usize) -> CalibrationProblem {
    let arm = builtin::arm6();
    let repeats = modules.div_ceil(arm.modules.len()) as f64;
    let mut robot = arm.clone();
    robot.name = format!("chain{modules}");
    robot.modules = (0..modules)
        .map(|i| {
            let mut m = arm.modules[i % arm.modules.len()].clone();
            m.body /= repeats;
            m
        })
        .collect();
    let spec = SimulationSpec {
        kind: MeasurementKind::Pose,
        poses,
        validation_poses: 0,
        error_sigma: 1e-3,
        base_errors: false,
        noise: Noise::default(),
        seed: 1,
    };
    let sim = simulate(&robot, None, &spec).expect("the chain simulates");
    let layout = ParameterLayout::new(modules, false, &[]).expect("no fixed parameters");
    CalibrationProblem::new(robot, layout, sim.data, Weights::default()).expect("data fit the chain")
}
