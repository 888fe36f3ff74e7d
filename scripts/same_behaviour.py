#!/usr/bin/env python3
"""Checks that a change left the closed loop's behaviour as it was.

    scripts/same_behaviour.py record --bin target/release/twin --out REF_DIR
    scripts/same_behaviour.py compare REF_DIR NEW_DIR

`record` runs the seven built-in scenarios on their default seeds and `cluttered` on seeds
0..50 (or `--cluttered-seeds A..B`) with default settings, and keeps for each run

  * summary.json without its wall-clock figures (wall_time_s, real_time_factor, mpc_step_us,
    planner_ms, lidar_scan_us) and without the `config` block (which lists every setting by
    name, so it changes whenever a setting is renamed or deleted), and
  * trajectory.csv without its `mpc_us` column (the solver's wall time).

`compare` reports every run whose kept files differ, field by field; exit 1 if any does.
Extra arguments after `--` are passed to every run (e.g. `-- --set planner.d_security=0.03`).
Only the standard library is used, so it runs wherever the project builds.
"""
import argparse
import concurrent.futures as cf
import csv
import io
import json
import os
import subprocess
import sys
import tempfile

BUILTINS = ["circle", "test1", "test2", "sphere", "cluttered", "table", "dynamic"]
TIMING_FIELDS = ["wall_time_s", "real_time_factor", "mpc_step_us", "planner_ms", "lidar_scan_us"]


def strip_summary(path):
    with open(path) as f:
        s = json.load(f)
    for k in TIMING_FIELDS + ["config"]:
        s.pop(k, None)
    return s


def strip_trajectory(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return ""
    drop = [i for i, name in enumerate(rows[0]) if name == "mpc_us"]
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    for r in rows:
        w.writerow([v for i, v in enumerate(r) if i not in drop])
    return out.getvalue()


def one_run(binary, scenario, seed, out_dir, extra):
    name = f"{scenario}" if seed is None else f"{scenario}_seed{seed}"
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [binary, "--scenario", scenario, "--out", tmp, "--json"]
        if seed is not None:
            cmd += ["--seed", str(seed)]
        cmd += extra
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode not in (0, 1):
            return name, f"exit {p.returncode}: {p.stderr.strip()[:300]}"
        summary = strip_summary(os.path.join(tmp, "summary.json"))
        traj = strip_trajectory(os.path.join(tmp, "trajectory.csv"))
    with open(os.path.join(out_dir, name + ".summary.json"), "w") as f:
        json.dump(summary, f, indent=1, sort_keys=True)
    with open(os.path.join(out_dir, name + ".trajectory.csv"), "w") as f:
        f.write(traj)
    return name, "success" if summary.get("success") else f"failed: {summary.get('failure')}"


def record(args):
    os.makedirs(args.out, exist_ok=True)
    a, b = (int(x) for x in args.cluttered_seeds.split(".."))
    runs = [(s, None) for s in BUILTINS] + [("cluttered", k) for k in range(a, b)]
    with cf.ThreadPoolExecutor(max_workers=args.jobs) as ex:
        futs = [ex.submit(one_run, args.bin, s, k, args.out, args.extra) for s, k in runs]
        for f in futs:
            name, what = f.result()
            print(f"{name}: {what}")
    return 0


def diff_json(a, b, path=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                yield f"{path}.{k}: only in {'new' if k not in a else 'reference'}"
            else:
                yield from diff_json(a[k], b[k], f"{path}.{k}")
    elif a != b:
        yield f"{path}: {a!r} -> {b!r}"


def compare(args):
    names = sorted(os.listdir(args.ref))
    bad = 0
    for n in names:
        p_new = os.path.join(args.new, n)
        if not os.path.exists(p_new):
            print(f"{n}: missing in {args.new}")
            bad += 1
            continue
        if n.endswith(".json"):
            with open(os.path.join(args.ref, n)) as f:
                a = json.load(f)
            with open(p_new) as f:
                b = json.load(f)
            diffs = list(diff_json(a, b))
        else:
            with open(os.path.join(args.ref, n)) as f:
                a = f.read()
            with open(p_new) as f:
                b = f.read()
            diffs = [] if a == b else [f"trajectory differs ({len(a)} vs {len(b)} bytes)"]
        if diffs:
            bad += 1
            print(f"{n}:")
            for d in diffs[:10]:
                print(f"    {d}")
    print(f"{len(names) - bad} identical, {bad} different")
    return 1 if bad else 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("--bin", default="target/release/twin")
    r.add_argument("--out", required=True)
    r.add_argument("--cluttered-seeds", default="0..50")
    r.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    r.add_argument("extra", nargs="*")
    c = sub.add_parser("compare")
    c.add_argument("ref")
    c.add_argument("new")
    args = p.parse_args()
    sys.exit(record(args) if args.cmd == "record" else compare(args))


if __name__ == "__main__":
    main()
