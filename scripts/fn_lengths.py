#!/usr/bin/env python3
# Lists the Rust functions longer than N lines (brace matching; strings and comments roughly skipped): `python3 scripts/fn_lengths.py 80 src`.
import sys, os, re
N = int(sys.argv[1]); dirs = sys.argv[2:] or ['src']
pat = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)')
res = []
for d in dirs:
    for root, _, files in os.walk(d):
        for f in files:
            if not f.endswith('.rs'): continue
            p = os.path.join(root, f)
            lines = open(p).read().split('\n')
            i = 0
            while i < len(lines):
                m = pat.match(lines[i])
                if m:
                    depth = 0; started = False; j = i
                    while j < len(lines):
                        s = re.sub(r'"(\\.|[^"\\])*"', '""', lines[j])
                        s = re.sub(r"'(\\.|[^'\\])'", "''", s)
                        s = s.split('//')[0]
                        if ';' in s and not started and '{' not in s: break
                        for ch in s:
                            if ch == '{': depth += 1; started = True
                            elif ch == '}': depth -= 1
                        if started and depth <= 0: break
                        j += 1
                    if started:
                        L = j - i + 1
                        if L > N: res.append((L, p, i+1, m.group(6)))
                i += 1
for L, p, ln, name in sorted(res, reverse=True): print(f"{L:4d} {p}:{ln} {name}")
