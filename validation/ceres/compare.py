"""Outside check (issue 14): mrrcal's `lm` against Ceres (pyceres) on the same data.

Chains of arm6's six modules repeated (3, 12, 48 modules: 18, 72, 288 parameters, the
chains of benches/common::chain_problem), pose data written by `mrrcal simulate` at 50,
500 and 5000 postures. Both solvers start at the nominal model (x = 0), minimise the
same ½‖r‖² (r per pose: p − p_m, log(R R_mᵀ); w₁ = w₂ = 1) with every parameter free,
tolerances 1e-14. Ceres: LM, DENSE_QR, one residual block, the analytic Jacobian below
(numpy), one thread. Runs are interleaved, several repetitions, median. Output: a
Markdown table on stdout. Usage: MRRCAL=target/release/mrrcal python3 compare.py
"""
import json, math, os, statistics, subprocess, sys, tempfile, time
import numpy as np
import pyceres

M = os.environ.get("MRRCAL", "mrrcal")
MODULES = [int(v) for v in os.environ.get("MODULES", "3,12,48").split(",")]
POSES = [int(v) for v in os.environ.get("POSES", "50,500,5000").split(",")]
REPS = int(os.environ.get("REPS", "5"))
TOL = 1e-14
WORK = tempfile.mkdtemp(prefix="mrrcal-ceres-")

# arm6 (`mrrcal show --robot arm6`): body vectors (m), PRY angles (deg), limits (deg).
ARM6 = [
    ([0.15, 0.0, 0.4], [0.0, 0.0, 0.0], [-170.0, 170.0]),
    ([0.6, 0.0, 0.0], [90.0, 0.0, 0.0], [-140.0, 40.0]),
    ([0.12, 0.0, 0.0], [0.0, 0.0, 0.0], [-60.0, 160.0]),
    ([0.0, 0.0, 0.62], [0.0, 90.0, 0.0], [-180.0, 180.0]),
    ([0.0, 0.0, 0.0], [0.0, -90.0, 0.0], [-120.0, 120.0]),
    ([0.0, 0.0, 0.1], [0.0, 90.0, 0.0], [-180.0, 180.0]),
]


def chain(modules):
    """The chain of benches/common::chain_problem: arm6's modules cycled, body / repeats."""
    repeats = math.ceil(modules / len(ARM6))
    mods = [ARM6[i % len(ARM6)] for i in range(modules)]
    body = np.array([[v / repeats for v in b] for b, _, _ in mods])
    pry = np.radians(np.array([p for _, p, _ in mods]))
    toml = f'name = "chain{modules}"\n\n[base]\nposition = [0.0, 0.0, 0.0]\norientation = [0.0, 0.0, 0.0]\n'
    for b, p, lim in zip(body, [p for _, p, _ in mods], [l for _, _, l in mods]):
        toml += (f'\n[[module]]\njoint = "revolute"\nbody = [{float(b[0])!r}, {float(b[1])!r}, {float(b[2])!r}]\n'
                 f'pry = [{p[0]!r}, {p[1]!r}, {p[2]!r}]\nlimits = [[{lim[0]!r}, {lim[1]!r}]]\n')
    return body, pry, toml


# ---------------------------------------------------------------- the model, in numpy
# Tip pose (docs/model.md, Lin 2008 Eq. 3.41-3.46): R0 = I, p = 0; per module
# R_i = R_{i-1} R_pry(θ_s) Rz(q_i), p += R_i b_s. Parameters per module: Δb (3), Δθ (3).

def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def drx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[0, 0, 0], [0, -s, -c], [0, c, -s]])


def dry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[-s, 0, c], [0, 0, 0], [-c, 0, -s]])


def drz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[-s, -c, 0], [c, -s, 0], [0, 0, 0]])


def pry_and_omegas(t):
    """R_pry(t) = Rx Ry Rz (problems/src/rotation.rs) and, per angle, the vector ω_k of
    (∂R/∂t_k) Rᵀ (a skew matrix): turning R_s by dt_k turns what follows by ω_k dt_k."""
    X, Y, Z = rx(t[0]), ry(t[1]), rz(t[2])
    R = X @ Y @ Z
    parts = [drx(t[0]) @ Y @ Z, X @ dry(t[1]) @ Z, X @ Y @ drz(t[2])]
    om = []
    for d in parts:
        S = d @ R.T
        om.append([S[2, 1], S[0, 2], S[1, 0]])
    return R, np.array(om).T  # 3 x 3, column k = ω_k in the frame before R_s


