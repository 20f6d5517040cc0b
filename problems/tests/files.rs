//! File formats round-trip: a robot written as TOML reads back with the same forward
//! kinematics, and measurement CSVs of every kind read back to the same numbers.

use mrrcal_problems::builtin;
use mrrcal_problems::io::{measurements_csv, robot_toml};
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::measurement::{MeasurementKind, Observation};
use mrrcal_problems::robot::{CalibrationInfo, Target};
use mrrcal_problems::simulate::{random_joint_values, simulate, Noise, SimulationSpec};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn with_target(mut robot: mrrcal_problems::robot::Robot) -> mrrcal_problems::robot::Robot {
    robot.target = Some(Target {
        points: [
            Vector3::new(0.05, 0.0, 0.0),
            Vector3::new(0.0, 0.05, 0.0),
            Vector3::new(0.0, 0.0, 0.05),
        ],
    });
    robot
}

#[test]
fn a_calibrated_robot_round_trips_through_toml() {
    for nominal in [builtin::mrr1(), builtin::mrr1_reconfigured(), builtin::arm6()] {
        let errors = if nominal.modules.len() == 3 {
            builtin::table_6_3_errors()
        } else {
            mrrcal_problems::params::ModelErrors::zero(nominal.modules.len())
        };
        let mut robot = with_target(errors.apply(&nominal));
        robot.base.orientation = Vector3::new(0.1, -0.2, 0.3);
        robot.calibration = Some(CalibrationInfo {
            solver: "lm".into(),
            identified: [("m1.dx".to_string(), -1.2977e-3)].into_iter().collect(),
            statistics: [("final_cost".to_string(), 1.5e-30)].into_iter().collect(),
            date: "2026-12-13".into(),
            dataset: "data.csv".into(),
            version: "0.1.0".into(),
            frame: None,
        });
        let text = robot_toml::write(&robot);
        let back = robot_toml::parse(&text, "written.toml").unwrap();
        assert_eq!(back.calibration, robot.calibration);
        assert_eq!(back.target, robot.target);
        assert_eq!(back.reconfiguration, robot.reconfiguration);
        assert_eq!(back.chain_order(), robot.chain_order());
        let (a, b) = (Chain::new(&robot), Chain::new(&back));
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..20 {
            let q = random_joint_values(&robot, &mut rng);
            let (pa, pb) = (a.tip(&q), b.tip(&q));
            assert!((pa.position - pb.position).norm() < 1e-12);
            assert!((pa.rotation - pb.rotation).norm() < 1e-12);
        }
    }
}

#[test]
fn measurement_files_of_every_kind_round_trip() {
    let robot = with_target(builtin::mrr1());
    for kind in [
        MeasurementKind::Position,
        MeasurementKind::Pose,
        MeasurementKind::ThreePoint,
        MeasurementKind::Distance,
    ] {
        let spec = SimulationSpec {
            kind,
            poses: 7,
            validation_poses: 0,
            error_sigma: 0.003,
            base_errors: false,
            noise: Noise {
                position: 1e-5,
                rotation: 1e-5,
            },
            seed: 2,
        };
        let data = simulate(&robot, None, &spec).unwrap().data;
        let text = measurements_csv::write(&data, &robot);
        let back = measurements_csv::parse(&text, "data.csv", &robot).unwrap();
        assert_eq!(back.kind, kind);
        assert_eq!(back.measurements.len(), 7);
        for (m, b) in data.measurements.iter().zip(&back.measurements) {
            // Joint angles go through degrees: equal to rounding.
            for (x, y) in m.q.iter().zip(&b.q) {
                assert!((x - y).abs() < 1e-14);
            }
            match (&m.observation, &b.observation) {
                (
                    Observation::Distance {
                        distance: d1,
                        q_b: q1,
                    },
                    Observation::Distance {
                        distance: d2,
                        q_b: q2,
                    },
                ) => {
                    assert_eq!(d1, d2);
                    assert!(q1.iter().zip(q2).all(|(x, y)| (x - y).abs() < 1e-14));
                }
                (a, b) => assert_eq!(a, b, "{kind:?}: coordinates are written exactly"),
            }
        }
    }
}
