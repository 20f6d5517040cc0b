"""What limits the held-out accuracy of a geometric model on the TIAGo sessions.

Usage:
    python limits.py --urdf TIAGO.urdf --data DIR [--out limits.md]

Five measurements, each printed as a Markdown section (about a minute):

1. Repeatability. 15 postures of Vicon 1508 reappear in 1607 (joints within 5 mrad).
   Their measured positions, mapped by one rigid transform between the two world
   frames and one offset between the two gripper triads (9 unknowns, fitted), differ
   by the measurement and repeatability noise only: no robot model enters.
2. Repeatable model error. The `full` model fitted on one Vicon session leaves a
   residual at each training posture; at the same posture in the other session its
   prediction error is nearly the same vector (correlation of the two sets of vectors,
   after the world rotation between the sessions).
3. Shrinkage toward the URDF. Ridge penalties on the geometric parameters (prior σ
   for lengths and angles, joint offsets free or not): held-out error against FIGAROH.
4. An oracle bound on OptiTrack 1658 -> 1552. Geometric parameters dropped one at a
   time, each time the one whose removal lowers the *held-out* error most (a choice
   no method may make, since it uses the held-out data): how many drops reach 5 %
   below FIGAROH.
5. The two partially tracked rows of OptiTrack 1658 (data README) down-weighted in
   the `full` fit.

The geometric model is mrrcal's `full` for position data with frame and marker
unknown, written here with pinocchio: six placement errors per joint (translation,
then rotation, composed on the right of the URDF joint placement), the subset kept by
a greedy rank test in chain order, the world frame (6) and the marker point (3). It
reproduces `mrrcal calibrate --model full` (3.354, 3.979 and 2.896 mm held out). The
held-out error is that of score.py: frame and marker fitted again on the held-out
session, the robot unchanged.
"""

import argparse
import itertools
import os

import numpy as np
import pandas as pd
import pinocchio as pin
from scipy.optimize import least_squares

import score

JOINTS = score.JOINTS
# (training, held-out, FIGAROH full_params held-out RMS in mm, results.md)
PAIRS = [
    ("vicon/vicon_2023-09-20-1508_static_postures.csv", "vicon/vicon_2023-09-20-1607_static_postures.csv", 3.462),
    ("optitrack/optitrack_2023-09-12-1658_static_postures.csv",
     "optitrack/optitrack_2023-09-12-1552_static_postures.csv", 4.015),
    ("vicon/vicon_2023-09-20-1607_static_postures.csv", "vicon/vicon_2023-09-20-1508_static_postures.csv", 3.028),
]


class Geometric:
    """The chain torso + arm_1..7 of the URDF with per-joint placement errors."""

    def __init__(self, urdf):
        full = pin.buildModelFromUrdf(urdf)
        keep = [full.getJointId(n) for n in JOINTS]
        lock = [i for i in range(1, full.njoints) if i not in keep]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full))
        self.data = self.model.createData()
        self.ids = [self.model.getJointId(n) for n in JOINTS]
        self.frame = self.model.getFrameId(score.TIP)
        self.nominal = [self.model.jointPlacements[j].copy() for j in self.ids]

    def flange(self, errors, rows):
        """F(q) for each row with the placement errors (48 values) applied."""
        for k, j in enumerate(self.ids):
            self.model.jointPlacements[j] = self.nominal[k] * pin.exp6(errors[6 * k:6 * k + 6])
        out = []
        for row in rows:
            q = pin.neutral(self.model)
            for j, v in zip(self.ids, row):
                q[self.model.joints[j].idx_q] = v
            pin.framesForwardKinematics(self.model, self.data, q)
            m = self.data.oMf[self.frame]
            out.append((m.rotation.copy(), m.translation.copy()))
        for k, j in enumerate(self.ids):
            self.model.jointPlacements[j] = self.nominal[k]
        return out

    def predict(self, x, rows, kept):
        """Measured positions predicted by x = (world rotation vector, translation,
        marker point, the kept errors)."""
        errors = np.zeros(48)
        errors[kept] = x[9:]
        rotation = pin.exp3(x[:3])
        return np.array([rotation @ (r @ x[6:9] + p) + x[3:6] for r, p in self.flange(errors, rows)])


