"""Squirming slip and its Stokes extension inside the disk, in closed form.

DESIGN §1 / paper eqs. (1), (10).  In local coordinates
``(X, Y) = Q^T (x - x_i)``, with ``Q`` the rotation by ``theta_i``::

    u_theta = Q (alpha/2) (1 - (X^2 + 3 Y^2)/R^2,  2 X Y / R^2)

is the Stokes solution in the disk whose trace is the slip
``alpha sin(phi - theta) e_phi``.  Its strain rate is linear:
``D_XX = -alpha X/R^2``, ``D_YY = alpha X/R^2``, ``D_XY = -alpha Y/R^2``.
It is divergence free with zero volume mean and zero volume-mean rotation, so
eqs. (19)-(20) reduce to the mean and the moment of ``u`` over the disk.
"""

from __future__ import annotations

import numpy as np


def _local(x, centre, theta):
    """Local coordinates ``(X, Y) = Q^T (x - centre)`` and ``(cos, sin)``."""
    c, s = np.cos(theta), np.sin(theta)
    dx = x[..., 0] - centre[..., 0]
    dy = x[..., 1] - centre[..., 1]
    return c * dx + s * dy, -s * dx + c * dy, c, s


def slip(phi, theta, alpha):
    """Surface slip ``u_s = alpha sin(phi - theta) e_phi`` (paper eq. 1), lab frame."""
    a = alpha * np.sin(phi - theta)
    return np.stack([-a * np.sin(phi), a * np.cos(phi)], axis=-1)


def u_theta(x, centre, theta, alpha, R):
    """Interior extension ``u_theta`` at points ``x`` (..., 2), lab frame."""
    X, Y, c, s = _local(x, centre, theta)
    uX = 0.5 * alpha * (1.0 - (X**2 + 3.0 * Y**2) / R**2)
    uY = alpha * X * Y / R**2
    return np.stack([c * uX - s * uY, s * uX + c * uY], axis=-1)


def D_u_theta(x, centre, theta, alpha, R):
    """Strain rate ``D(u_theta)`` at ``x``: array (..., 3) = (D_xx, D_yy, D_xy), lab frame.

    ``D_lab = Q D_loc Q^T`` with ``D_loc = (alpha/R^2) [[-X, -Y], [-Y, X]]``.
    """
    X, Y, c, s = _local(x, centre, theta)
    a = alpha / R**2
    dXX, dXY = -a * X, -a * Y  # D_YY = -D_XX: traceless
    c2, s2 = c * c - s * s, 2 * s * c  # cos 2theta, sin 2theta
    dxx = c2 * dXX - s2 * dXY
    dxy = s2 * dXX + c2 * dXY
    return np.stack([dxx, -dxx, dxy], axis=-1)


def swim_direction(theta):
    """Unit vector ``(cos theta, sin theta)``."""
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def exact_exterior(x, centre, theta, alpha, R):
    """Exact exterior flow of an isolated squirmer, unbounded fluid, lab frame.

    ``u = U (R/r)^2 (cos(phi - theta) e_r + sin(phi - theta) e_phi)``, ``U = alpha/2``
    (DESIGN §1).  Valid for ``r >= R``.
    """
    dx = x[..., 0] - centre[..., 0]
    dy = x[..., 1] - centre[..., 1]
    r2 = dx**2 + dy**2
    phi = np.arctan2(dy, dx)
    U = 0.5 * alpha
    f = U * R**2 / r2
    ur, up = f * np.cos(phi - theta), f * np.sin(phi - theta)
    return np.stack([ur * np.cos(phi) - up * np.sin(phi), ur * np.sin(phi) + up * np.cos(phi)], axis=-1)


# Speeds of one squirmer (alpha = 1) in the unit box, from body-fitted conforming
# FEM converged to 1e-8 (DESIGN §2): biperiodic with the zero-mean-velocity gauge,
# and the closed box with no-slip walls.  Keyed by radius.
EXACT_SPEED_UNIT_BOX = {
    "periodic": {0.015: 0.499647, 0.05: 0.496073, 0.1: 0.484270},
    "walls": {0.015: 0.499203, 0.05: 0.491214, 0.1: 0.465768},
}


def reference_speed(R: float, alpha: float, boundary: str, Lx: float = 1.0, Ly: float = 1.0):
    """Exact swimming speed of a centred squirmer in the unit box, or ``None`` if not tabulated."""
    if Lx != 1.0 or Ly != 1.0:
        return None
    for r, s in EXACT_SPEED_UNIT_BOX.get(boundary, {}).items():
        if abs(r - R) < 1e-12:
            return s * alpha
    return None
