"""One scorer for every calibrated TIAGo model: held-out position RMS after registration.

A model is a pinocchio model of the URDF; its forward kinematics to `arm_7_link` in
`base_footprint` (the URDF's root) gives the flange pose F(q) = (R_q, p_q). The
measurement world frame X = (R_x, t_x) and the marker's point t in the flange frame
are unknown on a new session (the Vicon base stood elsewhere, the marker body was
redefined), so they are fitted by least squares,

    min over X, t of  sum_i |R_x (R_qi t + p_qi) + t_x - m_i|^2,

with the robot unchanged (Kabsch start with t = 0, alternating linear least
squares for t and Kabsch for X, then Levenberg-Marquardt on all nine unknowns).
The fixed links after arm_7_link (and the marker) are absorbed by t.
"""

import numpy as np
import pandas as pd
import pinocchio as pin
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

JOINTS = ["torso_lift_joint"] + [f"arm_{k}_joint" for k in range(1, 8)]
TIP = "arm_7_link"


def urdf_model(path):
    return pin.buildModelFromUrdf(path)


def figaroh_model(urdf, parameters, level):
    """The URDF with FIGAROH's identified joint parameters applied to the joint
    placements as FIGAROH's forward model (calc_updated_fkm) applies them."""
    from figaroh.calibration.calibration_tools import apply_joint_offset, update_joint_placement
    from figaroh.calibration.parameter import FULL_PARAMTPL, JOINT_OFFSETTPL

    model = pin.buildModelFromUrdf(urdf)
    template = FULL_PARAMTPL if level == "full_params" else JOINT_OFFSETTPL
    for joint in JOINTS:
        j = model.getJointId(joint)
        xyz_rpy = np.zeros(6)
        for key, value in parameters.items():
            if key.endswith("_" + joint):
                for axis, prefix in enumerate(template):
                    if key.startswith(prefix + "_"):
                        xyz_rpy[axis] += value
        if level == "full_params":
            model = update_joint_placement(model, j, xyz_rpy)
        else:
            model = apply_joint_offset(model, j, xyz_rpy)
    return model


def flange_poses(model, q_rows):
    data = model.createData()
    frame = model.getFrameId(TIP)
    poses = []
    for row in q_rows:
        q = pin.neutral(model)
        for name, value in zip(JOINTS, row):
            q[model.joints[model.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(model, data, q)
        m = data.oMf[frame]
        poses.append((m.rotation.copy(), m.translation.copy()))
    return poses


def kabsch(a, b):
    """R, t minimising sum |R a_i + t - b_i|^2."""
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((b - cb).T @ (a - ca))
    d = np.diag([1, 1, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    return r, cb - r @ ca


def register(poses, measured):
    """World frame and tool point on these positions; the residuals (m)."""
    rq = np.array([p[0] for p in poses])
    pq = np.array([p[1] for p in poses])
    t = np.zeros(3)
    for _ in range(50):
        r, _ = kabsch(np.einsum("nij,j->ni", rq, t) + pq, measured)
        # given R_x, t and t_x by linear least squares
        a = np.concatenate([np.einsum("ij,njk->nik", r, rq), np.repeat(np.eye(3)[None], len(rq), 0)], 2)
        b = measured - pq @ r.T
        sol = np.linalg.lstsq(a.reshape(-1, 6), b.reshape(-1), rcond=None)[0]
        t = sol[:3]

    def residual(x):
        rx = Rotation.from_rotvec(x[:3]).as_matrix()
        return ((np.einsum("nij,j->ni", rq, x[6:]) + pq) @ rx.T + x[3:6] - measured).ravel()

    r, tx = kabsch(np.einsum("nij,j->ni", rq, t) + pq, measured)
    x0 = np.concatenate([Rotation.from_matrix(r).as_rotvec(), tx, t])
    fit = least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return fit.fun.reshape(-1, 3)


def score(model, csv):
    """RMS and max position error (m) of `model` on the file, frame and tool re-registered."""
    df = pd.read_csv(csv)
    df = df.dropna(subset=JOINTS + ["x1", "y1", "z1"])
    e = np.linalg.norm(register(flange_poses(model, df[JOINTS].to_numpy()), df[["x1", "y1", "z1"]].to_numpy()), axis=1)
    return {"rms": float(np.sqrt(np.mean(e ** 2))), "max": float(e.max()), "n": len(e)}
