"""paper-scale step 0 of the 30 % rheometer: velocities after a random relative 1e-15 perturbation
of the cut elements' moments, against the unperturbed solve (the round-off floor of the system)"""
import json, numpy as np
from squirm import scenes as S
from squirm.scenes import Common, build_method
from squirm.runner import keep_freed_memory
keep_freed_memory()
c = Common(grid="auto", radius=0.015, solver="pardiso", seed=0)
sc = S.rheometer(c, n=450); m = build_method(sc.box, c); P = sc.particles
a = m.solve(P); Va = np.c_[a.v, a.omega]
orig = m._cut_moments
rng = np.random.default_rng(0)
def perturbed(disks, cut):
    cm = orig(disks, cut); cm.M = cm.M * (1 + 1e-15 * rng.standard_normal(cm.M.shape)); return cm
m._cut_moments = perturbed
b = m.solve(P); Vb = np.c_[b.v, b.omega]
print(json.dumps({"what": __doc__, "grid": c.grid, "n": len(P),
                  "max_rel_velocity_change": float(np.abs(Va - Vb).max() / np.abs(Va).max())}))
