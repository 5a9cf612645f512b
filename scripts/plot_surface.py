#!/usr/bin/env python3
# Plots the control surface written by `nxtloop surface`: the fuzzy PD's u over the scaled
# inputs (E, R), with the square |E|, |R| <= L and its diagonals, where the regions meet; or,
# with --raw, any controller's u over the raw inputs the loop feeds (error, rate).
# Usage: plot_surface.py SURFACE.csv OUT.png [--L L] [--raw --title TITLE]
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--L", type=float, default=None)
    ap.add_argument("--raw", action="store_true", help="u over the raw inputs (columns e, r)")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    rows = list(csv.DictReader(open(a.csv)))
    E = np.array([float(r["e" if a.raw else "E"]) for r in rows])
    R = np.array([float(r["r" if a.raw else "R"]) for r in rows])
    U = np.array([float(r["u"]) for r in rows])
    n = int(round(np.sqrt(len(rows))))
    E, R, U = E.reshape(n, n), R.reshape(n, n), U.reshape(n, n)
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_surface(E, R, U, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel("error (deg)" if a.raw else "E = Ge e")
    ax.set_ylabel("rate" if a.raw else "R = Gr r")
    ax.set_zlabel("u" if a.raw else "u* = Gu u")
    ax.set_title(a.title or "Fuzzy PD control surface")
    ax2 = fig.add_subplot(1, 2, 2)
    cs = ax2.contourf(E, R, U, levels=21, cmap="viridis")
    fig.colorbar(cs, ax=ax2, label="u" if a.raw else "u*")
    if a.L:
        L = a.L
        ax2.plot([-L, L, L, -L, -L], [-L, -L, L, L, -L], "w-", lw=1)
        ax2.plot([-L, L], [-L, L], "w--", lw=0.8)
        ax2.plot([-L, L], [L, -L], "w--", lw=0.8)
    if a.raw:
        ax2.set_xlabel("error (deg)")
        ax2.set_ylabel("rate")
        ax2.set_title("u over the inputs the loop feeds")
    else:
        ax2.set_xlabel("E")
        ax2.set_ylabel("R")
        ax2.set_title("Regions: the square |E|,|R| <= L and its diagonals")
        ax2.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
