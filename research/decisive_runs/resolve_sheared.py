"""Solve stored steps of a rheometer run again, on other grids and/or passive: the grid check in the
sheared state and the decomposition of the active-passive difference (issue: the 30 % result
against its weak links).  One JSON line per (step, grid, passive) on stdout.

    python research/decisive_runs/resolve_sheared.py RUN.h5 --steps 400,800 --grids 367,460,550
    python research/decisive_runs/resolve_sheared.py RUN.h5 --every 10 --passive
    python research/decisive_runs/resolve_sheared.py RUN.h5 --every 10 --shares

RUN.h5 is a run file or its trajectory (``trajectories/<run>.h5``).  ``--every K``: every K-th
complete step.  One method is built per grid and reused across steps.
"""

from __future__ import annotations

import argparse
import json

from squirm.io import read
from squirm.scenes import build_method, scene_from_file
from squirm.studies.resolve import resolve_step


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--steps", default="", help="comma-separated step indices")
    ap.add_argument("--every", type=int, default=0, help="every K-th complete step instead")
    ap.add_argument("--grids", default="", help="comma-separated grids (default: the run's)")
    ap.add_argument("--passive", action="store_true", help="solve with every disk passive (alpha = 0)")
    ap.add_argument("--shares", action="store_true",
                    help="eta_app, eta_passive and each disk's exact share of their difference, one factorisation")
    a = ap.parse_args()
    d = read(a.run)
    K = d["complete_steps"]
    steps = list(range(0, K, a.every)) if a.every else [int(s) for s in a.steps.split(",") if s]
    scene = scene_from_file(d)
    for g in [int(x) for x in a.grids.split(",") if x] or [scene.common.grid]:
        scene.common.grid = g
        method = build_method(scene.box, scene.common)
        for k in steps:
            r = resolve_step(a.run, k, grid=g, passive=a.passive, method=method, shares=a.shares)
            print(json.dumps({"run": a.run, **r}), flush=True)


if __name__ == "__main__":
    main()
