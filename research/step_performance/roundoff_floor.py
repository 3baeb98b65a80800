"""The round-off floor of the 30 % rheometer's system: the particle velocities of step 0 (grid
auto, 450 disks, seed 0) after a random relative perturbation of 1e-15 of every cut element's
moments, against the unperturbed solve.  JSON on stdout (``roundoff_floor.json``).

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python research/step_performance/roundoff_floor.py
"""

import json

import numpy as np

from squirm import scenes as S
from squirm.runner import keep_freed_memory
from squirm.scenes import Common, build_method

keep_freed_memory()
c = Common(grid="auto", radius=0.015, solver="pardiso", seed=0)
sc = S.rheometer(c, n=450)
m = build_method(sc.box, c)
P = sc.particles
a = m.solve(P)
orig = m._cut_moments
rng = np.random.default_rng(0)


def perturbed(disks, cut):
    cm = orig(disks, cut)
    cm.M = cm.M * (1 + 1e-15 * rng.standard_normal(cm.M.shape))
    return cm


m._cut_moments = perturbed
b = m.solve(P)
Va, Vb = np.c_[a.v, a.omega], np.c_[b.v, b.omega]
print(json.dumps({"what": __doc__.split("\n\n")[0], "grid": c.grid, "n": len(P),
                  "max_rel_velocity_change": float(np.abs(Va - Vb).max() / np.abs(Va).max())}))
