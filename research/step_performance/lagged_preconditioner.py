"""An earlier step's factorisation as the preconditioner of GMRES for cut-FEM (JSON on stdout).

The experiment behind the performance issue's note: record the constrained
cut-FEM matrices of a few steps of a dense suspension, then solve step ``k``'s
system with right-preconditioned GMRES (no restart, true residual), the
preconditioner being PARDISO's factorisation of step 0.  Also counts the DOFs
that switch between active (fluid) and inactive (identity rows) from step 0 to
step 1.  Measured (2026-12-12, grid 100, 38 particles of R = 0.05, 30 %): 385 DOFs
switch, and 60 iterations leave a true residual of 3.1e-2 at step 1 and 0.66 at
step 2 -- every switched DOF is an outlier eigenvalue.
Usage: ``python benchmarks/lagged_preconditioner.py [--grid 100] [--n 38] [--radius 0.05] [--steps 4]``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import scipy.sparse as sp

import squirm.fem.cutfem as cutfem
from squirm import __version__
from squirm.contact import Contacts
from squirm.fem.solvers import PardisoSolver
from squirm.scenes import Common, build_method, suspension
from squirm.stepper import Simulation


def gmres(A, b, Minv, tol=1e-12, maxit=60):
    """Right-preconditioned GMRES from x = 0: (x, iterations, true relative residual)."""
    nb = np.linalg.norm(b)
    V, Z = [b / nb], []
    H = np.zeros((maxit + 1, maxit))
    for j in range(maxit):
        z = Minv(V[j])
        Z.append(z)
        w = A @ z
        for i in range(j + 1):
            H[i, j] = w @ V[i]
            w -= H[i, j] * V[i]
        H[j + 1, j] = np.linalg.norm(w)
        V.append(w / H[j + 1, j])
        e = np.zeros(j + 2)
        e[0] = nb
        y = np.linalg.lstsq(H[:j + 2, :j + 1], e, rcond=None)[0]
        if np.linalg.norm(H[:j + 2, :j + 1] @ y - e) / nb < tol:
            break
    x = sum(yi * zi for yi, zi in zip(y, Z))
    return x, j + 1, float(np.linalg.norm(A @ x - b) / nb)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--n", type=int, default=38)
    ap.add_argument("--radius", type=float, default=0.05)
    ap.add_argument("--steps", type=int, default=4)
    a = ap.parse_args()
    systems = []

    class Recording(PardisoSolver):
        def factorize(self, data):
            systems.append({"A": sp.csr_matrix((data.copy(), self.indices.copy(), self.indptr.copy()),
                                               shape=(self.n, self.n)), "solver": self})
            super().factorize(data)

        def solve(self, b):
            x = super().solve(b)
            systems[-1].update(b=b.copy(), x=x)
            return x

    cutfem.make_solver = lambda name, ip, ind, n: Recording(ip, ind, n)
    c = Common(grid=a.grid, radius=a.radius, method="cutfem", dt=0.2 / a.grid)
    scene = suspension(c, n=a.n)
    m = build_method(scene.box, c)
    m.keep_factor = True  # step 0's factor preconditions the later steps
    sim = Simulation(scene.box, scene.particles, m, c.dt, project=Contacts(h=m.fluid.smesh.h))
    for _ in range(a.steps):
        m.solver = None  # every step its own factorisation object, kept in `systems`
        sim.step()
    identity = [np.diff(s["A"].indptr) == 1 for s in systems[:2]]
    P0 = systems[0]["solver"]
    P0._ps.set_iparm(8, 0)  # no iterative refinement inside the preconditioner
    rows = []
    nV = 3 * len(scene.particles)
    for k, s in enumerate(systems):
        x, it, res = gmres(s["A"], s["b"], P0.solve)
        dv = np.abs(x[-nV:] - s["x"][-nV:]).max() / np.abs(s["x"][-nV:]).max()
        rows.append({"step": k, "iterations": it, "true_residual": res, "rel_error_particle_velocities": float(dv)})
    print(json.dumps({"benchmark": "lagged_preconditioner", "version": __version__, "grid": a.grid,
                      "n": len(scene.particles), "area_fraction": scene.extra["area_fraction"],
                      "unknowns": int(systems[0]["A"].shape[0]),
                      "dofs_switching_step0_to_1": int((identity[0] != identity[1]).sum()), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
