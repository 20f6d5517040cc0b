//! Closed-form registration (issue 11 §2) against injected truth: a measurement frame X,
//! a tool point or tool frame, recovered from noise-free data to 1e-9 and from noisy
//! data to the order of the noise; the registered robot's FK reproduces the
//! registration's prediction; degenerate geometry gives errors, never panics or NaN.

use mrrcal_problems::builtin;
use mrrcal_problems::joint::JointType;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::registration::{
    apply_tool_frame, apply_tool_point, apply_world, flange_poses, register_points, register_poses,
    similarity_scale, units_hint, RegistrationError, Transform,
};
use mrrcal_problems::robot::{Module, Robot};
use mrrcal_problems::rotation::{exp_so3, rot_x, rot_y, rot_z, rotation_angle};
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    let angle = rng.random_range(0.0..std::f64::consts::PI);
    exp_so3(&(random_unit(rng) * angle))
}

fn random_transform(rng: &mut ChaCha8Rng, reach: f64) -> Transform {
    (
        random_rotation(rng),
        random_unit(rng) * rng.random_range(0.0..reach),
    )
}

/// arm6 with a trailing fixed tool module (a nominal tool with an orientation).
fn arm6_with_tool() -> Robot {
    let mut robot = builtin::arm6();
    robot.modules.push(Module {
        joint: JointType::Fixed,
        body: Vector3::new(0.03, -0.02, 0.12),
        pry: Vector3::new(10f64.to_radians(), (-20f64).to_radians(), 35f64.to_radians()),
        ..Default::default()
    });
    robot
}

fn random_postures(robot: &Robot, n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let limits = robot.variable_limits();
    (0..n)
        .map(|_| limits.iter().map(|[lo, hi]| rng.random_range(*lo..*hi)).collect())
        .collect()
}

fn apply(x: &Transform, p: &Vector3<f64>) -> Vector3<f64> {
    x.0 * p + x.1
}

fn compose(a: &Transform, b: &Transform) -> Transform {
    (a.0 * b.0, a.0 * b.1 + a.1)
}

/// Position of the tool point t of flange pose f, seen through X.
fn point_of(x: &Transform, f: &Transform, t: &Vector3<f64>) -> Vector3<f64> {
    apply(x, &apply(f, t))
}

fn assert_transform_close(got: &Transform, want: &Transform, tolerance: f64, what: &str) {
    let angle = rotation_angle(&(got.0 * want.0.transpose()));
    let distance = (got.1 - want.1).norm();
    assert!(
        angle < tolerance && distance < tolerance,
        "{what}: rotation off by {angle:e} rad, translation by {distance:e} m"
    );
}

/// Positions of tool point t through X at random postures of `robot`, with isotropic
/// noise σ per coordinate.
fn point_data(
    robot: &Robot,
    x: &Transform,
    t: &Vector3<f64>,
    n: usize,
    sigma: f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<Vec<f64>>, Vec<Transform>, Vec<Vector3<f64>>) {
    let q = random_postures(robot, n, rng);
    let flange = flange_poses(robot, &q);
    let noise = Normal::new(0.0, sigma.max(1e-300)).unwrap();
    let measured = flange
        .iter()
        .map(|f| {
            let e = Vector3::from_fn(|_, _| if sigma > 0.0 { noise.sample(rng) } else { 0.0 });
            point_of(x, f, t) + e
        })
        .collect();
    (q, flange, measured)
}

fn sum_of_squares(flange: &[Transform], measured: &[Vector3<f64>], x: &Transform, t: &Vector3<f64>) -> f64 {
    flange
        .iter()
        .zip(measured)
        .map(|(f, m)| (point_of(x, f, t) - m).norm_squared())
        .sum()
}