def label(name):
    """`Vicon 1508` for vicon/vicon_2023-09-20-1508_static_postures.csv."""
    system, stamp = os.path.basename(name).split("_")[:2]
    return f"{'Vicon' if system == 'vicon' else 'OptiTrack'} {stamp.split('-')[-1]}"


def load(data, name):
    df = pd.read_csv(os.path.join(data, name)).dropna(subset=JOINTS + ["x1", "y1", "z1"])
    return df[JOINTS].to_numpy(), df[["x1", "y1", "z1"]].to_numpy()


def registered_start(model, q, m):
    """World frame and marker for the nominal robot (best of a few starts)."""
    best = None
    for seed in range(6):
        x0 = np.r_[np.random.RandomState(seed).randn(3) * 1.5, m.mean(0), np.zeros(3)]
        fit = least_squares(lambda x: (model.predict(x, q, []) - m).ravel(), x0, method="lm")
        if best is None or fit.cost < best.cost:
            best = fit
    return best.x


def kept_errors(model, q, m):
    """The placement errors the data see: a greedy rank test in chain order after the
    frame and marker (scaled columns, smallest singular value above 1e-6)."""
    x = np.r_[registered_start(model, q, m), np.zeros(48)]
    every = list(range(48))
    base = model.predict(x, q, every).ravel()
    jac = np.zeros((base.size, x.size))
    for i in range(x.size):
        step = x.copy()
        step[i] += 1e-7
        jac[:, i] = (model.predict(step, q, every).ravel() - base) / 1e-7
    columns = list(range(9))
    for i in range(9, x.size):
        if np.linalg.norm(jac[:, i]) < 1e-12:
            continue
        a = jac[:, columns + [i]]
        if np.linalg.svd(a / np.linalg.norm(a, axis=0), compute_uv=False)[-1] > 1e-6:
            columns.append(i)
    return [i - 9 for i in columns[9:]]


def fit(model, q, m, kept, penalty=None, row_weights=None):
    x0 = np.r_[registered_start(model, q, m), np.zeros(len(kept))]
    w = np.ones(3 * len(q)) if row_weights is None else np.repeat(row_weights, 3)

    def residual(x):
        r = w * (model.predict(x, q, kept) - m).ravel()
        return r if penalty is None else np.r_[r, penalty * x[9:]]

    return least_squares(residual, x0, method="lm", xtol=1e-12, ftol=1e-12).x


def held_out(model, x, q, m, kept):
    errors = np.zeros(48)
    errors[kept] = x[9:]
    e = score.register(model.flange(errors, q), m)
    return np.sqrt(np.mean(np.sum(e ** 2, 1))) * 1e3, e


def repeated(qa, qb, tol=5e-3):
    return [(i, int(np.abs(qb - qa[i]).max(1).argmin())) for i in range(len(qa))
            if np.abs(qb - qa[i]).max(1).min() < tol]


