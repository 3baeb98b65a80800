"""The tail of cut-FEM's promise at paper scale: sheared configurations of the committed rheometer
trajectories solved by cut-FEM at the grid ``--grid auto`` picks for them and by the multipole
method at ``--tol 1e-8`` (the reference); per configuration the worst particle's velocity error
over the mean speed, the worst rotation error over the mean |omega| (the dense-suspension targets
of docs/accuracy.md#choosing-the-grid---grid-auto: tol and 3 tol), and eta_app of both.

    PYTHONPATH=. OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        python research/promise_tail/tail.py [--grids G1,G2,...] [FILE:STEP ...] > research/promise_tail/tail.json

Without configurations, those of ``CASES``; with ``--grids``, cut-FEM at each of those grids
instead of the auto one (the grid ladder), the reference solved once.  One JSON line per solve.
"""

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from squirm.geometry import Particles
from squirm.io import load
from squirm.multipole.method import MultipoleMethod
from squirm.scenes import build_method, resolve_grid, scene_from_file
from squirm.studies.resolve import particle_errors

HERE = Path(__file__).resolve().parents[1]
CASES = [
    "decisive_runs/trajectories/rheometer_0.318_active_s2.h5:400",
    "decisive_runs/trajectories/rheometer_0.318_active_s2.h5:799",
    "decisive_runs/trajectories/rheometer_0.318_passive_s2.h5:700",
    "decisive_runs/trajectories/rheometer_0.318_active_s3.h5:300",
    "decisive_runs/trajectories/rheometer_0.318_active_s3.h5:600",
    "decisive_runs/trajectories/rheometer_0.318_passive_s3.h5:500",
    "decisive_runs/visc_30_seed4/trajectories/rheometer_0.318_active_s4.h5:200",
    "decisive_runs/visc_30_seed4/trajectories/rheometer_0.318_active_s4.h5:399",
    "decisive_runs/visc_30_seed4/trajectories/rheometer_0.318_passive_s4.h5:300",
    "decisive_runs/visc_30_dt002/trajectories/rheometer_0.318_active_s0.h5:350",
]


def case(spec: str, grids: list | None = None) -> list[dict]:
    name, k = spec.rsplit(":", 1)
    path = Path(name) if Path(name).is_absolute() or Path(name).exists() else HERE / name
    run = load(path)
    k = int(k)
    scene = scene_from_file(run)
    # cut-FEM at the grid --grid auto picks, whatever method made the trajectory
    auto = resolve_grid(replace(scene.common, grid="auto", grid_auto="no", method="cutfem", element="p2",
                                tol=0.01), "rheometer")  # the campaigns' --tol, whatever made the file
    P = Particles(run.position[k], run.orientation[k], run.alpha, auto.radius, beta=auto.beta)
    t0 = time.perf_counter()
    ref = MultipoleMethod(scene.box, tol=1e-8).solve(P)
    t_ref = time.perf_counter() - t0
    rows = []
    for c in [auto] if grids is None else [replace(auto, grid=g, grid_auto="no") for g in grids]:
        rows.append(_compare(path, k, run, scene, c, P, ref, t_ref))
    return rows


def _compare(path, k, run, scene, c, P, ref, t_ref) -> dict:
    t0 = time.perf_counter()
    fem = build_method(scene.box, c).solve(P)
    t_fem = time.perf_counter() - t0
    return {"configuration": f"{path.relative_to(HERE) if path.is_relative_to(HERE) else path}:{k}",
            "time": float(run.time[k]), "n": len(P), "active": bool(np.any(P.alpha)), "grid": c.grid,
            "grid_auto": c.grid_auto, "margin_R": c.margin / c.radius, **particle_errors(fem.v, fem.omega, ref),
            "eta_app_fem": fem.eta_app, "eta_app_multipole": ref.eta_app,
            "eta_app_rel_diff": (fem.eta_app - ref.eta_app) / ref.eta_app,
            "multipole_p": ref.p, "multipole_iterations": ref.iterations, "multipole_bound_max": float(
                np.max(ref.constraint_error)), "seconds_multipole": t_ref, "seconds_fem": t_fem}


if __name__ == "__main__":
    args = sys.argv[1:]
    grids = None
    if args and args[0] == "--grids":
        grids, args = [int(g) for g in args[1].split(",")], args[2:]
    for spec in args or CASES:
        for row in case(spec, grids):
            print(json.dumps(row), flush=True)
