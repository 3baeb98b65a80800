"""Interior faces of the (periodic) mesh and normal-derivative jumps across them.

For a face ``F`` shared by elements ``T`` and ``T'`` with unit normal ``n_F``,
``[d_n v] = (grad v|_T - grad v|_T') . n_F``.  For P1 it is constant on ``F``; for
P2 it is linear along ``F`` and the second derivative jump ``[d_nn v]`` is
constant.  These enter the ghost penalty (Burman 2010)::

    g(u, w) = sum_F  h int_F [d_n u][d_n w]  (+ h^3 int_F [d_nn u][d_nn w] for P2).

Each jump is ``sum_k c_k v_k`` over the scalar DOFs of the two elements (the
stencil), computed once.  Faces on periodic sides are paired with their copies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import p2
from .mesh import StructuredMesh

GAUSS2 = (np.array([0.5 - 0.5 / np.sqrt(3), 0.5 + 0.5 / np.sqrt(3)]), np.array([0.5, 0.5]))


@dataclass
class Faces:
    elems: np.ndarray  # (nf, 2) the two elements
    length: np.ndarray  # (nf,)
    normal: np.ndarray  # (nf, 2)
    ends: np.ndarray  # (nf, 2, 2): local vertex indices of the face's two ends in each element
    of_element: np.ndarray  # (ne, 3) face ids of each element, -1 where none

    def touching(self, elems: np.ndarray) -> np.ndarray:
        """Ids of the faces of the given elements (unique)."""
        f = self.of_element[elems].ravel()
        return np.unique(f[f >= 0])


def interior_faces(smesh: StructuredMesh) -> Faces:
    m = smesh.mesh
    facets, f2t = m.facets, m.f2t
    nm = smesh.node_map
    inner = np.nonzero(f2t[1] >= 0)[0]
    E = [f2t[:, inner].T]
    fa = [inner]
    fb = [inner]
    bnd = np.nonzero(f2t[1] < 0)[0]
    if bnd.size and any(smesh.box.periodic):
        key = np.sort(nm[facets[:, bnd]], axis=0)
        k = key[0] * (smesh.n_reduced + 1) + key[1]
        order = np.argsort(k, kind="stable")
        ks = k[order]
        same = np.nonzero(ks[1:] == ks[:-1])[0]
        a, b = bnd[order[same]], bnd[order[same + 1]]
        E.append(np.stack([f2t[0, a], f2t[0, b]], axis=1))
        fa.append(a)
        fb.append(b)
    E = np.concatenate(E)
    fa, fb = np.concatenate(fa), np.concatenate(fb)
    p = m.p
    e = facets[:, fa]
    t = p[:, e[1]] - p[:, e[0]]
    length = np.hypot(t[0], t[1])
    normal = np.stack([t[1], -t[0]], axis=1) / length[:, None]
    # local vertex index of each face end, in each element (matched through the reduced nodes)
    red_t = nm[m.t]  # (3, ne)
    ends = np.zeros((len(fa), 2, 2), dtype=np.int64)
    for side in range(2):
        for k in range(2):
            node = nm[facets[k, fa]]
            ends[:, side, k] = np.argmax(red_t[:, E[:, side]] == node[None, :], axis=0)
    of_element = -np.ones((m.t.shape[1], 3), dtype=np.int64)
    slot = np.zeros(m.t.shape[1], dtype=np.int64)
    for col in range(2):
        el = E[:, col]
        order = np.argsort(el, kind="stable")
        els = el[order]
        # rank of each face among the faces of its element
        first = np.searchsorted(els, els)
        rank = np.arange(len(els)) - first + slot[els]
        of_element[els, rank] = order
        np.add.at(slot, els, 1)
    return Faces(E, length, normal, ends, of_element)


def p1_jumps(faces: Faces, G: np.ndarray, red_t: np.ndarray):
    """Stencil (nf, 6) of vertex nodes and coefficients (nf, 6) of ``[d_n v]`` for P1."""
    E = faces.elems
    coef = np.concatenate([np.einsum("fkd,fd->fk", G[E[:, 0]], faces.normal),
                           -np.einsum("fkd,fd->fk", G[E[:, 1]], faces.normal)], axis=1)
    nodes = np.concatenate([red_t[E[:, 0]], red_t[E[:, 1]]], axis=1)
    return nodes, coef


def p2_jumps(faces: Faces, G: np.ndarray, scalar_dofs: np.ndarray):
    """P2 stencil (nf, 12), first-derivative jump coefficients at the two Gauss points of the
    face (nf, 2, 12) and second-derivative jump coefficients (nf, 12)."""
    E, n = faces.elems, faces.normal
    nf = len(E)
    s, _ = GAUSS2
    c1 = np.zeros((nf, 2, 12))
    H = [p2.scalar_hessian(G[E[:, side]]) for side in range(2)]
    c2 = np.concatenate([np.einsum("fi,fkij,fj->fk", n, H[0], n), -np.einsum("fi,fkij,fj->fk", n, H[1], n)], axis=1)
    for g, sg in enumerate(s):
        for side, sign in ((0, 1.0), (1, -1.0)):
            lam = np.zeros((nf, 3))
            a, b = faces.ends[:, side, 0], faces.ends[:, side, 1]
            lam[np.arange(nf), a] = 1.0 - sg
            lam[np.arange(nf), b] += sg
            _, grad = p2.scalar_basis(lam, G[E[:, side]])
            c1[:, g, 6 * side:6 * side + 6] = sign * np.einsum("fkd,fd->fk", grad, n)
    nodes = np.concatenate([scalar_dofs[E[:, 0]], scalar_dofs[E[:, 1]]], axis=1)
    return nodes, c1, c2