#[test]
fn points_with_a_known_tool_recover_the_frame_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let robot = builtin::arm6();
    for _ in 0..10 {
        let x = random_transform(&mut rng, 3.0);
        let t = random_unit(&mut rng) * 0.15;
        let (_, flange, measured) = point_data(&robot, &x, &t, 12, 0.0, &mut rng);
        let fit = register_points(&flange, &measured, Some(t)).unwrap();
        assert_transform_close(&fit.world, &x, 1e-9, "frame");
        assert_eq!(fit.tool, t);
        assert_eq!(fit.iterations, 0);
        assert!(fit.rms < 1e-9, "rms {}", fit.rms);
    }
}

#[test]
fn points_with_an_unknown_tool_recover_frame_and_tool_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let robot = builtin::arm6();
    for trial in 0..10 {
        let x = random_transform(&mut rng, 3.0);
        let t = random_unit(&mut rng) * rng.random_range(0.0..0.3);
        // 4 points: 12 equations for the 9 unknowns (3 would allow several solutions).
        let n = [4, 5, 8, 30, 200][trial % 5];
        let (_, flange, measured) = point_data(&robot, &x, &t, n, 0.0, &mut rng);
        let fit = register_points(&flange, &measured, None).unwrap();
        assert_transform_close(&fit.world, &x, 1e-9, "frame");
        assert!((fit.tool - t).norm() < 1e-9, "tool {} vs {}", fit.tool, t);
        assert!(fit.rms < 1e-9, "rms {}", fit.rms);
        // From 5 points on (10 pairs for the 9 unknowns of the distance system) the
        // closed-form start is exact; with 4 the rounds start from t = 0.
        if n >= 5 {
            assert!(
                fit.iterations <= 1,
                "{} rounds after the closed form",
                fit.iterations
            );
        } else {
            assert!((1..100).contains(&fit.iterations));
        }
    }
}

/// With noise the result is the least-squares optimum (no direction of the nine
/// unknowns lowers the sum of squares, checked by finite differences), its errors are
/// of the order of σ, and its RMS is σ·√3 corrected for the 9 fitted unknowns.
#[test]
fn points_with_noise_reach_the_least_squares_optimum_within_the_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let robot = builtin::arm6();
    let sigma = 5e-5;
    let n = 60;
    for _ in 0..5 {
        let x = random_transform(&mut rng, 3.0);
        let t = random_unit(&mut rng) * 0.2;
        let (_, flange, measured) = point_data(&robot, &x, &t, n, sigma, &mut rng);
        let fit = register_points(&flange, &measured, None).unwrap();
        assert!(fit.iterations < 100, "did not converge in 100 rounds");
        assert_transform_close(&fit.world, &x, 10.0 * sigma, "frame");
        assert!(
            (fit.tool - t).norm() < 10.0 * sigma,
            "tool off by {:e}",
            (fit.tool - t).norm()
        );
        let expected = sigma * (3.0 * (3.0 * n as f64 - 9.0) / (3.0 * n as f64)).sqrt();
        assert!(
            (fit.rms / expected - 1.0).abs() < 0.3,
            "rms {} vs {}",
            fit.rms,
            expected
        );

        let cost = sum_of_squares(&flange, &measured, &fit.world, &fit.tool);
        let h = 1e-6;
        for k in 0..9 {
            for sign in [-1.0, 1.0] {
                let mut d = Vector3::zeros();
                d[k % 3] = sign * h;
                let (mut world, mut tool) = (fit.world, fit.tool);
                match k / 3 {
                    0 => world.0 = exp_so3(&d) * world.0,
                    1 => world.1 += d,
                    _ => tool += d,
                }
                let moved = sum_of_squares(&flange, &measured, &world, &tool);
                assert!(
                    moved >= cost - 1e-18,
                    "direction {k}, sign {sign}: {moved:e} < {cost:e}"
                );
            }
        }
    }
}

