#!/usr/bin/env python3
# Cycles between sibling module files of each crate (a parent module and its children excepted): `python3 scripts/module_cycles.py src/physics src/pipeline src/viz`.
import os, re, sys, itertools
def modpath(root, f):
    rel = os.path.relpath(f, root)[:-3].split(os.sep)
    if rel[-1] in ('mod','lib'): rel = rel[:-1]
    return tuple(rel)
for root in sys.argv[1:]:
    files = [os.path.join(d, f) for d, _, fs in os.walk(root) for f in fs if f.endswith('.rs')]
    mods = {modpath(root, f): f for f in files}
    edges = {}
    for m, f in mods.items():
        src = open(f).read()
        src = re.sub(r'(?s)#\[cfg\(test\)\]\s*mod tests.*', '', src)
        # comments (doc links name modules without using them)
        src = re.sub(r'//[^\n]*', '', src)
        deps = set()
        for mm in re.finditer(r'\b(crate|super)((?:::[a-z_][a-z0-9_]*)+)', src):
            parts = mm.group(2).split('::')[1:]
            base = list(m) if mm.group(1) == 'super' else []
            if mm.group(1) == 'super':
                # super from a file module = its parent module
                base = list(m[:-1]) if not f.endswith('mod.rs') else list(m[:-1])
            path = tuple(base + parts)
            # longest prefix that is a module
            for k in range(len(path), 0, -1):
                if path[:k] in mods: deps.add(path[:k]); break
        deps.discard(m)
        edges[m] = {d for d in deps if not (d == m[:len(d)] or m == d[:len(m)])}  # drop ancestor/descendant
    # find cycles (Tarjan SCC)
    idx = {}; low = {}; st = []; on = set(); out = []; c = [0]
    sys.setrecursionlimit(10000)
    def sc(v):
        idx[v] = low[v] = c[0]; c[0] += 1; st.append(v); on.add(v)
        for w in edges.get(v, ()):
            if w not in idx: sc(w); low[v] = min(low[v], low[w])
            elif w in on: low[v] = min(low[v], idx[w])
        if low[v] == idx[v]:
            comp = []
            while True:
                w = st.pop(); on.discard(w); comp.append(w)
                if w == v: break
            if len(comp) > 1: out.append(comp)
    for v in mods:
        if v not in idx: sc(v)
    print(root, 'cycles:', ['/'.join('::'.join(x) or 'lib' for x in comp) for comp in out] or 'none')
