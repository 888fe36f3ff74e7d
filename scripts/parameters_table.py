#!/usr/bin/env python3
"""Writes the settings table of docs/parameters.md from the code.

    scripts/parameters_table.py [--bin target/release/twin] [--check]

One row per key of `twin config`: the key, the twin's default, the thesis preset's value
(`twin config --preset thesis`) and the first sentence of the field's doc comment in the source.
The table sits between the markers `<!-- settings:begin -->` and `<!-- settings:end -->`.
With --check, exits 1 when the file's table differs from the generated one (what CI could run).
"""
import argparse, re, subprocess, sys, tomllib

SOURCES = {
    "": ("src/sim/config.rs", "RunConfig"),
    "limits": ("src/params.rs", "MotionLimits"),
    "lidar": ("src/params.rs", "LidarParams"),
    "planner": ("src/params.rs", "PlannerParams"),
    "perception": ("src/params.rs", "PerceptionParams"),
    "map": ("src/params.rs", "MapParams"),
    "mpc": ("src/params.rs", "MpcParams"),
    "physics": ("src/world/physics.rs", "PhysicsParams"),
    "truth": ("src/world/truth.rs", "TruthParams"),
}

def field_docs(path, struct):
    text = open(path, encoding="utf-8").read()
    m = re.search(r"pub struct " + struct + r"\s*\{(.*?)\n\}", text, re.S)
    docs, cur = {}, []
    for line in m.group(1).split("\n"):
        s = line.strip()
        if s.startswith("///"):
            cur.append(s[3:].strip())
        elif s.startswith("pub "):
            name = s[4:].split(":")[0].strip()
            doc = " ".join(cur)
            # the first sentence
            first = re.split(r"(?<=\.)\s", doc, maxsplit=1)[0]
            if ";" in first:
                first = first.split(";")[0].rstrip() + "."
            docs[name] = first.replace("|", "\\|")
            cur = []
        elif not s.startswith("#"):
            cur = []
    return docs

def fmt(v):
    if isinstance(v, float):
        if v != v:
            return "nan"
        if v in (float("inf"), float("-inf")):
            return "inf" if v > 0 else "-inf"
        return repr(v) if (abs(v) < 1e6 or v == 0) else f"{v:.3g}"
    if isinstance(v, list):
        if len(set(map(repr, v))) == 1:
            return f"{fmt(v[0])} × {len(v)}"
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)

def flatten(tree):
    for k, v in tree.items():
        if isinstance(v, dict):
            for k2, v2 in v.items():
                yield k, k2, v2
        else:
            yield "", k, v

def table(binary):
    default = tomllib.loads(subprocess.run([binary, "config"], check=True, capture_output=True, text=True).stdout)
    thesis = tomllib.loads(subprocess.run([binary, "config", "--preset", "thesis"], check=True, capture_output=True, text=True).stdout)
    docs = {sec: field_docs(*src) for sec, src in SOURCES.items()}
    th = {(s, k): v for s, k, v in flatten(thesis)}
    rows = ["| key | default | `--preset thesis` | meaning |", "|---|---|---|---|"]
    for sec, key, v in flatten(default):
        name = f"{sec}.{key}" if sec else key
        t = th.get((sec, key))
        same = t is not None and fmt(t) == fmt(v)
        rows.append(f"| `{name}` | {fmt(v)} | {'=' if same else fmt(t)} | {docs.get(sec, {}).get(key, '')} |")
    return "\n".join(rows) + f"\n\n{len(rows) - 2} settings; `=`: the thesis preset keeps the default.\n"

def main():
    p = argparse.ArgumentParser()
    p.add_argument("--bin", default="target/release/twin")
    p.add_argument("--file", default="docs/parameters.md")
    p.add_argument("--check", action="store_true")
    a = p.parse_args()
    text = open(a.file, encoding="utf-8").read()
    begin, end = "<!-- settings:begin -->\n", "<!-- settings:end -->"
    i, j = text.index(begin) + len(begin), text.index(end)
    new = text[:i] + table(a.bin) + text[j:]
    if a.check:
        sys.exit(0 if new == text else 1)
    open(a.file, "w", encoding="utf-8").write(new)

main()
