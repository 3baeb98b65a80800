"""Mini element (P1 + cubic bubble velocity, P1 pressure): element kernels at points.

Local velocity DOFs ``[ux0, ux1, ux2, uy0, uy1, uy2, bx, by]`` (``b = 27 l0 l1 l2``),
pressure DOFs ``[p0, p1, p2]``.  Symmetric gradients are stored as 3-vectors
``(D_xx, D_yy, sqrt2 D_xy)`` so that ``D(u):D(v)`` is a dot product.

These kernels integrate the per-step particle terms on arbitrary point sets
(cut-cell quadrature), which scikit-fem's assembler, with one rule for all
elements, does not do; the constant fluid operator is assembled by scikit-fem
(``system.py``) and a test checks the two agree.
"""

from __future__ import annotations

import numpy as np

SQ2 = np.sqrt(2.0)
N_VEL = 8
N_PRES = 3

# Dunavant degree-4 rule on the triangle: barycentric points (6, 3), weights summing to 1.
_a, _b = 0.445948490915965, 0.091576213509771
_wa, _wb = 0.223381589678011, 0.109951743655322
QUAD4_L = np.array(
    [[1 - 2 * _a, _a, _a], [_a, 1 - 2 * _a, _a], [_a, _a, 1 - 2 * _a],
     [1 - 2 * _b, _b, _b], [_b, 1 - 2 * _b, _b], [_b, _b, 1 - 2 * _b]]
)
QUAD4_W = np.array([_wa, _wa, _wa, _wb, _wb, _wb])
BUBBLE_MEAN = 27.0 / 60.0  # int_T b = (9/20) |T|


def element_geometry(p: np.ndarray, t: np.ndarray):
    """Vertices (ne, 3, 2), barycentric gradients (ne, 3, 2) and areas (ne,)."""
    V = p[:, t].transpose(2, 1, 0)  # (ne, 3, 2)
    e1, e2 = V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    # grad l1 = (e2_y, -e2_x)/det, grad l2 = (-e1_y, e1_x)/det, grad l0 = -(sum)
    g1 = np.stack([e2[:, 1], -e2[:, 0]], axis=1) / det[:, None]
    g2 = np.stack([-e1[:, 1], e1[:, 0]], axis=1) / det[:, None]
    G = np.stack([-g1 - g2, g1, g2], axis=1)
    return V, G, 0.5 * np.abs(det)


def basis_at(lam: np.ndarray, G: np.ndarray):
    """Values and symmetric gradients of the 8 velocity basis functions at points.

    ``lam`` (nq, 3) barycentric coordinates, ``G`` (nq, 3, 2) barycentric gradients
    of the point's element.  Returns ``phi`` (nq, 8, 2), ``Dphi`` (nq, 8, 3) and
    ``div`` (nq, 8).
    """
    nq = lam.shape[0]
    l0, l1, l2 = lam[:, 0], lam[:, 1], lam[:, 2]
    b = 27.0 * l0 * l1 * l2
    gb = 27.0 * ((l1 * l2)[:, None] * G[:, 0] + (l0 * l2)[:, None] * G[:, 1] + (l0 * l1)[:, None] * G[:, 2])
    scal = np.concatenate([lam, b[:, None]], axis=1)  # (nq, 4): l0, l1, l2, b
    grad = np.concatenate([G, gb[:, None, :]], axis=1)  # (nq, 4, 2)
    phi = np.zeros((nq, N_VEL, 2))
    D = np.zeros((nq, N_VEL, 3))
    div = np.zeros((nq, N_VEL))
    ix = [0, 1, 2, 6]  # x-component functions
    iy = [3, 4, 5, 7]  # y-component functions
    phi[:, ix, 0] = scal
    phi[:, iy, 1] = scal
    D[:, ix, 0] = grad[:, :, 0]
    D[:, ix, 2] = grad[:, :, 1] / SQ2
    D[:, iy, 1] = grad[:, :, 1]
    D[:, iy, 2] = grad[:, :, 0] / SQ2
    div[:, ix] = grad[:, :, 0]
    div[:, iy] = grad[:, :, 1]
    return phi, D, div


def strain_vec(Dxx, Dyy, Dxy):
    """(D_xx, D_yy, D_xy) -> the dot-product representation (D_xx, D_yy, sqrt2 D_xy)."""
    return np.stack([Dxx, Dyy, SQ2 * Dxy], axis=-1)


def fluid_local(V: np.ndarray, mu: float = 1.0, basis=None):
    """Local matrices of one element with vertices ``V`` (3, 2) over the whole element.

    ``A = 2 mu int_T D(phi_k):D(phi_l)`` (8x8) and ``Bdiv = int_T q_a div phi_k`` (3x8),
    for this module's basis or the ``basis`` function given (same signature as ``basis_at``).
    """
    _, G, area = element_geometry(V.T, np.arange(3)[:, None])
    lam = QUAD4_L
    _, D, div = (basis or basis_at)(lam, np.repeat(G, len(lam), axis=0))
    w = QUAD4_W * area[0]
    A = 2 * mu * np.einsum("q,qki,qli->kl", w, D, D)
    Bdiv = np.einsum("q,qa,qk->ak", w, lam, div)
    return A, Bdiv
