"""Draws success_vs_share.png from batch.csv and free_cells.csv beside this file: the share of
runs in which every UAV reached its goal, against the share of the room's free cells that hold
a UAV (UAVs / free cells, averaged over the seeds of a count), one line per policy.
Run from this folder: python3 plot.py (matplotlib)."""
import csv
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

free = {int(r["seed"]): int(r["free_cells"]) for r in csv.DictReader(open("free_cells.csv"))}
runs = defaultdict(list)
for r in csv.DictReader(open("batch.csv")):
    runs[(r["policy"], int(r["uavs"]))].append(r)

fig, ax = plt.subplots(figsize=(7, 4.2))
for policy, style in (("paper", "o:"), ("pibt", "s--"), ("pibt_make_way", "D-")):
    counts = sorted(u for p, u in runs if p == policy)
    share, success = [], []
    for u in counts:
        rows = runs[(policy, u)]
        share.append(100 * sum(u / free[int(r["seed"])] for r in rows) / len(rows))
        success.append(100 * sum(r["status"] == "success" for r in rows) / len(rows))
    ax.plot(share, success, style, label=policy)
ax.set_xlabel("free cells holding a UAV [%]")
ax.set_ylabel("runs with every UAV on its goal [%]")
ax.set_ylim(-3, 103)
ax.grid(True, alpha=0.4)
ax.legend()
ax.set_title("10 × 10 × 4 rooms, 15 % obstacle cells, stop motion, seeds 0–9")
fig.tight_layout()
fig.savefig("success_vs_share.png", dpi=110)
