#!/usr/bin/env python3
"""Convert one run folder of a batch into the 3-D map and scenario files of lacam3's 3-D build.

Input  RUN_DIR/scenario.toml  ([room] size, [[obstacle]] boxes)
       RUN_DIR/summary.json   (uavs[].start/goal cells, status, arrival times)
Output OUT_DIR/room.map3d     size X Y Z / obstacles N / one line "x y z" per obstacle cell
       OUT_DIR/agents.scen3d  agents N / one line "sx sy sz gx gy gz" per UAV, in id order
       OUT_DIR/meta.json      seed, uavs, free_cells, lower_bound, makespan_s, outcome, ...

Obstacles (docs/files.md, section 1.1): `min`/`max` are in cells, each box is the set of cells
with  min <= (i, j, k) < max  (min inclusive, max exclusive); boxes may overlap, the obstacles
are their union. Scenarios with [random] obstacles are not supported (explicit boxes only; a
batch's runs/<run>/scenario.toml has them written out).

lower_bound is the makespan lower bound in moves: the largest, over the UAVs, BFS distance from
start to goal on the 6-connected grid of free cells.

makespan_s (the swarm's makespan, seconds) is taken from summary.json's makespan_s if present,
else from the batch's batch.csv (the row whose `folder` is this run; the batch.csv given with
--batch-csv, else the first one found in the folders above RUN_DIR, following symlinks), else
the time the last UAV arrived when every UAV reached its goal.

Usage: export.py RUN_DIR OUT_DIR [--batch-csv FILE ...]      (prints meta.json)
"""
import argparse
import csv
import json
import os
import tomllib

from check import lower_bound


def obstacle_cells(scn):
    X, Y, Z = scn.get("room", {}).get("size", [12, 12, 12])
    if "random" in scn and "obstacles" in scn["random"]:
        raise SystemExit("scenario uses [random] obstacles = d: not supported by export.py "
                         "(only explicit [[obstacle]] boxes)")
    obs = set()
    for k, box in enumerate(scn.get("obstacle", [])):
        lo, hi = box["min"], box["max"]
        assert len(lo) == 3 and len(hi) == 3, f"obstacle[{k}]"
        for a in range(3):
            assert 0 <= lo[a] < hi[a] <= (X, Y, Z)[a], f"obstacle[{k}] {lo} {hi} outside room"
        for x in range(lo[0], hi[0]):
            for y in range(lo[1], hi[1]):
                for z in range(lo[2], hi[2]):
                    obs.add((x, y, z))
    return (X, Y, Z), obs


def _row_in(batch_csv, run_dir):
    """The row of batch_csv whose `folder` (relative to batch_csv's folder) is run_dir, or has
    run_dir's name."""
    base = os.path.dirname(os.path.abspath(batch_csv))
    with open(batch_csv, newline="") as f:
        for row in csv.DictReader(f):
            folder = row.get("folder", "")
            if folder and (os.path.realpath(os.path.join(base, folder)) == run_dir
                           or os.path.basename(folder.rstrip("/")) == os.path.basename(run_dir)):
                return row
    return None


def find_batch_row(run_dir, batch_csvs=()):
    """This run's row of its batch's batch.csv, or None.

    With batch_csvs: the first of those files holding a row for the run. Without: the
    batch.csv in the folders above the run folder (run folders may be symlinks into a batch;
    the real path is used)."""
    run_dir = os.path.realpath(run_dir)
    if batch_csvs:
        for p in batch_csvs:
            row = _row_in(p, run_dir)
            if row is not None:
                return row
        return None
    d = os.path.dirname(run_dir)
    for _ in range(4):
        p = os.path.join(d, "batch.csv")
        if os.path.exists(p):
            row = _row_in(p, run_dir)
            if row is not None:
                return row
        d = os.path.dirname(d)
    return None


