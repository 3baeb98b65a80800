"""Same-run ratios of two per-step optimisations of cut-FEM (JSON on stdout).

1. The cut elements' fluid matrices from element moments (P2) against the
   per-point products they replace (``pointwise=True``), on one suspension.
2. PARDISO's analysis (phase 11) with METIS nested dissection (``iparm[2] = 2``)
   against its OpenMP-parallel version (``iparm[2] = 3``), on the same matrix.

Usage: ``python benchmarks/cut_assembly.py [--grid 175] [--n 150] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from squirm import __version__
from squirm.geometry import Box, Particles
from squirm.placement import random_placement
from squirm.scenes import Common, build_method


def best(f, repeat):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grid", type=int, default=175)
    ap.add_argument("--n", type=int, default=150)
    ap.add_argument("--radius", type=float, default=0.015)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    m = build_method(Box(), Common(grid=a.grid, radius=a.radius))
    rng = np.random.default_rng(0)
    x = random_placement(Box(), a.n, a.radius, np.sqrt(2) / a.grid, rng)
    P = Particles(x, rng.uniform(0, 2 * np.pi, a.n), 1.0, a.radius)
    m.solve(P)
    disks, _, _, cut = m._cut_geometry(P, points=True)  # the per-point products need the points
    t_moment = best(lambda: m._fluid_part_of_cut_elements(disks, cut), a.repeat)
    t_point = best(lambda: m._fluid_part_of_cut_elements(disks, cut, pointwise=True), a.repeat)
    ps, data = m.solver._ps, m.solver._data
    phase = {}
    for order in (2, 3):
        def analyse():
            ps.free()
            ps.set_iparm(2, order)
            ps.call(11, data)
        phase[order] = best(analyse, a.repeat)
    print(json.dumps({"benchmark": "cut_assembly", "version": __version__, "grid": a.grid, "n": a.n,
                      "cut_elements": int(len(cut)), "moments_s": t_moment, "pointwise_s": t_point,
                      "pointwise_over_moments": t_point / t_moment, "analysis_metis_s": phase[2],
                      "analysis_parallel_metis_s": phase[3], "metis_over_parallel": phase[2] / phase[3],
                      "solve_timings_s": m.solve(P).timings}, indent=1))


if __name__ == "__main__":
    main()