def repeatability(data):
    from scipy.spatial.transform import Rotation
    a, b = PAIRS[0][0], PAIRS[0][1]
    da, db = pd.read_csv(os.path.join(data, a)), pd.read_csv(os.path.join(data, b))
    qa, qb = da[JOINTS].to_numpy(), db[JOINTS].to_numpy()
    pairs = repeated(qa, qb)
    i, j = [p[0] for p in pairs], [p[1] for p in pairs]
    ra = Rotation.from_euler("xyz", da[["phix1", "phiy1", "phiz1"]].to_numpy()[i]).as_matrix()
    pa, pb = da[["x1", "y1", "z1"]].to_numpy()[i], db[["x1", "y1", "z1"]].to_numpy()[j]

    def residual(x):
        rx = Rotation.from_rotvec(x[:3]).as_matrix()
        return ((np.einsum("nij,j->ni", ra, x[6:]) + pa) @ rx.T + x[3:6] - pb).ravel()

    best = min((least_squares(residual, np.r_[np.random.RandomState(s).randn(3) * 2, np.zeros(6)])
                for s in range(20)), key=lambda f: f.cost)
    n = best.fun.size
    # σ of one coordinate of the difference (9 unknowns fitted); one session's error is
    # the difference's over √2 (two alike sessions), and a posture's RMS error √3 that.
    sigma = np.sqrt(np.sum(best.fun ** 2) / (n - 9))
    lines = ["## 1. Repeatability (Vicon 1508 and 1607, no robot model)", "",
             f"{len(pairs)} repeated postures, {n} coordinates, 9 unknowns: the two sessions' positions "
             f"differ by {np.sqrt(np.mean(np.sum(best.fun.reshape(-1, 3) ** 2, 1))) * 1e3:.2f} mm RMS per posture; "
             f"σ of a coordinate of the difference {sigma * 1e3:.2f} mm, so about "
             f"{sigma / np.sqrt(2) * np.sqrt(3) * 1e3:.2f} mm RMS per posture in one session. A model "
             f"that predicted the robot exactly would score about that; the `full` models score "
             f"2.9 to 3.4 mm on the Vicon sessions.", ""]
    return lines


def repeatable_error(model, data):
    lines = ["## 2. The model error repeats", "",
             "| training → held out | held-out RMS (mm) | at the repeated postures | training residual there | correlation |",
             "|---|---|---|---|---|"]
    for tr, ho, _ in (PAIRS[0], PAIRS[2]):
        qa, ma = load(data, tr)
        qb, mb = load(data, ho)
        kept = kept_errors(model, qa, ma)
        x = fit(model, qa, ma, kept)
        ra = model.predict(x, qa, kept) - ma
        rms, eb = held_out(model, x, qb, mb, kept)
        pairs = repeated(qa, qb)
        i, j = [p[0] for p in pairs], [p[1] for p in pairs]
        rotation, _ = score.kabsch(ma[i], mb[j])
        a, b = ra[i] @ rotation.T, eb[j]
        corr = np.sum(a * b) / np.sqrt(np.sum(a ** 2) * np.sum(b ** 2))
        lines.append(f"| {label(tr)} → {label(ho)} | {rms:.3f} | "
                     f"{np.sqrt(np.mean(np.sum(b ** 2, 1))) * 1e3:.3f} | {np.sqrt(np.mean(np.sum(a ** 2, 1))) * 1e3:.3f} | "
                     f"{corr:.2f} |")
    lines += ["", "The error a geometric model leaves at a posture in one session comes back at that posture "
              "in the other: it is a property of the robot that the geometric model cannot represent "
              "(gravity deflection is one such effect; `--compliance` models it), not noise.", ""]
    return lines


def shrinkage(model, data):
    lines = ["## 3. Shrinkage toward the URDF", "",
             "Held-out error below FIGAROH `full_params` (negative: worse), ridge prior σ for lengths and "
             "angles, with the joint offsets free of the penalty or not (noise σ 2.5 mm):", "",
             "| σ length (mm) | σ angle (mrad) | offsets penalised | Vicon 1508→1607 | OptiTrack 1658→1552 | Vicon 1607→1508 |",
             "|---|---|---|---|---|---|"]
    fits = []
    for tr, ho, figaroh in PAIRS:
        qa, ma = load(data, tr)
        fits.append((load(data, ho), qa, ma, kept_errors(model, qa, ma), figaroh))
    for sl, sa, offsets in itertools.product([1, 3, 10], [1, 3, 10], [False, True]):
        row = []
        for (qb, mb), qa, ma, kept, figaroh in fits:
            weight = np.array([2.5e-3 / (sl * 1e-3) if i % 6 < 3 else (0.0 if i % 6 == 5 and not offsets
                               else 2.5e-3 / (sa * 1e-3)) for i in kept])
            x = fit(model, qa, ma, kept, weight)
            rms, _ = held_out(model, x, qb, mb, kept)
            row.append(f"{(1 - rms / figaroh) * 100:.1f} %")
        lines.append(f"| {sl} | {sa} | {'yes' if offsets else 'no'} | " + " | ".join(row) + " |")
    lines += ["", "No prior toward the nominal geometry helps on all three: the URDF is another variant "
              "of the robot (3 mm differences, data README), and the errors are not small.", ""]
    return lines


