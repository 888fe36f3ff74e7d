#!/usr/bin/env python3
"""daqp on the QPs a run exported, beside `twin qp-bench` on the same files.

    twin --scenario cluttered --seed 1 --export-qp qps --export-qp-every 5 --export-qp-max 100000
    python3 scripts/qp_bench_daqp.py qps [--bin target/release/twin] [--reps 21]

Needs `pip install daqp numpy` (not the test suite: an optional cross-check). Each exported
file (twin-qp/1: min 0.5 x'Hx + c'x s.t. A x <= b, lb <= x <= ub) is handed to daqp with the
bounds as simple bounds; daqp's own timers, which exclude Python, are kept: `solve_time` alone
and `setup_time + solve_time` (the setup factors H, which twin's solver does inside its solve),
the median of `--reps` solves per QP, cold (daqp keeps no state between these calls). It prints the
median and p95 over the QPs, twin's cold and warm numbers from `twin qp-bench --json` on the
same folder, the ratio, and the largest objective difference between daqp and the file.
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys

import numpy as np
import daqp


def p95(v):
    v = sorted(v)
    k = max(1, min(len(v), int(np.ceil(0.95 * len(v)))))
    return v[k - 1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--bin", default="target/release/twin")
    ap.add_argument("--reps", type=int, default=21)
    a = ap.parse_args()
    files = sorted(glob.glob(os.path.join(a.dir, "*.json")))
    if not files:
        sys.exit(f"no *.json in {a.dir}")
    times, totals, gaps, failed = [], [], [], 0
    for f in files:
        r = json.load(open(f))
        H = np.array(r["H"], dtype=float)
        c = np.array(r["c"], dtype=float)
        A = np.array(r["A"], dtype=float).reshape(len(r["b"]), r["n"])
        bu = np.concatenate([np.array(r["ub"]), np.array(r["b"], dtype=float)])
        bl = np.concatenate([np.array(r["lb"]), np.full(len(r["b"]), -1e30)])
        sense = np.zeros(len(bu), dtype=np.int32)
        ts, tt = [], []
        for _ in range(a.reps):
            x, fval, flag, info = daqp.solve(H, c, A, bu, bl, sense)
            ts.append(info["solve_time"] * 1e6)
            tt.append((info["solve_time"] + info["setup_time"]) * 1e6)
        times.append(statistics.median(ts))
        totals.append(statistics.median(tt))
        if flag < 1:
            failed += 1
        elif r["status"] == "solved" and not r["fallback"]:
            gaps.append(abs(fval - r["objective"]) / (1 + abs(r["objective"])))
    out = subprocess.run([a.bin, "qp-bench", a.dir, "--json", "--reps", str(a.reps)],
                         capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"twin qp-bench failed: {out.stderr.strip()}")
    t = json.loads(out.stdout)
    dm = statistics.median(totals)
    print(f"{len(files)} QPs from {a.dir}, median of {a.reps} solves each")
    print("| solver | median [µs] | p95 [µs] | median / daqp setup + solve |")
    print("|---|---|---|---|")
    print(f"| daqp solve_time | {statistics.median(times):.2f} | {p95(times):.2f} | "
          f"{statistics.median(times) / dm:.2f} |")
    print(f"| daqp setup_time + solve_time | {dm:.2f} | {p95(totals):.2f} | 1.00 |")
    for k in ("cold", "warm"):
        m = t[k]["median_us"]
        print(f"| twin active-set, {k} | {m:.2f} | {t[k]['p95_us']:.2f} | {m / dm:.2f} |")
    print(f"daqp not solved: {failed}; largest relative objective gap daqp - file: "
          f"{max(gaps) if gaps else float('nan'):.1e}")


if __name__ == "__main__":
    main()
