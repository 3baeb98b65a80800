"""How a multipole solve grows with N: every pair against the tree far field (JSON lines: the run's
provenance and load first, then one line per row as it runs, then the load at the end).

The configuration is the 30 % rheometer's channel made larger at the same density and aspect: the
square ``s x s``, ``s = sqrt(N/450)``, x-periodic, walls ``y = 0, s`` moving at ``-+s/2`` (shear
rate 1), ``N`` squirmers of R = 0.015 (area fraction 0.318, as the 450-disk rheometer; a channel
of height 1 would need ``L = N/450``, and the walls' Fourier modes grow with ``L``) placed by
``squirm.placement.place``
with the paper's margin (seed 0), random orientations, alpha = 1, beta = 0.  For each N, each
``--tol`` (``MultipoleMethod``'s) and each far field (``direct`` up to ``--direct-max`` disks,
``tree``) one row, each in its own process so its peak memory is its own, one thread: the terms
per series ``p``, GMRES iterations, the solve time (numba's caches loaded first on a small
problem) and its parts, the peak RSS, eta_app; a tree row also gives its error against the
direct row of the same N and tol (the worst velocity and rotation over the mean ones, eta_app)
and ``direct_over_tree``, the ratio of the solve times.  With ``--reference TOL`` a tree row at
that tolerance comes first for each N, and every row gives the same errors against it
(``*_ref``): which of the two is off.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python benchmarks/multipole_scaling.py [--n 450,1000,2000,4000]
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import time

import numpy as np
from _common import header, parser

R = 0.015


def channel(n: int, seed: int = 0):
    """The rheometer's channel at its density, ``n`` disks: the square ``s x s``, ``s = sqrt(n/450)``
    (450 disks in the unit box), walls at ``-+s/2`` (shear rate 1)."""
    from squirm.geometry import Box, Particles
    from squirm.placement import place
    from squirm.scenes import PAPER_MARGIN

    s = math.sqrt(n / 450)
    box = Box(s, s, (True, False), (-0.5 * s, 0.5 * s))
    rng = np.random.default_rng(seed)
    x = place(box, n, R, PAPER_MARGIN, rng)
    return box, Particles(x, rng.uniform(0, 2 * np.pi, n), 1.0, R, beta=0.0)


def row(n: int, tol: float, far_field: str) -> dict:
    from squirm.multipole.method import MultipoleMethod

    box, P = channel(n)
    small_box, small = channel(60)
    MultipoleMethod(small_box, tol=tol, far_field=far_field).solve(small)  # numba's caches
    m = MultipoleMethod(box, tol=tol, far_field=far_field)
    t0 = time.perf_counter()
    sol = m.solve(P)
    t = time.perf_counter() - t0
    return {"n": n, "L": box.Lx, "fraction": n * np.pi * R**2 / box.area, "tol": tol, "far_field": far_field,
            "p": sol.p, "iterations": sol.iterations,
            "solve_s": t, "timings": sol.timings,
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "eta_app": sol.eta_app, "bound_max": float(sol.constraint_error.max()), "v": sol.v.tolist(),
            "omega": sol.omega.tolist()}


def main():
    ap = parser(__doc__)
    ap.add_argument("--n", default="450,1000,2000,4000")
    ap.add_argument("--tol", default="1e-2,1e-6")
    ap.add_argument("--direct-max", type=int, default=4000)
    ap.add_argument("--reference", help="a tolerance: one tree row at it per N, the others' errors against it")
    ap.add_argument("--row", nargs=3, help=argparse_suppress())
    a = ap.parse_args()
    if a.row:
        print(json.dumps(row(int(a.row[0]), float(a.row[1]), a.row[2])))
        return
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    print(json.dumps({"benchmark": "multipole_scaling", **header(), "threads": 1, "load_start": os.getloadavg(),
                      "configuration": "channel s x s, s = sqrt(N/450), walls -+s/2, R = 0.015, fraction 0.318, "
                                       "squirm.placement.place seed 0"}), flush=True)
    def run(n, tol, ff):
        r = subprocess.run([sys.executable, __file__, "--row", str(n), tol, ff], env=env, capture_output=True,
                           text=True, check=True)
        out = json.loads(r.stdout.strip().splitlines()[-1])
        return out, np.array(out.pop("v")), np.array(out.pop("omega"))

    def errors(out, v, w, against, suffix):
        d, vd, wd = against
        out["worst_dv_rel" + suffix] = float(np.abs(v - vd).max() / np.abs(vd).mean())
        out["worst_domega_rel" + suffix] = float(np.abs(w - wd).max() / np.abs(wd).mean())
        out["eta_app_error" + suffix] = out["eta_app"] - d["eta_app"]

    for n in map(int, a.n.split(",")):
        ref = None
        if a.reference:
            ref = run(n, a.reference, "tree")
            ref[0].update(row="reference", load=os.getloadavg())
            print(json.dumps(ref[0]), flush=True)
        for tol in a.tol.split(","):
            direct = None
            for ff in (("direct", "tree") if n <= a.direct_max else ("tree",)):
                out, v, w = run(n, tol, ff)
                if ff == "direct":
                    direct = (out, v, w)
                elif direct is not None:
                    errors(out, v, w, direct, "")
                    out["direct_over_tree"] = direct[0]["solve_s"] / out["solve_s"]
                if ref is not None:
                    errors(out, v, w, ref, "_ref")
                out["load"] = os.getloadavg()
                print(json.dumps(out), flush=True)
    print(json.dumps({"load_end": os.getloadavg()}), flush=True)


def argparse_suppress():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    main()
