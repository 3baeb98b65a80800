"""Squirming slip and its Stokes extension inside the disk, in closed form.

docs/physics.md#units-and-conventions / paper eqs. (1), (10), with the second squirming mode
(docs/physics.md#pushers-and-pullers---beta).  With ``psi = phi - theta`` the slip is::

    u_s = alpha (sin psi + beta sin 2 psi) e_phi,

``beta > 0`` a puller, ``beta < 0`` a pusher, ``beta = 0`` the paper's neutral squirmer.
In local coordinates ``(X, Y) = Q^T (x - x_i)``, with ``Q`` the rotation by ``theta_i``,
the Stokes solution in the disk whose trace is the slip is::

    u_theta = Q [ (alpha/2) (1 - (X^2 + 3 Y^2)/R^2,  2 X Y / R^2)
                + (alpha beta / R) (X (1 - (X^2 + 3 Y^2)/R^2),  -Y (1 - (3 X^2 + Y^2)/R^2)) ],

(mode 2: the stream function ``(alpha beta / 2R) r^2 (1 - r^2/R^2) sin 2 psi``).  Its strain
rate ``D_loc = (alpha/R^2) [[-X, -Y], [-Y, X]] + (alpha beta/R)(1 - 3 r^2/R^2) diag(1, -1)``.
It is divergence free with zero volume mean and zero volume-mean rotation (mode 2 is odd in
X and in Y), so eqs. (19)-(20) reduce to the mean and the moment of ``u`` over the disk.
"""

from __future__ import annotations

import numpy as np


def _local(x, centre, theta):
    """Local coordinates ``(X, Y) = Q^T (x - centre)`` and ``(cos, sin)``."""
    c, s = np.cos(theta), np.sin(theta)
    dx = x[..., 0] - centre[..., 0]
    dy = x[..., 1] - centre[..., 1]
    return c * dx + s * dy, -s * dx + c * dy, c, s


def slip(phi, theta, alpha, beta=0.0):
    """Surface slip ``u_s = alpha (sin(phi - theta) + beta sin 2(phi - theta)) e_phi`` (paper
    eq. 1 with the second mode), lab frame."""
    a = alpha * (np.sin(phi - theta) + beta * np.sin(2 * (phi - theta)))
    return np.stack([-a * np.sin(phi), a * np.cos(phi)], axis=-1)


def u_theta(x, centre, theta, alpha, R, beta=0.0):
    """Interior extension ``u_theta`` at points ``x`` (..., 2), lab frame."""
    X, Y, c, s = _local(x, centre, theta)
    uX = 0.5 * alpha * (1.0 - (X**2 + 3.0 * Y**2) / R**2)
    uY = alpha * X * Y / R**2
    if np.any(beta):
        A = alpha * beta / R
        uX = uX + A * X * (1.0 - (X**2 + 3.0 * Y**2) / R**2)
        uY = uY - A * Y * (1.0 - (3.0 * X**2 + Y**2) / R**2)
    return np.stack([c * uX - s * uY, s * uX + c * uY], axis=-1)


def D_u_theta(x, centre, theta, alpha, R, beta=0.0):
    """Strain rate ``D(u_theta)`` at ``x``: array (..., 3) = (D_xx, D_yy, D_xy), lab frame.

    ``D_lab = Q D_loc Q^T`` with ``D_loc = (alpha/R^2) [[-X, -Y], [-Y, X]]
    + (alpha beta/R)(1 - 3 (X^2 + Y^2)/R^2) diag(1, -1)``.
    """
    X, Y, c, s = _local(x, centre, theta)
    a = alpha / R**2
    dXX, dXY = -a * X, -a * Y  # D_YY = -D_XX: traceless
    if np.any(beta):
        dXX = dXX + alpha * beta / R * (1.0 - 3.0 * (X**2 + Y**2) / R**2)
    c2, s2 = c * c - s * s, 2 * s * c  # cos 2theta, sin 2theta
    dxx = c2 * dXX - s2 * dXY
    dxy = s2 * dXX + c2 * dXY
    return np.stack([dxx, -dxx, dxy], axis=-1)


def swim_direction(theta):
    """Unit vector ``(cos theta, sin theta)``."""
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def exact_exterior(x, centre, theta, alpha, R, beta=0.0):
    """Exact exterior flow of an isolated squirmer, unbounded fluid, lab frame; ``r >= R``.

    With ``psi = phi - theta`` and ``U = alpha/2`` (docs/physics.md#units-and-conventions, for mode 1)::

        u = U (R/r)^2 (cos psi e_r + sin psi e_phi)
          + alpha beta [ -(R/r) (1 - R^2/r^2) cos 2 psi e_r + (R/r)^3 sin 2 psi e_phi ].

    Mode 2 is the stream function ``-(alpha beta R/2)(1 - R^2/r^2) sin 2 psi``: a 2D stresslet
    (``1/r``) and a potential quadrupole (``1/r^3``), with the body at rest (mode 2 gives no
    force, torque, speed or rotation).  On the axis (``psi = 0, pi``) the far field is
    ``-alpha beta R/r e_r``: drawn in for ``beta > 0`` (a puller), pushed out for ``beta < 0``.
    """
    dx = x[..., 0] - centre[..., 0]
    dy = x[..., 1] - centre[..., 1]
    r2 = dx**2 + dy**2
    phi = np.arctan2(dy, dx)
    U = 0.5 * alpha
    f = U * R**2 / r2
    ur, up = f * np.cos(phi - theta), f * np.sin(phi - theta)
    if np.any(beta):
        A, q = alpha * beta, R / np.sqrt(r2)
        ur = ur - A * q * (1.0 - q**2) * np.cos(2 * (phi - theta))
        up = up + A * q**3 * np.sin(2 * (phi - theta))
    return np.stack([ur * np.cos(phi) - up * np.sin(phi), ur * np.sin(phi) + up * np.cos(phi)], axis=-1)


# Speeds of one squirmer (alpha = 1) in the unit box (docs/physics.md#exact-values): biperiodic with
# the zero-mean-velocity gauge, from the multipole series (the same at p = 8, 12, 20; body-fitted
# conforming FEM, converged to 1e-8, agrees in its six digits), so the multipole rows of
# `squirm convergence --case single` show its convergence in p, not an independent check; and
# the closed box with no-slip walls, from the FEM.  Keyed by radius.
EXACT_SPEED_UNIT_BOX = {
    "periodic": {0.015: 0.499646571, 0.05: 0.496072643, 0.1: 0.484269508},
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
