"""Outside check (issue 10): a 0.1° tool tilt and a 2 mm marker offset calibrated on every
chain kind; the patched URDF loads in pinocchio with the original names and predicts the
true robot at the noise floor."""
import csv, glob, json, math, os, subprocess, tomllib
import numpy as np
import pinocchio as pin

M = os.environ.get("MRRCAL", "mrrcal")
ROOT = os.environ["ROBOTS"]  # example-robot-data's robots/ folder
seen = set()
# parse again robustly: "<file> <base> -> <tip> <n> joints <diff>"
todo = []
for line in open("fk_check.out"):
    p = line.split()
    if len(p) == 7 and p[2] == "->" and p[5] == "joints" and int(p[4]) >= 3 and p[0] not in seen:
        seen.add(p[0]); todo.append((p[0], p[1], p[3]))
SIGMA = 1e-5
rows = []
for rel, base, tip in todo:
    # fk_check printed the path after /robots/ (or the package name): find the file again.
    cands = [x for x in glob.glob(f"{ROOT}/**/*.urdf", recursive=True) if x.split('/robots/', 1)[1] == rel or x.split('/robots/', 1)[1].startswith(rel + "/")]
    ok_file = None
    for c in cands:
        if subprocess.run([M, "show", "--urdf", c, "--base", base, "--tip", tip], capture_output=True).returncode == 0:
            ok_file = c; break
    if ok_file is None: continue
    d = f"cal/{len(rows)}"; os.makedirs(d, exist_ok=True)
    nominal = subprocess.run([M, "show", "--urdf", ok_file, "--base", base, "--tip", tip], capture_output=True, text=True).stdout
    robot = tomllib.loads(nominal)
    # Truth: the tool module (last) moved by a 2 mm marker offset and tilted by 0.1°.
    text = nominal.rstrip().split("\n")
    tool = robot["module"][-1]
    b = [tool["body"][0] + 0.002, tool["body"][1] - 0.0012, tool["body"][2] + 0.0009]
    r = [tool["pry"][0] + 0.1, tool["pry"][1] - 0.1, tool["pry"][2] + 0.1]
    last = max(i for i, l in enumerate(text) if l.startswith("[[module]]"))
    for i in range(last, len(text)):
        if text[i].startswith("body = "): text[i] = f"body = [{b[0]!r}, {b[1]!r}, {b[2]!r}]"
        if text[i].startswith("pry = "): text[i] = f"pry = [{r[0]!r}, {r[1]!r}, {r[2]!r}]"
    open(f"{d}/truth.toml", "w").write("\n".join(text) + "\n")
    sim = subprocess.run([M, "simulate", "--robot", f"{d}/truth.toml", "--kind", "pose", "--poses", "40", "--error-sigma", "0",
                          "--noise-pos", str(SIGMA), "--noise-rot", str(SIGMA), "--seed", "3", "--out", f"{d}/sim"], capture_output=True, text=True)
    if sim.returncode: rows.append((rel, tip, "simulate failed", sim.stderr[:100])); continue
    cal = subprocess.run([M, "calibrate", "--urdf", ok_file, "--base", base, "--tip", tip, "--data", f"{d}/sim/data.csv",
                          "--validation", f"{d}/sim/validation.csv", "--frame", "known", "--model", "registration",
                          "--out", f"{d}/cal.toml", "--json", f"{d}/run.json"], capture_output=True, text=True)
    if cal.returncode: rows.append((rel, tip, "calibrate failed", cal.stderr[:200])); continue
    run = json.load(open(f"{d}/run.json"))
    val_rms = run["validation"]["after"]["rms_position"]
    exp = subprocess.run([M, "export-urdf", f"{d}/cal.toml", "--urdf", ok_file, "--out", f"{d}/patched.urdf"], capture_output=True, text=True)
    if exp.returncode: rows.append((rel, tip, "export failed", exp.stderr[:200])); continue
    original, patched = pin.buildModelFromUrdf(ok_file), pin.buildModelFromUrdf(f"{d}/patched.urdf")
    same_names = list(original.names) == list(patched.names)
    frame = tip + "_calibrated" if patched.existFrame(tip + "_calibrated") else tip
    data = patched.createData()
    # Predict the validation measurements with the patched file in pinocchio.
    movable = [m for m in robot["module"] if m["joint"] != "fixed"]
    errs = []
    with open(f"{d}/sim/validation.csv") as fh:
        for row in csv.DictReader(fh):
            q = pin.neutral(patched)
            for k, m in enumerate(movable):
                v = float(row[f"q{k+1}"]); j = patched.joints[patched.getJointId(m["name"])]
                val = math.radians(v) if m["joint"] == "revolute" else v
                if j.nq == 1: q[j.idx_q] = val
                else: q[j.idx_q], q[j.idx_q + 1] = math.cos(val), math.sin(val)
            pin.framesForwardKinematics(patched, data, q)
            rel_pose = data.oMf[patched.getFrameId(base)].inverse() * data.oMf[patched.getFrameId(frame)]
            errs.append(np.linalg.norm(rel_pose.translation - np.array([float(row[c]) for c in "xyz"])))
    pin_rms = math.sqrt(np.mean(np.square(errs)))
    floor = math.sqrt(3) * SIGMA
    rows.append((rel, tip, f"{len(movable)} joints", f"mrrcal {val_rms*1e3:.4f} mm, pinocchio(patched) {pin_rms*1e3:.4f} mm, floor {floor*1e3:.4f} mm, names kept {same_names}, at floor {pin_rms < 1.25*floor}"))
for r in rows: print(*r)
print(f"chains: {len(rows)}, all at the floor with names kept: {all('at floor True' in r[-1] and 'names kept True' in r[-1] for r in rows)}")
