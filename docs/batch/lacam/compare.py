#!/usr/bin/env python3
"""Run LaCAM* (lacam3, built with 3-D grid support) on every run folder under RUNS_ROOT and
compare its makespan with the swarm's runs'.

For each run folder under RUNS_ROOT (any folder holding scenario.toml and summary.json,
symlinks followed), named <run> by its path below RUNS_ROOT (e.g. 80u-seed30):
  1. export.py  -> OUT/inst/<run>/{room.map3d, agents.scen3d, meta.json}
  2. lacam3, from the folder OUT, with lacam3's default (LaCAM*) settings:
       SOLVER -m inst/<run>/room.map3d -i inst/<run>/agents.scen3d -N <uavs>
              -t <time-limit> -s <seed> -v 1 -o inst/<run>/result.txt
     result.txt holds the first solution found (`initial_solution=`) and the best one at the
     time limit (`solution=`); the solver's output goes to inst/<run>/solver_stdout.txt.
  3. check.py validates both solutions and recomputes the lower bound (inst/<run>/check.json).
Then OUT/results.csv (one row per run) and OUT/commands.txt (the solver command lines, to be
run in OUT, with $LACAM3 standing for the solver).

With --first-seeds A..B, also: LaCAM's first solution for each solver seed in A..B
(--no-star: the search stops at its first solution, which is found the same way as in
LaCAM*), each checked, -> OUT/first_solution_seeds.csv (and inst/<run>/first_seed<k>.txt).

The swarm's makespan_s comes from summary.json, else from the batch's batch.csv (see export.py:
--batch-csv, else the batch.csv found above each run folder).

Usage: compare.py RUNS_ROOT --solver PATH --out DIR [--time-limit 10] [--seed 0]
                  [--batch-csv FILE ...] [--first-seeds A..B]
"""
import argparse
import csv
import json
import os
import resource
import shlex
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import check  # noqa: E402
import export  # noqa: E402

# Time of one move (one cell) of a lone UAV in stop motion, in seconds, to turn the swarm's makespan_s
# into moves: a 9-cell straight flight arrives at 42.23 s, a 1-cell one at 4.63 s, so
# (42.23 - 4.63) / 8 = 4.70 s per cell.
MOVE_S = 4.70

SOLVER_PLACEHOLDER = "$LACAM3"


def fields(time_limit):
    t = f"lacam_{time_limit}s"
    return ["run", "room", "uavs", "free_cells", "lower_bound",
            "lacam_first_makespan", "lacam_first_ms", f"{t}_makespan",
            "makespan_s", "ours_moves", "ours_over_first", "outcome",
            "lacam_first_soc", f"{t}_soc", f"{t}_sum_of_loss", "lacam_lb_internal",
            "checker_valid", "solver_rc", "solver_wall_s", "solver_cpu_s",
            "run_max_moves", "policy"]


def add_ours(row):
    """ours_moves = makespan_s / MOVE_S (1 decimal); ours_over_first = makespan_s / MOVE_S /
    lacam_first_makespan (2 decimals, from the unrounded moves). Empty where an input is empty."""
    row["ours_moves"] = row["ours_over_first"] = ""
    if row.get("makespan_s", "") not in ("", None):
        row["ours_moves"] = round(float(row["makespan_s"]) / MOVE_S, 1)
        if row.get("lacam_first_makespan", "") not in ("", None):
            moves = float(row["makespan_s"]) / MOVE_S
            row["ours_over_first"] = round(moves / int(row["lacam_first_makespan"]), 2)
    return row


def parse_seeds(s):
    """'A..B' (B excluded), 'A..=B', or one seed -> list of ints."""
    if "..=" in s:
        a, b = s.split("..=")
        return list(range(int(a), int(b) + 1))
    if ".." in s:
        a, b = s.split("..")
        return list(range(int(a), int(b)))
    return [int(s)]


def find_runs(root):
    out = []
    for d, _, files in os.walk(root, followlinks=True):
        if "summary.json" in files and "scenario.toml" in files:
            out.append(d)
    return sorted(out)


