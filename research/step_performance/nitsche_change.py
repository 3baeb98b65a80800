"""How much the element-wise Nitsche parameter moves a run's particle velocities (JSON).

Solves the first configuration of ``squirm run suspension --n N --radius R --grid G
--seed S`` twice in one process, with the constant ``gamma_N = 20`` used before the
dense-suspension fix and with the default element-wise parameter, and reports the
per-particle differences: ``|v_new - v_old| / mean |v_new|`` and
``|omega_new - omega_old| / mean |omega_new|`` (max and mean).  It says how far results
computed before the fix can be off, without rerunning them.  Also the assembly time of
the system with each (best of two, same process): what the parameter costs per step.
Usage: ``python benchmarks/nitsche_change.py --n 300 --radius 0.0195 --grid 350 --seed 1``.
"""

from __future__ import annotations

import argparse
import gc
import json
import time

import numpy as np

from squirm.fem.cutfem import CutFEMMethod
from squirm.scenes import Common, build_method, suspension


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--radius", type=float, default=0.0195)
    ap.add_argument("--grid", type=int, default=350)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    sc = suspension(Common(grid=a.grid, radius=a.radius, seed=a.seed), n=a.n)
    res, assembly = {}, {}
    for name, gl in (("constant_20", 0.0), ("element_wise", CutFEMMethod.LOCAL["p2"])):
        m = build_method(sc.box, sc.common)
        m.gamma_n, m.gamma_local = 20.0, (gl or None)
        ts = []
        for _ in range(2):
            t0 = time.perf_counter()
            m.assemble(sc.particles)
            ts.append(time.perf_counter() - t0)
        assembly[name] = min(ts)
        s = m.solve(sc.particles)
        res[name] = (s.v.copy(), s.omega.copy())
        del m, s
        gc.collect()
    (vo, wo), (vn, wn) = res["constant_20"], res["element_wise"]
    dv = np.linalg.norm(vn - vo, axis=1) / np.linalg.norm(vn, axis=1).mean()
    dw = np.abs(wn - wo) / np.abs(wn).mean()
    print(json.dumps({"benchmark": "nitsche_change", "n": a.n, "R": a.radius, "grid": a.grid, "seed": a.seed,
                      "max_dv": float(dv.max()), "mean_dv": float(dv.mean()), "max_dw": float(dw.max()),
                      "mean_dw": float(dw.mean()), "particles_dw_over_3pct": int((dw > 0.03).sum()),
                      "assembly_s": assembly,
                      "assembly_ratio": assembly["element_wise"] / assembly["constant_20"]}, indent=1))


if __name__ == "__main__":
    main()
