"""squirm's zero-copy PARDISO binding against pypardiso's call, on one system (JSON on stdout).

One step's constrained system of the rheometer (``--n`` disks of ``--radius``, seed 0, the
defaults otherwise: ``--grid auto``, cut-FEM, the METIS order on the vertex graph) is assembled
once.  Then, alternately ``--repeat`` times each, in the same process:

* ``pypardiso``: the path squirm used before 2026-12-16 (third session): a ``PyPardisoSolver``
  made for the step's pattern (its constructor searches ``sys.prefix`` for MKL), one-based
  indexing, and ``_call_pardiso`` for phases 11, 22 and 33, which copies and shifts both
  index arrays on every call;
* ``binding``: ``squirm.fem.solvers.Pardiso``, zero-based, the int32 CSR arrays handed to MKL
  as they are, MKL located once per process.

Both with the same iparm (the caller's order, no matching or scaling, no forced refinement).
Reported: each phase's median time, their sum per path, the ratio, the largest difference of
the two solutions (bit-identical expected: same matrix, same order, CNR mode) and MKL's own
memory report of the factorisation (iparm 15-17, the peak of the analysis, the permanent
memory and the numeric factorisation).  Usage: ``OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python
benchmarks/pardiso_binding.py [--n 450] [--radius 0.015] [--grid auto] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from squirm import __version__


def _pypardiso_path(A, b, perm, threads):
    from pypardiso.pardiso_wrapper import PyPardisoSolver

    tm = {}
    t0 = time.perf_counter()
    ps = PyPardisoSolver(mtype=-2)
    for i, v in ((1, 1), (2, 3), (10, 8), (34, threads), (35, 0), (5, 1), (8, 0), (11, 0), (13, 0)):
        ps.set_iparm(i, v)
    ps.perm = np.ascontiguousarray(perm + 1, dtype=np.int32)
    tm["create"] = time.perf_counter() - t0
    for phase, rhs in ((11, np.zeros((A.shape[0], 1))), (22, np.zeros((A.shape[0], 1))),
                       (33, np.asfortranarray(b.reshape(-1, 1)))):
        t0 = time.perf_counter()
        ps.set_phase(phase)
        x = ps._call_pardiso(A, rhs)
        tm[f"phase_{phase}"] = time.perf_counter() - t0
    mem = {k: int(ps.iparm[i]) for k, i in (("analysis_peak_kB", 14), ("permanent_kB", 15), ("factor_kB", 16))}
    ps.free_memory(everything=True)
    return x.ravel(), tm, mem


def _binding_path(A, b, perm, threads):
    from squirm.fem.solvers import PardisoSolver

    tm = {}
    t0 = time.perf_counter()
    s = PardisoSolver(A.indptr, A.indices, A.shape[0], upper=True, perm=perm)
    tm["create"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s._ps.call(11, A.data)
    s._analysed = True
    tm["phase_11"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s.factorize(A.data)
    tm["phase_22"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    x = s.solve(b)
    tm["phase_33"] = time.perf_counter() - t0
    mem = {k: int(s._ps.iparm[i]) for k, i in (("analysis_peak_kB", 14), ("permanent_kB", 15), ("factor_kB", 16))}
    return x, tm, mem


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=450)
    ap.add_argument("--radius", type=float, default=0.015)
    ap.add_argument("--grid", default="auto")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    from squirm.fem.solvers import _mkl_pardiso, _threads
    from squirm.scenes import Common, build_method, rheometer

    c = Common(grid=a.grid if a.grid == "auto" else int(a.grid), radius=a.radius, seed=0)
    sc = rheometer(c, n=a.n)
    m = build_method(sc.box, c)
    S = m.assemble(sc.particles)
    perm = m._metis_order(S, len(sc.particles))
    threads = _threads()
    _mkl_pardiso()  # the binding locates MKL once per process, not once per step
    runs = {"pypardiso": [], "binding": []}
    xs, mems = {}, {}
    for _ in range(a.repeat):
        for name, path in (("pypardiso", _pypardiso_path), ("binding", _binding_path)):
            x, tm, mem = path(S.A, S.b, perm, threads)
            runs[name].append(tm)
            xs[name], mems[name] = x, mem
    med = {k: {p: float(np.median([r[p] for r in v])) for p in v[0]} for k, v in runs.items()}
    tot = {k: sum(v.values()) for k, v in med.items()}
    print(json.dumps({"benchmark": "pardiso_binding", "version": __version__, "grid": c.grid, "n": len(sc.particles),
                      "n_dof": int(S.A.shape[0]), "nnz_upper": int(S.A.nnz), "threads": threads,
                      "omp_threads_env": os.environ.get("OMP_NUM_THREADS"), "repeat": a.repeat,
                      "median_s": med, "total_s": tot, "ratio_pypardiso_to_binding": tot["pypardiso"] / tot["binding"],
                      "saved_s": tot["pypardiso"] - tot["binding"],
                      "max_abs_solution_difference": float(np.abs(xs["pypardiso"] - xs["binding"]).max()),
                      "mkl_memory": mems, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
