"""One time step and the run loop (paper §5).  No I/O here.

Step ``k`` solves the Stokes problem on configuration ``k`` (the method) for the
fluid velocities ``u_k, w_k`` of every particle, forms the velocity of the
update with the chosen integrator, projects its translational part onto the
admissible set (contacts, eq. 22, linearised at configuration ``k``) and moves::

    euler (paper eq. 21):  V = u_k
    ab2 (Adams-Bashforth): V = 3/2 u_k - 1/2 u_{k-1}      (euler on the first step)
    rk2 (midpoint):        V = u(x_k + dt/2 P(u_k))        (two solves per step)

    x_{k+1} = x_k + dt P(V),     theta_{k+1} = theta_k + dt W,

``P`` the contact projection, ``W`` the rotational part of ``V`` (never projected).
The history AB2 needs (``u_{k-1}, w_{k-1}``) is part of the state, so a run
resumed from a file continues exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from .errors import DivergenceError
from .geometry import Box, Particles
from .method import Method

INTEGRATORS = ("euler", "ab2", "rk2")


@dataclass
class StepRecord:
    """What step ``k`` computed on configuration ``k`` (positions before the update).

    ``v, omega``: the velocity of the update (after the integrator and the
    projection); ``u, w``: the fluid velocities on configuration ``k``.
    """

    step: int
    time: float
    particles: Particles
    v: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    w: np.ndarray
    solution: object
    min_gap: float
    step_time: float


def min_gap(box: Box, particles: Particles) -> float:
    """Smallest particle-particle (minimum image) or particle-wall gap; ``inf`` if none."""
    return box.min_gap(particles.x, particles.R)


def speed_bound(box: Box, particles: Particles, factor: float = 100.0) -> float:
    """Sane bound on a particle speed: ``factor`` times the free swimming speed plus the
    wall speed (docs/physics.md: alpha/2 in an unbounded fluid); for passive particles between
    still walls, ``factor`` times the unit velocity scale."""
    alpha = float(np.max(np.abs(particles.alpha))) if len(particles) else 0.0
    ref = 0.5 * alpha + max(abs(s) for s in box.wall_speed)
    return factor * (ref if ref > 0 else 1.0)


def advance(box: Box, P: Particles, v: np.ndarray, omega: np.ndarray, dt: float) -> Particles:
    """``x + dt v`` wrapped into the box (image counters updated), ``theta + dt omega``."""
    xn, image = box.wrap(P.x + dt * v)
    return Particles(xn, P.theta + dt * omega, P.alpha, P.R, P.image + image, P.beta)


class Simulation:
    """State (box, particles, time, integrator history) plus the operations of a step."""

    def __init__(self, box: Box, particles: Particles, method: Method, dt: float,
                 project: Callable | None = None, t0: float = 0.0, step0: int = 0,
                 integrator: str = "euler", history: tuple[np.ndarray, np.ndarray] | None = None,
                 guard: float | None = 100.0):
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS} (got {integrator!r})")
        self.box = box
        self.particles = particles
        self.method = method
        self.dt = float(dt)
        self.project = project
        self.time = t0
        self.step_index = step0
        self.integrator = integrator
        self.history = history  # (u_{k-1}, w_{k-1}) for ab2
        self.guard = guard
        self.vmax = speed_bound(box, particles, guard) if guard else np.inf

    @classmethod
    def resume(cls, run, K: int, box: Box, particles: Particles, method: Method, dt: float,
               **options) -> Simulation:
        """The simulation after step ``K - 1`` of a stored run (``run``: an ``io.Run``, read by its
        attributes), as the uninterrupted run held it: configuration ``K`` is
        ``advance(x_{K-1}, v_{K-1})`` computed as ``step`` computed it, bit for bit; the time is
        ``t_{K-1} + dt``; the AB2 history ``(u_{K-1}, w_{K-1})`` is the stored fluid velocity of
        step ``K - 1``.  ``particles`` gives what a configuration does not store (alpha, R, beta);
        ``K = 0`` starts from ``particles``.  ``options``: as ``Simulation``'s."""
        if K == 0:
            return cls(box, particles, method, dt, **options)
        P = Particles(run.position[K - 1], run.orientation[K - 1], particles.alpha, particles.R, run.image[K - 1],
                      particles.beta)
        P = advance(box, P, run.velocity[K - 1], run.angular_velocity[K - 1], dt)
        obs = run.observables
        history = (obs["fluid_velocity"][K - 1], obs["fluid_angular_velocity"][K - 1]) if "fluid_velocity" in obs \
            else None
        return cls(box, P, method, dt, t0=float(run.time[K - 1]) + dt, step0=K, history=history, **options)

    def _check(self, v: np.ndarray, omega: np.ndarray, P: Particles) -> None:
        bad_v = ~np.isfinite(v).all(axis=1) | (np.linalg.norm(v, axis=1) > self.vmax) if len(v) else np.zeros(0, bool)
        bad_w = ~np.isfinite(omega) | (np.abs(omega) * P.R > self.vmax) if len(omega) else np.zeros(0, bool)
        bad = np.nonzero(bad_v | bad_w)[0]
        if bad.size:
            i = int(bad[0])
            raise DivergenceError(
                f"step {self.step_index} (t = {self.time:.6g}): particle {i} has velocity {v[i].tolist()} and "
                f"angular velocity {float(omega[i]):.6g}; the bound is |v| <= {self.vmax:.4g} "
                f"({self.guard:g} x (alpha/2 + wall speed)). Try a smaller --dt or a finer --grid.")

    def _project(self, P: Particles, v: np.ndarray, dt: float) -> np.ndarray:
        return v if self.project is None else self.project(self.box, P, v, dt)

    def step(self) -> StepRecord:
        t0 = time.perf_counter()
        P, dt = self.particles, self.dt
        sol = self.method.solve(P)
        u, w = np.asarray(sol.v, float), np.asarray(sol.omega, float)
        self._check(u, w, P)
        if self.integrator == "ab2" and self.history is not None:
            v, omega = 1.5 * u - 0.5 * self.history[0], 1.5 * w - 0.5 * self.history[1]
        elif self.integrator == "rk2":
            mid = advance(self.box, P, self._project(P, u, 0.5 * dt), w, 0.5 * dt)
            s2 = self.method.solve(mid)
            v, omega = np.asarray(s2.v, float), np.asarray(s2.omega, float)
            self._check(v, omega, mid)
        else:
            v, omega = u, w
        v = self._project(P, v, dt)
        self._check(v, omega, P)
        rec = StepRecord(self.step_index, self.time, P.copy(), v.copy(), omega.copy(), u.copy(), w.copy(), sol,
                         min_gap(self.box, P), 0.0)
        self.particles = advance(self.box, P, v, omega, dt)
        self.history = (u.copy(), w.copy())
        self.step_index += 1
        self.time += dt
        rec.step_time = time.perf_counter() - t0
        return rec

    def run(self, n_steps: int) -> Iterator[StepRecord]:
        for _ in range(n_steps):
            yield self.step()
