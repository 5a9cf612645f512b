#!/usr/bin/env python3
"""Draws the paper's figures from a CSV written by `nxtloop run`.

orientation (figure 9): the heading error and both motor powers against the iteration.
path (figure 11): the waypoints and the actual trajectory in centimetres, and the distance
to the current waypoint against time.

Usage: plot_run.py RUN.csv OUT.png   (the experiment is told by the columns filled in)
"""
import argparse
import csv
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def number(s):
    return float(s) if s not in ("", None) else math.nan


def waypoints(col):
    """The waypoints a path run aimed at, in order (metres), from its target columns."""
    wps = []
    for x, y in zip(col["target_x_m"], col["target_y_m"]):
        if not math.isnan(x) and (not wps or wps[-1] != (x, y)):
            wps.append((x, y))
    return wps


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv")
    ap.add_argument("png")
    a = ap.parse_args()
    rows = list(csv.DictReader(open(a.csv)))
    if not rows:
        raise SystemExit(f"plot_run.py: {a.csv} has no rows")
    col = {k: [number(r[k]) for r in rows] for k in rows[0].keys()}
    path = any(not math.isnan(v) for v in col["x_m"])
    if not path:
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        ax1.plot(col["cycle"], col["error_deg"], color="tab:blue")
        ax1.axhline(0, color="grey", lw=0.6)
        ax1.set_ylabel("error (degrees)")
        ax1.set_title(f"Orientation control to {col['target_deg'][0]:.0f} degrees (paper, figure 9)")
        ax1.grid(alpha=0.3)
        ax2.plot(col["cycle"], col["power_a"], label="motor A (left)", color="tab:green")
        ax2.plot(col["cycle"], col["power_b"], label="motor B (right)", color="tab:red")
        ax2.set_xlabel("iteration")
        ax2.set_ylabel("motor power")
        ax2.legend(loc="upper right")
        ax2.grid(alpha=0.3)
    else:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5))
        xs = [100 * v for v in col["x_m"]]
        ys = [100 * v for v in col["y_m"]]
        ref = [(xs[0], ys[0])] + [(100 * x, 100 * y) for x, y in waypoints(col)]
        ax1.plot([p[0] for p in ref], [p[1] for p in ref], "k--", lw=1, label="reference")
        ax1.plot([p[0] for p in ref[1:]], [p[1] for p in ref[1:]], "ks", label="waypoints")
        ax1.plot(xs, ys, color="tab:blue", label="robot (odometry)")
        ax1.set_xlabel("x (cm)")
        ax1.set_ylabel("y (cm)")
        ax1.set_title("Path tracking (paper, figure 11)")
        ax1.set_aspect("equal", adjustable="datalim")
        ax1.legend(loc="best")
        ax1.grid(alpha=0.3)
        ax2.plot(col["t_s"], [100 * v for v in col["distance_m"]], color="tab:purple")
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("distance to the waypoint (cm)")
        ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
