"""One time step and the run loop (paper §5).  No I/O here.

Step ``k``: solve the Stokes problem on configuration ``k`` (the method), optionally
project the translational velocities onto the admissible set (contacts, eq. 22),
then explicit Euler (eq. 21)::

    x_i^{k+1} = x_i^k + dt v_i^k,     theta_i^{k+1} = theta_i^k + dt omega_i^k.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterator, Protocol

import numpy as np

from .geometry import Box, Particles


class Method(Protocol):
    name: str

    def solve(self, particles: Particles): ...


@dataclass
class StepRecord:
    """What step ``k`` computed on configuration ``k`` (positions before the update)."""

    step: int
    time: float
    particles: Particles
    v: np.ndarray
    omega: np.ndarray
    solution: object
    min_gap: float
    step_time: float


def min_gap(box: Box, particles: Particles) -> float:
    """Smallest particle-particle (minimum image) or particle-wall gap; ``inf`` if none."""
    x, R = particles.x, particles.R
    gaps = [np.inf]
    wg = box.wall_gaps(x, R)
    if wg.size:
        gaps.append(float(wg.min()))
    n = len(x)
    if n > 1:
        i, j = np.triu_indices(n, 1)
        d = box.minimum_image(x[j] - x[i])
        gaps.append(float(np.sqrt((d**2).sum(-1)).min() - 2 * R))
    return float(min(gaps))


class Simulation:
    """State (box, particles, time) plus the operations applied at each step."""

    def __init__(self, box: Box, particles: Particles, method: Method, dt: float,
                 project: Callable | None = None, t0: float = 0.0, step0: int = 0):
        self.box = box
        self.particles = particles
        self.method = method
        self.dt = float(dt)
        self.project = project
        self.time = t0
        self.step_index = step0

    def step(self) -> StepRecord:
        t0 = time.perf_counter()
        P = self.particles
        sol = self.method.solve(P)
        v, omega = sol.v, sol.omega
        if self.project is not None:
            v = self.project(self.box, P, v, self.dt)
        rec = StepRecord(self.step_index, self.time, P.copy(), v.copy(), omega.copy(), sol,
                         min_gap(self.box, P), 0.0)
        xn, image = self.box.wrap(P.x + self.dt * v)
        self.particles = Particles(xn, P.theta + self.dt * omega, P.alpha, P.R, P.image + image)
        self.time += self.dt
        self.step_index += 1
        rec.step_time = time.perf_counter() - t0
        return rec

    def run(self, n_steps: int) -> Iterator[StepRecord]:
        for _ in range(n_steps):
            yield self.step()