def load_run(run_dir):
    """A run folder's scenario and summary, the room's size, its obstacle cells and its free cells."""
    with open(os.path.join(run_dir, "scenario.toml"), "rb") as f:
        scn = tomllib.load(f)
    with open(os.path.join(run_dir, "summary.json")) as f:
        summ = json.load(f)
    (X, Y, Z), obs = obstacle_cells(scn)
    free = {(x, y, z) for x in range(X) for y in range(Y) for z in range(Z)} - obs
    return scn, summ, (X, Y, Z), obs, free


def export(run_dir, out_dir, batch_csvs=()):
    scn, summ, (X, Y, Z), obs, free = load_run(run_dir)

    uavs = sorted(summ["uavs"], key=lambda u: u["id"])
    assert [u["id"] for u in uavs] == list(range(len(uavs))), "uav ids not 0..N-1"
    starts = [tuple(u["start"]) for u in uavs]
    goals = [tuple(u["goal"]) for u in uavs]
    for i, (s, g) in enumerate(zip(starts, goals)):
        assert s in free, f"uav {i} start {s} is in an obstacle or outside the room"
        assert g in free, f"uav {i} goal {g} is in an obstacle or outside the room"
    assert len(set(starts)) == len(starts), "duplicate starts"
    assert len(set(goals)) == len(goals), "duplicate goals"

    # the summary's start/goal must agree with scenario.toml's [[uav]] tables if present
    if "uav" in scn:
        assert [tuple(u["start"]) for u in scn["uav"]] == starts
        assert [tuple(u["goal"]) for u in scn["uav"]] == goals

    lb = lower_bound(free, starts, goals)
    assert lb is not None, "a start cannot reach its goal"

    outcome = summ.get("outcome", summ.get("status"))
    makespan_s, src = None, None
    if summ.get("makespan_s") is not None:
        makespan_s, src = summ["makespan_s"], "summary.makespan_s"
    else:
        row = find_batch_row(run_dir, batch_csvs)
        if row is not None and row.get("makespan_s", "") != "":
            makespan_s, src = float(row["makespan_s"]), "batch.csv"
        elif all(u.get("reached") and u.get("arrival_time_s") is not None for u in uavs):
            makespan_s, src = max(u["arrival_time_s"] for u in uavs), "max(uavs.arrival_time_s)"

    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "room.map3d"), "w") as f:
        f.write(f"size {X} {Y} {Z}\nobstacles {len(obs)}\n")
        for c in sorted(obs, key=lambda c: (c[2], c[1], c[0])):
            f.write(f"{c[0]} {c[1]} {c[2]}\n")
    with open(os.path.join(out_dir, "agents.scen3d"), "w") as f:
        f.write(f"agents {len(starts)}\n")
        for s, g in zip(starts, goals):
            f.write(f"{s[0]} {s[1]} {s[2]} {g[0]} {g[1]} {g[2]}\n")
    meta = {
        "run": os.path.basename(os.path.normpath(run_dir)),
        "seed": summ.get("seed", scn.get("seed")),
        "scenario": summ.get("scenario"),
        "room_size": [X, Y, Z],
        "uavs": len(starts),
        "obstacle_cells": len(obs),
        "free_cells": len(free),
        "lower_bound": lb,
        "makespan_s": makespan_s,
        "makespan_source": src,
        "outcome": outcome,
        "sim_time_s": summ.get("sim_time_s"),
        "max_moves": max((u.get("moves", 0) for u in uavs), default=0),
        "policy": (summ.get("policy") or {}).get("kind"),
    }
    with open(os.path.join(out_dir, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
    return meta


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (scenario.toml, summary.json)")
    ap.add_argument("out_dir", metavar="OUT_DIR", help="where to write the instance files")
    ap.add_argument("--batch-csv", action="append", default=[], metavar="FILE",
                    help="batch.csv to take makespan_s from (repeatable); default: the one "
                         "in the folders above RUN_DIR")
    args = ap.parse_args()
    print(json.dumps(export(args.run_dir, args.out_dir, args.batch_csv), indent=1))


if __name__ == "__main__":
    main()