/// Writes the registration into the robot and checks its FK against the registration's
/// own prediction and the measurements.
fn check_applied_point_registration(robot: &Robot, q: &[Vec<f64>], measured: &[Vector3<f64>]) -> Robot {
    let flange = flange_poses(robot, q);
    let fit = register_points(&flange, measured, None).unwrap();
    let registered = apply_tool_point(&apply_world(robot, &fit.world), &fit.tool).unwrap();
    let chain = Chain::new(&registered);
    for ((q, f), m) in q.iter().zip(&flange).zip(measured) {
        let tip = chain.tip(q);
        let predicted = point_of(&fit.world, f, &fit.tool);
        assert!(
            (tip.position - predicted).norm() < 1e-9,
            "FK {} vs {}",
            tip.position,
            predicted
        );
        assert!((tip.position - m).norm() < 1e-9);
    }
    registered
}

#[test]
fn a_y_up_world_like_optitrack_is_registered_and_applied() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let robot = arm6_with_tool();
    // Robot z → world +y: Rx(−90°) maps ẑ to ŷ.
    let x = (
        rot_x(-std::f64::consts::FRAC_PI_2) * rot_z(0.7),
        Vector3::new(1.2, 0.9, -2.5),
    );
    assert!((x.0 * Vector3::z() - Vector3::y()).norm() < 1e-15);
    let t = Vector3::new(0.01, 0.02, 0.05);
    let (q, _, measured) = point_data(&robot, &x, &t, 20, 0.0, &mut rng);
    let registered = check_applied_point_registration(&robot, &q, &measured);
    let base = Chain::new(&registered).base_rotation;
    assert!((base * Vector3::z() - Vector3::y()).norm() < 1e-9);
}

#[test]
fn a_z_down_world_like_vicon_is_registered_and_applied() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let robot = arm6_with_tool();
    let x = (
        rot_x(std::f64::consts::PI) * rot_z(-2.0),
        Vector3::new(-0.4, 3.0, 1.5),
    );
    let t = Vector3::new(-0.03, 0.0, 0.08);
    let (q, _, measured) = point_data(&robot, &x, &t, 15, 0.0, &mut rng);
    let registered = check_applied_point_registration(&robot, &q, &measured);
    let base = Chain::new(&registered).base_rotation;
    assert!((base * Vector3::z() + Vector3::z()).norm() < 1e-9);
}

/// A world whose base PRY angles land at (or next to) θy = ±90°, where the PRY
/// inverse is not unique: the base written back still gives R_x R₀ to round-off, and
/// a tool module turned there still gives F·Y.
#[test]
fn a_world_at_the_pry_singularity_is_applied_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let robot = arm6_with_tool();
    let half = std::f64::consts::FRAC_PI_2;
    for roll in [half, -half, half - 1e-9, -half + 1e-7] {
        let x = (
            rot_x(0.3) * rot_y(roll) * rot_z(-1.1),
            Vector3::new(0.5, -0.2, 0.1),
        );
        let registered = apply_world(&robot, &x);
        let (before, after) = (Chain::new(&robot), Chain::new(&registered));
        for q in random_postures(&robot, 10, &mut rng) {
            let (a, b) = (before.tip(&q), after.tip(&q));
            let want = compose(&x, &(a.rotation, a.position));
            assert_transform_close(&(b.rotation, b.position), &want, 1e-9, "apply_world");
        }
        // The same for the tool module: a tool frame that puts its PRY at θy = ±90°.
        let tool = robot.modules.last().unwrap();
        let static_rotation = rot_x(tool.pry.x) * rot_y(tool.pry.y) * rot_z(tool.pry.z);
        let y = (static_rotation.transpose() * x.0, Vector3::new(0.01, 0.02, -0.03));
        let registered = apply_tool_frame(&robot, &y).unwrap();
        let after = Chain::new(&registered);
        for q in random_postures(&robot, 10, &mut rng) {
            let (a, b) = (before.tip(&q), after.tip(&q));
            let want = compose(&(a.rotation, a.position), &y);
            assert_transform_close(&(b.rotation, b.position), &want, 1e-9, "apply_tool_frame");
        }
    }
}

