#!/usr/bin/env python3
"""Draws one figure with the runs of `nxtloop compare`, one colour per controller.

orientation: the heading error against time, and both motor powers (A solid, B dashed).
path: the trajectories over the waypoints, and the distance to the current waypoint.
Under them, the table nxtloop compare printed (settle time, overshoot, final error, energy).

Usage: plot_compare.py --out OUT.png --table compare.csv NAME=RUN.csv NAME=RUN.csv ...
"""
import argparse
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_run import number, waypoints  # noqa: E402  (installed beside it)

COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]


def read(path):
    rows = list(csv.DictReader(open(path)))
    if not rows:
        raise SystemExit(f"plot_compare.py: {path} has no rows")
    return {k: [number(r[k]) for r in rows] for k in rows[0].keys()}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--table", required=True)
    ap.add_argument("runs", nargs="+", metavar="NAME=RUN.csv")
    a = ap.parse_args()
    runs = []
    for spec in a.runs:
        name, _, path = spec.partition("=")
        if not path:
            raise SystemExit(f"plot_compare.py: expected NAME=RUN.csv, not {spec}")
        runs.append((name, read(path)))
    table = list(csv.DictReader(open(a.table)))
    path_runs = any(not math.isnan(v) for v in runs[0][1]["x_m"])

    fig = plt.figure(figsize=(11, 8.5))
    grid = fig.add_gridspec(3, 2, height_ratios=[3, 3, 1.2])
    if not path_runs:
        ax1 = fig.add_subplot(grid[0, :])
        ax2 = fig.add_subplot(grid[1, :], sharex=ax1)
        for i, (name, col) in enumerate(runs):
            c = COLOURS[i % len(COLOURS)]
            ax1.plot(col["t_s"], col["error_deg"], color=c, label=name)
            ax2.plot(col["t_s"], col["power_a"], color=c, label=f"{name}: A (left)")
            ax2.plot(col["t_s"], col["power_b"], color=c, ls="--", label=f"{name}: B (right)")
        target = runs[0][1]["target_deg"][0]
        ax1.axhline(0, color="grey", lw=0.6)
        ax1.set_ylabel("error (degrees)")
        ax1.set_title(f"Orientation control to {target:.0f} degrees: the same run, controller by controller")
        ax1.legend(loc="upper right")
        ax1.grid(alpha=0.3)
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("motor power")
        ax2.legend(loc="upper right", ncol=2, fontsize="small")
        ax2.grid(alpha=0.3)
    else:
        ax1 = fig.add_subplot(grid[0:2, 0])
        ax2 = fig.add_subplot(grid[0:2, 1])
        col0 = runs[0][1]
        ref = [(100 * col0["x_m"][0], 100 * col0["y_m"][0])] + [(100 * x, 100 * y) for x, y in waypoints(col0)]
        ax1.plot([p[0] for p in ref], [p[1] for p in ref], "k--", lw=1, label="reference")
        ax1.plot([p[0] for p in ref[1:]], [p[1] for p in ref[1:]], "ks", label="waypoints")
        for i, (name, col) in enumerate(runs):
            c = COLOURS[i % len(COLOURS)]
            ax1.plot([100 * v for v in col["x_m"]], [100 * v for v in col["y_m"]], color=c, label=name)
            ax2.plot(col["t_s"], [100 * v for v in col["distance_m"]], color=c, label=name)
        ax1.set_xlabel("x (cm)")
        ax1.set_ylabel("y (cm)")
        ax1.set_title("Path tracking: the same run, controller by controller")
        ax1.set_aspect("equal", adjustable="datalim")
        ax1.legend(loc="best")
        ax1.grid(alpha=0.3)
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("distance to the waypoint (cm)")
        ax2.legend(loc="upper right")
        ax2.grid(alpha=0.3)
    ax3 = fig.add_subplot(grid[2, :])
    ax3.axis("off")
    if path_runs:
        head = ["controller", "arrived (s)", "strayed from the route (cm)", "final distance (cm)", "energy (power s)"]
    else:
        head = ["controller", "settled within 2 deg (s)", "overshoot (deg)", "final error (deg)", "energy (power s)"]
    cells = []
    for r in table:
        settle = r["settle_s"] if r["settle_s"] else "no"
        if settle != "no":
            settle = f"{float(settle):.2f}"
        cells.append([r["controller"], settle, f"{float(r['overshoot']):.2f}", f"{float(r['final_error']):.2f}",
                      f"{float(r['energy']):.1f}"])
    t = ax3.table(cellText=cells, colLabels=head, loc="center", cellLoc="center")
    t.scale(1, 1.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)


if __name__ == "__main__":
    main()
