"""Same-run ratio of the penalty particle term from moments against the per-point
strain products it replaced (JSON on stdout).

Both integrate the same sub-cell points of one random suspension
(``PenaltyMethod.particle_term`` against ``particle_term_pointwise``; tested
equal to 1e-13 in ``tests/test_penalty.py``).  Usage:
``python benchmarks/penalty_assembly.py [--grid 350] [--n 450] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from cut_assembly import best
from squirm import __version__
from squirm.geometry import Box, Particles
from squirm.placement import random_placement
from squirm.scenes import Common, build_method


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grid", type=int, default=350)
    ap.add_argument("--n", type=int, default=450)
    ap.add_argument("--radius", type=float, default=0.015)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    m = build_method(Box(), Common(grid=a.grid, radius=a.radius, method="penalty"))
    rng = np.random.default_rng(0)
    x = random_placement(Box(), a.n, a.radius, np.sqrt(2) / a.grid, rng)
    P = Particles(x, rng.uniform(0, 2 * np.pi, a.n), 1.0, a.radius)
    pts = m.points(P)
    t_moment = best(lambda: m.particle_term(pts), a.repeat)
    t_point = best(lambda: m.particle_term_pointwise(pts), a.repeat)
    print(json.dumps({"benchmark": "penalty_assembly", "version": __version__, "grid": a.grid, "n": a.n,
                      "points": int(len(pts.w)), "moments_s": t_moment, "pointwise_s": t_point,
                      "pointwise_over_moments": t_point / t_moment}, indent=1))


if __name__ == "__main__":
    main()
