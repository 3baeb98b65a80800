"""cut-FEM's linear solve with a single-precision factor refined in double (``PardisoSolver``,
``precision="mixed"``, ``--solver pardiso-mixed``) against the double-precision factor (the
default ``pardiso``), on one configuration, in one process, alternately.

One system is assembled (a rheometer run's configuration: ``--from RUN.h5 --step K``, or a
random one: ``--n``), ordered once (METIS on the vertex graph, the order both use), and then
``--repeat`` times each: a new solver on the pattern, PARDISO's analysis (phase 11), the
numerical factorisation (phase 22), and the solve (one substitution for double; for mixed the
substitutions and double-precision residuals of the refinement).  Reported per precision:
median seconds of each phase, the corrections taken, MKL's memory for the factor (iparm(17)),
and the difference of the solution and of the particle velocities from the double solve::

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python benchmarks/mixed_precision.py \\
        --from outputs/visc_paper/rheometer_0.318_active_s0.h5 --step 400 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm import __version__  # noqa: E402
from squirm.fem.solvers import PardisoSolver  # noqa: E402
from squirm.fem.sparse import symmetric_matvec  # noqa: E402
from squirm.geometry import Box, Particles  # noqa: E402
from squirm.placement import random_placement  # noqa: E402
from squirm.scenes import Common, build_method  # noqa: E402

BOX = Box(1.0, 1.0, (True, False), (-0.5, 0.5))  # the rheometer's channel


def configuration(a) -> tuple[np.ndarray, np.ndarray, float, float]:
    if a.source:
        from squirm.io import read

        d = read(a.source)
        return (np.asarray(d["position"]["value"][a.step], float), np.asarray(d["orientation"]["value"][a.step], float),
                float(np.max(d["radius"])), float(np.max(d["alpha"])))
    rng = np.random.default_rng(a.seed)
    x = random_placement(BOX, a.n, a.radius, np.sqrt(2) / 350, rng)
    return x, rng.uniform(0, 2 * np.pi, a.n), a.radius, 2 * a.radius / 0.06


def one(S, perm, precision: str) -> tuple[dict, np.ndarray]:
    A, b = S.A, S.b
    t = {}
    t0 = time.perf_counter()
    s = PardisoSolver(A.indptr, A.indices, A.shape[0], upper=True, perm=perm, precision=precision)
    s._ps.call(11, np.ascontiguousarray(A.data, dtype=s._ps.dtype))
    s._analysed = True
    t["analysis"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s.factorize(A.data)
    t["factorize"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    x = s.solve(b)
    t["solve"] = time.perf_counter() - t0
    t["factor_MB"] = int(s._ps.iparm[16]) / 1024
    t["corrections"] = s.refinements
    t["fallbacks"] = s.fallbacks
    t["perturbed"] = s.perturbed
    t["residual"] = float(np.linalg.norm(b - symmetric_matvec(A, x)) / np.linalg.norm(b))
    s.release()
    s._ps.free()
    return t, x


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="source", default=None, help="a rheometer run's HDF5 file")
    ap.add_argument("--step", type=int, default=0)
    ap.add_argument("--n", type=int, default=450)
    ap.add_argument("--radius", type=float, default=0.015)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grid", type=int, default=367)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    x, theta, R, alpha = configuration(a)
    m = build_method(BOX, Common(grid=a.grid, radius=R, method="cutfem"))
    P = Particles(x, theta, alpha, R)
    S = m.assemble(P)
    perm = m._metis_order(S, len(P))
    nf = m.fluid.n_dof
    rows = {"double": [], "mixed": []}
    sol = {}
    for _ in range(a.repeat):
        for precision in ("double", "mixed"):
            t, xs = one(S, perm, precision)
            rows[precision].append(t)
            sol[precision] = xs
    full = {}
    for k, xs in sol.items():
        xf = S.x0.copy()
        xf[S.free] = xs
        full[k] = xf
    V = {k: xf[nf:].reshape(-1, 3) for k, xf in full.items()}
    out = {"benchmark": "mixed_precision", "version": __version__, "source": a.source, "step": a.step,
           "grid": a.grid, "n": len(P), "unknowns": int(S.A.shape[0]), "repeat": a.repeat, "rows": {}}
    for k, rs in rows.items():
        med = {f: float(np.median([r[f] for r in rs])) for f in ("analysis", "factorize", "solve")}
        med["total"] = med["analysis"] + med["factorize"] + med["solve"]
        out["rows"][k] = {"median_s": med, "all": rs}
    d, mx = out["rows"]["double"]["median_s"], out["rows"]["mixed"]["median_s"]
    out["ratio_double_over_mixed"] = {f: d[f] / mx[f] for f in d}
    out["saved_s"] = d["total"] - mx["total"]
    out["solution_rel_diff"] = float(np.linalg.norm(sol["mixed"] - sol["double"]) / np.linalg.norm(sol["double"]))
    out["velocity_rel_diff"] = float(np.abs(V["mixed"] - V["double"]).max() / np.abs(V["double"]).max())
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
