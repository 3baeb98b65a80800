"""``MultipoleMethod``: the Laurent-multipole solver behind the method protocol (``solve(particles)``).

Supported boxes: the x-periodic channel with walls at ``y = 0`` and ``y = Ly`` moving at
``box.wall_speed`` (``wall``, ``rheometer``), the biperiodic box (``single``, ``pair``,
``suspension``; zero mean velocity over the box), and free space (``box=None``, with an optional
background shear, for checks).  The number of terms per series ``p`` is either given or chosen
from ``tol`` at the configuration's nearest gap (``squirm.multipole.solve.modes_for``): rigid
velocities converge like ``r*^(2p)``, ``r*`` the bipolar focus radius of that gap.  eta_app is
``G / gamma_dot`` with ``G`` the mean wall shear, which equals
``1 + 4 pi sum_i Im a1_i / (gamma_dot L H)`` (``squirm.multipole.walls``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..geometry import Box, Particles
from .biperiodic import closing_shear, mean_velocity, y_images
from .series import evaluate
from .solve import FAR_FIELDS, System, modes_for, solve_disks
from .walls import Channel

P_MAX = 96  # beyond this many terms per series a gap is refused rather than solved slowly


@dataclass
class MultipoleSolution:
    """One solve: particle velocities ``v`` (n, 2), rotations ``omega`` (n,), ``eta_app`` (None
    without moving walls), the GMRES relative ``residual``, the terms per series ``p``, the
    per-disk ``constraint_error`` (the boundary data the truncation drops, in velocity units), the
    stresslet coefficients ``a1`` (n,) complex, GMRES ``iterations`` and ``timings`` (s);
    ``velocity_at(points)`` evaluates the flow."""

    v: np.ndarray
    omega: np.ndarray
    eta_app: float | None
    residual: float
    p: int
    constraint_error: np.ndarray
    a1: np.ndarray
    iterations: int
    timings: dict = field(default_factory=dict)
    far_field: str = "direct"  # how the disks reached each other: "direct" (every pair) or "tree"
    # what velocity_at needs: centres, the series, R, the box they were solved in, the background shear
    coefficients: tuple = field(default=None, repr=False)
    eta_walls: tuple[float, float] | None = None  # each plate's own eta: not separated by the series

    def velocity_at(self, points) -> np.ndarray:
        """The velocity (m, 2) at ``points`` (m, 2): the series (and the wall correction) in the fluid,
        the rigid motion inside a disk.  Direct sums: for checks and small field plots."""
        z, A, B, R, box, shear = self.coefficients
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if box is not None and box.periodic[1]:
            pts = box.wrap(pts)[0]  # the images are summed about the cell 0 <= y < H
        c = pts[:, 0] + 1j * pts[:, 1]
        w = np.zeros(len(c), dtype=complex)
        d = c[:, None] - z[None, :]
        if box is not None:
            d = d - box.Lx * np.round(d.real / box.Lx)
            if box.periodic[1]:
                d = d - 1j * box.Ly * np.round(d.imag / box.Ly)
        inside = np.abs(d) < R
        fluid = ~inside.any(axis=1)
        if box is None:
            w[fluid] = evaluate(c[fluid], z, A, B, R)[0] + shear * c[fluid].imag
        elif box.periodic[1]:  # squirm.multipole.biperiodic: the y-images, the closing shear, the gauge
            J = y_images(box.Lx, box.Ly)
            cf = c[fluid]
            for j in range(-J, J + 1):
                w[fluid] += evaluate(cf, z + 1j * j * box.Ly, A, B, R, box.Lx)[0]
            G = closing_shear(A, R, box.Lx, box.Ly).sum()
            w[fluid] += G * cf.imag - mean_velocity(z, A, B, R, box.Lx, box.Ly)
        else:
            ch = Channel(box.Lx, box.Ly, box.wall_speed, R, z, A.shape[1] - 1)
            w[fluid] = evaluate(c[fluid], z, A, B, R, box.Lx)[0] + ch.evaluate(c[fluid], A, B)
        V = self.v[:, 0] + 1j * self.v[:, 1]
        i, k = np.nonzero(inside)
        w[i] = V[k] + 1j * self.omega[k] * d[i, k]
        return np.stack([w.real, w.imag], axis=1)


FIELD_GRID = 64  # cells per unit length of the points --save-fields evaluates the flow at


def check_box(box: Box) -> None:
    """The boxes the series solve: the x-periodic channel and the biperiodic box up to 1.4 times
    taller than wide.  Else an ``InputError``."""
    if tuple(box.periodic) not in ((True, False), (True, True)):
        raise InputError("--method", "multipole solves the x-periodic channel (wall, rheometer) and the "
                                     "biperiodic box; the closed box needs --method cutfem")
    if box.periodic[1] and box.Ly > 1.4 * box.Lx:
        raise InputError("--method", f"multipole: a biperiodic box taller than 1.4 times its width "
                                     f"({box.Lx:g} x {box.Ly:g}) is not supported")


BETA_EXPONENT = 1.5  # the error of the r* rule grows like (1 + |beta|)^1.5 at small gaps (measured)


def beta_factor(particles: Particles) -> float:
    """``(1 + max |beta|)^BETA_EXPONENT``: the factor the tolerance is divided by before the terms
    per series are chosen.  The second squirming mode adds slip of ``alpha |beta|`` at the
    surface, and at a gap of 0.08 R the rigid velocities' error at the r* rule's order grew with
    ``|beta|`` by up to 18 times at ``beta = -10`` (research/multipole/README.md)."""
    b = np.abs(np.asarray(particles.beta, dtype=float))
    return (1.0 + (float(b.max()) if b.size else 0.0)) ** BETA_EXPONENT


class MultipoleMethod:
    """Laurent multipole series per disk.  ``box=None``: free space with background ``u = shear y e_x``."""

    name = "multipole"

    def __init__(self, box: Box | None, tol: float = 1e-6, p: int | None = None, shear: float = 0.0,
                 margin: int = 6, warm_start: bool = False, far_field: str = "auto"):
        if box is not None:
            check_box(box)
        if not tol > 0:
            raise InputError("--tol", f"must be positive, got {tol}")
        if p is not None and not 1 <= p <= P_MAX:
            raise InputError("--modes", f"must be in 1 .. {P_MAX}, got {p}")
        if far_field not in FAR_FIELDS:
            raise InputError("far_field", f"must be one of {', '.join(FAR_FIELDS)}, got {far_field!r}")
        self.box, self.tol, self.p_fixed, self.shear, self.margin = box, float(tol), p, float(shear), margin
        self.far_field = far_field  # every pair, or the tree's cells (squirm.multipole.solve.uses_tree)
        # GMRES to 1e-2 tol: its relative residual is that of the whole coefficient vector, and on
        # the 450-disk sheared state a residual of tol left the worst rotation 18 tol off (of the mean
        # |omega|), 1e-2 tol left 0.2 tol (research/multipole/README.md).  Pair translations are cut
        # at 1e-3 tol (each order's terms are bounded by (2R/|d|)^s times the coefficients), and so
        # are the walls' Fourier modes (a floor of 1e-12 there changed no disk's error on the
        # sheared state by more than 7 % of itself, at 1e-2 and 1e-6).
        self.gmres_tol = 0.01 * self.tol
        self.eps = 1e-3 * self.tol
        # warm_start: the last solve's coefficients start the next GMRES when the disks and p are the
        # same (on the 450-disk state, one step of dt 0.01 apart: 45 -> 41 iterations at 1e-8, 20 -> 16
        # at 1e-4).  Off by default: a solve then depends on the one before, to GMRES's tolerance, so a
        # run resumed from its file would not continue bit for bit.
        self.warm_start = warm_start
        self._last = None
        self._mesh = None  # built when --save-fields first asks (``mesh``)

    def _gaps(self, P: Particles) -> tuple[float, float]:
        """Nearest pair gap and nearest wall gap, in units of R."""
        z, R = P.x, P.R
        pair = math.inf
        if len(z) > 1:  # the nearest neighbours (minimum image) by a k-d tree: O(N log N)
            tree = cKDTree(z) if self.box is None else self.box.kdtree(z)
            dist, _ = tree.query(tree.data, k=2)
            pair = float(dist[:, 1].min() / R - 2)
        if self.box is not None and len(z):  # a disk's own periodic images
            pair = min(pair, min(L for L, per in zip(self.box.lengths, self.box.periodic) if per) / R - 2)
        wall = math.inf
        if self.box is not None and len(z) and not self.box.periodic[1]:
            wall = float(self.box.wall_gaps(z, R).min() / R)
        return pair, wall

    def modes(self, particles: Particles) -> int:
        """Terms per series for this configuration (given, or from ``tol`` at the nearest gap)."""
        pair, wall = self._gaps(particles)
        if min(pair, wall) <= 0:
            raise InputError("--method", f"multipole: disks overlap or touch (nearest gap {min(pair, wall):.3g} R)")
        if self.p_fixed is not None:
            return self.p_fixed
        p = modes_for(self.tol / beta_factor(particles), pair, wall, self.margin)
        if p > P_MAX:
            raise InputError("--tol", f"a gap of {min(pair, wall):.3g} R needs {p} terms per series at {self.tol:g}; "
                                      f"at most {P_MAX} are allowed")
        return p

    def check(self, particles: Particles) -> None:
        """A configuration whose nearest gap needs more than ``P_MAX`` terms at ``tol`` (or whose
        disks touch) is refused (``InputError``, from ``modes``)."""
        self.modes(particles)

    def solve(self, particles: Particles) -> MultipoleSolution:
        t0 = time.perf_counter()
        P = particles
        p = self.modes(P)
        x = P.x if self.box is None else self.box.wrap(P.x)[0]  # centres in the cell
        z = x[:, 0] + 1j * x[:, 1]
        x0 = self._last[2] if self.warm_start and self._last and self._last[:2] == (len(P), p) else None
        if self.box is None:
            s = solve_disks(z, P.theta, P.alpha, P.beta, P.R, p, shear=self.shear, tol=self.gmres_tol, eps=self.eps,
                            x0=x0, far_field=self.far_field)
            eta = None
        elif self.box.periodic[1]:
            b = self.box
            s = solve_disks(z, P.theta, P.alpha, P.beta, P.R, p, L=b.Lx, biperiodic=b.Ly, tol=self.gmres_tol,
                            eps=self.eps, x0=x0, far_field=self.far_field)
            eta = None
        else:
            b = self.box
            s = solve_disks(z, P.theta, P.alpha, P.beta, P.R, p, L=b.Lx, channel=(b.Ly, b.wall_speed),
                            tol=self.gmres_tol, eps=self.eps, x0=x0, far_field=self.far_field)
            gamma = (b.wall_speed[1] - b.wall_speed[0]) / b.Ly
            eta = float(s.G / gamma) if gamma != 0 else None
        self._last = (len(P), p, System.pack(s.A, s.B))
        timings = dict(s.timings)
        timings["solve"] = time.perf_counter() - t0
        return MultipoleSolution(v=np.stack([s.V.real, s.V.imag], axis=1), omega=s.Omega, eta_app=eta,
                                 residual=s.residual, p=p, constraint_error=s.bc_residual, a1=s.a1,
                                 iterations=s.iterations, timings=timings, far_field=s.far_field,
                                 coefficients=(z, s.A, s.B, P.R, self.box, self.shear))

    @property
    def mesh(self):
        """The points ``--save-fields`` evaluates the flow at: a structured mesh of the box at
        ``FIELD_GRID`` cells per unit length (the series need none to solve)."""
        if self.box is None:
            return None
        if self._mesh is None:
            from ..fem.mesh import structured_mesh

            self._mesh = structured_mesh(self.box, FIELD_GRID)
        return self._mesh

    def parameters(self) -> dict:
        """What a run records of the method: its error target."""
        return {"multipole_tol": self.tol}

    def observables(self, solution: MultipoleSolution) -> dict[str, float]:
        """The terms per series ``p`` of the step (chosen from ``tol`` at its nearest gap) and
        GMRES's iterations; the per-disk bound is the common ``constraint_error``.  (Whether the far
        field was the tree is ``solution.far_field``; not recorded per step: a run file does not
        take an observable its first steps did not write, so a new one would stop every resume of
        an earlier run.)"""
        return {"series_terms": solution.p, "gmres_iterations": solution.iterations}

    def fields(self, solution: MultipoleSolution) -> dict[str, np.ndarray]:
        """The velocity at the nodes of ``mesh`` (``MultipoleSolution.velocity_at``)."""
        return {"velocity": solution.velocity_at(self.mesh.p.T)}