/// Pose data M_i = X·F_i·Y on a robot with a tool module: X and Y recovered exactly,
/// and the robot with both applied (base and tool module) reproduces every M_i — the
/// check of `b_s' = R_yᵀ(b_s + t_y)`, `R_s' = R_s R_y`.
#[test]
fn poses_with_an_unknown_tool_recover_frame_and_tool_exactly_and_apply() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let robot = arm6_with_tool();
    for n in [3, 5, 40] {
        let x = random_transform(&mut rng, 3.0);
        let y = random_transform(&mut rng, 0.2);
        let q = random_postures(&robot, n, &mut rng);
        let flange = flange_poses(&robot, &q);
        let measured: Vec<Transform> = flange.iter().map(|f| compose(&compose(&x, f), &y)).collect();
        let fit = register_poses(&flange, &measured, None).unwrap();
        assert_transform_close(&fit.world, &x, 1e-9, "frame");
        assert_transform_close(&fit.tool, &y, 1e-9, "tool");
        assert!(fit.rms_position < 1e-9 && fit.rms_orientation < 1e-9);

        let registered = apply_tool_frame(&apply_world(&robot, &fit.world), &fit.tool).unwrap();
        let chain = Chain::new(&registered);
        for (q, m) in q.iter().zip(&measured) {
            let tip = chain.tip(q);
            assert_transform_close(
                &(tip.rotation, tip.position),
                m,
                1e-9,
                "FK of the registered robot",
            );
        }
    }
}

#[test]
fn poses_with_a_known_tool_recover_the_frame_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let robot = builtin::arm6();
    for n in [1, 2, 10] {
        let x = random_transform(&mut rng, 3.0);
        let y = random_transform(&mut rng, 0.2);
        let flange = flange_poses(&robot, &random_postures(&robot, n, &mut rng));
        let measured: Vec<Transform> = flange.iter().map(|f| compose(&compose(&x, f), &y)).collect();
        let fit = register_poses(&flange, &measured, Some(y)).unwrap();
        assert_transform_close(&fit.world, &x, 1e-9, "frame");
        assert_eq!(fit.tool, y);
    }
}

#[test]
fn poses_with_noise_are_recovered_to_the_order_of_the_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let robot = builtin::arm6();
    let (sigma_pos, sigma_rot) = (1e-4, 1e-4);
    let n = 50;
    let noise = Normal::new(0.0, 1.0).unwrap();
    for _ in 0..5 {
        let x = random_transform(&mut rng, 3.0);
        let y = random_transform(&mut rng, 0.2);
        let flange = flange_poses(&robot, &random_postures(&robot, n, &mut rng));
        let measured: Vec<Transform> = flange
            .iter()
            .map(|f| {
                let (r, p) = compose(&compose(&x, f), &y);
                let dr = Vector3::from_fn(|_, _| noise.sample(&mut rng)) * sigma_rot;
                let dp = Vector3::from_fn(|_, _| noise.sample(&mut rng)) * sigma_pos;
                (exp_so3(&dr) * r, p + dp)
            })
            .collect();
        let fit = register_poses(&flange, &measured, None).unwrap();
        // Rotations of X and Y: averaged over n poses; translations: lever arms of
        // about a metre turn σ_rot into position errors of σ_rot·1 m.
        assert_transform_close(&fit.world, &x, 10.0 * sigma_pos, "frame");
        assert_transform_close(&fit.tool, &y, 10.0 * sigma_pos, "tool");
        assert!(fit.rms_position < 3.0 * sigma_pos * 3f64.sqrt());
        assert!((fit.rms_orientation / (sigma_rot * 3f64.sqrt()) - 1.0).abs() < 0.3);

        let known = register_poses(&flange, &measured, Some(y)).unwrap();
        assert_transform_close(&known.world, &x, 10.0 * sigma_pos, "frame, known tool");
    }
}

