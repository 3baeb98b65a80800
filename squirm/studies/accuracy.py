"""Per-particle accuracy of cut-FEM in dense suspensions: the configurations, the method at a
grid, and the error of the worst particle against a finer grid
(docs/accuracy.md#dense-suspensions-every-particle-not-the-mean;
``benchmarks/dense_accuracy.py`` prints the table, ``tests/test_dense.py`` asserts it).

The measure is the worst particle, not a mean::

    max_dv = max_i |v_i - v_i^ref| / mean_i |v_i^ref|,
    max_dw = max_i |omega_i - omega_i^ref| / mean_i |omega_i^ref|.
"""

from __future__ import annotations

import numpy as np

from ..contact import Contacts
from ..fem.cutfem import CutFEMMethod
from ..fem.fluid import FluidOperator
from ..fem.mesh import structured_mesh
from ..geometry import Box, Particles
from ..placement import random_placement
from ..stepper import Simulation

BOX = Box()


DEFAULT = (*CutFEMMethod.DEFAULTS["p2"], CutFEMMethod.LOCAL.get("p2", 0.0))


def method(grid: int, gamma=DEFAULT) -> CutFEMMethod:
    """P2 cut-FEM with ``gamma = (gamma_N, gamma_u, gamma_p, gamma_local)``; ``gamma_local = 0``:
    the constant ``gamma_N`` on every cut element."""
    gn, gu, gp, gl = (*gamma, 0.0)[:4] if len(gamma) == 3 else gamma
    F = FluidOperator(structured_mesh(BOX, grid), element="p2")
    return CutFEMMethod(F, gamma_n=gn, gamma_u=gu, gamma_p=gp, gamma_local=gl)


def random_config(seed: int, n: int, R: float, margin: float) -> Particles:
    """``n`` disks of radius ``R`` placed by squirm's own placement with every gap ``>= margin``,
    random orientations, ``alpha = 1``."""
    rng = np.random.default_rng(seed)
    x = random_placement(BOX, n, R, margin, rng)
    return Particles(x, rng.uniform(0, 2 * np.pi, n), 1.0, R)


def stepped_configs(P0: Particles, m: CutFEMMethod, steps: int, margin: float) -> list[Particles]:
    """Configurations 0..steps of a run with contacts, moving 0.1 cell per step."""
    dt = 0.1 * m.fluid.smesh.dx / 0.5
    sim = Simulation(BOX, P0.copy(), m, dt, project=Contacts(margin))
    out = [P0.copy()]
    for _ in range(steps):
        sim.step()
        out.append(sim.particles.copy())
    return out


def nearest_gaps(P: Particles) -> np.ndarray:
    """Each particle's smallest gap to another (minimum image)."""
    d = BOX.minimum_image(P.x[None, :, :] - P.x[:, None, :])
    g = np.hypot(d[..., 0], d[..., 1]) - 2 * P.R
    np.fill_diagonal(g, np.inf)
    return g.min(axis=1)


def errors(s, ref) -> dict:
    """The worst particle of solve ``s`` against ``ref``: ``max_i |v_i - v_i^ref| / mean_i |v_i^ref|``
    and ``max_i |omega_i - omega_i^ref| / mean_i |omega_i^ref|``, with which particle."""
    dv = np.linalg.norm(s.v - ref.v, axis=1) / np.linalg.norm(ref.v, axis=1).mean()
    dw = np.abs(s.omega - ref.omega) / np.abs(ref.omega).mean()
    return {"max_dv": float(dv.max()), "worst_v": int(dv.argmax()), "max_dw": float(dw.max()),
            "worst_w": int(dw.argmax())}
