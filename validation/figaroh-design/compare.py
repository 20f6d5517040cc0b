"""Outside check of issue 13: mrrcal design's D-optimal plans against the D-optimal
selection of the published toolbox FIGAROH (figaroh.optimal.base_optimal_calibration:
SOCPOptimizer and Detmax), from the same candidate postures of the same robot, every
selected set evaluated the same way by this script. Not part of the test suite (needs
Python, pinocchio, FIGAROH, picos/cvxopt and a vendor's URDF). See README.md."""
import csv, math, os, random, subprocess, sys, time, warnings

import numpy as np
import pinocchio as pin

warnings.filterwarnings("ignore")
import logging

logging.disable(logging.WARNING)
from figaroh.calibration.calibration_tools import calculate_base_kinematics_regressor
from figaroh.optimal.base_optimal_calibration import Detmax, SOCPOptimizer

MRRCAL = os.environ.get("MRRCAL", "mrrcal")
URDF = os.environ["URDF"]  # e.g. example-robot-data's ur_description/urdf/ur5_robot.urdf
BASE, TIP = os.environ.get("BASE", "base_link"), os.environ.get("TIP", "tool0")
N = int(os.environ.get("N", "500"))
KS = [int(k) for k in os.environ.get("KS", "10,15,20,30").split(",")]
SEED = int(os.environ.get("SEED", "1"))
SIGMA = 1e-5  # m, the noise of a measured coordinate (mrrcal's default)
OUT = os.environ.get("OUT", "run")
os.makedirs(OUT, exist_ok=True)

model = pin.buildModelFromUrdf(URDF)
# Only the joints from the root to the tip move (a gripper's are locked at zero).
chain = set(model.supports[model.frames[model.getFrameId(TIP)].parentJoint])
locked = [j for j in range(1, model.njoints) if j not in chain]
if locked:
    model = pin.buildReducedModel(model, locked, pin.neutral(model))
data = model.createData()
tool = model.getFrameId(TIP)
nq = model.nq
assert nq == model.njoints - 1, "a serial chain of one-variable joints"

