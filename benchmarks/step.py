"""Per-step cost of the penalty method for one particle, split by phase (JSON on stdout).

For each grid: the particle term (quadrature + local matrices + condensation +
scatter into the fixed pattern), the factorisation, the solve, the velocities, the
HDF5 output, and -- measured in the same run -- a full re-assembly of the whole
system with ``skfem.asm`` (viscous + divergence + the penalty form over every
element with the disk indicator as coefficient), the baseline the fixed-pattern
update replaces.  Usage: ``python benchmarks/step.py [--grids 100,200,350] [--repeat 3]``.

With ``--n 150,300,450 [--method cutfem] [--grids 350] [--radius 0.015]`` it runs
suspensions instead (random placement, seed 0) and reports per step the fluid
solve (split as the method reports it) and the contact projection, and the QP
time against N.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
import skfem
from skfem.helpers import ddot, div, sym_grad

from squirm import __version__
from squirm.fem.fluid import FluidOperator
from squirm.fem.mesh import structured_mesh
from squirm.fem.penalty import PenaltyMethod
from squirm.geometry import Box, Particles
from squirm.io import Writer
from squirm.stepper import Simulation


def skfem_full_assembly(smesh, centre, R, eps):
    m = smesh.mesh
    ub = skfem.Basis(m, skfem.ElementVector(skfem.ElementTriMini()), intorder=4)
    pb = skfem.Basis(m, skfem.ElementTriP1(), intorder=4)

    @skfem.BilinearForm
    def a(u, v, w):
        chi = ((w.x[0] - centre[0]) ** 2 + (w.x[1] - centre[1]) ** 2 < R**2).astype(float)
        return (2.0 + chi / eps) * ddot(sym_grad(u), sym_grad(v))

    @skfem.BilinearForm
    def b(u, q, w):
        return q * div(u)

    A = skfem.asm(a, ub)
    B = skfem.asm(b, ub, pb)
    return A, B


def bench(grid: int, repeat: int, R: float = 0.05):
    t0 = time.perf_counter()
    smesh = structured_mesh(Box(), grid)
    F = FluidOperator(smesh)
    method = PenaltyMethod(F, eps=1e-3)
    setup = time.perf_counter() - t0
    P = Particles([[0.5, 0.5]], 0.0, 1.0, R)
    sim = Simulation(Box(), P, method, dt=0.2 / grid)
    phases = {}
    out_t = []
    with tempfile.TemporaryDirectory() as d:
        with Writer(f"{d}/b.h5", Box(), P, {"grid": grid}) as w:
            for k in range(repeat + 1):
                rec = sim.step()
                t1 = time.perf_counter()
                w.record(rec, {"step_time": rec.step_time, "min_gap": rec.min_gap})
                w.flush()
                out_t.append(time.perf_counter() - t1)
                if k == 0:
                    first = dict(rec.solution.timings)
                    continue  # step 0 includes the one-off symbolic analysis
                for key, val in rec.solution.timings.items():
                    phases.setdefault(key, []).append(val)
    med = {k: float(np.median(v)) for k, v in phases.items()}
    particle_term = med["quadrature"] + med["assembly"]
    full = []
    for _ in range(max(1, repeat // 2)):
        t1 = time.perf_counter()
        skfem_full_assembly(smesh, P.x[0], R, 1e-3)
        full.append(time.perf_counter() - t1)
    full_t = float(np.median(full))
    return {
        "grid": grid, "R": R, "n_dof": F.n_dof, "solver": method.solver.name, "setup_s": setup,
        "particle_term_s": particle_term, "factorize_s": med["factorize"], "solve_s": med["solve"],
        "velocities_s": med["velocities"], "output_s": float(np.median(out_t[1:])),
        "first_factorize_s": first["factorize"],
        "skfem_full_assembly_s": full_t,
        "ratio_particle_term_to_full_assembly": particle_term / full_t,
    }


def bench_suspension(grid: int, n: int, method: str, R: float, repeat: int):
    from squirm.contact import Contacts
    from squirm.scenes import Common, build_method, suspension

    c = Common(grid=grid, radius=R, method=method, dt=0.2 / grid)
    scene = suspension(c, n=n)
    t0 = time.perf_counter()
    m = build_method(scene.box, c)
    setup = time.perf_counter() - t0
    contacts = Contacts(h=m.fluid.smesh.h)
    sim = Simulation(scene.box, scene.particles, m, c.dt, project=contacts)
    fluid, cont, phases = [], [], {}
    for k in range(repeat + 1):
        rec = sim.step()
        if k == 0:
            continue
        fluid.append(sum(v for key, v in rec.solution.timings.items() if key != "cg_iterations"))
        cont.append(contacts.seconds)
        for key, v in rec.solution.timings.items():
            phases.setdefault(key, []).append(v)
    return {"grid": grid, "n": n, "method": method, "R": R, "area_fraction": scene.extra["area_fraction"],
            "n_dof": m.fluid.n_dof, "setup_s": setup, "fluid_s": float(np.median(fluid)),
            "contacts_s": float(np.median(cont)), "qp_calls": contacts.calls,
            "phases_s": {k: float(np.median(v)) for k, v in phases.items()}}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grids", default="100,200,350")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", default="", help="particle counts: suspension mode")
    ap.add_argument("--method", default="cutfem")
    ap.add_argument("--radius", type=float, default=0.015)
    a = ap.parse_args()
    if a.n:
        rows = [bench_suspension(int(g), int(n), a.method, a.radius, a.repeat)
                for g in a.grids.split(",") for n in a.n.split(",")]
        print(json.dumps({"benchmark": "step_suspension", "version": __version__, "rows": rows}, indent=1))
        return
    rows = [bench(int(g), a.repeat) for g in a.grids.split(",")]
    print(json.dumps({"benchmark": "step", "version": __version__, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
