"""The cost of one time step, split by phase, with peak memory (JSON on stdout); the table of
docs/performance.md is ``--accuracy-per-second``; ``--default-scenes`` times every scene at the
grid ``--grid auto`` picks (docs/accuracy.md#choosing-the-grid---grid-auto); ``--scaling``, how the
step outside PARDISO and METIS grows with N and the grid; ``--multipole``, the multipole method
against the cut-FEM default step at one and two threads (``multipole_rows``).

``--accuracy-per-second``: the 30 % rheometer (450 disks of R = 0.015) and the biperiodic
suspension at grid auto with each solver path, each row in its own process, the median of
``--repeat`` full steps (fluid solve, contacts, HDF5 output) after a warm-up step.

Without options, the penalty method for one particle: for each grid, the particle term
(quadrature + local matrices + condensation + scatter into the fixed pattern), the factorisation,
the solve, the velocities, the HDF5 output, and -- measured in the same run -- a full re-assembly of the whole
system with ``skfem.asm`` (viscous + divergence + the penalty form over every
element with the disk indicator as coefficient), the baseline the fixed-pattern
update replaces.  Usage: ``python benchmarks/step.py [--grids 100,200,350] [--repeat 3]``.

With ``--n 150,300,450 [--method cutfem] [--grids 350] [--radius 0.015] [--naive]`` it
runs suspensions instead (random placement, seed 0; each row in its own process, so
its peak memory is its own) and reports the median full step after a warm-up step
(fluid solve split as the method reports it, contact projection, HDF5 output), and
with ``--naive`` the naive baseline's step in the same process as a ratio, with the
particle velocities of both paths compared.  ``--issue`` runs the scaling table of
research/step_performance: N = 1, 150, 300, 450 at grid 350; grids 100, 200, 350, 500 at
N = 150 (the baseline at grid 200); the contact QP alone against N; fitted exponents.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import skfem
from _common import emit, parser
from skfem.helpers import ddot, div, sym_grad

from squirm.fem.fluid import FluidOperator
from squirm.fem.mesh import structured_mesh
from squirm.fem.penalty import PenaltyMethod
from squirm.geometry import Box, Particles
from squirm.io import Writer
from squirm.stepper import Simulation

ROOT = Path(__file__).resolve().parent.parent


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


def _naive_fluid(F):
    """The naive baseline's fluid operator: a full ``skfem.asm`` of the whole box (periodic map,
    constraints), as a code that re-assembles everything each step would build it."""
    return F.reference()


def bench_suspension(grid: int, n: int, method: str, R: float, repeat: int, naive: bool = False, dt_cells: float = 0.2):
    """One suspension row: the median full step (fluid solve split by phase, contacts, HDF5 output).

    With ``naive``, the same configurations are also solved by the naive baseline -- the fluid
    operator re-assembled in full by scikit-fem, the cut elements integrated point by point
    instead of from their moments, and a fresh factorisation with its analysis --
    reported as a ratio to the production step, and the particle velocities of the two paths
    are compared (they must agree to 1e-8 relative: same discrete problem, two assemblies).
    """
    import resource

    from squirm.contact import Contacts
    from squirm.fem.reference import PointwiseCutFEM
    from squirm.scenes import Common, build_method, suspension

    c = Common(grid=grid, radius=R, method=method, dt=dt_cells / grid)
    scene = suspension(c, n=n)
    t0 = time.perf_counter()
    m = build_method(scene.box, c)
    setup = time.perf_counter() - t0
    contacts = Contacts(h=m.fluid.smesh.h) if n > 1 else None
    sim = Simulation(scene.box, scene.particles, m, c.dt, project=contacts)
    step, fluid, cont, out, phases = [], [], [], [], {}
    naive_t, naive_dv = [], []
    slow = PointwiseCutFEM.like(m) if naive and method == "cutfem" else m  # cut elements from per-point products
    with tempfile.TemporaryDirectory() as d:
        with Writer(f"{d}/b.h5", scene.box, scene.particles, {"grid": grid}) as w:
            for k in range(repeat + 1):
                P = sim.particles
                t1 = time.perf_counter()
                rec = sim.step()
                t2 = time.perf_counter()
                w.record(rec, {"step_time": rec.step_time, "min_gap": rec.min_gap})
                w.flush()
                t3 = time.perf_counter()
                if k == 0:
                    continue  # warm-up: first-touch allocations, OSQP set-up
                step.append(t3 - t1)
                out.append(t3 - t2)
                fluid.append(sum(v for key, v in rec.solution.timings.items() if key != "cg_iterations"))
                cont.append(contacts.seconds if contacts else 0.0)
                for key, v in rec.solution.timings.items():
                    phases.setdefault(key, []).append(v)
                if naive:
                    F = m.fluid
                    keep = F.data
                    t4 = time.perf_counter()
                    F.data = _naive_fluid(F)
                    slow.solver = None  # fresh factorisation, analysis included
                    s2 = slow.solve(P)
                    naive_t.append(time.perf_counter() - t4 + (contacts.seconds if contacts else 0.0))
                    F.data = keep
                    Va, Vb = np.c_[rec.u, rec.w], np.c_[s2.v, s2.omega]
                    naive_dv.append(float(np.abs(Va - Vb).max() / max(np.abs(Vb).max(), 1e-300)))
    row = {"grid": grid, "n": n, "method": method, "element": m.fluid.element, "R": R,
           "R_over_dx": R * grid, "area_fraction": scene.extra["area_fraction"], "n_dof": m.fluid.n_dof,
           "setup_s": setup, "step_s": float(np.median(step)), "fluid_s": float(np.median(fluid)),
           "contacts_s": float(np.median(cont)), "output_s": float(np.median(out)),
           "qp_calls": contacts.calls if contacts else 0,
           "phases_s": {k: float(np.median(v)) for k, v in phases.items()},
           "peak_memory_GB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}
    if naive:
        row["naive_step_s"] = float(np.median(naive_t))
        row["ratio_naive_to_step"] = row["naive_step_s"] / row["step_s"]
        row["max_rel_velocity_difference_naive"] = max(naive_dv)
    return row


SHEARED = ROOT / "research/decisive_runs/trajectories/rheometer_0.318_active_s2.h5"


def sheared_particles(step: int = 400):
    """Step ``step`` of the committed seed-2 active 30 % trajectory: 450 disks of R = 0.015 in the
    sheared state, the nearest gaps at the margin (0.269 R) between disks and to the walls."""
    from squirm.geometry import Particles
    from squirm.io.run import load

    run = load(SHEARED)
    return Particles(run.position[step], run.orientation[step], run.alpha, run.R,
                     beta=float(run.parameters["beta"]))


def bench_scene(scene: str, grid: str, solver: str, n: int = 450, R: float = 0.015, repeat: int = 3,
                seed: int = 0) -> dict:
    """One row of the accuracy-per-second table: the full step (fluid solve by phase, contacts,
    HDF5 output) of ``scene`` (rheometer or suspension; ``rheometer@K``: the rheometer started
    from step K of the sheared trajectory ``SHEARED``) with ``n`` disks of radius ``R``, the
    grid (``auto`` or a number) and the solver (``multipole:TOL``: the multipole method at that
    tolerance, no grid), median over ``repeat`` steps after a warm-up step; the particle
    velocities of the first measured step are kept for the comparison of solver paths."""
    import resource

    from squirm import scenes as S
    from squirm.contact import Contacts
    from squirm.runner import keep_freed_memory
    from squirm.scenes import Common, build_method

    keep_freed_memory()  # as a run does (runner.run_scene); SQUIRM_GLIBC_DEFAULTS=1 measures without
    scene, _, start = scene.partition("@")
    if solver.startswith("multipole:"):
        c = Common(method="multipole", tol=float(solver.split(":")[1]), radius=R, seed=seed)
    else:
        c = Common(grid=grid, radius=R, solver=solver, seed=seed)
    sc = getattr(S, scene)(c, n=n) if scene in ("rheometer", "suspension") else getattr(S, scene)(c)
    if start:
        sc = replace(sc, particles=sheared_particles(int(start)))
    t0 = time.perf_counter()
    c = sc.common  # the scene's options, its grid resolved
    m = build_method(sc.box, c)
    setup = time.perf_counter() - t0
    contacts = Contacts(h=c.margin)
    sim = Simulation(sc.box, sc.particles, m, c.dt, project=contacts)
    step, out, cont, phases, V, resid, pert = [], [], [], {}, None, [], []
    with tempfile.TemporaryDirectory() as d:
        with Writer(f"{d}/b.h5", sc.box, sc.particles, {"grid": c.grid}) as w:
            for k in range(repeat + 1):
                t1 = time.perf_counter()
                rec = sim.step()
                t2 = time.perf_counter()
                obs = {"step_time": rec.step_time, "min_gap": rec.min_gap}
                if scene == "rheometer":
                    obs["eta_app"] = rec.solution.eta_app
                w.record(rec, obs)
                w.flush()
                t3 = time.perf_counter()
                resid.append(rec.solution.residual)
                pert.append(getattr(getattr(m, "solver", None), "perturbed", -1))
                if k == 0:
                    V = np.c_[rec.solution.v, rec.solution.omega].tolist()
                    continue  # warm-up: numba compilation, first-touch allocations, OSQP set-up
                step.append(t3 - t1)
                out.append(t3 - t2)
                cont.append(contacts.seconds)
                for key, v in rec.solution.timings.items():
                    phases.setdefault(key, []).append(v)
    return {"scene": scene, "grid": c.grid, "grid_auto": c.grid_auto, "solver": solver, "n": len(sc.particles),
            "R": R, "R_over_dx": R * c.grid if hasattr(m, "fluid") else None, "margin": c.margin,
            "area_fraction": sc.extra.get("area_fraction"),
            "n_dof": m.fluid.n_dof if hasattr(m, "fluid") else None, "method": c.method,
            "series_terms": rec.solution.p if c.method == "multipole" else None,
            "threads": int(os.environ.get("MKL_NUM_THREADS", os.cpu_count() or 1)),
            "setup_s": setup, "step_s": float(np.median(step)), "steps_measured": len(step),
            "contacts_s": float(np.median(cont)), "output_s": float(np.median(out)),
            "phases_s": {k: float(np.median(v)) for k, v in phases.items()},
            "peak_memory_GB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, "V_step0": V,
            "max_residual": float(max(resid)), "perturbed_pivots": [int(p) for p in pert]}


def _scene_subprocess(args: str, env_threads: int | None = None) -> dict:
    import subprocess

    env = dict(os.environ)
    if env_threads:
        env.update({k: str(env_threads) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")})
    r = subprocess.run([sys.executable, __file__, "--scene-row", args], capture_output=True, text=True, env=env)
    if r.returncode:
        raise SystemExit(f"row {args} failed:\n{r.stderr}")
    return json.loads(r.stdout)


def accuracy_per_second(repeat: int) -> dict:
    """The table of docs/performance.md: the 30 % rheometer (450 disks, R = 0.015) at the
    defaults (``--grid auto``, ``--solver pardiso``: METIS on the vertex graph, one substitution)
    against the baseline (grid 350, PARDISO's METIS order and matching every step) and the
    reference solve on the default grid (``pardiso-metis``), in the same run; the biperiodic
    suspension as a second row; the
    particle velocities of each fast path against the reference on the same configuration; two
    concurrent one-thread runs against one two-thread run; the paper campaign (6 x 1600 steps)
    extrapolated."""
    import subprocess
    import sys

    rows = {
        "issue_baseline_grid350": _scene_subprocess(f"rheometer,350,pardiso-metis,{repeat}"),
        "reference_auto": _scene_subprocess(f"rheometer,auto,pardiso-metis,{repeat}"),
        "new_default": _scene_subprocess(f"rheometer,auto,pardiso,{repeat}"),
        "suspension_new": _scene_subprocess(f"suspension,auto,pardiso,{repeat}"),
    }

    def dv(a, b):
        A, B = np.array(rows[a]["V_step0"]), np.array(rows[b]["V_step0"])
        return float(np.abs(A - B).max() / np.abs(B).max())

    base = rows["issue_baseline_grid350"]["step_s"]
    res = {"rows": rows,
           "velocity_difference_new_vs_reference": dv("new_default", "reference_auto"),
           "ratio_step_baseline_to_new": base / rows["new_default"]["step_s"],
           "ratio_step_reference_to_new": rows["reference_auto"]["step_s"] / rows["new_default"]["step_s"],
           "campaign_6x1600_hours_baseline": 6 * 1600 * base / 3600,
           "campaign_6x1600_hours_new": 6 * 1600 * rows["new_default"]["step_s"] / 3600}
    # throughput: two one-thread runs at once against one two-thread run (the row above)
    cmd = [sys.executable, __file__, "--scene-row", f"rheometer,auto,pardiso,{repeat}"]
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    t0 = time.perf_counter()
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    outs = [json.loads(p.communicate()[0]) for p in procs]
    res["two_one_thread_runs"] = {"step_s": [o["step_s"] for o in outs], "wall_s": time.perf_counter() - t0}
    one = rows["new_default"]["step_s"]
    two = float(np.mean(res["two_one_thread_runs"]["step_s"]))
    res["throughput_two_one_thread_over_one_two_thread"] = (2 / two) / (1 / one)
    for r in rows.values():
        r.pop("V_step0", None)
    return res


# The default scenes (`squirm run SCENE` with --grid auto): radius, disks, and the grid of the table
# before it had margin and beta rows (R/dx 2.5, 3, 2.5, 5.5, 5.5 at margin/R 0.27)
DEFAULT_SCENES = {"single": (0.05, 1, 50), "pair": (0.05, 2, 60), "wall": (0.05, 1, 50),
                  "suspension": (0.0195, 300, 283), "rheometer": (0.015, 450, 367)}


def default_scenes(repeat: int) -> dict:
    """Each default scene's full step at the grid ``--grid auto`` chooses now and at the grid
    it chose before (``DEFAULT_SCENES``), each row in its own process, in the same run."""
    rows = {}
    for scene, (R, n, before) in DEFAULT_SCENES.items():
        rows[scene] = {when: _scene_subprocess(f"{scene},{g},pardiso,{repeat},{n},{R}")
                       for when, g in (("before", before), ("now", "auto"))}
        for r in rows[scene].values():
            r.pop("V_step0", None)
        rows[scene]["ratio_step_now_to_before"] = rows[scene]["now"]["step_s"] / rows[scene]["before"]["step_s"]
    return {"scenes": rows}


MULTIPOLE_TOLS = ("1e-6", "1e-2")  # the issue's per-particle accuracy and the cut-FEM promise (--tol 0.01)


def multipole_rows(repeat: int, threads=(1, 2)) -> dict:
    """The multipole method against the cut-FEM default step, in the same run, each row in its own
    process: the 30 % rheometer from the sheared state (``rheometer@400``: 450 disks, gaps at the
    margin) at cut-FEM's ``--grid auto`` and the grid it chose before the paper-scale factors (400),
    and the 300-disk suspension (R = 0.0195) at ``--grid auto``; the multipole method at
    ``MULTIPOLE_TOLS``; at each thread count.  The particle errors of each row are those of its
    first solve (the same configuration for every row) against the multipole method at 1e-10:
    the worst velocity over the mean speed and the worst rotation over the mean ``|omega|``."""
    cases = {"rheometer": ("rheometer@400", 450, 0.015, ("auto", "400")),
             "suspension": ("suspension", 300, 0.0195, ("auto",))}
    out = {}
    for name, (scene, n, R, grids) in cases.items():
        ref = _scene_subprocess(f"{scene},auto,multipole:1e-10,0,{n},{R}", 1)
        V0 = np.array(ref["V_step0"])
        rows = {}
        for t in threads:
            cells = [(f"cutfem_grid_{g}", f"{scene},{g},pardiso,{repeat},{n},{R}") for g in grids]
            cells += [(f"multipole_{tol}", f"{scene},auto,multipole:{tol},{repeat},{n},{R}") for tol in MULTIPOLE_TOLS]
            for key, args in cells:
                r = _scene_subprocess(args, t)
                V = np.array(r.pop("V_step0"))
                r["worst_dv_over_mean_speed"] = float(np.abs(V[:, :2] - V0[:, :2]).max()
                                                      / np.hypot(*V0[:, :2].T).mean())
                r["worst_domega_over_mean_abs_omega"] = float(np.abs(V[:, 2] - V0[:, 2]).max()
                                                              / np.abs(V0[:, 2]).mean())
                rows[f"{key}_threads_{t}"] = r
                print(json.dumps({"case": name, "row": f"{key}_threads_{t}", "step_s": r["step_s"],
                                  "peak_memory_GB": r["peak_memory_GB"]}), file=sys.stderr, flush=True)
            base = rows[f"cutfem_grid_{grids[0]}_threads_{t}"]["step_s"]
            for tol in MULTIPOLE_TOLS:
                rows[f"ratio_cutfem_auto_over_multipole_{tol}_threads_{t}"] = (
                    base / rows[f"multipole_{tol}_threads_{t}"]["step_s"])
        out[name] = {"reference_series_terms": ref["series_terms"], "rows": rows}
    return out


SOLVER_PHASES = ("ordering", "factorize", "solve")  # METIS and PARDISO (its substitution and residual check)


def outside_solver(row: dict) -> float:
    """The step less METIS's order and PARDISO's analysis, factorisation and substitution."""
    return row["step_s"] - sum(row["phases_s"].get(k, 0.0) for k in SOLVER_PHASES)


def scaling(repeat: int) -> dict:
    """How the step outside the solver grows: the 30 % rheometer's geometry (R = 0.015, seed 0)
    with 150, 300 and 450 disks at its default grid, and 450 disks at grids 300, 400 and 500; the
    biperiodic suspension (R = 0.0195) with 150 and 300 disks at its default grid.  Each row in its
    own process, at the environment's thread count; fitted exponents against N and the unknowns."""
    rows_n = [_scene_subprocess(f"rheometer,auto,pardiso,{repeat},{n},0.015") for n in (150, 300, 450)]
    rows_g = [_scene_subprocess(f"rheometer,{g},pardiso,{repeat},450,0.015") for g in (300, 500)]
    rows_g.insert(1, rows_n[-1])
    rows_s = [_scene_subprocess(f"suspension,auto,pardiso,{repeat},{n},0.0195") for n in (150, 300)]
    for r in rows_n + rows_g + rows_s:
        r.pop("V_step0", None)
        r["outside_solver_s"] = outside_solver(r)
    return {"rheometer_vs_n": rows_n, "rheometer_vs_grid": rows_g, "suspension_vs_n": rows_s,
            "exponent_outside_vs_n": fit_exponent([r["n"] for r in rows_n], [r["outside_solver_s"] for r in rows_n]),
            "exponent_outside_vs_dof": fit_exponent([r["n_dof"] for r in rows_g],
                                                    [r["outside_solver_s"] for r in rows_g]),
            "exponent_step_vs_dof": fit_exponent([r["n_dof"] for r in rows_g], [r["step_s"] for r in rows_g])}


def bench_qp(ns, R: float = 0.015, seed: int = 0, repeat: int = 5):
    """The contact QP alone against N: random placement, velocities that drive every near
    pair into contact within one step (so every gap is a constraint and many are active)."""
    from squirm.contact import Contacts, near_gaps
    from squirm.geometry import Box
    from squirm.placement import random_placement

    rows = []
    for n in ns:
        box = Box(1.0, 1.0, (True, True))
        h = np.sqrt(2) / 350
        x = random_placement(box, n, R, h, np.random.default_rng(seed))
        P = Particles(x, np.zeros(n), 1.0, R)
        v = np.random.default_rng(seed + 1).normal(size=(n, 2))
        dt = 2 * h / np.abs(v).max()
        c = Contacts(h=h)
        c(box, P, v, dt)  # warm-up (OSQP set-up code paths)
        ts = []
        for _ in range(repeat):
            c._warm = {}
            c(box, P, v, dt)
            ts.append(c.seconds)
        rows.append({"n": n, "gaps": len(near_gaps(box, P.x, R, v, dt, h).b), "active": c.active,
                     "qp_s": float(np.median(ts))})
    return rows


def fit_exponent(x, y) -> float:
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def _row_subprocess(grid, n, method, R, repeat, naive, cache: str | None = None) -> dict:
    """A row in its own process, so that its peak memory is its own; with ``cache`` (a
    directory) each finished row is kept there and reused, so an interrupted table resumes."""
    import subprocess
    import sys

    key = f"{grid}_{n}_{method}_{R}_{repeat}_{int(naive)}.json"
    if cache and os.path.exists(os.path.join(cache, key)):
        with open(os.path.join(cache, key)) as f:
            return json.load(f)
    cmd = [sys.executable, __file__, "--row", f"{grid},{n},{method},{R},{repeat},{int(naive)}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"row {grid},{n},{method} failed:\n{r.stderr}")
    if cache:
        os.makedirs(cache, exist_ok=True)
        with open(os.path.join(cache, key), "w") as f:
            f.write(r.stdout)
    return json.loads(r.stdout)


def issue_table(a) -> dict:
    """The scaling table: N = 1..450 at grid 350, grids 100..500 at N = 150, the
    naive baseline at grid 200, the contact QP against N, fitted exponents."""
    rows_n = [_row_subprocess(350, n, a.method, a.radius, a.repeat, False, a.cache) for n in (1, 150, 300, 450)]
    rows_g = [_row_subprocess(g, 150, a.method, a.radius, a.repeat, g == 200, a.cache) for g in (100, 200, 500)]
    rows_g.insert(2, next(r for r in rows_n if r["n"] == 150))
    n150 = [r for r in rows_n if r["n"] > 1]
    res = {"rows_n_at_grid_350": rows_n, "rows_grid_at_n_150": rows_g,
           "exponent_step_vs_n": fit_exponent([r["n"] for r in n150], [r["step_s"] for r in n150]),
           "exponent_step_vs_dof": fit_exponent([r["n_dof"] for r in rows_g], [r["step_s"] for r in rows_g]),
           "exponent_factorize_vs_dof": fit_exponent([r["n_dof"] for r in rows_g],
                                                     [r["phases_s"]["factorize"] for r in rows_g]),
           "qp": bench_qp([150, 300, 450])}
    res["exponent_qp_vs_n"] = fit_exponent([r["n"] for r in res["qp"]], [r["qp_s"] for r in res["qp"]])
    return res


def main():
    ap = parser(__doc__)
    ap.add_argument("--grids", default="100,200,350")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", default="", help="particle counts: suspension mode")
    ap.add_argument("--method", default="cutfem")
    ap.add_argument("--radius", type=float, default=0.015)
    ap.add_argument("--naive", action="store_true", help="suspension mode: also the naive baseline")
    ap.add_argument("--issue", action="store_true",
                    help="the scaling table: N and grid at grid 350 / N = 150, the contact QP alone, fitted exponents")
    ap.add_argument("--cache", default=None, help="directory keeping finished suspension rows (resume)")
    ap.add_argument("--scaling", action="store_true",
                    help="the step outside PARDISO and METIS against N and the grid (rheometer, suspension)")
    ap.add_argument("--row", default="", help=argparse.SUPPRESS)
    ap.add_argument("--scene-row", default="", help=argparse.SUPPRESS)
    ap.add_argument("--default-scenes", action="store_true",
                    help="each scene's step at its --grid auto grid, now and before the margin rows")
    ap.add_argument("--multipole", action="store_true",
                    help="the multipole method against the cut-FEM default step (rheometer, suspension; 1, 2 threads)")
    ap.add_argument("--accuracy-per-second", action="store_true",
                    help="the rheometer and suspension at grid auto, per solver path (docs/performance.md)")
    a = ap.parse_args()
    if a.scene_row:
        sc, g, solver, rep, *nR = a.scene_row.split(",")
        extra = {"n": int(nR[0]), "R": float(nR[1])} if nR else {}
        print(json.dumps(bench_scene(sc, g, solver, repeat=int(rep), **extra)))
        return
    if a.row:
        g, n, meth, R, rep, nv = a.row.split(",")
        print(json.dumps(bench_suspension(int(g), int(n), meth, float(R), int(rep), bool(int(nv)))))
        return
    meta = {"cores": os.cpu_count(), "memory_GB": os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30}
    if a.default_scenes:
        emit("default_scenes", **meta, **default_scenes(a.repeat))
        return
    if a.multipole:
        emit("step_multipole", **meta, **multipole_rows(a.repeat))
        return
    if a.accuracy_per_second:
        emit("accuracy_per_second", **meta, **accuracy_per_second(a.repeat))
        return
    if a.issue:
        emit("step_issue", **meta, **issue_table(a))
        return
    if a.scaling:
        emit("step_scaling", **meta, **scaling(a.repeat))
        return
    if a.n:
        rows = [_row_subprocess(int(g), int(n), a.method, a.radius, a.repeat, a.naive, a.cache)
                for g in a.grids.split(",") for n in a.n.split(",")]
        emit("step_suspension", **meta, rows=rows)
        return
    rows = [bench(int(g), a.repeat) for g in a.grids.split(",")]
    emit("step", **meta, rows=rows)


if __name__ == "__main__":
    main()
