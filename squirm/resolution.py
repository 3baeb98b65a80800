"""The default grid, chosen by measured error (``--grid auto``, ``--tol``).

Each scene has targets: quantities that must be within ``k * tol`` of a converged
reference (the accuracy-per-second issue; ``tol`` defaults to 1 %)::

    single       speed (k = 1), transverse velocity (k = 1/2, of the speed)
    pair         rotation at 2.5 R and 3 R (k = 3), at a gap equal to the margin (k = 5)
    wall         rotation at 1.5 R and 2 R from the wall (k = 3)
    suspension   all of the above, and in dense (30 %) configurations every particle's
                 velocity (k = 1, of the mean speed) and rotation (k = 3, of the mean |omega|)
    rheometer    the suspension's targets and a passive disk in shear (k = 1)

``ERRORS[q][r]`` is the measured |relative error| of quantity ``q`` at ``r = R/dx`` cells
per radius (P2 cut-FEM, the default method; geometry in units of R, the margin gap
0.27 R, the rheometer's).  ``--grid auto`` takes the smallest tabulated ``r`` at which
every target of the scene holds and resolves it to ``grid = ceil(r / R)`` cells per unit
length; the choice and its expected errors are recorded in ``/parameters``.  Where the
table came from: docs/accuracy.md#choosing-the-grid---grid-auto.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# |relative error| at R/dx = 2.5, 3, 3.5, 4, 5, 5.5, 6, 7.5 (docs/accuracy.md#choosing-the-grid---grid-auto):
# `python benchmarks/accuracy.py --R 0.05 --margin 0.0135 --grids 50,60,70,80,100,110,120,150,200,300`
# (speed against the exact value, transverse against 0, the rest against Richardson from grids 200 and
# 300) and `python benchmarks/dense_accuracy.py --grids 50,60,70,80,100,110,120,150 --ref-grid 300
# --no-inertia` (the worst particle of 10 configurations of 38 disks at 30 %, gaps >= 0.28 R).
_R = (2.5, 3.0, 3.5, 4.0, 5.0, 5.5, 6.0, 7.5)
_PERCENT = {
    "single_speed": (0.768, 0.364, 0.287, 0.128, 0.041, 0.025, 0.011, 0.0004),
    "single_transverse": (0.033, 0.018, 0.002, 0.005, 0.004, 0.008, 0.006, 0.002),
    "pair2.5_omega": (1.344, 0.062, 0.393, 0.196, 0.234, 0.151, 0.127, 0.044),
    "pair3_omega": (3.243, 0.748, 0.663, 0.325, 0.163, 0.063, 0.028, 0.073),
    "pairM_omega": (9.335, 4.736, 2.088, 0.876, 0.240, 0.333, 0.250, 0.092),
    "wall1.5_omega": (0.973, 0.426, 0.321, 0.129, 0.043, 0.021, 0.011, 0.0004),
    "wall2_omega": (0.457, 0.033, 0.176, 0.047, 0.014, 0.002, 0.021, 0.014),
    "shear_omega": (0.001, 0.001, 0.001, 0.001, 0.0004, 0.0004, 0.0004, 0.0004),
    "dense_v": (2.963, 1.502, 0.754, 0.344, 0.148, 0.102, 0.101, 0.032),
    "dense_omega": (36.09, 16.17, 17.14, 7.94, 3.76, 2.139, 0.987, 0.546),
}
ERRORS: dict[str, dict[float, float]] = {q: {r: p / 100 for r, p in zip(_R, v)} for q, v in _PERCENT.items()}

TARGETS = {
    "single": (("single_speed", 1.0), ("single_transverse", 0.5)),
    "pair": (("pair2.5_omega", 3.0), ("pair3_omega", 3.0), ("pairM_omega", 5.0)),
    "wall": (("wall1.5_omega", 3.0), ("wall2_omega", 3.0)),
}
TARGETS["suspension"] = (*TARGETS["single"], *TARGETS["pair"], *TARGETS["wall"],
                         ("dense_v", 1.0), ("dense_omega", 3.0))
TARGETS["rheometer"] = (*TARGETS["suspension"], ("shear_omega", 1.0))
NAMES = {"single_speed": "speed", "single_transverse": "transverse velocity", "pair2.5_omega": "pair 2.5 R rotation",
         "pair3_omega": "pair 3 R rotation", "pairM_omega": "pair at the margin, rotation",
         "wall1.5_omega": "wall 1.5 R rotation", "wall2_omega": "wall 2 R rotation",
         "dense_v": "dense velocities", "dense_omega": "dense rotations", "shear_omega": "passive disk in shear"}


class NoResolution(ValueError):
    """No tabulated resolution meets the targets."""


@dataclass
class Choice:
    grid: int
    r: float  # cells per radius of the table row
    worst: str  # the quantity closest to its target
    worst_error: float
    worst_target: float

    def describe(self) -> str:
        return (f"R/dx {self.r:g}: {NAMES[self.worst]} {100 * self.worst_error:.2g} % "
                f"(target {100 * self.worst_target:.2g} %)")


def ratios() -> list[float]:
    return sorted({r for t in ERRORS.values() for r in t})


def expected(scene: str, r: float, tol: float) -> tuple[str, float, float, bool]:
    """At ``r`` cells per radius: the quantity of ``scene`` nearest its target (error/target
    largest), its error, its target, and whether every target holds."""
    worst, ratio, err, target = "", -1.0, 0.0, 0.0
    ok = True
    for q, k in TARGETS[scene]:
        e = ERRORS[q].get(r)
        if e is None:  # not measured at this resolution: it cannot be claimed
            return q, math.nan, k * tol, False
        if e > k * tol:
            ok = False
        if e / (k * tol) > ratio:
            worst, ratio, err, target = q, e / (k * tol), e, k * tol
    return worst, err, target, ok


def choose(scene: str, R: float, tol: float) -> Choice:
    """The cheapest tabulated resolution of ``scene`` meeting every target at ``tol``."""
    for r in ratios():
        q, e, t, ok = expected(scene, r, tol)
        if ok:
            return Choice(max(8, math.ceil(r / R - 1e-9)), r, q, e, t)
    r = ratios()[-1]
    q, e, t, _ = expected(scene, r, tol)
    raise NoResolution(f"no measured resolution meets the targets at tol = {tol:g}: at the finest, R/dx = {r:g}, "
                       f"{NAMES[q]} is {100 * e:.2g} % against {100 * t:.2g} %; give --grid")
