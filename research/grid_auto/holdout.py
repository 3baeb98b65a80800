"""Does --grid auto keep its promise on configurations the table never saw?  Fresh seeds, at
margins the table does not list, each configuration at the grid --grid auto picks for the
suspension scene and against a grid twice finer; the worst particle against the promise
(velocity within tol of the mean speed, rotation within 3 tol of the mean |omega|).  Random
placements and the configurations of a run with contacts from the first (pairs at the margin).
JSON lines on stdout.

    OMP_NUM_THREADS=1 python research/grid_auto/holdout.py --margins 0.09,0.15,0.35 --seeds 101,102,103,104,105,106
    OMP_NUM_THREADS=1 python research/grid_auto/holdout.py --margins 0.28 --seeds 201 --stepped-seeds \
        201,202,203,204,205,206 --stepped 6,9,12,15,18,21,24,27,30,33,36,39
"""

import argparse
import json

from squirm.scenes import Common, resolve_grid
from squirm.studies.accuracy import errors, method, random_config, stepped_configs

ap = argparse.ArgumentParser()
ap.add_argument("--margins", default="0.09,0.15,0.35")
ap.add_argument("--betas", default="0")
ap.add_argument("--seeds", default="101,102,103,104,105,106")
ap.add_argument("--stepped", default="5,10,15,20")
ap.add_argument("--stepped-seeds", default=None, help="seeds of the contact runs (default: the first seed)")
ap.add_argument("--R", type=float, default=0.1)
ap.add_argument("--n", type=int, default=10)
ap.add_argument("--tol", type=float, default=0.01)
ap.add_argument("--scene", default="suspension")
a = ap.parse_args()
stepped = [int(k) for k in a.stepped.split(",")] if a.stepped else []
for mR in (float(m) for m in a.margins.split(",")):
    for beta in (float(b) for b in a.betas.split(",")):
        c = Common(grid="auto", radius=a.R, margin=mR * a.R, beta=beta, tol=a.tol)
        resolve_grid(c, a.scene)
        g = c.grid
        work, fine = method(g), method(2 * g)
        seeds = [int(s) for s in a.seeds.split(",")]
        configs = [(f"seed {s}", random_config(s, a.n, a.R, mR * a.R, beta)) for s in seeds]
        run_seeds = [int(s) for s in a.stepped_seeds.split(",")] if a.stepped_seeds else seeds[:1]
        for s0 in run_seeds if stepped else []:
            run = stepped_configs(random_config(s0, a.n, a.R, mR * a.R, beta), work, max(stepped), mR * a.R,
                                  move=0.1 * a.R)
            configs += [(f"seed {s0} step {k}", run[k]) for k in stepped]
        for name, P in configs:
            e = errors(work.solve(P), fine.solve(P))
            print(json.dumps({"margin_R": mR, "beta": beta, "config": name, "grid": g, "grid_auto": c.grid_auto,
                              "max_dv": e["max_dv"], "max_dw": e["max_dw"],
                              "ratio_to_promise": max(e["max_dv"] / a.tol, e["max_dw"] / (3 * a.tol))}), flush=True)
