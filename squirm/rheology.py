"""The 2D rheometer's observables (paper §6.4): wall reactions, eta_app, eta_eff.

Walls ``y = 0`` at ``-S e_x`` and ``y = H`` at ``+S e_x``, ``gamma_dot = 2 S / H``.
The reaction ``r_k = a(u, phi_k) - l(phi_k)`` of an assembled momentum row at a
wall DOF (before the Dirichlet rows are replaced) is ``int sigma(u) n . phi_k``,
the traction on the fluid; summed over the x-rows of a wall it is the total
tangential traction.  The shear stress (paper §6.4) is the mean over the two
plates of the force the fluid exerts on them along ``tau``, the direction
opposed to each plate's motion::

    F = (sum_top r_x - sum_bottom r_x) / (2 L),     eta_app = F / gamma_dot.

Variationally consistent (no differentiation of the discrete velocity): an empty
channel gives ``eta_app = mu`` to solver precision.
"""

from __future__ import annotations

import numpy as np

from .geometry import Box


def shear_rate(box: Box) -> float:
    return (box.wall_speed[1] - box.wall_speed[0]) / box.Ly


def eta_app(fluid, reaction: np.ndarray, box: Box) -> float:
    """Apparent viscosity from the reactions of the wall rows."""
    top, bottom = fluid.wall_dofs("top"), fluid.wall_dofs("bottom")
    F = (reaction[top].sum() - reaction[bottom].sum()) / (2 * box.Lx)
    return float(F / shear_rate(box))


def eta_eff(series: np.ndarray, discard: float = 0.2, blocks: int = 10) -> tuple[float, float, int]:
    """Time average of ``eta_app`` after discarding the first ``discard`` fraction of the
    samples (the transient), with the standard error from ``blocks`` block means.
    Returns (mean, error, samples used); error is NaN with fewer than 2 blocks."""
    x = np.asarray(series, dtype=float)
    x = x[int(np.floor(discard * len(x))):]
    if len(x) == 0:
        return float("nan"), float("nan"), 0
    nb = min(blocks, len(x))
    if nb < 2:
        return float(x.mean()), float("nan"), len(x)
    m = len(x) // nb
    means = x[: nb * m].reshape(nb, m).mean(axis=1)
    return float(x.mean()), float(means.std(ddof=1) / np.sqrt(nb)), len(x)
