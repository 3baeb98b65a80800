"""A method of the Stokes problem, as the stepper, the writer and the rheology see it.

For a configuration of rigid disks ``B_i`` (centres ``x_i``, radius ``R``, orientations
``theta_i``, slips ``u_s,i``; docs/physics.md), force- and torque-free, in the box with its walls,
a method solves (mu = 1; paper eqs. 1-4)::

    -Delta u + grad p = 0,  div u = 0                 in the fluid,
    u = v_i + omega_i e_z x (x - x_i) + u_s,i          on each dB_i,
    int_{dB_i} sigma n = 0,  int_{dB_i} (x - x_i) x sigma n = 0,
    u = (S_k, 0)                                       on the wall k (periodic sides: periodic),

and returns a ``Solution``: every disk's ``v_i`` and ``omega_i`` and, where the box has moving
walls, the apparent viscosity ``eta_app = F / gamma_dot`` (paper §6.4), ``F`` the mean over the
two plates of the tangential force per unit length the fluid exerts on them against their motion.
How the method gets there (a mesh, a series) is its own; what it records of it goes to the run's
``/parameters`` through ``parameters()``.  A method with a mesh also offers its fields there
(``mesh``, ``fields``) for ``--save-fields``; a mesh-free one has ``mesh = None``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .geometry import Box, Particles


class Solution(Protocol):
    """One solve: ``v`` (n, 2) and ``omega`` (n,) of the disks; ``constraint_error`` (n,), the
    method's own per-disk measure of how well the rigid-body and slip conditions hold;
    ``residual``, the relative residual of its linear solve; ``eta_app`` (None without moving
    walls) and ``eta_walls`` (each plate's own ``eta``, top and bottom); ``timings`` (stage ->
    seconds)."""

    v: np.ndarray
    omega: np.ndarray
    constraint_error: np.ndarray
    residual: float
    eta_app: float | None
    eta_walls: tuple[float, float] | None
    timings: dict


class Method(Protocol):
    """``solve(particles)`` in ``box``.  ``name`` is the ``--method`` that built it."""

    name: str
    box: Box
    mesh: object | None

    def solve(self, particles: Particles) -> Solution: ...

    def check(self, particles: Particles) -> None:
        """Raise ``InputError`` if ``particles`` is a configuration the method cannot solve to its
        promise (called on the initial configuration, before a run writes anything)."""
        ...

    def parameters(self) -> dict:
        """What the run records of the discretisation (``/parameters``)."""
        ...

    def fields(self, solution: Solution) -> dict[str, np.ndarray]:
        """The saved fields of a solution at the writer's mesh nodes (``mesh``), by name."""
        ...

    def observables(self, solution: Solution) -> dict[str, float]:
        """What a step records of the discretisation beside the common observables (``/observables``)."""
        ...


def shear_rate(box: Box) -> float:
    """``gamma_dot = (S_top - S_bottom) / H`` of the walls ``y = 0, H`` moving at ``S_bottom, S_top``."""
    return (box.wall_speed[1] - box.wall_speed[0]) / box.Ly


def sheared(box: Box) -> bool:
    """Whether the box has moving walls, so that a solve measures ``eta_app``."""
    return not box.periodic[1] and box.wall_speed[1] != box.wall_speed[0]