def log_so3(R):
    """Rotation vectors of a stack of rotations (P, 3, 3), as problems/src/rotation.rs."""
    v = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    s = np.linalg.norm(v, axis=1)
    c = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    ang = np.arctan2(s, c)
    small = ang < 1e-6
    f = np.where(small, 1.0 + ang * ang / 6.0, ang / np.where(small, 1.0, s))
    if np.any(ang > math.pi - 1e-6):
        raise ValueError("orientation error near pi")
    return v * f[:, None]


def skew(v):
    P = v.shape[0]
    K = np.zeros((P, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return K


def jl_inv(phi):
    """Inverse left Jacobian of SO(3) (problems/src/rotation.rs: left_jacobian_inverse)."""
    a = np.linalg.norm(phi, axis=1)
    K = skew(phi)
    half = 0.5 * np.where(a < 1e-4, 1.0, a)
    coef = np.where(a < 1e-4, 1.0 / 12.0 + a * a / 720.0,
                    (1.0 - half * np.cos(half) / np.sin(half)) / np.where(a < 1e-4, 1.0, a * a))
    return np.eye(3)[None] - 0.5 * K + coef[:, None, None] * (K @ K)


class Model:
    def __init__(self, body, pry, q, pm, Rm):
        self.body, self.pry, self.pm, self.Rm = body, pry, pm, Rm
        self.n = len(body)
        self.P = len(q)
        self.Rq = np.stack([np.stack([rz(qi) for qi in q[:, i]]) for i in range(self.n)])  # n,P,3,3

    def walk(self, x):
        """Tip poses, and per module the rotation before it, its origin and R_i."""
        e = x.reshape(self.n, 6)
        R = np.broadcast_to(np.eye(3), (self.P, 3, 3)).copy()
        p = np.zeros((self.P, 3))
        frames = []
        for i in range(self.n):
            Rs, om = pry_and_omegas(self.pry[i] + e[i, 3:])
            parent, origin = R, p
            R = parent @ Rs @ self.Rq[i]
            p = p + R @ (self.body[i] + e[i, :3])
            frames.append((parent, origin, R, om))
        return p, R, frames

    def residuals(self, x):
        p, R, _ = self.walk(x)
        phi = log_so3(R @ np.transpose(self.Rm, (0, 2, 1)))
        return np.concatenate([p - self.pm, phi], axis=1).reshape(-1)

    def residuals_and_jacobian(self, x):
        p, R, frames = self.walk(x)
        phi = log_so3(R @ np.transpose(self.Rm, (0, 2, 1)))
        Ji = jl_inv(phi)
        J = np.zeros((self.P, 6, 6 * self.n))
        for i, (parent, origin, Ri, om) in enumerate(frames):
            J[:, 0:3, 6 * i:6 * i + 3] = Ri  # Δb moves the tip by R_i Δb
            w = parent @ om  # P,3,3: world ω of each Δθ, about the joint's origin
            J[:, 0:3, 6 * i + 3:6 * i + 6] = np.cross(w, (p - origin)[:, :, None], axis=1)
            J[:, 3:6, 6 * i + 3:6 * i + 6] = Ji @ w
        # Δb turns nothing: rotation rows of the Δb columns stay 0.
        r = np.concatenate([p - self.pm, phi], axis=1).reshape(-1)
        return r, J.reshape(6 * self.P, 6 * self.n)


def load(path, n):
    d = np.loadtxt(path, delimiter=",", skiprows=1)
    q = np.radians(d[:, :n])
    pm = d[:, n:n + 3]
    Rm = d[:, n + 3:n + 12].reshape(-1, 3, 3)
    return q, pm, Rm


def read_truth(path):
    import tomllib
    t = tomllib.load(open(path, "rb"))
    return (np.array([m["body"] for m in t["module"]]), np.radians(np.array([m["pry"] for m in t["module"]])))


# ---------------------------------------------------------------- checks of the model
def check_model(modules, body, pry, data_dir, q, model):
    """FK against `mrrcal fk` (truth robot, so x ≠ 0) and the Jacobian against central
    differences; the worst differences."""
    tb, tp = read_truth(f"{data_dir}/truth.toml")
    xt = np.concatenate([tb - body, tp - pry], axis=1).reshape(-1)
    p, R, _ = model.walk(xt)
    worst_fk = 0.0
    for k in range(0, model.P, max(1, model.P // 5)):
        out = subprocess.run([M, "fk", "--robot", f"{data_dir}/truth.toml", "--q",
                              ",".join(repr(float(v)) for v in q[k])], capture_output=True, text=True, check=True)
        fk = json.loads(out.stdout)
        worst_fk = max(worst_fk, np.abs(p[k] - fk["position"]).max(), np.abs(R[k] - np.array(fk["rotation"])).max())
    worst_j = 0.0
    if modules <= 12 and model.P <= 50:
        _, J = model.residuals_and_jacobian(xt)
        h = 1e-6
        for j in range(J.shape[1]):
            e = np.zeros(J.shape[1]); e[j] = h
            fd = (model.residuals(xt + e) - model.residuals(xt - e)) / (2 * h)
            worst_j = max(worst_j, np.abs(fd - J[:, j]).max())
    return worst_fk, worst_j


# ---------------------------------------------------------------- the two solvers
class Cost(pyceres.CostFunction):
    def __init__(self, model):
        super().__init__()
        self.model = model
        self.set_num_residuals(6 * model.P)
        self.set_parameter_block_sizes([6 * model.n])

    def Evaluate(self, parameters, residuals, jacobians):
        x = np.asarray(parameters[0])
        if jacobians is None or jacobians[0] is None:
            residuals[:] = self.model.residuals(x)
        else:
            r, J = self.model.residuals_and_jacobian(x)
            residuals[:] = r
            jacobians[0][:] = J.reshape(-1)  # row-major
        return True


def ceres(model):
    x = np.zeros(6 * model.n)
    problem = pyceres.Problem()
    problem.add_residual_block(Cost(model), None, [x])
    o = pyceres.SolverOptions()
    o.minimizer_type = pyceres.MinimizerType.TRUST_REGION
    o.trust_region_strategy_type = pyceres.TrustRegionStrategyType.LEVENBERG_MARQUARDT
    o.linear_solver_type = pyceres.LinearSolverType.DENSE_QR
    o.function_tolerance = o.gradient_tolerance = o.parameter_tolerance = TOL
    o.max_num_iterations = 1000
    o.num_threads = 1
    o.logging_type = pyceres.LoggingType.SILENT
    s = pyceres.SolverSummary()
    pyceres.solve(o, problem, s)
    evals = s.residual_evaluation_time_in_seconds + s.jacobian_evaluation_time_in_seconds
    return dict(solve=s.minimizer_time_in_seconds, algebra=s.minimizer_time_in_seconds - evals,
                cost=s.final_cost, iters=s.num_jacobian_evaluations, x=x.copy())


def mrrcal(robot, data):
    out = f"{WORK}/cal.toml"
    run = f"{WORK}/run.json"
    t = time.perf_counter()
    subprocess.run([M, "calibrate", "--robot", robot, "--data", data, "--frame", "known", "--unseen", "free",
                    "--w1", "1", "--w2", "1", "--out", out, "--json", run], capture_output=True, check=True)
    wall = time.perf_counter() - t
    rec = json.load(open(run))["record"]
    return dict(solve=rec["solve_seconds"], wall=wall, cost=rec["final_cost"], iters=rec["jacobian_evaluations"],
                x=np.array(rec["parameters"]), status=rec["termination"]["status"])


def read_time(rows):
    """An upper bound of the time to read a position file of `rows` rows: the whole
    `calibrate` of the six frame parameters on it (read, closed-form start, solve)."""
    d = f"{WORK}/read{rows}"
    subprocess.run([M, "simulate", "--robot", "arm6", "--kind", "position", "--poses", str(rows),
                    "--validation-poses", "1", "--out", d], capture_output=True, check=True)
    t = time.perf_counter()
    res = subprocess.run([M, "calibrate", "--robot", "arm6", "--data", f"{d}/data.csv", "--model", "registration",
                          "--frame", "unknown", "--out", f"{d}/cal.toml", "--json", f"{d}/run.json"],
                         capture_output=True, text=True)
    wall = time.perf_counter() - t
    solve = json.load(open(f"{d}/run.json"))["record"]["solve_seconds"] if res.returncode == 0 else float("nan")
    return wall, solve, res.returncode


def main():
    rows = []
    checks = []
    for modules in MODULES:
        body, pry, toml = chain(modules)
        robot = f"{WORK}/chain{modules}.toml"
        open(robot, "w").write(toml)
        for poses in POSES:
            d = f"{WORK}/c{modules}p{poses}"
            subprocess.run([M, "simulate", "--robot", robot, "--poses", str(poses), "--validation-poses", "1",
                            "--error-sigma", "1e-3", "--noise-pos", "1e-5", "--noise-rot", "1e-5", "--seed", "1",
                            "--out", d], capture_output=True, check=True)
            q, pm, Rm = load(f"{d}/data.csv", modules)
            model = Model(body, pry, q, pm, Rm)
            fk, jac = check_model(modules, body, pry, d, np.loadtxt(f"{d}/data.csv", delimiter=",", skiprows=1)[:, :modules], model)
            reps = REPS if modules * poses <= 48 * 500 else max(3, REPS // 2)
            ms, cs = [], []
            for _ in range(reps):  # interleaved
                ms.append(mrrcal(robot, f"{d}/data.csv"))
                cs.append(ceres(model))
            m_cost = ms[0]["cost"]
            # The residual is the same: mrrcal's result costs the same in numpy.
            same = abs(0.5 * np.sum(model.residuals(ms[0]["x"]) ** 2) - m_cost) / m_cost
            med = lambda xs, k: statistics.median(v[k] for v in xs)
            row = dict(n=6 * modules, poses=poses, m_solve=med(ms, "solve"), m_wall=med(ms, "wall"),
                       c_solve=med(cs, "solve"), c_alg=med(cs, "algebra"), m_cost=m_cost, c_cost=cs[0]["cost"],
                       m_it=ms[0]["iters"], c_it=cs[0]["iters"], status=ms[0]["status"], reps=reps)
            rows.append(row)
            checks.append((6 * modules, poses, fk, jac, same))
            print(f"# {row}", file=sys.stderr, flush=True)

    print("| params × poses | mrrcal lm solve | Ceres solve | Ceres solve without its (numpy) evaluations "
          "| ratio mrrcal ÷ Ceres | ratio ÷ Ceres without evaluations | Jacobians mrrcal / Ceres "
          "| final cost mrrcal | relative cost difference |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rel = (r["m_cost"] - r["c_cost"]) / r["c_cost"]
        print(f"| {r['n']} × {r['poses']} | {r['m_solve'] * 1e3:.2f} ms | {r['c_solve'] * 1e3:.2f} ms "
              f"| {r['c_alg'] * 1e3:.2f} ms | {r['m_solve'] / r['c_solve']:.2f} | {r['m_solve'] / r['c_alg']:.2f} "
              f"| {r['m_it']} / {r['c_it']} | {r['m_cost']:.6e} | {rel:+.1e} |")
    print()
    print("Growth in parameters (exponent of the time from 18 to 288 parameters, log-log slope):")
    print()
    print("| poses | mrrcal | Ceres | Ceres without evaluations |")
    print("|---|---|---|---|")
    for poses in POSES:
        a = [r for r in rows if r["poses"] == poses]
        slope = lambda k: math.log(a[-1][k] / a[0][k]) / math.log(a[-1]["n"] / a[0]["n"])
        print(f"| {poses} | {slope('m_solve'):.2f} | {slope('c_solve'):.2f} | {slope('c_alg'):.2f} |")
    print()
    print("Whole `calibrate` process (median wall time, reading, notes, reports included) against its solve time:")
    print()
    print("| params × poses | calibrate wall | lm solve | ratio |")
    print("|---|---|---|---|")
    for r in rows:
        if r["poses"] == 5000:
            print(f"| {r['n']} × {r['poses']} | {r['m_wall'] * 1e3:.0f} ms | {r['m_solve'] * 1e3:.0f} ms "
                  f"| {r['m_wall'] / r['m_solve']:.2f} |")
    print()
    print("Checks of the numpy model (worst absolute differences):")
    print()
    print("| params × poses | FK vs `mrrcal fk` (truth robot) | Jacobian vs central differences (h = 1e-6) "
          "| numpy cost at mrrcal's result vs mrrcal's, relative |")
    print("|---|---|---|---|")
    for n, poses, fk, jac, same in checks:
        print(f"| {n} × {poses} | {fk:.1e} | {jac:.1e} | {same:.1e} |")
    print()
    wall, solve, rc = read_time(1_000_000)
    print(f"10^6-row position file: `calibrate --model registration` (6 parameters) {wall:.2f} s wall, "
          f"of which solve {solve:.2f} s (exit {rc}).")


if __name__ == "__main__":
    main()