def path_cost(sol, i):
    """Sum-of-costs contribution of agent i: the timestep it last arrived on its goal."""
    g = sol[-1][i]
    c = len(sol) - 1
    while c > 0 and sol[c - 1][i] == g:
        c -= 1
    return c


def run_solver(solver, args, out_dir):
    """Run solver with args (paths relative to out_dir) in out_dir; return (proc, wall, cpu)."""
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    p = subprocess.run([solver] + args, cwd=out_dir, capture_output=True, text=True)
    wall = time.monotonic() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    return p, wall, cpu


def compare_run(rel, meta, a, cmds):
    T = f"lacam_{a.time_limit}s"
    inst = os.path.join("inst", rel)  # relative to a.out
    od = os.path.join(a.out, inst)
    mp, sc, res = (os.path.join(inst, n) for n in ("room.map3d", "agents.scen3d", "result.txt"))
    args = ["-m", mp, "-i", sc, "-N", str(meta["uavs"]),
            "-t", str(a.time_limit), "-s", str(a.seed), "-v", "1", "-o", res]
    cmds.append(SOLVER_PLACEHOLDER + " " + shlex.join(args))
    res_abs = os.path.join(a.out, res)
    if os.path.exists(res_abs):
        os.remove(res_abs)
    p, wall, cpu = run_solver(a.solver, args, a.out)
    with open(os.path.join(od, "solver_stdout.txt"), "w") as f:
        f.write(p.stdout + p.stderr)
    row = {
        "run": rel, "room": meta["seed"], "uavs": meta["uavs"],
        "free_cells": meta["free_cells"], "lower_bound": meta["lower_bound"],
        "lacam_first_makespan": "", "lacam_first_ms": "", f"{T}_makespan": "",
        # batch.csv may hold e.g. 167.42000000000002 (float printing); 3 decimals are exact
        "makespan_s": round(meta["makespan_s"], 3) if meta["makespan_s"] is not None else "",
        "outcome": meta["outcome"],
        "lacam_first_soc": "", f"{T}_soc": "", f"{T}_sum_of_loss": "",
        "lacam_lb_internal": "", "checker_valid": False, "solver_rc": p.returncode,
        "solver_wall_s": round(wall, 2), "solver_cpu_s": round(cpu, 2),
        "run_max_moves": meta["max_moves"], "policy": meta["policy"],
    }
    if p.returncode == 0 and os.path.exists(res_abs):
        chk = check.check_files(os.path.join(a.out, mp), os.path.join(a.out, sc), res_abs)
        hdr, blocks = check.parse_result(res_abs)
        assert chk["lower_bound"] == meta["lower_bound"], (rel, chk["lower_bound"])
        if chk["solved"]:
            row["lacam_first_makespan"] = chk["initial_solution"]["makespan"]
            row["lacam_first_ms"] = hdr.get("comp_time_initial_solution", "")
            row[f"{T}_makespan"] = chk["solution"]["makespan"]
            row[f"{T}_soc"] = hdr.get("soc", "")
            row[f"{T}_sum_of_loss"] = hdr.get("sum_of_loss", "")
            if blocks.get("initial_solution"):
                row["lacam_first_soc"] = sum(path_cost(blocks["initial_solution"], i)
                                             for i in range(meta["uavs"]))
        row["lacam_lb_internal"] = hdr.get("makespan_lb", "")
        row["checker_valid"] = chk["all_valid"]
        with open(os.path.join(od, "check.json"), "w") as f:
            json.dump(chk, f, indent=1)
    return add_ours(row)