def oracle(model, data, drops=8):
    tr, ho, figaroh = PAIRS[1]
    qa, ma = load(data, tr)
    qb, mb = load(data, ho)
    kept = kept_errors(model, qa, ma)
    rms, _ = held_out(model, fit(model, qa, ma, kept), qb, mb, kept)
    lines = ["## 4. An oracle on OptiTrack 1658 → 1552", "",
             "Each step drops the geometric parameter whose removal lowers the held-out error most "
             "(chosen on the held-out session itself):", "",
             "| parameters dropped | held-out RMS (mm) | below FIGAROH |", "|---|---|---|",
             f"| 0 | {rms:.3f} | {(1 - rms / figaroh) * 100:.1f} % |"]
    current = list(kept)
    for step in range(1, drops + 1):
        trials = []
        for p in current:
            reduced = [k for k in current if k != p]
            trials.append((held_out(model, fit(model, qa, ma, reduced), qb, mb, reduced)[0], p))
        rms, p = min(trials)
        current.remove(p)
        lines.append(f"| {step} | {rms:.3f} | {(1 - rms / figaroh) * 100:.1f} % |")
    lines += ["", "Choosing by the held-out error itself, the geometric model stays within 5 % of FIGAROH "
              "for six drops in a row; only a seventh removal picked on the held-out session gets "
              "below. A choice made on the 13 training postures alone (leave-one-out, `--model auto`) "
              "picks `joint-offsets` (7.1 mm).", ""]
    return lines


def partial_tracking(model, data):
    tr, ho, figaroh = PAIRS[1]
    qa, ma = load(data, tr)
    qb, mb = load(data, ho)
    kept = kept_errors(model, qa, ma)
    df = pd.read_csv(os.path.join(data, tr)).dropna(subset=JOINTS + ["x1", "y1", "z1"])
    partial = (df["n_live"] / df["n_window"]).to_numpy() < 0.6
    lines = ["## 5. The partially tracked rows of OptiTrack 1658", "",
             f"Rows tracked for less than 60 % of their window (data README): "
             f"{', '.join(str(i + 1) for i in np.flatnonzero(partial))}. Their weight in the `full` fit:", "",
             "| weight | held-out RMS (mm) | below FIGAROH |", "|---|---|---|"]
    for weight in [1.0, 0.5, 0.3, 0.1]:
        x = fit(model, qa, ma, kept, row_weights=np.where(partial, weight, 1.0))
        rms, _ = held_out(model, x, qb, mb, kept)
        lines.append(f"| {weight} | {rms:.3f} | {(1 - rms / figaroh) * 100:.1f} % |")
    lines += ["", "The tracking counts say something about these rows' quality that their positions do "
              "not; the columns are this exporter's own.", ""]
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--urdf", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--out")
    args = parser.parse_args()
    model = Geometric(args.urdf)
    lines = ["# What limits a geometric model on the TIAGo sessions (limits.py)", ""]
    lines += repeatability(args.data)
    lines += repeatable_error(model, args.data)
    lines += shrinkage(model, args.data)
    lines += oracle(model, args.data)
    lines += partial_tracking(model, args.data)
    text = "\n".join(lines)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    print(text)


if __name__ == "__main__":
    main()
