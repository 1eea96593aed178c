"""Draws FOLDER/success_vs_share.png from FOLDER/batch.csv and FOLDER/free_cells.csv: the share
of runs in which every UAV reached its goal, against the share of the room's free cells that
hold a UAV (UAVs / free cells, averaged over the seeds of a count), one line per policy.

    python3 plot_curve.py FOLDER TITLE      (matplotlib)

e.g. python3 plot_curve.py dense-curve "10 × 10 × 4 rooms, 15 % obstacle cells, stop motion, seeds 0–9"
"""
import csv
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

STYLES = {"paper": "o:", "pibt": "s--", "pibt_make_way": "D-", "pibt_group": "^-"}

if len(sys.argv) != 3:
    sys.exit(__doc__)
folder, title = sys.argv[1], sys.argv[2]
free = {int(r["seed"]): int(r["free_cells"]) for r in csv.DictReader(open(os.path.join(folder, "free_cells.csv")))}
runs = defaultdict(list)
for r in csv.DictReader(open(os.path.join(folder, "batch.csv"))):
    if r["status"] == "interrupted":
        continue  # stopped before it ended: neither a success nor a failure
    runs[(r["policy"], int(r["uavs"]))].append(r)
unknown = {p for p, _ in runs} - STYLES.keys()
if unknown:
    sys.exit(f"batch.csv names policies this script has no style for: {sorted(unknown)}")

fig, ax = plt.subplots(figsize=(7, 4.2))
for policy, style in STYLES.items():
    counts = sorted(u for p, u in runs if p == policy)
    if not counts:
        continue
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
ax.set_title(title)
fig.tight_layout()
fig.savefig(os.path.join(folder, "success_vs_share.png"), dpi=110)
