//! Built-in robots, named instead of a file path (docs/robot-toml.md), and the thesis's error set.

use crate::joint::JointType;
use crate::params::ModelErrors;
use crate::reconfiguration::PathMatrix;
use crate::robot::{Base, Module, Robot, Target};
use nalgebra::Vector3;

/// Names accepted wherever a robot file is.
pub const BUILTIN_ROBOTS: &[&str] = &["mrr1", "mrr1-reconfigured", "arm6"];

/// The built-in robot of that name.
pub fn by_name(name: &str) -> Option<Robot> {
    match name {
        "mrr1" => Some(mrr1()),
        "mrr1-reconfigured" => Some(mrr1_reconfigured()),
        "arm6" => Some(arm6()),
        _ => None,
    }
}

fn module(joint: JointType, body: [f64; 3], pry_deg: [f64; 3], limits: Vec<[f64; 2]>) -> Module {
    Module {
        joint,
        body: Vector3::from(body),
        pry: Vector3::from(pry_deg.map(f64::to_radians)),
        limits,
        ..Default::default()
    }
}

/// The three-point target of the built-in robots (docs/robot-toml.md's example, Fig. 3.6): sphere
/// centres 5 cm along the tip frame's x, y and z axes, so that `simulate --kind
/// three-point` works on them.
pub fn default_target() -> Target {
    Target {
        points: [
            Vector3::new(0.05, 0.0, 0.0),
            Vector3::new(0.0, 0.05, 0.0),
            Vector3::new(0.0, 0.0, 0.05),
        ],
    }
}

fn degrees(lo: f64, hi: f64) -> [f64; 2] {
    [lo.to_radians(), hi.to_radians()]
}

/// MRR-1, Table 6.1: base at (0, 0, 0.8); R, R, P modules; the [`default_target`].
pub fn mrr1() -> Robot {
    Robot {
        name: "MRR-1".into(),
        base: Base {
            position: Vector3::new(0.0, 0.0, 0.8),
            orientation: Vector3::zeros(),
        },
        modules: vec![
            module(
                JointType::Revolute,
                [0.5, 0.0, -0.15],
                [0.0; 3],
                vec![degrees(-180.0, 180.0)],
            ),
            module(
                JointType::Revolute,
                [0.4, 0.0, 0.0],
                [0.0; 3],
                vec![degrees(-180.0, 180.0)],
            ),
            module(
                JointType::Prismatic,
                [0.0, 0.0, 0.2],
                [0.0, 180.0, 0.0],
                vec![[0.0, 0.3]],
            ),
        ],
        target: Some(default_target()),
        reconfiguration: None,
        calibration: None,
    }
}

/// MRR-1 reassembled as in Fig. 7.2(b): the same modules B1, B2, B3, chained in the
/// order B2, B3, B1 given by the path matrix of Eq. 7.4.
pub fn mrr1_reconfigured() -> Robot {
    let mut robot = mrr1();
    robot.name = "MRR-1 reconfigured".into();
    robot.reconfiguration = Some(
        PathMatrix::new(vec![vec![1, 0, 0], vec![1, 1, 1], vec![1, 0, 1]], 3).expect("Eq. 7.4 is a chain"),
    );
    robot
}

/// A six-joint industrial-size arm (about 1.3 m reach, KUKA-like layout) in the
/// six-parameter model: 36 error parameters; the [`default_target`].
pub fn arm6() -> Robot {
    use JointType::Revolute;
    Robot {
        name: "arm6".into(),
        base: Base {
            position: Vector3::zeros(),
            orientation: Vector3::zeros(),
        },
        modules: vec![
            module(
                Revolute,
                [0.15, 0.0, 0.40],
                [0.0, 0.0, 0.0],
                vec![degrees(-170.0, 170.0)],
            ),
            module(
                Revolute,
                [0.60, 0.0, 0.0],
                [90.0, 0.0, 0.0],
                vec![degrees(-140.0, 40.0)],
            ),
            module(
                Revolute,
                [0.12, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                vec![degrees(-60.0, 160.0)],
            ),
            module(
                Revolute,
                [0.0, 0.0, 0.62],
                [0.0, 90.0, 0.0],
                vec![degrees(-180.0, 180.0)],
            ),
            module(
                Revolute,
                [0.0, 0.0, 0.0],
                [0.0, -90.0, 0.0],
                vec![degrees(-120.0, 120.0)],
            ),
            module(
                Revolute,
                [0.0, 0.0, 0.10],
                [0.0, 90.0, 0.0],
                vec![degrees(-180.0, 180.0)],
            ),
        ],
        target: Some(default_target()),
        reconfiguration: None,
        calibration: None,
    }
}

/// The assumed geometric errors of Table 6.3 (m, rad) for MRR-1's three modules.
pub fn table_6_3_errors() -> ModelErrors {
    ModelErrors {
        base: [0.0; 6],
        modules: vec![
            [-1.2977e-3, -4.9968e-3, 3.76e-4, -8.6303e-4, 3.4394e-3, 3.5727e-3],
            [3.5675e-3, -1.129e-4, 9.8188e-4, 5.2392e-4, -5.6013e-4, 2.1774e-3],
            [-1.7649e-3, 6.5496e-3, -4.0919e-4, 3.4179e-4, 3.2003e-3, 1.7784e-4],
        ],
        compliance: vec![0.0; 3],
    }
}
