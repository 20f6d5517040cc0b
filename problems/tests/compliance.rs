//! Joint compliance under gravity (docs/model.md): the gravity loads against an
//! independent static recursive Newton–Euler, the analytic Jacobian with compliances
//! free against central differences (every joint type, every measurement kind), the
//! parameter names and the robot TOML keys.

use mrrcal_problems::calibration::{CalibrationProblem, Weights};
use mrrcal_problems::gravity::{gravity_torques, Gravity};
use mrrcal_problems::io::robot_toml;
use mrrcal_problems::joint::JointType;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::MeasurementKind;
use mrrcal_problems::params::{ParameterLayout, ParameterSpace};
use mrrcal_problems::robot::{Base, Inertial, Module, Robot, Target};
use mrrcal_problems::rotation::pry_matrix;
use mrrcal_problems::simulate::{simulate_compliant, ComplianceSpec, Noise, SimulationSpec};
use mrrcal_solvers::problem::{finite_difference_jacobian, Jacobian, Residuals, Vector};
use nalgebra::{Matrix3, Vector3};

fn module(joint: JointType, body: [f64; 3], pry_deg: [f64; 3], mass: Option<(f64, [f64; 3])>) -> Module {
    Module {
        joint,
        body: Vector3::from(body),
        pry: Vector3::from(pry_deg.map(f64::to_radians)),
        limits: Module::default_limits(joint),
        inertial: mass.map(|(mass, com)| Inertial {
            mass,
            com: Vector3::from(com),
        }),
        ..Default::default()
    }
}

fn robot(name: &str, modules: Vec<Module>) -> Robot {
    Robot {
        name: name.into(),
        base: Base {
            position: Vector3::new(0.1, -0.2, 0.5),
            orientation: Vector3::new(0.2, -0.15, 0.4),
        },
        modules,
        target: Some(Target {
            points: [
                Vector3::new(0.05, 0.0, 0.0),
                Vector3::new(0.0, 0.05, 0.0),
                Vector3::new(0.0, 0.0, 0.05),
            ],
        }),
        reconfiguration: None,
        calibration: None,
    }
}

/// A small arm with offsets and tilted axes: revolute, prismatic, revolute, revolute.
fn small_arm() -> Robot {
    robot(
        "small arm",
        vec![
            module(
                JointType::Revolute,
                [0.05, 0.02, 0.3],
                [10.0, -5.0, 20.0],
                Some((3.0, [0.01, 0.02, 0.15])),
            ),
            module(
                JointType::Prismatic,
                [0.1, -0.03, 0.05],
                [80.0, 15.0, -30.0],
                Some((1.5, [0.02, -0.01, 0.04])),
            ),
            module(
                JointType::Revolute,
                [0.25, 0.0, 0.02],
                [-70.0, 30.0, 5.0],
                Some((2.2, [0.12, 0.01, -0.02])),
            ),
            module(
                JointType::Revolute,
                [0.0, 0.04, 0.12],
                [35.0, -60.0, 45.0],
                Some((0.8, [0.0, 0.03, 0.06])),
            ),
        ],
    )
}

/// The static case of the recursive Newton–Euler equations (backward recursion of the
/// force and moment each joint transmits), on frames from the plain Table 3.3 product:
/// f_i = f_{i+1} − m_i g, n_i = n_{i+1} + (o_{i+1} − o_i) × f_{i+1} − (c_i − o_i) × m_i g
/// about the joint origins o_i; the joint holds z·n_i (revolute) or z·f_i (prismatic),
/// so gravity loads it by the opposite.
fn newton_euler(robot: &Robot, q: &[f64], gravity: &Gravity) -> Vec<f64> {
    let offsets = robot.joint_offsets();
    let mut rotation: Matrix3<f64> = pry_matrix(&robot.base.orientation);
    let mut position = robot.base.position;
    // (joint origin, axis, centre of mass, mass, joint) per module.
    let mut frames = Vec::new();
    for (i, m) in robot.modules.iter().enumerate() {
        let n = m.joint.variables().len();
        let (rm, bm) = m.joint.motion(&q[offsets[i]..offsets[i] + n]);
        let origin = position;
        rotation = rotation * pry_matrix(&m.pry) * rm;
        let (mass, com) = m.inertial.map_or((0.0, Vector3::zeros()), |i| (i.mass, i.com));
        frames.push((
            origin,
            rotation.column(2).into_owned(),
            origin + rotation * (bm + com),
            mass,
            m.joint,
        ));
        position += rotation * (m.body + bm);
    }
    let g = gravity.vector;
    let (mut f, mut n, mut o_next) = match gravity.payload {
        Some(p) => {
            let c = position + rotation * p.com;
            (-p.mass * g, -(c - position).cross(&(p.mass * g)), position)
        }
        None => (Vector3::zeros(), Vector3::zeros(), position),
    };
    let mut out = vec![0.0; q.len()];
    for (i, (o, z, c, mass, joint)) in frames.into_iter().enumerate().rev() {
        n = n + (o_next - o).cross(&f) - (c - o).cross(&(mass * g));
        f -= mass * g;
        o_next = o;
        match joint {
            JointType::Revolute => out[offsets[i]] = -z.dot(&n),
            JointType::Prismatic => out[offsets[i]] = -z.dot(&f),
            _ => {}
        }
    }
    out
}

