//! Property tests of the invariants every pose must keep: rotations stay proper
//! orthogonal (RᵀR = I, det R = 1) through the PRY map, every joint type and the whole
//! chain, and the thesis's Eq. 3.21 inverse recovers PRY angles on its half range.

use mrrcal_problems::builtin;
use mrrcal_problems::kinematics::Chain;
use mrrcal_problems::rotation::{
    exp_so3, log_so3, orthogonality_loss, pry_from_matrix, pry_matrix, PryInverse,
};
use nalgebra::Vector3;
use proptest::prelude::*;

fn angle() -> impl Strategy<Value = f64> {
    -std::f64::consts::PI..std::f64::consts::PI
}

proptest! {
    #[test]
    fn pry_matrices_are_rotations(x in angle(), y in angle(), z in angle()) {
        let r = pry_matrix(&Vector3::new(x, y, z));
        prop_assert!(orthogonality_loss(&r) < 1e-14);
        prop_assert!((r.determinant() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn eq_3_21_recovers_angles_with_theta_y_inside_the_half_range(
        x in angle(), y in -1.5f64..1.5, z in angle()
    ) {
        let t = Vector3::new(x, y, z);
        let back = pry_from_matrix(&pry_matrix(&t), PryInverse::Atan2PositiveRoot);
        prop_assert!((back - t).norm() < 1e-9, "{t} -> {back}");
    }

    #[test]
    fn log_inverts_exp_below_pi(v in prop::array::uniform3(-1.8f64..1.8)) {
        let v = Vector3::from(v);
        prop_assert!((log_so3(&exp_so3(&v)) - v).norm() < 1e-9);
    }

    #[test]
    fn chain_tips_are_rotations_for_every_built_in_robot(q in prop::collection::vec(-3.0f64..3.0, 6)) {
        for robot in [builtin::mrr1(), builtin::mrr1_reconfigured(), builtin::arm6()] {
            let k = robot.num_joint_variables();
            let tip = Chain::new(&robot).tip(&q[..k]);
            prop_assert!(orthogonality_loss(&tip.rotation) < 1e-13);
            prop_assert!((tip.rotation.determinant() - 1.0).abs() < 1e-13);
            prop_assert!(tip.position.iter().all(|v| v.is_finite()));
        }
    }
}