#[test]
fn millimetre_measurements_are_detected_by_the_similarity_scale() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let robot = builtin::arm6();
    let x = random_transform(&mut rng, 3.0);
    let t = Vector3::new(0.0, 0.0, 0.1);
    let q = random_postures(&robot, 30, &mut rng);
    let model: Vec<Vector3<f64>> = flange_poses(&robot, &q).iter().map(|f| apply(f, &t)).collect();
    for (factor, word) in [(1000.0, "mm"), (0.001, "look like m:")] {
        let measured: Vec<Vector3<f64>> = model.iter().map(|a| apply(&x, a) * factor).collect();
        let scale = similarity_scale(&model, &measured).unwrap();
        assert!((scale / factor - 1.0).abs() < 1e-9, "scale {scale}");
        assert!(units_hint(scale).unwrap().contains(word));
    }
    let same: Vec<Vector3<f64>> = model.iter().map(|a| apply(&x, a)).collect();
    let scale = similarity_scale(&model, &same).unwrap();
    assert!((scale - 1.0).abs() < 1e-9);
    assert_eq!(units_hint(scale), None);
    // A mirrored data set still has a positive scale (the reflection guard).
    let mirrored: Vec<Vector3<f64>> = same
        .iter()
        .map(|p| Vector3::new(-p.x, p.y, p.z) * 1000.0)
        .collect();
    let scale = similarity_scale(&model, &mirrored).unwrap();
    assert!(scale > 0.0 && scale < 1000.0);
    // Within a factor 3 only.
    assert!(units_hint(340.0).is_some() && units_hint(2900.0).is_some());
    assert!(units_hint(330.0).is_none() && units_hint(3100.0).is_none());
    assert!(units_hint(0.0029).is_some() && units_hint(0.0031).is_none());
    assert!(units_hint(f64::NAN).is_none() && units_hint(-1000.0).is_none());
}

#[test]
fn degenerate_geometry_gives_errors_that_say_why() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let identity = |p: [f64; 3]| (Matrix3::identity(), Vector3::from(p));
    let line: Vec<Transform> = (0..5)
        .map(|i| identity([i as f64 * 0.1, 0.2 * i as f64, 0.0]))
        .collect();
    let line_measured: Vec<Vector3<f64>> = line.iter().map(|f| f.1).collect();
    assert_eq!(
        register_points(&line, &line_measured, Some(Vector3::zeros())),
        Err(RegistrationError::Collinear)
    );
    // Same flange orientation everywhere and an unknown tool.
    let plane: Vec<Transform> = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        .map(identity)
        .to_vec();
    let plane_measured: Vec<Vector3<f64>> = plane.iter().map(|f| f.1).collect();
    assert_eq!(
        register_points(&plane, &plane_measured, None),
        Err(RegistrationError::SameOrientation)
    );
    assert_eq!(
        register_points(&plane[..2], &plane_measured[..2], Some(Vector3::zeros())),
        Err(RegistrationError::TooFew { needed: 3, got: 2 })
    );
    assert_eq!(
        register_points(&plane, &plane_measured[..3], None),
        Err(RegistrationError::LengthMismatch {
            flange: 4,
            measured: 3
        })
    );
    for value in [f64::NAN, f64::INFINITY, 1e31] {
        let mut bad = plane_measured.clone();
        bad[2].y = value;
        assert_eq!(
            register_points(&plane, &bad, Some(Vector3::zeros())),
            Err(RegistrationError::NonFinite {
                what: "measurement",
                index: 2
            })
        );
    }

    // MRR-1 turns about the base z only (R, R, P): the tool point along the flange's
    // z (base z through Ry(180°)) is not identifiable, from points or from poses.
    let robot = builtin::mrr1();
    let q = random_postures(&robot, 10, &mut rng);
    let flange = flange_poses(&robot, &q);
    let measured: Vec<Vector3<f64>> = flange.iter().map(|f| f.1).collect();
    let error = register_points(&flange, &measured, None).unwrap_err();
    let RegistrationError::OneAxis { axis } = error.clone() else {
        panic!("{error}")
    };
    assert!((axis[2].abs() - 1.0).abs() < 1e-9, "{axis:?}");
    assert!(error.to_string().contains("one axis"));
    let poses: Vec<Transform> = flange.clone();
    assert!(matches!(
        register_poses(&flange, &poses, None),
        Err(RegistrationError::OneAxis { .. })
    ));
    // With the tool known, the same data register fine.
    assert!(
        register_points(&flange, &measured, Some(Vector3::zeros()))
            .unwrap()
            .rms
            < 1e-12
    );

    assert_eq!(
        similarity_scale(&[Vector3::x(); 4], &[Vector3::y(); 4]),
        Err(RegistrationError::NoSpread)
    );
    // Every message is one sentence on one line.
    for e in [
        RegistrationError::Collinear,
        RegistrationError::SameOrientation,
        error,
        RegistrationError::NoModules,
    ] {
        let text = e.to_string();
        assert!(!text.contains('\n') && !text.ends_with('.'), "{text}");
    }
}

