#!/usr/bin/env python3
"""Issue 16's outside check of `mrrcal compare` studies.

1. The study (study.toml: 3 robots x 2 kinds x 8 solvers x 30 trials) is run unsharded,
   and as 8 shards in separate processes merged by `mrrcal report`; every file of the
   two outputs must be byte-identical (both with --no-timing).
2. From each case's runs CSV alone, an independent analysis (numpy + scipy) recomputes
   what the report's findings are built from — successes, aRT, median validation RMS
   position, and the Wilcoxon signed-rank test of every solver pair with Holm's
   correction — and compares them with the report's tables and findings.

Usage: check.py MRRCAL_BINARY WORK_DIR   (writes results.md beside this script)
"""
import csv
import filecmp
import math
import os
import re
import subprocess
import sys
from itertools import combinations
from pathlib import Path

import numpy as np
from scipy import stats

HERE = Path(__file__).resolve().parent
STUDY = HERE / "study.toml"
SHARDS = 8


def run(binary, work):
    """The unsharded and the merged reports, each written as `check.md` in its own
    directory (the same relative --out, so that the reports' reproduce lines agree)."""
    un, shards, merged = work / "unsharded", work / "shards", work / "merged"
    for d in (un, shards, merged):
        d.mkdir(parents=True, exist_ok=True)
    subprocess.run([binary, "compare", "--study", STUDY, "--no-timing", "--out", "check.md"],
                   cwd=un, check=True, capture_output=True)
    procs = [subprocess.Popen([binary, "compare", "--study", STUDY, "--no-timing", "--shard", f"{k}/{SHARDS}",
                               "--out-runs", shards / f"shard-{k}.csv"], stdout=subprocess.DEVNULL)
             for k in range(1, SHARDS + 1)]
    assert all(p.wait() == 0 for p in procs), "a shard failed"
    subprocess.run([binary, "report", "--study", STUDY, "--no-timing", "--runs", str(shards / "shard-*.csv"),
                    "--out", "check.md"], cwd=merged, check=True, capture_output=True)
    return un, merged


def identical(un, merged):
    names = sorted(os.listdir(un))
    assert names == sorted(os.listdir(merged)), "different file sets"
    differ = [n for n in names if not filecmp.cmp(un / n, merged / n, shallow=False)]
    return names, differ


def sig6(x):
    return float(f"{x:.6g}")


def wilcoxon(a, b):
    """n, W+, W-, p as the report defines them: results rounded to six significant
    digits, zero differences dropped, two-sided normal approximation with tie and
    continuity corrections (scipy's `wilcoxon(..., method="approx", correction=True)`)."""
    d = np.array(a) - np.array(b)
    d = d[d != 0]
    n = len(d)
    if n == 0:
        return 0, 0.0, 0.0, 1.0
    ranks = stats.rankdata(np.abs(d))
    w_plus, w_minus = ranks[d > 0].sum(), ranks[d < 0].sum()
    p = stats.wilcoxon(d, zero_method="wilcox", correction=True, method="approx").pvalue
    return n, w_plus, w_minus, p


def holm(p):
    order = np.argsort(p, kind="stable")
    m = len(p)
    adjusted = np.empty(m)
    running = 0.0
    for i, k in enumerate(order):
        running = max(running, min(1.0, (m - i) * p[k]))
        adjusted[k] = running
    return adjusted


def report_pairs(md):
    rows = {}
    table = md[md.index("<details><summary>Every pair"):]
    for line in table.splitlines():
        m = re.match(r"\| `(.+?)` \| `(.+?)` \| (\d+) \| ([\d.]+) \| ([\d.]+) \| (\S+) \| (\S+) \|", line)
        if m:
            rows[(m[1], m[2])] = (int(m[3]), float(m[4]), float(m[5]), float(m[6]), float(m[7]))
    return rows


