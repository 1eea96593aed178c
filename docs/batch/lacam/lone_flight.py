#!/usr/bin/env python3
"""The pace of one move for a UAV flying alone the room's longest way, in stop and continuous motion.

For every run folder under RUNS (each with scenario.toml and summary.json, as `launch batch
--keep all` leaves them), this finds the UAVs whose shortest way from start to goal (BFS on the
6-connected free cells, as check.py counts it) is the longest of the run, writes for each of
them a scenario with the same room, obstacles and policy but that UAV alone, flies it in stop and
in continuous motion with `launch run --engine inproc`, and takes its arrival over the moves it
made as the time one move takes a lone UAV (alone it meets obstacles only as it senses them, and
may make more moves than the shortest way has). Of several UAVs with the longest way, the fastest
pace counts. A run's makespan over that pace is its makespan in moves' worth of time, in the
motion it was flown in; with --lacam, the stop-motion makespan of the same room (lacam/results.csv)
is converted too, and both are set against LaCAM*'s first solution.

Output: a CSV, one row per run: run, seed, uavs, lower_bound (moves), lone_uavs (the ids flown),
lone_stop and lone_continuous (each flight as arrival/moves), stop_s_per_move and
continuous_s_per_move (the pace), then for each motion the makespan [s], the makespan in moves
and its ratio to LaCAM*'s first solution (empty where not known), and lacam_first (steps).

Usage: lone_flight.py RUNS --launch PATH/TO/launch --out lone_flight.csv [--lacam results.csv]
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

from check import bfs
from export import find_batch_row, load_run


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise SystemExit(f"lone_flight.py: cannot write the TOML value {v!r}")


def lone_scenario(scn, uav, motion):
    """The scenario's room, obstacles and policy, with `uav` alone, in `motion`."""
    lines = [f"name = {toml_value(scn.get('name', 'room') + '-lone-' + str(uav['id']))}"]
    lines += ["[room]"] + [f"{k} = {toml_value(v)}" for k, v in scn["room"].items()]
    for box in scn.get("obstacle", []):
        lines += ["[[obstacle]]"] + [f"{k} = {toml_value(v)}" for k, v in box.items()]
    lines += ["[[uav]]", f"start = {toml_value(uav['start'])}", f"goal = {toml_value(uav['goal'])}"]
    if "policy" in scn:
        lines += ["[policy]"] + [f"{k} = {toml_value(v)}" for k, v in scn["policy"].items()]
    own = scn.get("motion", {})
    table = dict(own) if own.get("kind", "stop") == motion else {}
    table["kind"] = motion
    lines += ["[motion]"] + [f"{k} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def fly_alone(launch, scenario_text, work):
    path = os.path.join(work, "lone.toml")
    with open(path, "w") as f:
        f.write(scenario_text)
    out = subprocess.run(
        [launch, "run", path, "--engine", "inproc", "--no-record", "--no-trajectory", "--json",
         "--out", os.path.join(work, "out")],
        capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"lone_flight.py: `launch run {path}` failed:\n{out.stderr}")
    summary = json.loads(out.stdout)
    (u,) = summary["uavs"]
    if not u["reached"]:
        raise SystemExit(f"lone_flight.py: a lone UAV did not reach its goal ({summary['reason']})")
    return u["arrival_time_s"], u["moves"]


MOTIONS = ("stop", "continuous")


def run_row(run_dir, launch, work, lacam):
    scn, summ, _, _, free = load_run(run_dir)
    dist = {}
    for u in summ["uavs"]:
        d = bfs(free, tuple(u["goal"]))
        dist[u["id"]] = d[tuple(u["start"])]
    lb = max(dist.values())
    longest = [u for u in summ["uavs"] if dist[u["id"]] == lb]
    # Alone a UAV meets the room's obstacles only as it senses them, and may make a longer way
    # than the shortest: its pace is its arrival over the moves it made. Of several UAVs with the
    # longest way, the fastest pace is taken (the one that counts the most moves for a run).
    flights = {m: [fly_alone(launch, lone_scenario(scn, u, m), work) for u in longest] for m in MOTIONS}
    pace = {m: min(t / n for t, n in flights[m]) for m in MOTIONS}
    motion = scn.get("motion", {}).get("kind", "stop")
    makespan = summ.get("makespan_s")
    if makespan is None:
        row = find_batch_row(run_dir)
        makespan = float(row["makespan_s"]) if row and row.get("makespan_s") else None
    name = os.path.basename(os.path.normpath(run_dir))
    row = {
        "run": name,
        "seed": summ.get("seed", scn.get("seed")),
        "uavs": len(summ["uavs"]),
        "lower_bound": lb,
        "lone_uavs": " ".join(str(u["id"]) for u in longest),
    }
    for m in MOTIONS:
        row[f"lone_{m}"] = " ".join(f"{t:.2f}s/{n}" for t, n in flights[m])
        row[f"{m}_s_per_move"] = f"{pace[m]:.3f}"
    # The run's own makespan, and (from lacam/results.csv) the stop-motion run's and LaCAM*'s.
    makespans = {motion: makespan}
    first = None
    if name in lacam:
        first = int(lacam[name]["lacam_first_makespan"])
        assert int(lacam[name]["lower_bound"]) == lb, f"{name}: another room than results.csv's"
        makespans.setdefault("stop", float(lacam[name]["makespan_s"]))
    for m in MOTIONS:
        ms = makespans.get(m)
        moves = None if ms is None else ms / pace[m]
        row[f"{m}_makespan_s"] = "" if ms is None else f"{ms:.2f}"
        row[f"{m}_moves"] = "" if moves is None else f"{moves:.1f}"
        row[f"{m}_over_first"] = "" if moves is None or first is None else f"{moves / first:.2f}"
    row["lacam_first"] = "" if first is None else first
    return row


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", help="a folder of run folders (searched recursively)")
    p.add_argument("--launch", required=True, help="the launch binary")
    p.add_argument("--lacam", help="lacam/results.csv: adds the stop-motion run's makespan and "
                   "LaCAM*'s first solution, by run name")
    p.add_argument("--out", required=True, help="the CSV to write")
    a = p.parse_args()
    lacam = {}
    if a.lacam:
        with open(a.lacam, newline="") as f:
            lacam = {r["run"]: r for r in csv.DictReader(f)}
    dirs = sorted(
        root for root, _, files in os.walk(a.runs, followlinks=True)
        if "scenario.toml" in files and "summary.json" in files)
    if not dirs:
        raise SystemExit(f"lone_flight.py: no run folder (scenario.toml + summary.json) under {a.runs}")
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for d in dirs:
            rows.append(run_row(d, a.launch, work, lacam))
            r = rows[-1]
            print(f"{r['run']}: lower bound {r['lower_bound']} moves; one move alone "
                  f"{r['stop_s_per_move']} s stopping, {r['continuous_s_per_move']} s continuous",
                  file=sys.stderr)
    with open(a.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