#[test]
fn gravity_torques_are_those_of_a_static_newton_euler_recursion() {
    let arm = small_arm();
    let gravities = [
        Gravity::default(),
        Gravity {
            vector: Vector3::new(1.2, -3.0, -9.0),
            payload: Some(Inertial {
                mass: 0.7,
                com: Vector3::new(0.03, -0.02, 0.08),
            }),
        },
    ];
    let chain = Chain::new(&arm);
    for gravity in &gravities {
        for s in 0..5 {
            let q: Vec<f64> = (0..4).map(|k| 0.9 * ((s * 4 + k) as f64 * 1.3).sin()).collect();
            let ours = gravity_torques(&chain, &q, gravity);
            let theirs = newton_euler(&arm, &q, gravity);
            let scale = theirs.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            assert!(scale > 1.0, "loads of a few N·m: {theirs:?}");
            for (a, b) in ours.iter().zip(&theirs) {
                assert!((a - b).abs() <= 1e-12 * scale, "{ours:?} vs {theirs:?}");
            }
        }
    }
}

/// Every joint type, masses on most modules, a non-zero compliance on two joints.
fn every_joint_robot() -> Robot {
    let mut r = robot(
        "every joint",
        vec![
            module(
                JointType::Revolute,
                [0.3, 0.05, 0.1],
                [5.0, -10.0, 15.0],
                Some((2.0, [0.1, 0.0, 0.05])),
            ),
            module(
                JointType::Cylindrical,
                [0.2, 0.0, 0.05],
                [90.0, 0.0, 0.0],
                Some((1.0, [0.05, 0.0, 0.0])),
            ),
            module(
                JointType::Prismatic,
                [0.05, 0.0, 0.1],
                [0.0, 120.0, 0.0],
                Some((1.2, [0.0, 0.02, 0.03])),
            ),
            module(JointType::Universal, [0.0, 0.25, 0.0], [0.0, 45.0, -30.0], None),
            module(
                JointType::Revolute,
                [0.1, 0.0, 0.2],
                [-30.0, 20.0, 10.0],
                Some((0.9, [0.05, 0.01, 0.0])),
            ),
            module(
                JointType::Spherical,
                [0.0, 0.0, 0.15],
                [-20.0, 0.0, 60.0],
                Some((0.4, [0.0, 0.0, 0.05])),
            ),
            module(
                JointType::Fixed,
                [0.02, 0.01, 0.08],
                [0.0, 0.0, 12.0],
                Some((0.3, [0.0, 0.0, 0.02])),
            ),
        ],
    );
    r.modules[0].compliance = 2e-3;
    r.modules[4].compliance = 5e-3;
    r
}

