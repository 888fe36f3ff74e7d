#!/usr/bin/env python3
"""Runs the held-out benchmark: `twin validate` over seeds nobody tuned on, one markdown table.

    python3 scripts/heldout.py [--bin PATH] [--set KEY=VAL]... [--jobs N] [--quick]
                               [--only NAME[,NAME...]] [--json OUT]

The default list is

  * the built-ins `cluttered` seeds 1000..1300, `table` 1000..1200, `test2` 1000..1100
    (every result published so far used seeds below 200), and
  * the held-out scenes of scenarios/heldout/ (files, not built-ins): random20, shelf,
    low_target and crossing seeds 0..100 each, and unseen_swing, whose only obstacle is fixed,
    one run (seed 0),

1001 runs in all, about 1-4 s of CPU each. `--quick` runs a few seeds of each (a smoke test of
a minute or two). `--only` keeps the scenes named (labels as in the table, e.g.
`--only cluttered,heldout/shelf`). Every `--set KEY=VAL` is passed to every run, as is
`--jobs N` (`twin validate --jobs`; default: twin's, the number of cores).

Columns: runs; succeeded; reached (the target, whatever came after); contact steps (steps in
which an arm body touched an obstacle or the ground, summed over the runs: validate's
`collisions`); self-contact steps (validate's `self_collisions`); runs with contact (runs whose
failure is a collision: a contact takes precedence over every other failure reason, so this
counts every run with at least one contact step); min clearance (the smallest true clearance of
any run, negative = penetration depth); failures by reason (the first reason of each failed
run, as twin reports it, grouped: collision, self-collision, limit violation, stuck (target or
home), unreachable (target or home), time limit (target or home), non-finite state, goal not reached, error).

`--json OUT` writes the raw numbers: for each scene the validate report as twin printed it,
the grouped failure counts and the failed seeds by group.

Exit 0 when every batch ran (whatever its successes), 2 when a batch could not run (bad
binary, unknown --set key, bad scenario: the error is in the table and on stderr).
Only the standard library is used.
"""
import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# (label, scenario as given to --scenario, full seed range, quick seed range)
SCENES = [
    ("cluttered", "cluttered", (1000, 1300), (1000, 1004)),
    ("table", "table", (1000, 1200), (1000, 1002)),
    ("test2", "test2", (1000, 1100), (1000, 1002)),
    ("heldout/random20", "scenarios/heldout/random20.toml", (0, 100), (0, 2)),
    ("heldout/shelf", "scenarios/heldout/shelf.toml", (0, 100), (0, 2)),
    ("heldout/low_target", "scenarios/heldout/low_target.toml", (0, 100), (0, 2)),
    ("heldout/crossing", "scenarios/heldout/crossing.toml", (0, 100), (0, 2)),
    ("heldout/unseen_swing", "scenarios/heldout/unseen_swing.toml", (0, 1), (0, 1)),
]

# Failure groups, in the order of twin's precedence, by the start of the reason text.
GROUPS = [
    ("collision", "collision"),
    ("self-collision", "self-collision"),
    ("limit violation", "limit violation"),
    ("stuck (target)", "stuck: no progress towards the target"),
    ("stuck (home)", "stuck: no progress towards the home"),
    ("unreachable (target)", "unreachable: the target"),
    ("unreachable (home)", "unreachable: the home"),
    ("time limit (target)", None),
    ("time limit (home)", None),
    ("non-finite state", "the plant's joint state became non-finite"),
    ("goal not reached", "goal not reached"),
    ("error", "error"),
]


def group_of(reason):
    """The failure group of one of validate's `failures[].reason` texts."""
    r = reason.strip()
    if r.startswith("time limit"):
        return "time limit (home)" if r.endswith("home position") else "time limit (target)"
    if r.startswith("stuck"):
        return "stuck (home)" if "home position" in r else "stuck (target)"
    for name, prefix in GROUPS:
        if prefix is not None and r.startswith(prefix):
            return name
    return "other"


def run_batch(binary, scenario, seeds, jobs, sets):
    """One `twin validate ... --json`: (report dict or None, error text or None, wall s)."""
    cmd = [binary, "validate", "--scenario", scenario, "--seeds", f"{seeds[0]}..{seeds[1]}",
           "--json"]
    if jobs is not None:
        cmd += ["--jobs", str(jobs)]
    for kv in sets:
        cmd += ["--set", kv]
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    except OSError as e:
        return None, f"cannot run {binary}: {e}", 0.0
    wall = time.monotonic() - t0
    if p.returncode not in (0, 1):
        err = p.stderr.strip().splitlines()
        return None, (err[-1] if err else f"exit {p.returncode}"), wall
    try:
        return json.loads(p.stdout), None, wall
    except json.JSONDecodeError as e:
        return None, f"unreadable JSON from twin validate: {e}", wall


def summarise(report):
    """Grouped failure counts and seeds, and the runs with contact, of one validate report."""
    counts, seeds = {}, {}
    for f in report.get("failures", []):
        g = group_of(f["reason"])
        counts[g] = counts.get(g, 0) + 1
        seeds.setdefault(g, []).append(f["seed"])
    return counts, seeds, counts.get("collision", 0)


