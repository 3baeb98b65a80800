"""Accuracy of the methods on isolated squirmers, pairs, walls and a disk in shear (JSON on stdout; docs/accuracy.md).

Cases (alpha = 1, unit box):

* ``single``: one squirmer at the centre, biperiodic; exact speed from docs/physics.md#exact-values;
* ``pair``: two squirmers at ``(0.5, 0.5 -/+ D R/2)``, theta = 0, biperiodic; the
  upper one's angular velocity for ``D = 2.5, 3``;
* ``pairM``: the same pair at a gap equal to the contact margin (``--margin``, default the
  paper's sqrt(2)/350; at R = 0.015 that is 0.27 R, under a cell at R/dx < 3.7, where two
  circles cut one element); the upper one's angular velocity;
* ``wall``: one squirmer at ``(0.5, D R)``, theta = 0, periodic in x, no-slip walls
  at y = 0, 1; its angular velocity for ``D = 1.5, 2``;
* ``shear``: a passive disk at the centre of the rheometer (walls at -/+0.5 e_x,
  shear rate 1); its angular velocity.

For each case and grid: value, time per solve (after the first) and, for cases
without an exact value, the Richardson extrapolation from the two finest grids
with the order observed on the three finest (or the given ``--order``).
Usage: ``python benchmarks/accuracy.py --R 0.015 --grids 175,263,350 --methods cutfem``.
"""

from __future__ import annotations

import time

import numpy as np
from _common import emit, parser

from squirm.scenes import PAPER_MARGIN, Common, build_method
from squirm.squirmer import reference_speed
from squirm.studies.accuracy import isolated_cases
from squirm.studies.convergence import richardson

CASES = ("single_speed", "single_transverse", "pair2.5_omega", "pair3_omega", "pairM_omega", "wall1.5_omega",
         "wall2_omega", "shear_omega")


def cases(R, margin=PAPER_MARGIN):
    """The isolated cases of ``--grid auto``'s table (``squirm.studies.accuracy.isolated_cases``)."""
    every = isolated_cases(R, margin)
    return {name: every[name] for name in CASES}


def measure(method, grid, R, names, margin=PAPER_MARGIN):
    out = {}
    built = {}
    for name, (box, P, f) in cases(R, margin).items():
        if name not in names:
            continue
        key = (box.periodic, box.wall_speed)
        if key not in built:
            built[key] = build_method(box, Common(grid=grid, radius=R, method=method))
        m = built[key]
        t0 = time.perf_counter()
        s = m.solve(P)
        out[name] = {"value": float(f(s, m)), "solve_s": time.perf_counter() - t0, "n_dof": m.fluid.n_dof}
    return out


def main():
    ap = parser(__doc__)
    ap.add_argument("--R", type=float, default=0.05)
    ap.add_argument("--grids", default="50,100,200")
    ap.add_argument("--methods", default="cutfem")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--margin", type=float, default=PAPER_MARGIN, help="gap of the pairM case [box units]")
    a = ap.parse_args()
    names = a.cases.split(",")
    grids = [int(g) for g in a.grids.split(",")]
    exact = reference_speed(a.R, 1.0, "periodic")
    result = {"R": a.R, "margin": a.margin, "exact_speed": exact, "methods": {}}
    for method in a.methods.split(","):
        table = {g: measure(method, g, a.R, names, a.margin) for g in grids}
        rows = {}
        for name in names:
            vals = np.array([table[g][name]["value"] for g in grids])
            row = {"grids": grids, "R_over_dx": [a.R * g for g in grids], "values": vals.tolist(),
                   "solve_s": [table[g][name]["solve_s"] for g in grids]}
            if name == "single_speed" and exact is not None:
                row["reference"] = exact
                row["reference_kind"] = "exact (docs/physics.md#exact-values)"
            elif name == "single_transverse":
                row["reference"] = 0.0
                row["reference_kind"] = "symmetry"
            elif len(grids) >= 2:
                row["reference"], p = richardson(grids, vals)
                row["reference_kind"] = f"Richardson, order {p:.2f}"
            if "reference" in row:
                ref = row["reference"]
                scale = abs(ref) if ref != 0 else 0.5
                row["rel_error"] = [float((v - ref) / scale) for v in vals]
            rows[name] = row
        result["methods"][method] = rows
    emit("accuracy", **result)


if __name__ == "__main__":
    main()