#[test]
fn jacobian_with_free_compliances_matches_central_differences() {
    let robot = every_joint_robot();
    let space = ParameterSpace::of(&robot);
    let compliances = space.compliances();
    assert_eq!(compliances.len(), 3, "revolute, prismatic, revolute");
    let mut free: Vec<usize> = compliances.clone();
    free.extend([0, 4, 7, 11, 20, 29, 40]);
    let layout = ParameterLayout::from_indices(space, free);
    let gravity = Gravity {
        vector: Vector3::new(0.5, 0.0, -9.81),
        payload: Some(Inertial {
            mass: 0.5,
            com: Vector3::new(0.0, 0.02, 0.04),
        }),
    };
    for kind in [
        MeasurementKind::Position,
        MeasurementKind::Pose,
        MeasurementKind::ThreePoint,
        MeasurementKind::Distance,
    ] {
        let spec = SimulationSpec {
            kind,
            poses: 6,
            validation_poses: 0,
            error_sigma: 0.005,
            base_errors: true,
            noise: Noise {
                position: 1e-4,
                rotation: 1e-4,
            },
            seed: 11,
        };
        let truth = ComplianceSpec { sigma: 3e-3, gravity };
        let sim = simulate_compliant(&robot, None, &spec, &truth).unwrap();
        let problem = CalibrationProblem::new(robot.clone(), layout.clone(), sim.data, Weights::default())
            .unwrap()
            .with_gravity(gravity);
        let n = problem.num_params();
        let x = Vector::from_iterator(n, (0..n).map(|i| 0.002 * ((i as f64) * 1.7).sin().abs()));
        let analytic = problem.jacobian(&x).unwrap();
        let numeric = finite_difference_jacobian(&problem, &x, 1e-7).unwrap();
        for k in 0..n {
            let column = analytic.column(k);
            let scale = column.amax().max(1e-3);
            assert!(
                layout.compliance_of(k).is_none() || column.amax() > 1e-2,
                "{kind:?}: compliance column {k} is not trivial"
            );
            let err = (column - numeric.column(k)).amax();
            assert!(
                err < 1e-5 * scale,
                "{kind:?} column {k} ({}): {err}",
                layout.label(k)
            );
        }
    }
}

#[test]
fn compliance_is_a_residual_change_only_where_joints_carry_mass() {
    // No masses: the loads are zero, the compliance columns too.
    let mut bare = small_arm();
    for m in &mut bare.modules {
        m.inertial = None;
    }
    let chain = Chain::new(&bare);
    assert!(
        gravity_torques(&chain, &[0.3, 0.1, -0.4, 0.2], &Gravity::default())
            .iter()
            .all(|t| *t == 0.0)
    );
    // Gravity along a vertical first axis loads that joint with no torque.
    let mut vertical = small_arm();
    vertical.base.orientation = Vector3::zeros();
    vertical.modules[0].pry = Vector3::zeros();
    let t = gravity_torques(
        &Chain::new(&vertical),
        &[0.3, 0.1, -0.4, 0.2],
        &Gravity::default(),
    );
    assert!(t[0].abs() < 1e-12 && t[2].abs() > 0.1, "{t:?}");
}

#[test]
fn compliance_names_patterns_and_toml() {
    let mut arm = small_arm();
    arm.modules[2].names.name = Some("arm_3_joint".into());
    let space = ParameterSpace::of(&arm);
    let all = space.compliances();
    assert_eq!(all, (0..4).map(|m| space.compliance_index(m)).collect::<Vec<_>>());
    assert_eq!(space.name(all[2]), "m3.c");
    assert_eq!(space.alias(all[2]), "arm_3_joint.c");
    assert_eq!(space.group(all[2]), "compliance");
    assert_eq!(space.matching("arm_3_joint.c", &all, "--fix").unwrap(), [all[2]]);
    assert_eq!(space.matching("m3.c", &all, "--fix").unwrap(), [all[2]]);
    assert_eq!(space.matching("*.c", &all, "--fix").unwrap(), all);
    assert_eq!(space.matching("m3.*", &all, "--fix").unwrap(), [all[2]]);
    assert!(space.matching("*.dz", &all, "--fix").is_err());
    assert!(!space.matches("*.c", space.compliance_index(0) - 1));

    arm.modules[1].compliance = 1.5e-4;
    let text = robot_toml::write(&arm);
    assert!(text.contains("compliance = 0.00015"), "{text}");
    assert_eq!(text.matches("compliance").count(), 1, "omitted when 0: {text}");
    let back = robot_toml::parse(&text, "r.toml").unwrap();
    let compliance = |r: &Robot| {
        r.modules
            .iter()
            .map(|m| (m.compliance, m.inertial))
            .collect::<Vec<_>>()
    };
    assert_eq!(compliance(&back), compliance(&arm));
    let negative = text.replace("compliance = 0.00015", "compliance = -1e-3");
    let e = robot_toml::parse(&negative, "r.toml").unwrap_err().to_string();
    assert!(e.contains("r.toml") && e.contains("module[2].compliance"), "{e}");
    let negative_mass = text.replacen("mass = 1.5", "mass = -1.5", 1);
    assert_ne!(negative_mass, text);
    let e = robot_toml::parse(&negative_mass, "r.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("module[2].mass") && e.contains("line"), "{e}");
}