def fmt_failures(counts):
    order = [g for g, _ in GROUPS] + ["other"]
    parts = [f"{g} {counts[g]}" for g in order if counts.get(g)]
    return ", ".join(parts) if parts else "–"


def fmt_clearance(m):
    return "–" if m is None else f"{m * 1000:.1f} mm"


def git_commit():
    try:
        p = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                           capture_output=True, text=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return p.stdout.strip() + ("+changes" if dirty else "") if p.returncode == 0 else None
    except OSError:
        return None


def main():
    ap = argparse.ArgumentParser(
        description="twin validate over held-out seeds and scenes; one markdown table")
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "twin"),
                    help="the twin binary (default: target/release/twin of this tree)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VAL",
                    help="a setting passed to every run (repeatable)")
    ap.add_argument("--jobs", type=int, default=None, help="runs in parallel (twin validate --jobs)")
    ap.add_argument("--quick", action="store_true", help="a few seeds per scene (smoke test)")
    ap.add_argument("--only", default=None, metavar="NAMES",
                    help="comma-separated scene labels to keep (e.g. cluttered,heldout/shelf)")
    ap.add_argument("--json", default=None, metavar="OUT", help="write the raw numbers to OUT")
    a = ap.parse_args()
    if a.jobs is not None and a.jobs < 1:
        ap.error("--jobs must be at least 1")
    binary = os.path.abspath(a.bin)
    if not os.access(binary, os.X_OK):
        ap.error(f"--bin: {binary} is not an executable file (cargo build --release?)")
    scenes = SCENES
    if a.only:
        keep = [s.strip() for s in a.only.split(",") if s.strip()]
        unknown = [k for k in keep if k not in [s[0] for s in SCENES]]
        if unknown:
            ap.error(f"--only: unknown scene(s) {unknown}; known: {[s[0] for s in SCENES]}")
        scenes = [s for s in SCENES if s[0] in keep]

    rows, raw, any_error = [], [], False
    tot = {"runs": 0, "succeeded": 0, "reached": 0, "collisions": 0, "self_collisions": 0,
           "contact_runs": 0, "min_clearance_m": None, "failures": {}}
    t_all = time.monotonic()
    for label, scenario, full, quick in scenes:
        seeds = quick if a.quick else full
        print(f"heldout: {label} seeds {seeds[0]}..{seeds[1]} ...", file=sys.stderr, flush=True)
        report, error, wall = run_batch(binary, scenario, seeds, a.jobs, a.set)
        entry = {"label": label, "scenario": scenario, "seeds": list(seeds), "wall_s": wall,
                 "error": error, "report": report}
        if error is not None:
            any_error = True
            print(f"heldout: {label}: {error}", file=sys.stderr)
            rows.append([label, f"{seeds[0]}..{seeds[1]}", "–", "–", "–", "–", "–", "–", "–",
                         "not run: " + error.replace("|", "\\|")])
            raw.append(entry)
            continue
        counts, fseeds, contact_runs = summarise(report)
        entry.update({"failure_counts": counts, "failure_seeds": fseeds,
                      "runs_with_contact": contact_runs})
        raw.append(entry)
        mc = report.get("min_clearance_m")
        rows.append([label, f"{seeds[0]}..{seeds[1]}", str(report["runs"]),
                     str(report["succeeded"]), str(report["reached"]),
                     str(report["collisions"]), str(report["self_collisions"]),
                     str(contact_runs), fmt_clearance(mc), fmt_failures(counts)])
        print(f"heldout: {label}: {report['succeeded']}/{report['runs']} succeeded, "
              f"{report['collisions']} contact steps, {wall:.0f} s", file=sys.stderr, flush=True)
        for k in ("runs", "succeeded", "reached", "collisions", "self_collisions"):
            tot[k] += report[k]
        tot["contact_runs"] += contact_runs
        if mc is not None and (tot["min_clearance_m"] is None or mc < tot["min_clearance_m"]):
            tot["min_clearance_m"] = mc
        for g, n in counts.items():
            tot["failures"][g] = tot["failures"].get(g, 0) + n
    wall_all = time.monotonic() - t_all
    rows.append(["**total**", "", str(tot["runs"]), str(tot["succeeded"]), str(tot["reached"]),
                 str(tot["collisions"]), str(tot["self_collisions"]), str(tot["contact_runs"]),
                 fmt_clearance(tot["min_clearance_m"]), fmt_failures(tot["failures"])])

    head = ["scene", "seeds", "runs", "succeeded", "reached", "contact steps",
            "self-contact steps", "runs with contact", "min clearance", "failures by reason"]
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    commit = git_commit()
    sets = " ".join(f"--set {kv}" for kv in a.set) or "defaults"
    print(f"\n{tot['runs']} runs, {sets}, {'quick' if a.quick else 'full'} list, "
          f"tree {commit or 'unknown'}, {wall_all:.0f} s wall"
          f"{'' if a.jobs is None else f' with --jobs {a.jobs}'}.")

    if a.json:
        doc = {"bin": binary, "commit": commit, "sets": a.set, "jobs": a.jobs,
               "quick": a.quick, "wall_s": wall_all, "scenes": raw, "total": tot}
        with open(a.json, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
    return 2 if any_error else 0


if __name__ == "__main__":
    sys.exit(main())