# 1. The candidates: uniform within the URDF's joint limits, one CSV for mrrcal (degrees).
rng = np.random.default_rng(SEED)
Q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, size=(N, nq))
cand = f"{OUT}/candidates.csv"
with open(cand, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow([f"q{j + 1}" for j in range(nq)])
    for q in Q:
        w.writerow([repr(float(np.degrees(v))) for v in q])


def logdet(m):
    sign, ld = np.linalg.slogdet(m)
    return ld if sign > 0 else -math.inf


# 2. The common parameterisation, by central differences of pinocchio's forward
#    kinematics (neither tool's Jacobian code): a 6-vector twist on every joint's
#    placement (the first one's is the unknown measurement frame) and the tool point's
#    3 coordinates in the last link: a complete model of the tip position. Restricted
#    to its identifiable subspace by the SVD of all candidates' rows.
def tip(q):
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[tool].translation.copy()


def fd_rows(q, h=1e-6):
    cols = []
    for j in range(1, model.njoints):
        base = model.jointPlacements[j].copy()
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            model.jointPlacements[j] = base * pin.exp6(e)
            plus = tip(q)
            e[k] = -h
            model.jointPlacements[j] = base * pin.exp6(e)
            minus = tip(q)
            cols.append((plus - minus) / (2 * h))
        model.jointPlacements[j] = base
    frame = model.frames[tool]
    base = frame.placement.copy()
    for k in range(3):
        for s, store in ((h, "plus"), (-h, "minus")):
            p = base.copy()
            p.translation = base.translation + s * np.eye(3)[k]
            frame.placement = p
            model.frames[tool] = frame
            v = tip(q)
            if s > 0:
                plus = v
            else:
                minus = v
        cols.append((plus - minus) / (2 * h))
    frame.placement = base
    model.frames[tool] = frame
    return np.array(cols).T / SIGMA  # 3 × (6 nq + 3), noise-weighted


t0 = time.time()
J = np.array([fd_rows(q) for q in Q])  # N × 3 × P
_, s, vt = np.linalg.svd(J.reshape(3 * N, -1), full_matrices=False)
rank = int((s > 1e-8 * s[0]).sum())
print("singular values around the cut (relative):", s[rank - 2 : rank + 2] / s[0], file=sys.stderr)
V = vt[:rank].T
Jc = J @ V  # N × 3 × r: the common (complete, identifiable) parameterisation
joint_only = np.linalg.svd(J[:, :, : 6 * nq].reshape(3 * N, -1), compute_uv=False)
rank_joints = int((joint_only > 1e-8 * joint_only[0]).sum())
# FIGAROH's optimisers get the common information without the noise weight
# (a constant factor, the same optimum; cvxopt fails on entries of 1e10).
Xc = {i: SIGMA**2 * Jc[i].T @ Jc[i] for i in range(N)}
print(f"common parameterisation: {J.shape[2]} parameters, {rank} identifiable "
      f"({rank_joints} without the tool point); {time.time() - t0:.1f} s", file=sys.stderr)

# 3. FIGAROH's own information (its base regressor of the joint placements, position rows).
cfg = dict(free_flyer=False, calib_model="full_params", NbSample=N, calibration_index=3,
           measurability=[True, True, True, False, False, False], start_frame="universe",
           end_frame=TIP, IDX_TOOL=tool, q0=pin.neutral(model), config_idx=list(range(nq)),
           param_name=[], NbMarkers=1, random_seed=0)
_, Rb, _, _, _ = calculate_base_kinematics_regressor(Q, model, data, cfg)
Rb = Rb.reshape(3, N, -1).transpose(1, 0, 2)  # FIGAROH stacks x rows, then y, then z
Xf = {i: Rb[i].T @ Rb[i] for i in range(N)}
print(f"FIGAROH base parameters: {Rb.shape[2]}", file=sys.stderr)


def figaroh_socp(X):
    t = time.time()
    w, ranked = SOCPOptimizer(X, {"NbSample": N}).solve()
    return list(ranked), np.array(w), time.time() - t


def figaroh_detmax(X, k):
    """FIGAROH's Detmax keeps its set in a local variable (main_algo returns only the
    criterion history): the list random.sample returns is that set, mutated in place."""
    sampled = []
    original = random.sample

    def capture(*a, **kw):
        r = original(*a, **kw)
        sampled.append(r)
        return r

    random.sample, t = capture, time.time()
    random.seed(SEED)
    try:
        Detmax(X, k).main_algo()
    finally:
        random.sample = original
    return sorted(sampled[0]), time.time() - t


def mrrcal_plan(k):
    plan = f"{OUT}/mrrcal_{k}.csv"
    t = time.time()
    r = subprocess.run([MRRCAL, "design", "--urdf", URDF, "--base", BASE, "--tip", TIP,
                        "--candidates-file", cand, "--poses", str(k), "--criterion", "d",
                        "--sigma-pos", str(SIGMA), "--out", plan], capture_output=True, text=True)
    elapsed = time.time() - t
    if r.returncode:
        sys.exit(f"mrrcal design failed: {r.stderr}")
    print(r.stdout.strip().splitlines()[0], file=sys.stderr)
    rows = np.array([[float(v) for v in row] for row in list(csv.reader(open(plan)))[1:]])
    deg = np.degrees(Q)
    chosen = sorted(int(np.argmin(np.abs(deg - row).max(axis=1))) for row in rows)
    assert all(np.abs(deg[i] - rows).max(axis=1).min() < 1e-6 for i in chosen)
    return chosen, elapsed, r.stdout


def mrrcal_evaluate(chosen, k):
    plan = f"{OUT}/eval_{k}_{abs(hash(tuple(chosen)))}.csv"
    with open(plan, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"q{j + 1}" for j in range(nq)])
        for i in chosen:
            w.writerow([repr(float(np.degrees(v))) for v in Q[i]])
    r = subprocess.run([MRRCAL, "design", "--urdf", URDF, "--base", BASE, "--tip", TIP,
                        "--candidates-file", cand, "--evaluate", plan, "--criterion", "d",
                        "--sigma-pos", str(SIGMA)], capture_output=True, text=True)
    if r.returncode:
        sys.exit(f"mrrcal design --evaluate failed: {r.stderr}")
    line = next(l for l in r.stdout.splitlines() if l.startswith(f"| {len(chosen)} |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    return float(cells[1]), float(cells[2])  # log det, κ (column-scaled)


def info(X, chosen):
    return sum(X[i] for i in chosen)


def evaluate(chosen, k):
    ld_m, kappa_m = mrrcal_evaluate(chosen, k)
    Js = Jc[chosen].reshape(-1, rank)
    return dict(common=logdet(Js.T @ Js), kappa=np.linalg.cond(Js), mrrcal=ld_m,
                kappa_mrrcal=kappa_m, figaroh=logdet(info(Xf, chosen)))


ranked_f, w_f, t_socp_f = figaroh_socp(Xf)
ranked_c, w_c, t_socp_c = figaroh_socp(Xc)
threshold = int((w_f > 1e-5).sum())  # FIGAROH's own count ("threshold" selection)
print(f"SOCP: {t_socp_f:.1f} s (FIGAROH's information), {t_socp_c:.1f} s (common); "
      f"FIGAROH's threshold selects {threshold}", file=sys.stderr)

rows = []
sizes = sorted(set(KS + [threshold]))
for k in sizes:
    m_set, t_m, _ = mrrcal_plan(k)
    sets = {
        "mrrcal design": (m_set, t_m),
        "FIGAROH SOCP top-K": (sorted(ranked_f[:k]), t_socp_f),
        "FIGAROH Detmax": figaroh_detmax(Xf, k),
        "FIGAROH SOCP top-K, common information": (sorted(ranked_c[:k]), t_socp_c),
        "FIGAROH Detmax, common information": figaroh_detmax(Xc, k),
    }
    rr = np.random.default_rng(SEED + k)
    randoms = [sorted(rr.choice(N, k, replace=False)) for _ in range(20)]
    for name, (chosen, elapsed) in sets.items():
        e = evaluate(chosen, k)
        e["distinct"] = len(set(chosen))
        rows.append((k, name, e, elapsed))
        print(k, name, e, f"{elapsed:.1f}s", file=sys.stderr)
    evaluated = [evaluate(s, k) for s in randoms]
    median = {key: float(np.median([e[key] for e in evaluated])) for key in evaluated[0]}
    median["distinct"] = k
    rows.append((k, "random (median of 20)", median, math.nan))

print(f"# {os.path.basename(URDF)} {BASE} → {TIP}, {N} candidates (seed {SEED}), position, σ = {SIGMA} m")
print(f"# common parameterisation: {rank} identifiable of {J.shape[2]}; FIGAROH's: {Rb.shape[2]} base parameters")
print("| K | selection | distinct postures | log det, common | κ, common | log det, mrrcal --evaluate | common − mrrcal | κ, mrrcal | log det, FIGAROH's regressor | time (s) |")
print("|---|---|---|---|---|---|---|---|---|---|")
for k, name, e, t in rows:
    print(f"| {k} | {name} | {e['distinct']} | {e['common']:.2f} | {e['kappa']:.3g} | {e['mrrcal']:.2f} | {e['common'] - e['mrrcal']:.2f} | "
          f"{e['kappa_mrrcal']:.3g} | {e['figaroh']:.2f} | {t:.1f} |")
