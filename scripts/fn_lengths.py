#!/usr/bin/env python3
"""Lists the functions of src/ longer than a threshold (default 120 lines), longest first.

    scripts/fn_lengths.py [--min N] [DIR]

A function runs from its `fn` line to the line of its matching closing brace (braces inside
strings, chars and comments are skipped). Functions preceded by a `// table:` comment line are
tables by design and listed apart.
"""
import argparse, os, re, sys

FN = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)')

def strip(line, state):
    out = []
    i = 0
    while i < len(line):
        c = line[i]
        if state['block']:
            if line.startswith('*/', i):
                state['block'] = False; i += 2; continue
            i += 1; continue
        if state['str']:
            if c == '\\': i += 2; continue
            if c == '"': state['str'] = False
            i += 1; continue
        if line.startswith('//', i): break
        if line.startswith('/*', i): state['block'] = True; i += 2; continue
        if c == '"': state['str'] = True; i += 1; continue
        if c == "'":
            m = re.match(r"'(\\.|[^\\'])'", line[i:])
            if m: i += len(m.group(0)); continue
        out.append(c); i += 1
    return ''.join(out)

def functions(path):
    lines = open(path, encoding='utf-8').read().split('\n')
    res = []
    for n, l in enumerate(lines):
        m = FN.match(l)
        if not m: continue
        table = n > 0 and any('// table:' in lines[j] for j in range(max(0, n - 3), n))
        depth, started, state = 0, False, {'block': False, 'str': False}
        for k in range(n, len(lines)):
            s = strip(lines[k], state)
            if not started and ';' in s and '{' not in s:
                break  # a declaration without a body
            for c in s:
                if c == '{': depth += 1; started = True
                elif c == '}': depth -= 1
            if started and depth == 0:
                res.append((k - n + 1, m.group(6), n + 1, table))
                break
    return res

def main():
    p = argparse.ArgumentParser()
    p.add_argument('--min', type=int, default=120)
    p.add_argument('dir', nargs='?', default='src')
    a = p.parse_args()
    found = []
    for root, _, files in os.walk(a.dir):
        for f in files:
            if f.endswith('.rs'):
                path = os.path.join(root, f)
                for length, name, line, table in functions(path):
                    if length > a.min:
                        found.append((length, f"{path}:{line}", name, table))
    found.sort(reverse=True)
    for length, where, name, table in found:
        print(f"{length:5d}  {name:30s} {where}{'  (table)' if table else ''}")
    print(f"{sum(1 for f in found if not f[3])} functions over {a.min} lines ({sum(1 for f in found if f[3])} tables)")
    sys.exit(0)

main()