#[test]
fn a_tool_frame_needs_a_fixed_last_module() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let y = random_transform(&mut rng, 0.1);
    assert_eq!(
        apply_tool_frame(&builtin::arm6(), &y),
        Err(RegistrationError::NoToolModule { joint: "revolute" })
    );
    let mut empty = builtin::arm6();
    empty.modules.clear();
    assert_eq!(apply_tool_point(&empty, &y.1), Err(RegistrationError::NoModules));
    // A tool point goes on any last module: MRR-1's prismatic one, in chain order
    // (the reconfigured MRR-1 ends with module B1).
    for robot in [builtin::mrr1(), builtin::mrr1_reconfigured()] {
        let moved = apply_tool_point(&robot, &y.1).unwrap();
        let (before, after) = (Chain::new(&robot), Chain::new(&moved));
        for q in random_postures(&robot, 5, &mut rng) {
            let (a, b) = (before.tip(&q), after.tip(&q));
            assert!((b.position - (a.position + a.rotation * y.1)).norm() < 1e-12);
            assert!((b.rotation - a.rotation).norm() < 1e-15);
        }
    }
}

fn transform_strategy() -> impl Strategy<Value = Transform> {
    (
        prop::array::uniform3(-4.0f64..4.0),
        prop::array::uniform3(prop_oneof![Just(0.0), Just(1.0), -2.0f64..2.0, -1e29f64..1e29]),
    )
        .prop_map(|(phi, p)| (exp_so3(&Vector3::from(phi)), Vector3::from(p)))
}

proptest! {
    /// Arbitrary small inputs — repeated points, identical orientations, one or two
    /// measurements, coordinates up to 1e29 — give a finite result or an error, never a
    /// panic or NaN.
    #[test]
    fn arbitrary_inputs_never_panic_or_give_nan(
        flange in prop::collection::vec(transform_strategy(), 0..6),
        measured in prop::collection::vec(transform_strategy(), 0..6),
        known in any::<bool>(),
    ) {
        let points: Vec<Vector3<f64>> = measured.iter().map(|m| m.1).collect();
        let tool = known.then(|| Vector3::new(0.0, 0.0, 0.1));
        if let Ok(fit) = register_points(&flange, &points, tool) {
            prop_assert!(fit.rms.is_finite() && fit.tool.iter().all(|v| v.is_finite()));
            prop_assert!(fit.world.0.iter().chain(fit.world.1.iter()).all(|v| v.is_finite()));
        }
        let frame = known.then(|| (Matrix3::identity(), Vector3::new(0.0, 0.0, 0.1)));
        if let Ok(fit) = register_poses(&flange, &measured, frame) {
            prop_assert!(fit.rms_position.is_finite() && fit.rms_orientation.is_finite());
            prop_assert!(fit.tool.0.iter().chain(fit.world.0.iter()).all(|v| v.is_finite()));
        }
        let model: Vec<Vector3<f64>> = flange.iter().map(|f| f.1).collect();
        if let Ok(scale) = similarity_scale(&model, &points) {
            prop_assert!(scale.is_finite() && scale >= 0.0);
        }
    }
}