def analyse(case_md, runs_csv):
    md = case_md.read_text()
    rows = list(csv.DictReader(open(runs_csv)))
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    trials = sorted({int(r["trial"]) for r in rows})
    value = {}
    for r in rows:
        v = r["validation_rms_position_after"]
        value[(r["solver"], int(r["trial"]))] = float(v) if v else math.inf
    finite = [v for v in value.values() if math.isfinite(v)]
    worse = 10 * max(finite) + 1  # a run without a result is worse than any
    series = {s: [sig6(value[(s, t)]) if math.isfinite(value[(s, t)]) else worse for t in trials] for s in solvers}
    success = {s: sum(r["outcome"] == "success" for r in rows if r["solver"] == s) for s in solvers}
    effort = {s: sum(int(r["effort"]) for r in rows if r["solver"] == s) for s in solvers}
    art = {s: effort[s] / success[s] if success[s] else math.inf for s in solvers}
    median = {s: float(np.median([value[(s, t)] for t in trials])) for s in solvers}
    pairs = list(combinations(solvers, 2))
    tests = [wilcoxon(series[a], series[b]) for a, b in pairs]
    adjusted = holm(np.array([t[3] for t in tests]))
    reported = report_pairs(md)
    problems = []
    for (a, b), (n, wp, wm, p), q in zip(pairs, tests, adjusted):
        rn, rwp, rwm, rp, rq = reported[(a, b)]
        if rn != n or abs(rwp - wp) > 0.01 or abs(rwm - wm) > 0.01:
            problems.append(f"{a}/{b}: n, W+, W- {rn} {rwp} {rwm} against {n} {wp} {wm}")
        # The report prints three significant digits.
        for name, r, mine in (("p", rp, p), ("Holm p", rq, q)):
            if abs(r - float(f"{mine:.2e}")) > 1e-12 * max(1.0, r):
                problems.append(f"{a}/{b}: {name} {r} against {mine:.3e}")
    best = max(success.values())
    most = [s for s in solvers if success[s] == best]
    lowest_art = min(most, key=lambda s: art[s])
    lowest_median = min(solvers, key=lambda s: median[s])
    significant = [(a, b, q) for (a, b), q in zip(pairs, adjusted) if q < 0.05]
    findings = md[md.index("### Findings"):md.index("<details><summary>Every pair")]
    expect = [
        "Most successes: " + ", ".join(f"`{s}`" for s in most) + f" ({best}/{len(trials)})",
        f"Lowest aRT among them: `{lowest_art}` ({art[lowest_art]:.0f})",
        f"Lowest median validation RMS position: `{lowest_median}` ({median[lowest_median]:.2e}".replace("e-0", "e-"),
        f"{len(significant)} of {len(pairs)} pairs differ" if significant else "no pair differs significantly",
    ]
    for e in expect:
        if e not in findings:
            problems.append(f"finding not in the report: {e!r}")
    return {"solvers": len(solvers), "trials": len(trials), "pairs": len(pairs), "significant": len(significant),
            "most": most, "best": best, "lowest_art": lowest_art, "problems": problems}


def main():
    binary, work = os.path.abspath(sys.argv[1]), Path(sys.argv[2]).resolve()
    un, merged = run(binary, work)
    names, differ = identical(un, merged)
    out = ["# Outside check of `mrrcal compare` studies (issue 16)", "",
           f"Study: `study.toml` (3 robots × 2 kinds × 8 solvers × 30 trials = 1440 runs), "
           f"unsharded and as {SHARDS} shards in separate processes merged by `mrrcal report`, both `--no-timing`.", "",
           f"- Files compared byte for byte: {len(names)}; differing: {len(differ)}" + (f" ({', '.join(differ)})" if differ else ""),
           "", "| case | solvers × trials | pairs | significant (Holm p̃ < 0.05) | most successes | lowest aRT | disagreements |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    total = 0
    for case_md in sorted(un.glob("check-*.md")):
        runs = case_md.with_name(case_md.stem + "-runs.csv")
        r = analyse(case_md, runs)
        total += len(r["problems"])
        out.append(f"| {case_md.stem} | {r['solvers']} × {r['trials']} | {r['pairs']} | {r['significant']} | "
                   f"{len(r['most'])} at {r['best']}/{r['trials']} | `{r['lowest_art']}` | {len(r['problems'])} |")
        for p in r["problems"]:
            out.append(f"|  | {p} | | | | | |")
    out += ["", f"Disagreements between the report and the separate analysis: {total}.",
            f"scipy {__import__('scipy').__version__}, numpy {np.__version__}."]
    (HERE / "results.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))
    sys.exit(1 if differ or total else 0)


if __name__ == "__main__":
    main()
