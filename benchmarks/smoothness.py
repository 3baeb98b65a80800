"""Velocity of one squirmer moved across a mesh cell in steps of dx/20 (JSON on stdout).

Reports, per method and cut-cell rule, the peak-to-peak variation of the speed
(relative to its mean), the largest transverse velocity and the largest angular
velocity (a particle in a symmetric setting should have neither).
Usage: ``python benchmarks/smoothness.py [--grid 100] [--R 0.05] [--methods penalty] [--rules subcell,indicator]``.
"""

from __future__ import annotations

import numpy as np
from _common import emit, parser

from squirm.geometry import Box, Particles
from squirm.scenes import Common, build_method


def sweep(grid, R, method, rule, mesh, direction):
    m = build_method(Box(), Common(grid=grid, radius=R, method=method, cut_rule=rule, mesh=mesh))
    dx = m.fluid.smesh.dx
    d = np.array(direction, dtype=float) / np.linalg.norm(direction)
    v = []
    for k in range(21):
        s = m.solve(Particles([np.array([0.5, 0.5]) + k * dx / 20 * d], 0.0, 1.0, R))
        v.append([s.v[0, 0], s.v[0, 1], s.omega[0]])
    v = np.array(v)
    return {"method": method, "rule": rule, "mesh": mesh, "grid": grid, "R_over_dx": R * grid,
            "direction": list(d), "speed_mean": float(v[:, 0].mean()),
            "speed_ptp_rel": float(np.ptp(v[:, 0]) / v[:, 0].mean()),
            "transverse_max_rel": float(np.abs(v[:, 1]).max() / v[:, 0].mean()),
            "omega_max_R_over_U": float(np.abs(v[:, 2]).max() * R / 0.5), "speeds": v[:, 0].tolist()}


def main():
    ap = parser(__doc__)
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--R", type=float, default=0.05)
    ap.add_argument("--methods", default="penalty")
    ap.add_argument("--rules", default="subcell,indicator")
    ap.add_argument("--mesh", default="diagonal")
    ap.add_argument("--direction", default="1,0")
    a = ap.parse_args()
    direction = [float(s) for s in a.direction.split(",")]
    rows = [sweep(a.grid, a.R, m, r, a.mesh, direction) for m in a.methods.split(",") for r in a.rules.split(",")]
    emit("smoothness", rows=rows)


if __name__ == "__main__":
    main()