def first_seeds_run(rel, meta, a, seeds, cmds):
    inst = os.path.join("inst", rel)
    mp, sc = os.path.join(inst, "room.map3d"), os.path.join(inst, "agents.scen3d")
    ms, ts = [], []
    for k in seeds:
        res = os.path.join(inst, f"first_seed{k}.txt")
        args = ["-m", mp, "-i", sc, "-N", str(meta["uavs"]), "-t", str(a.time_limit),
                "-s", str(k), "--no-star", "-v", "0", "-o", res]
        cmds.append(SOLVER_PLACEHOLDER + " " + shlex.join(args))
        p, _, _ = run_solver(a.solver, args, a.out)
        assert p.returncode == 0, (rel, k, p.stdout + p.stderr)
        res_abs = os.path.join(a.out, res)
        c = check.check_files(os.path.join(a.out, mp), os.path.join(a.out, sc), res_abs)
        assert c["all_valid"], (rel, k, c)
        assert c["initial_solution"]["makespan"] == c["solution"]["makespan"]
        h, _ = check.parse_result(res_abs)
        ms.append(c["solution"]["makespan"])
        ts.append(int(h["comp_time_initial_solution"]))
    tag = f"seeds{seeds[0]}_{seeds[-1]}"
    return {"run": rel, "uavs": meta["uavs"], "lower_bound": meta["lower_bound"],
            f"first_makespan_{tag}": " ".join(map(str, ms)),
            f"first_ms_{tag}": " ".join(map(str, ts)),
            "min": min(ms), "max": max(ms)}


def write_csv(path, rows, fieldnames):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fieldnames)
        w.writeheader()
        w.writerows(rows)


def main():
    ap = argparse.ArgumentParser(description="Run lacam3 (3-D) on every run folder of a batch "
                                             "and compare makespans.")
    ap.add_argument("root", metavar="RUNS_ROOT", help="folder holding the run folders "
                    "(e.g. a batch's runs/)")
    ap.add_argument("--solver", required=True, help="lacam3's main binary (3-D build)")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder")
    ap.add_argument("--time-limit", type=int, default=10, help="solver time limit, s (10)")
    ap.add_argument("--seed", type=int, default=0, help="solver seed (0)")
    ap.add_argument("--batch-csv", action="append", default=[], metavar="FILE",
                    help="batch.csv to take makespan_s from (repeatable); default: the "
                         "batch.csv above each run folder")
    ap.add_argument("--first-seeds", metavar="A..B",
                    help="also the first solution for solver seeds A..B (B excluded), "
                         "-> first_solution_seeds.csv")
    a = ap.parse_args()
    a.solver = os.path.abspath(a.solver)
    if not os.access(a.solver, os.X_OK):
        sys.exit(f"--solver {a.solver}: not an executable")
    seeds = parse_seeds(a.first_seeds) if a.first_seeds else []

    runs = find_runs(a.root)
    if not runs:
        sys.exit(f"no run folders (scenario.toml + summary.json) under {a.root}")
    print(f"{len(runs)} run folders under {a.root}", flush=True)
    os.makedirs(a.out, exist_ok=True)
    rows, first_rows, cmds = [], [], []
    for rd in runs:
        rel = os.path.relpath(rd, a.root)
        if rel == ".":
            rel = os.path.basename(os.path.abspath(rd))
        meta = export.export(rd, os.path.join(a.out, "inst", rel), a.batch_csv)
        row = compare_run(rel, meta, a, cmds)
        print(json.dumps({k: row[k] for k in fields(a.time_limit)[:11]}), flush=True)
        rows.append(row)
        if seeds:
            first_rows.append(first_seeds_run(rel, meta, a, seeds, cmds))
            print(json.dumps(first_rows[-1]), flush=True)

    write_csv(os.path.join(a.out, "results.csv"), rows, fields(a.time_limit))
    if first_rows:
        write_csv(os.path.join(a.out, "first_solution_seeds.csv"), first_rows,
                  list(first_rows[0]))
    with open(os.path.join(a.out, "commands.txt"), "w") as f:
        f.write(f"# run in this folder; {SOLVER_PLACEHOLDER} is lacam3's main binary "
                "(3-D build)\n")
        f.write("\n".join(cmds) + "\n")
    print(f"wrote {os.path.join(a.out, 'results.csv')}", flush=True)


if __name__ == "__main__":
    main()
