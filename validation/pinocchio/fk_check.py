"""Outside check (issue 10): mrrcal's URDF import vs pinocchio's forward kinematics."""
import glob, json, math, os, random, subprocess, tomllib
import numpy as np
import pinocchio as pin

M = os.environ.get("MRRCAL", "mrrcal")
ROOT = os.environ["ROBOTS"]  # example-robot-data's robots/ folder
files = sorted(set(glob.glob(f"{ROOT}/*/robots/*.urdf") + glob.glob(f"{ROOT}/*/urdf/*.urdf")))
rng = random.Random(1)
results = []
for f in files:
    try:
        model = pin.buildModelFromUrdf(f)
    except Exception as e:
        results.append((f, "-", "-", "pinocchio refuses", str(e)[:60])); continue
    data = model.createData()
    # Links: pinocchio BODY frames. Leaves: bodies that are nobody's parent frame.
    bodies = [fr for fr in model.frames if fr.type == pin.FrameType.BODY]
    parents = {model.frames[fr.parentFrame].name for fr in model.frames}
    leaves = [b.name for b in bodies if b.name not in parents]
    root = bodies[0].name if bodies else None
    # The chain tips: leaves under at least one movable joint, at most 4 per file.
    cands = [l for l in leaves if model.frames[model.getFrameId(l)].parentJoint > 0]
    rng.shuffle(cands)
    for tip in cands[:4]:
        show = subprocess.run([M, "show", "--urdf", f, "--base", root, "--tip", tip], capture_output=True, text=True)
        if show.returncode != 0:
            results.append((f, root, tip, "mrrcal refuses", ("mimic" if "mimic" in show.stderr else show.stderr.strip()[:200]))); continue
        robot = tomllib.loads(show.stdout)
        worst = 0.0
        for trial in range(5):
            qm, qp = [], pin.neutral(model)
            for mod in robot["module"]:
                if mod["joint"] == "fixed": continue
                jid = model.getJointId(mod["name"])
                j = model.joints[jid]
                lim = mod.get("limits", [[-180, 180]])[0]
                lo, hi = (lim if lim else [-180, 180])
                v = rng.uniform(max(lo, -720), min(hi, 720))
                qm.append(v)
                val = math.radians(v) if mod["joint"] == "revolute" else v
                if j.nq == 1: qp[j.idx_q] = val
                else: qp[j.idx_q], qp[j.idx_q + 1] = math.cos(val), math.sin(val)
            out = subprocess.run([M, "fk", "--urdf", f, "--base", root, "--tip", tip, "--q", ",".join(repr(v) for v in qm)], capture_output=True, text=True)
            if out.returncode != 0:
                worst = float("nan"); print(out.stderr); break
            fk = json.loads(out.stdout)
            pin.framesForwardKinematics(model, data, qp)
            rel = data.oMf[model.getFrameId(root)].inverse() * data.oMf[model.getFrameId(tip)]
            dp = np.linalg.norm(rel.translation - np.array(fk["position"]))
            dR = np.linalg.norm(rel.rotation - np.array(fk["rotation"]))
            worst = max(worst, dp, dR)
        n = sum(1 for m in robot["module"] if m["joint"] != "fixed")
        results.append((f, root, tip, f"{n} joints", f"{worst:.1e}"))
ok = 0
for f, b, t, what, v in results:
    print(f"{f.split('/robots/')[1]:<55} {b} -> {t:<28} {what:<16} {v}")
vals = [float(v) for *_, v in results if v.replace('.','').replace('e-','').replace('e+','').isdigit()]
print(f"chains compared: {len(vals)}, worst difference {max(vals):.2e}, all within 1e-9: {all(v <= 1e-9 for v in vals)}")
