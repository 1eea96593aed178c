"""Draws success.png from the nine folders wind-0 … wind-8 beside this file (their results.csv):
success, containment violations and tracking error p99 against the mean wind, both motions.
Run from this folder: python3 plot.py (matplotlib)."""
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

speeds = list(range(9))
rows = {m: [] for m in ("stop", "continuous")}
for u in speeds:
    for r in csv.DictReader(open(f"wind-{u}/results.csv")):
        motion = "continuous" if r["policy"].endswith("continuous") else "stop"
        rows[motion].append(r)

fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
for motion, style in (("stop", "o-"), ("continuous", "s--")):
    r = rows[motion]
    axes[0].plot(speeds, [100 * float(x["success_rate"]) for x in r], style, label=motion)
    axes[1].plot(speeds, [int(x["containment_violations"]) for x in r], style, label=motion)
    if motion == "continuous":
        axes[2].plot(speeds, [100 * float(x["tracking_error_p99_m"]) for x in r], style, color="C1", label=motion)
axes[0].set_ylabel("success [%]")
axes[1].set_ylabel("containment violations (30 runs)")
axes[2].set_ylabel("tracking error p99, worst UAV [cm]")
for ax in axes:
    ax.set_xlabel("mean wind [m/s] (gusts σ = a quarter of it)")
    ax.grid(True, alpha=0.4)
    ax.legend()
fig.suptitle("20 UAVs in the paper room, pibt, seeds 0–29, integral action on")
fig.tight_layout()
fig.savefig("success.png", dpi=110)
