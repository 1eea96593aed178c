#!/usr/bin/env python3
"""Independent checker for lacam3 (3-D variant) solutions.

Reads the 3-D map (size X Y Z / obstacles N / x y z ...), the 3-D scenario
(agents N / sx sy sz gx gy gz ...) and lacam3's output file (the blocks
`solution=` and `initial_solution=`, one line `t:(x,y,z),(x,y,z),...` per
timestep), and checks every solution against the MAPF rules on the
6-connected grid of free cells:
  - timestep 0 is the starts, the last timestep is the goals;
  - every agent, at every step, waits or moves to a 6-neighbour free cell;
  - no two agents in one cell at the same timestep (vertex conflict);
  - no two agents swapping along an edge (swap / edge conflict).
It also computes the makespan lower bound (max over agents of the BFS
distance start -> goal on the free cells) without using lacam3's code.

Usage: check.py MAP SCEN RESULT      (prints JSON; exit 1 if any check fails)
e.g.   check.py inst/80u-seed30/room.map3d inst/80u-seed30/agents.scen3d inst/80u-seed30/result.txt
"""
import json
import re
import sys
from collections import deque

NEIGH = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


def load_map(path):
    tok = open(path).read().split()
    assert tok[0] == "size", "map must start with 'size X Y Z'"
    X, Y, Z = int(tok[1]), int(tok[2]), int(tok[3])
    assert tok[4] == "obstacles"
    n = int(tok[5])
    obs = set()
    for k in range(n):
        c = tuple(int(t) for t in tok[6 + 3 * k: 9 + 3 * k])
        assert all(0 <= c[a] < (X, Y, Z)[a] for a in range(3)), c
        obs.add(c)
    assert len(tok) == 6 + 3 * n, "trailing tokens in map"
    free = {(x, y, z) for x in range(X) for y in range(Y) for z in range(Z)
            if (x, y, z) not in obs}
    return (X, Y, Z), free


def load_scen(path):
    tok = open(path).read().split()
    assert tok[0] == "agents"
    n = int(tok[1])
    starts, goals = [], []
    for k in range(n):
        v = [int(t) for t in tok[2 + 6 * k: 8 + 6 * k]]
        starts.append(tuple(v[:3]))
        goals.append(tuple(v[3:]))
    assert len(tok) == 2 + 6 * n, "trailing tokens in scenario"
    return starts, goals


CELL = re.compile(r"\((-?\d+),(-?\d+),(-?\d+)\)")


def parse_result(path):
    """Return dict of header key=value and the blocks 'solution', 'initial_solution'."""
    header, blocks, cur = {}, {}, None
    for line in open(path):
        line = line.rstrip("\n")
        if line in ("solution=", "initial_solution="):
            cur = line[:-1]
            blocks[cur] = []
            continue
        m = re.match(r"^(\d+):(.*)$", line)
        if cur is not None and m:
            t = int(m.group(1))
            assert t == len(blocks[cur]), f"{cur}: timestep {t} out of order"
            blocks[cur].append([tuple(int(a) for a in c) for c in CELL.findall(m.group(2))])
            continue
        if "=" in line:
            cur = None
            k, v = line.split("=", 1)
            header[k] = v
    return header, blocks


def bfs(free, src):
    dist = {src: 0}
    q = deque([src])
    while q:
        c = q.popleft()
        for d in NEIGH:
            n = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
            if n in free and n not in dist:
                dist[n] = dist[c] + 1
                q.append(n)
    return dist


def lower_bound(free, starts, goals):
    lb = 0
    for s, g in zip(starts, goals):
        d = bfs(free, g)
        if s not in d:
            return None  # unreachable
        lb = max(lb, d[s])
    return lb


def check_solution(free, starts, goals, sol):
    """Return list of error strings (empty = valid)."""
    errs = []
    N = len(starts)
    if not sol:
        return ["empty solution"]
    for t, C in enumerate(sol):
        if len(C) != N:
            errs.append(f"t={t}: {len(C)} positions, expected {N}")
            return errs
        for i, c in enumerate(C):
            if c not in free:
                errs.append(f"t={t} agent {i} at non-free cell {c}")
        if len(set(C)) != N:
            seen = {}
            for i, c in enumerate(C):
                if c in seen:
                    errs.append(f"t={t}: vertex conflict agents {seen[c]},{i} at {c}")
                seen[c] = i
    if [tuple(c) for c in sol[0]] != list(starts):
        errs.append("timestep 0 is not the starts")
    if [tuple(c) for c in sol[-1]] != list(goals):
        errs.append("last timestep is not the goals")
    for t in range(1, len(sol)):
        A, B = sol[t - 1], sol[t]
        where_prev = {c: i for i, c in enumerate(A)}
        for i in range(N):
            a, b = A[i], B[i]
            if a != b and sum(abs(a[k] - b[k]) for k in range(3)) != 1:
                errs.append(f"t={t}: agent {i} jumps {a}->{b}")
            if a != b:
                j = where_prev.get(b)
                if j is not None and j != i and B[j] == a:
                    errs.append(f"t={t}: swap agents {i},{j} on {a}<->{b}")
        if len(errs) > 20:
            break
    return errs


def check_files(map_path, scen_path, result_path):
    _, free = load_map(map_path)
    starts, goals = load_scen(scen_path)
    header, blocks = parse_result(result_path)
    out = {"agents": len(starts), "free_cells": len(free),
           "lower_bound": lower_bound(free, starts, goals),
           "solved": header.get("solved") == "1"}
    ok = True
    for name in ("initial_solution", "solution"):
        sol = blocks.get(name, [])
        if not sol:
            out[name] = {"valid": False, "errors": ["missing/empty"], "makespan": None}
            ok = False
            continue
        errs = check_solution(free, starts, goals, sol)
        out[name] = {"valid": not errs, "errors": errs[:10], "makespan": len(sol) - 1}
        ok = ok and not errs
    out["all_valid"] = ok
    return out


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: check.py MAP SCEN RESULT")
    r = check_files(*sys.argv[1:4])
    print(json.dumps(r, indent=1))
    sys.exit(0 if r["all_valid"] else 1)
