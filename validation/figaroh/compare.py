"""FIGAROH against mrrcal on the TIAGo motion-capture sessions: one table.

Usage:
    python compare.py --urdf TIAGO.urdf --data DIR --mrrcal PATH/TO/mrrcal --out results.md

DIR is a copy of the TIAGo mocap folder (vicon/ and optitrack/ as shipped). For
each training session, FIGAROH (figaroh_run.py, in a subprocess) fits its
`joint_offset` and `full_params` models and mrrcal fits `--model joint-offsets`,
`--model full` and its default (no --model). Every model is then scored on the
session held out for it with the same scorer (score.py): the calibrated robot's
forward kinematics to arm_7_link, computed by pinocchio (FIGAROH's model: its
identified parameters applied to the URDF's joint placements exactly as FIGAROH's
own forward model does; mrrcal's: the URDF written by `mrrcal export-urdf`), the
world frame (6 DOF) and the tool point (3) fitted again by least squares on the
held-out positions, the robot unchanged; the RMS position error in mm.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import score

HERE = os.path.dirname(os.path.abspath(__file__))
PAIRS = [  # (training, held-out): upstream's protocol version 2 roles
    ("vicon/vicon_2023-09-20-1508_static_postures.csv",
     "vicon/vicon_2023-09-20-1607_static_postures.csv"),
    ("optitrack/optitrack_2023-09-12-1658_static_postures.csv",
     "optitrack/optitrack_2023-09-12-1552_static_postures.csv"),
    # the roles swapped (the other sessions are too short for the full model)
    ("vicon/vicon_2023-09-20-1607_static_postures.csv",
     "vicon/vicon_2023-09-20-1508_static_postures.csv"),
]
MRRCAL_MODELS = [("joint-offsets", ["--model", "joint-offsets"]),
                 ("full", ["--model", "full"]),
                 ("default", [])]


def run_figaroh(urdf, data, level, work):
    out = os.path.join(work, f"figaroh-{level}.json")
    subprocess.run([sys.executable, os.path.join(HERE, "figaroh_run.py"), urdf, data, level, out],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.load(open(out))


def run_mrrcal(binary, urdf, data, extra, work, tag):
    """The mrrcal command a user types, its wall time (best of 5), and its outputs."""
    toml = os.path.join(work, f"mrrcal-{tag}.toml")
    record = os.path.join(work, f"mrrcal-{tag}.json")
    command = [binary, "calibrate", "--urdf", urdf, "--base", "base_footprint", "--tip", "arm_7_link",
               "--data", data, "--point", "x1,y1,z1", *extra, "--out", toml, "--json", record]
    times = []
    for _ in range(5):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    patched = os.path.join(work, f"mrrcal-{tag}.urdf")
    subprocess.run([binary, "export-urdf", toml, "--urdf", urdf, "--out", patched],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    run = json.load(open(record))["record"]
    parameters = dict(zip(run["parameter_names"], run["parameters"]))
    return {"parameters": parameters, "seconds": min(times), "urdf": patched,
            "command": " ".join(os.path.basename(c) if os.path.isabs(c) else c for c in command)}


def offsets_by_joint(parameters):
    """Joint offsets by joint name, from FIGAROH's or mrrcal's names."""
    out = {}
    for name, value in parameters.items():
        if name.startswith("offset"):  # FIGAROH: offsetRZ_arm_2_joint, offsetPZ_torso_lift_joint
            out[name.split("_", 1)[1]] = value
        elif "(" in name and name.endswith((".ds)", ".dz)")):  # mrrcal: m3.ds (arm_2_joint.ds)
            joint, component = name.split("(")[1].rstrip(")").rsplit(".", 1)
            if component == "ds" or joint.startswith("torso"):
                out[joint] = value
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--urdf", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--mrrcal", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    urdf, binary = os.path.abspath(a.urdf), os.path.abspath(a.mrrcal)
    lines, checks = [], []
    for train, held in PAIRS:
        train_path, held_path = os.path.join(a.data, train), os.path.join(a.data, held)
        work = tempfile.mkdtemp(prefix="figaroh-compare-")
        rows = []
        fig = {}
        for level in ("joint_offset", "full_params"):
            r = run_figaroh(urdf, train_path, level, work)
            fig[level] = r
            model = score.figaroh_model(urdf, r["parameters"], level)
            rows.append((f"FIGAROH `{level}`", r, score.score(model, held_path), score.score(model, train_path), r["seconds"]))
        mr = {}
        for tag, extra in MRRCAL_MODELS:
            r = run_mrrcal(binary, urdf, train_path, extra, work, tag)
            mr[tag] = r
            model = score.urdf_model(r["urdf"])
            rows.append((f"mrrcal {'`--model ' + tag + '`' if extra else '(no `--model`)'}", r, score.score(model, held_path), score.score(model, train_path), r["seconds"]))
        lines.append(f"### Training `{os.path.basename(train)}`, held out `{os.path.basename(held)}`\n")
        lines.append("| model | parameters | fit RMS (mm) | held-out RMS (mm) | held-out max (mm) | time (s) |")
        lines.append("|---|---|---|---|---|---|")
        for label, r, h, t, secs in rows:
            lines.append(f"| {label} | {len(r['parameters'])} | {t['rms'] * 1e3:.3f} | {h['rms'] * 1e3:.3f} | {h['max'] * 1e3:.3f} | {secs:.3f} |")
        fo, mo = offsets_by_joint(fig["joint_offset"]["parameters"]), offsets_by_joint(mr["joint-offsets"]["parameters"])
        lines.append("\nJoint offsets (rad or m), `joint_offset` against `--model joint-offsets`:\n")
        lines.append("| joint | FIGAROH | mrrcal | difference |")
        lines.append("|---|---|---|---|")
        worst = 0.0
        for joint in sorted(set(fo) | set(mo)):
            f, m = fo.get(joint), mo.get(joint)
            d = abs(f - m) if f is not None and m is not None else float("inf")
            worst = max(worst, d)
            cell = lambda v: "fixed (redundant)" if v is None else f"{v:+.9f}"
            lines.append(f"| {joint} | {cell(f)} | {cell(m)} | {d:.1e} |")
        h = {label: hh["rms"] for label, _, hh, _, _ in rows}
        full_f, full_m, default_m = h["FIGAROH `full_params`"], h["mrrcal `--model full`"], h["mrrcal (no `--model`)"]
        slowest = max(r["seconds"] for r in mr.values())
        checks.append((os.path.basename(train), worst, len(fo) == len(mo),
                       1 - full_m / full_f, default_m <= full_m * (1 + 1e-9), slowest))
        lines.append(f"\nCommand (default model): `{mr['default']['command']}`\n")
    out = ["## Bars (issue 11)\n",
           "| training | (a) offsets: max difference, same set | (b) full below FIGAROH's | (c) default ≤ full | (d) slowest command |",
           "|---|---|---|---|---|"]
    for name, worst, same, below, ok, slow in checks:
        out.append(f"| {name} | {worst:.1e}, {'yes' if same else 'no'} ({'pass' if worst < 1e-6 and same else 'FAIL'}) | "
                   f"{below * 100:.1f} % ({'pass' if below >= 0.05 else 'FAIL'}) | {'pass' if ok else 'FAIL'} | "
                   f"{slow * 1e3:.0f} ms ({'pass' if slow < 0.1 else 'FAIL'}) |")
    open(a.out, "w").write("\n".join(out + [""] + lines) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main()
