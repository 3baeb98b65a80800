"""Refinement study of one method for a centred squirmer (JSON on stdout).

Speed along theta, transverse velocity, error against the exact value of the
biperiodic unit box (DESIGN §2), observed order between consecutive grids, the
exterior field's relative L2 error against the dipole flow on ``2R < r < 5R``,
and the time per step (factorisation + solve, after the first step).
Usage: ``python benchmarks/penalty_convergence.py [--R 0.05] [--grids 100,200,350,700]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from squirm import __version__
from squirm.fem.fluid import FluidOperator
from squirm.fem.mesh import structured_mesh
from squirm.fem.penalty import PenaltyMethod
from squirm.geometry import Box, Particles
from squirm.squirmer import exact_exterior, reference_speed


def run(grid, R, eps, mesh, rule):
    smesh = structured_mesh(Box(), grid, mesh)
    m = PenaltyMethod(FluidOperator(smesh), eps=eps, rule=rule)
    P = Particles([[0.5, 0.5]], 0.0, 1.0, R)
    m.solve(P)  # symbolic analysis
    t0 = time.perf_counter()
    s = m.solve(P)
    dt = time.perf_counter() - t0
    x = smesh.p.T
    r = np.hypot(x[:, 0] - 0.5, x[:, 1] - 0.5)
    sel = (r > 2 * R) & (r < 5 * R)
    ue = exact_exterior(x[sel], np.array([0.5, 0.5]), 0.0, 1.0, R)
    l2 = float(np.sqrt(((s.u[smesh.node_map[sel]] - ue) ** 2).sum() / (ue**2).sum()))
    return {"grid": grid, "R_over_dx": R * grid, "speed": float(s.v[0, 0]), "transverse": float(s.v[0, 1]),
            "omega": float(s.omega[0]), "constraint_error": float(s.constraint_error[0]), "exterior_L2": l2,
            "time_per_step_s": dt, "n_dof": m.fluid.n_dof}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--R", type=float, default=0.05)
    ap.add_argument("--grids", default="100,200,350,700")
    ap.add_argument("--eps", type=float, default=1e-3)
    ap.add_argument("--mesh", default="diagonal")
    ap.add_argument("--rule", default="subcell")
    a = ap.parse_args()
    exact = reference_speed(a.R, 1.0, "periodic")
    rows = []
    for g in (int(s) for s in a.grids.split(",")):
        row = run(g, a.R, a.eps, a.mesh, a.rule)
        row["error"] = (row["speed"] - exact) / exact
        if rows:
            prev = rows[-1]
            row["order"] = float(np.log(abs(prev["error"]) / abs(row["error"])) / np.log(g / prev["grid"]))
        rows.append(row)
    print(json.dumps({"benchmark": "penalty_convergence", "version": __version__, "R": a.R, "eps": a.eps,
                      "mesh": a.mesh, "rule": a.rule, "exact_speed": exact, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
