"""Per-particle accuracy of cut-FEM in dense suspensions (JSON on stdout).

Configurations (biperiodic unit box, ``alpha = 1``): ``--seeds`` random placements of
``--n`` disks of radius ``--R`` with every gap ``>= --margin`` (the paper's 30 %: 38
disks of R = 0.05), plus every configuration of a short stepped run from the first of
them (``--stepped`` steps with contacts, ``dt`` moving a free swimmer 0.1 cell of the
first working grid per step).  Each is solved at the working ``--grids`` and at
``--ref-grid``; the reference is the same method at ``--ref-grid`` with the
parameters ``--ref-gamma`` (coercive there: its velocity block is checked).

Per configuration and grid: ``max_i |v_i - v_i^ref| / mean_i |v_i^ref|`` and
``max_i |omega_i - omega_i^ref| / mean_i |omega_i^ref|`` (the worst particle, not a
mean), the worst particle and its nearest gap in cells, and the number of negative
eigenvalues of the velocity block (``nitsche_negative_eigenvalues``: 0 when the
discrete Nitsche form is coercive), also at half the Nitsche parameters (the safety
margin of the choice).

Usage::

    python benchmarks/dense_accuracy.py --grids 50,60,100,150 --ref-grid 300
    python benchmarks/dense_accuracy.py --gamma 20,0.01,0.01,0    # the parameters before the fix
    python benchmarks/dense_accuracy.py --gamma 320,0.01,0.01,0   # a constant gamma_N large enough
"""

from __future__ import annotations

import json
import time

import numpy as np
from _common import emit, parser

from squirm.stepper import min_gap
from squirm.studies.accuracy import BOX, DEFAULT, errors, method, nearest_gaps, random_config, stepped_configs


def main():
    ap = parser(__doc__)
    ap.add_argument("--R", type=float, default=0.05)
    ap.add_argument("--n", type=int, default=38, help="disks per configuration (38 of R = 0.05: 30 %%)")
    ap.add_argument("--margin", type=float, default=np.sqrt(2) / 100, help="smallest gap at placement and contact")
    ap.add_argument("--seeds", default="1,2,3,4,5,6")
    ap.add_argument("--stepped", type=int, default=4, help="steps of the stepped run (0: none)")
    ap.add_argument("--grids", default="50,60,100,150")
    ap.add_argument("--ref-grid", type=int, default=300)
    ap.add_argument("--gamma", default=None, help="gamma_N,gamma_u,gamma_p[,gamma_local] (default: the method's; "
                    "gamma_local 0: a constant gamma_N)")
    ap.add_argument("--ref-gamma", default=None, help="the reference's parameters (default: --gamma)")
    ap.add_argument("--no-inertia", action="store_true", help="skip the coercivity count")
    a = ap.parse_args()
    gamma = tuple(float(v) for v in a.gamma.split(",")) if a.gamma else DEFAULT
    ref_gamma = tuple(float(v) for v in a.ref_gamma.split(",")) if a.ref_gamma else gamma
    grids = [int(g) for g in a.grids.split(",")]
    seeds = [int(s) for s in a.seeds.split(",")]
    configs = [(f"random seed {s}", random_config(s, a.n, a.R, a.margin)) for s in seeds]
    if a.stepped:
        steps = stepped_configs(configs[0][1], method(grids[0] if len(grids) == 1 else grids[-2], gamma),
                                a.stepped, a.margin)
        configs += [(f"seed {seeds[0]} step {k}", P) for k, P in enumerate(steps) if k > 0]
    working = {g: method(g, gamma) for g in grids}
    half = {g: method(g, (gamma[0] / 2, gamma[1], gamma[2], (gamma[3] if len(gamma) > 3 else 0.0) / 2)) for g in grids}
    ref_m = method(a.ref_grid, ref_gamma)
    rows = []
    for name, P in configs:
        t0 = time.perf_counter()
        ref = ref_m.solve(P)
        row = {"config": name, "n": len(P), "area_fraction": len(P) * np.pi * P.R**2, "ref_grid": a.ref_grid,
               "ref_s": time.perf_counter() - t0, "min_gap": min_gap(BOX, P),
               "mean_speed": float(np.linalg.norm(ref.v, axis=1).mean()),
               "mean_abs_omega": float(np.abs(ref.omega).mean()), "grids": {}}
        if not a.no_inertia:
            row["ref_negative_eigenvalues"] = ref_m.nitsche_negative_eigenvalues(P)
        gaps = nearest_gaps(P)
        for g in grids:
            s = working[g].solve(P)
            e = errors(s, ref)
            e["R_over_dx"] = P.R * g
            e["worst_w_nearest_gap_cells"] = float(gaps[e["worst_w"]] * g)
            if not a.no_inertia:
                e["negative_eigenvalues"] = working[g].nitsche_negative_eigenvalues(P)
                e["negative_eigenvalues_at_half_gamma_N"] = half[g].nitsche_negative_eigenvalues(P)
            row["grids"][str(g)] = e
        rows.append(row)
        print(json.dumps({"progress": name, **{g: (round(e["max_dv"], 4), round(e["max_dw"], 4))
                                               for g, e in row["grids"].items()}}), flush=True)
    summary = {}
    for g in grids:
        es = [r["grids"][str(g)] for r in rows]
        summary[str(g)] = {"R_over_dx": a.R * g, "max_dv": max(e["max_dv"] for e in es),
                           "max_dw": max(e["max_dw"] for e in es),
                           "configs_with_negative_eigenvalues": sum(e.get("negative_eigenvalues", 0) > 0 for e in es),
                           "configs_with_negative_eigenvalues_at_half_gamma_N":
                               sum(e.get("negative_eigenvalues_at_half_gamma_N", 0) > 0 for e in es)}
    emit("dense_accuracy", R=a.R, margin=a.margin, gamma=gamma, ref_gamma=ref_gamma, configs=rows, summary=summary)


if __name__ == "__main__":
    main()
