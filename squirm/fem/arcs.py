"""Exact quadrature on a circle over a structured mesh.

The circle ``c + R (cos phi, sin phi)`` is split at every crossing with a mesh
line (grid lines ``x = i dx``, ``y = j dy`` and the diagonals of the pattern),
so each arc lies in one element, and each arc gets Gauss-Legendre points in
``phi``.  The integrand (polynomial in x on each element, smooth in phi) is then
integrated to near machine precision and the rule moves smoothly with ``c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import StructuredMesh


@dataclass
class ArcQuadrature:
    elem: np.ndarray  # (nq,)
    lam: np.ndarray  # (nq, 3) barycentric coordinates in elem
    w: np.ndarray  # (nq,) arc-length weights
    phi: np.ndarray  # (nq,) polar angle
    r: np.ndarray  # (nq, 2) x - c (true offset; length R on the exact circle)
    normal: np.ndarray | None = None  # (nq, 2) unit normal into the particle (discrete interface only)


def _line_families(smesh: StructuredMesh):
    """(unit normal a, spacing Delta) with lines {a . x = k Delta}."""
    dx, dy = smesh.dx, smesh.dy
    ell = np.hypot(dx, dy)
    fam = [(np.array([1.0, 0.0]), dx), (np.array([0.0, 1.0]), dy), (np.array([-dy, dx]) / ell, dx * dy / ell)]
    if smesh.pattern == "crisscross":
        fam.append((np.array([dy, dx]) / ell, dx * dy / ell))
    return fam


def locate(smesh: StructuredMesh, x: np.ndarray) -> np.ndarray:
    """Element containing each point of ``x`` (n, 2), points already inside the box."""
    dx, dy = smesh.dx, smesh.dy
    I = np.clip(np.floor(x[:, 0] / dx).astype(np.int64), 0, smesh.nx - 1)
    J = np.clip(np.floor(x[:, 1] / dy).astype(np.int64), 0, smesh.ny - 1)
    xi = x[:, 0] / dx - I
    eta = x[:, 1] / dy - J
    if smesh.pattern == "diagonal":
        t = (eta > xi).astype(np.int64)  # 0: (n00, n10, n11) below the diagonal, 1: above
    else:  # 0 bottom, 1 right, 2 top, 3 left
        a, b = eta - xi, eta + xi - 1.0
        t = np.where(a <= 0, np.where(b <= 0, 0, 1), np.where(b >= 0, 2, 3))
    return (J * smesh.nx + I) * smesh.per_cell + t


def circle_quadrature(smesh: StructuredMesh, V_all, G_all, c, R, n_gauss: int = 4) -> ArcQuadrature:
    c = np.asarray(c, dtype=float)
    angles = [np.zeros(1)]
    for a, delta in _line_families(smesh):
        ac = a @ c
        k = np.arange(np.ceil((ac - R) / delta), np.floor((ac + R) / delta) + 1)
        d = (k * delta - ac) / R
        d = d[np.abs(d) < 1.0]
        pa = np.arctan2(a[1], a[0])
        ac_ = np.arccos(d)
        angles += [pa + ac_, pa - ac_]
    phi = np.unique(np.mod(np.concatenate(angles), 2 * np.pi))
    phi = phi[np.concatenate([[True], np.diff(phi) > 1e-13])]
    lo = phi
    hi = np.concatenate([phi[1:], [phi[0] + 2 * np.pi]])
    gx, gw = np.polynomial.legendre.leggauss(n_gauss)
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    P = (mid[:, None] + half[:, None] * gx[None, :]).ravel()
    W = (R * half[:, None] * gw[None, :]).ravel()
    r = R * np.stack([np.cos(P), np.sin(P)], axis=1)
    box = smesh.box
    L = box.lengths
    per = np.array(box.periodic)

    def wrap(x):
        return np.where(per, np.mod(x, L), x)

    xm = wrap(c + R * np.stack([np.cos(mid), np.sin(mid)], axis=1))
    seg_elem = locate(smesh, xm)
    elem = np.repeat(seg_elem, n_gauss)
    x = wrap(c + r)
    # barycentric coordinates in the segment's element (points on an edge may differ by wrapping)
    V0 = V_all[elem, 0]
    d = x - V0
    # undo a wrap that put the point on the far side of a periodic edge
    d = np.where(per & (np.abs(d) > 0.5 * L), d - np.sign(d) * L, d)
    l1 = np.einsum("qd,qd->q", G_all[elem, 1], d)
    l2 = np.einsum("qd,qd->q", G_all[elem, 2], d)
    lam = np.stack([1.0 - l1 - l2, l1, l2], axis=1)
    return ArcQuadrature(elem, lam, W, np.mod(P, 2 * np.pi), r)


def segment_quadrature(q, V_all, G_all, n_gauss: int = 3) -> ArcQuadrature:
    """Gauss points on the discrete interface of a sub-cell disk quadrature ``q``.

    The segments are the zero level of the linearly interpolated distance, i.e. the
    boundary of exactly the region the volume rule integrates, so the discrete
    divergence theorem holds: ``int_{T∩B_h} div w = int_{∂(T∩B_h)} w.n``.  Returns
    the points with ``r`` the offset from the centre and ``normal`` the unit normal
    of the segment pointing into the particle (the normal of the fluid region).
    """
    gx, gw = np.polynomial.legendre.leggauss(n_gauss)
    s = 0.5 * (gx + 1.0)
    lam = (1 - s)[None, :, None] * q.seg_lam[:, 0][:, None, :] + s[None, :, None] * q.seg_lam[:, 1][:, None, :]
    e = q.seg_elem
    Ve = V_all[e]
    a = np.einsum("kj,kjd->kd", q.seg_lam[:, 0], Ve)
    b = np.einsum("kj,kjd->kd", q.seg_lam[:, 1], Ve)
    t = b - a
    length = np.hypot(t[:, 0], t[:, 1])
    n = np.stack([t[:, 1], -t[:, 0]], axis=1) / np.maximum(length, 1e-300)[:, None]
    mid = 0.5 * (a + b)
    flip = np.einsum("kd,kd->k", n, q.seg_centre - mid) < 0
    n[flip] *= -1
    x = np.einsum("kgj,kjd->kgd", lam, Ve)
    r = (x - q.seg_centre[:, None, :]).reshape(-1, 2)
    w = (0.5 * length[:, None] * gw[None, :]).ravel()
    return ArcQuadrature(np.repeat(e, n_gauss), lam.reshape(-1, 3), w, np.mod(np.arctan2(r[:, 1], r[:, 0]), 2 * np.pi),
                         r, np.repeat(n, n_gauss, axis=0))
