"""Interior faces of the (periodic) mesh and the normal-derivative jumps of P1 functions.

For a face ``F`` shared by elements ``T`` and ``T'`` with unit normal ``n_F``,
``[d_n v] = (grad v|_T - grad v|_T') . n_F`` is constant on ``F`` for P1 ``v`` and
equals ``sum_k c_k v_k`` over the six local nodes of the two elements.  These are
the terms of the ghost penalty ``h int_F [d_n u][d_n w]`` (Burman 2010).
Faces on periodic sides are paired with their copies on the opposite side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import StructuredMesh


@dataclass
class Faces:
    elems: np.ndarray  # (nf, 2) the two elements
    nodes: np.ndarray  # (nf, 6) reduced nodes: 3 of elems[:,0], then 3 of elems[:,1]
    coef: np.ndarray  # (nf, 6) jump coefficients c_k
    length: np.ndarray  # (nf,)
    of_element: np.ndarray  # (ne, 3) face ids of each element, -1 where none

    def touching(self, elems: np.ndarray) -> np.ndarray:
        """Ids of the faces of the given elements (unique)."""
        f = self.of_element[elems].ravel()
        return np.unique(f[f >= 0])


def interior_faces(smesh: StructuredMesh, G: np.ndarray) -> Faces:
    m = smesh.mesh
    facets, f2t = m.facets, m.f2t
    nm = smesh.node_map
    pairs = [f2t[:, f2t[1] >= 0]]
    fid = [np.nonzero(f2t[1] >= 0)[0]]
    bnd = np.nonzero(f2t[1] < 0)[0]
    if bnd.size and any(smesh.box.periodic):
        key = np.sort(nm[facets[:, bnd]], axis=0)
        k = key[0] * (smesh.n_reduced + 1) + key[1]
        order = np.argsort(k, kind="stable")
        ks = k[order]
        same = np.nonzero(ks[1:] == ks[:-1])[0]
        a, b = bnd[order[same]], bnd[order[same + 1]]
        pairs.append(np.stack([f2t[0, a], f2t[0, b]]))
        fid.append(a)
    E = np.concatenate(pairs, axis=1).T  # (nf, 2)
    f_of = np.concatenate(fid)
    p = m.p
    e = facets[:, f_of]
    t = p[:, e[1]] - p[:, e[0]]
    length = np.hypot(t[0], t[1])
    n = np.stack([t[1], -t[0]], axis=1) / length[:, None]
    coef = np.concatenate([np.einsum("fkd,fd->fk", G[E[:, 0]], n), -np.einsum("fkd,fd->fk", G[E[:, 1]], n)], axis=1)
    nodes = np.concatenate([nm[m.t[:, E[:, 0]]].T, nm[m.t[:, E[:, 1]]].T], axis=1)
    # the sign of n is irrelevant (jumps enter squared); each face listed once
    of_element = -np.ones((m.t.shape[1], 3), dtype=np.int64)
    slot = np.zeros(m.t.shape[1], dtype=np.int64)
    for col in range(2):
        for f, el in enumerate(E[:, col]):
            of_element[el, slot[el]] = f
            slot[el] += 1
    return Faces(E, nodes, coef, length, of_element)
