"""The constant fluid operator on a fixed, periodic sparsity pattern.

Weak form (paper eq. 14 without the particle term)::

    2 mu int_Omega D(u):D(v) - int_Omega p div v - int_Omega q div u

assembled once, for the mini element (P1 + bubble / P1, the bubbles condensed:
they are element-interior, ``K_c = K_rr - K_rb K_bb^-1 K_br``) or Taylor-Hood
(P2 / P1), the periodic copies of nodes and edges identified, and the values laid
on a CSR pattern that holds every element's stencil (9x9 or 15x15), so a per-step
particle term only adds values.  The mesh is structured, so congruent elements share
their local matrix (``K_loc``, one per shape class) and the operator is the sum of those
over the elements (``sparse.scatter_typed``); ``reference()`` assembles the same weak
form with scikit-fem on the whole box, which the tests compare it with.

Reduced unknowns, with ``nv`` scalar velocity nodes (``nr`` vertices, plus the
edges for P2): ``ux[k] = k``, ``uy[k] = nv + k``, ``p[r] = 2 nv + r``.
Constraints: Dirichlet rows (walls, with their speeds) and the gauge pins (one
velocity node in a biperiodic box, one pressure node always); the gauge itself
(zero mean velocity, zero mean pressure) is restored after the solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import skfem
from skfem.helpers import ddot, div, sym_grad

from . import p2
from .mesh import StructuredMesh
from .mini import BUBBLE_MEAN, element_geometry, fluid_local
from .sparse import element_pattern, positions, scatter_typed

ELEMENTS = ("mini", "p2")

R_IDX = np.array([0, 1, 2, 3, 4, 5, 8, 9, 10])  # condensed local DOFs in the 11-vector
B_IDX = np.array([6, 7])  # bubbles


def local_saddle(A: np.ndarray, Bdiv: np.ndarray) -> np.ndarray:
    """Symmetric saddle matrix ``[[A, -B^T], [-B, 0]]`` (velocity DOFs first, 3 pressures last)."""
    nv = A.shape[-1]
    K = np.zeros(A.shape[:-2] + (nv + 3, nv + 3))
    K[..., :nv, :nv] = A
    K[..., nv:, :nv] = -Bdiv
    K[..., :nv, nv:] = -np.swapaxes(Bdiv, -1, -2)
    return K


def condense(K: np.ndarray, f: np.ndarray | None = None):
    """Static condensation of the bubbles of local matrices K (..., 11, 11).

    Returns the condensed (..., 9, 9) matrix, the condensed right-hand side (if
    ``f`` (..., 11) is given), and ``(Kbb^-1, Kbr)`` for recovering
    ``u_b = Kbb^-1 (f_b - Kbr u_r)``.
    """
    Krr = K[..., R_IDX[:, None], R_IDX]
    Krb = K[..., R_IDX[:, None], B_IDX]
    Kbr = K[..., B_IDX[:, None], R_IDX]
    Kbb_inv = np.linalg.inv(K[..., B_IDX[:, None], B_IDX])
    S = Krb @ Kbb_inv
    C = Krr - S @ Kbr
    fc = None
    if f is not None:
        fc = f[..., R_IDX] - np.einsum("...ij,...j->...i", S, f[..., B_IDX])
    return C, fc, Kbb_inv, Kbr


@dataclass
class Constraints:
    dofs: np.ndarray  # reduced DOF indices with prescribed values
    values: np.ndarray
    gauge_velocity: bool  # restore zero mean velocity after the solve


class FluidOperator:
    """Constant part of the discrete Stokes system (see module docstring)."""

    def __init__(self, smesh: StructuredMesh, mu: float = 1.0, element: str = "mini"):
        if element not in ELEMENTS:
            raise ValueError(f"unknown element {element!r}")
        self.smesh = smesh
        self.mu = mu
        self.element = element
        m = smesh.mesh
        nr = smesh.n_reduced
        self.nr = nr
        self.V, self.G, self.area = element_geometry(m.p, m.t)
        red = smesh.node_map[m.t].T  # (ne, 3)
        if element == "p2":
            self._edges(red)
            vel = np.hstack([red, nr + self.edge_of_element])
            self.nv = nr + self.n_edges
        else:
            vel = red
            self.nv = nr
        nv = self.nv
        self.n_dof = 2 * nv + nr
        self.edofs = np.hstack([vel, nv + vel, 2 * nv + red]).astype(np.int64)
        self.n_loc = self.edofs.shape[1]
        # per shape class: local fluid matrices (the mesh is structured)
        ntype = smesh.per_cell
        rep = np.array([np.nonzero(smesh.etype == k)[0][0] for k in range(ntype)])
        if element == "p2":
            self.K_loc = np.stack([local_saddle(*p2.fluid_local(self.V[e], mu)) for e in rep])  # (ntype, 15, 15)
            self.C_loc = self.K_loc
        else:
            self.K_loc = np.stack([local_saddle(*fluid_local(self.V[e], mu)) for e in rep])  # (ntype, 11, 11)
            self.C_loc, _, self.Kbb_inv_loc, self.Kbr_loc = condense(self.K_loc)
        self._build_pattern()
        self.data = scatter_typed(self.nnz, self.elem_idx, smesh.etype, self.C_loc)
        # integrals of the scalar velocity basis functions (P1: vertices; P2: edges, |T|/3 each)
        w = np.zeros(nv)
        if element == "p2":
            np.add.at(w, nr + self.edge_of_element.ravel(), np.repeat(self.area / 3.0, 3))
        else:
            np.add.at(w, red.ravel(), np.repeat(self.area / 3.0, 3))
        self.vel_mass = w
        pm = np.zeros(nr)
        np.add.at(pm, red.ravel(), np.repeat(self.area / 3.0, 3))
        self.node_mass = pm
        self.constraints = self._constraints()
        self._constraint_masks()

    def _edges(self, red: np.ndarray):
        """Periodic edge numbering: local edges (01), (12), (20) of each element."""
        nr = self.nr
        loc = [(0, 1), (1, 2), (2, 0)]
        a = np.stack([red[:, i] for i, _ in loc], axis=1)
        b = np.stack([red[:, j] for _, j in loc], axis=1)
        key = np.minimum(a, b) * nr + np.maximum(a, b)
        uniq, inv = np.unique(key.ravel(), return_inverse=True)
        self.edge_of_element = inv.reshape(-1, 3).astype(np.int64)
        self.n_edges = len(uniq)
        self._edge_keys = uniq
        self.edge_nodes = np.stack([uniq // nr, uniq % nr], axis=1)

    def edge_id(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Edge ids of reduced node pairs (P2)."""
        nr = self.nr
        return np.searchsorted(self._edge_keys, np.minimum(a, b) * nr + np.maximum(a, b))

    # -- pattern ---------------------------------------------------------
    def _build_pattern(self):
        self.indptr, self.indices, self.elem_idx = element_pattern(self.edofs, self.n_dof)
        self.nnz = len(self.indices)

    def lookup(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Positions in the data array of entries (rows, cols); -1 if not in the pattern."""
        return positions(self.indptr, self.indices, rows, cols)

    def scatter(self, elems: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Data array of ``sum_e`` of local matrices ``C`` (n_loc x n_loc) placed at elements ``elems``."""
        from .sparse import scatter_add

        return scatter_add(np.zeros(self.nnz), self.elem_idx[elems], C)

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_dof, self.n_dof))

    # -- assembly --------------------------------------------------------
    def skfem_full(self):
        """The uncondensed, non-periodic system assembled by scikit-fem, and its bases."""
        m = self.smesh.mesh
        velem = skfem.ElementTriP2() if self.element == "p2" else skfem.ElementTriMini()
        ub = skfem.Basis(m, skfem.ElementVector(velem), intorder=4)
        pb = skfem.Basis(m, skfem.ElementTriP1(), intorder=4)
        mu = self.mu

        @skfem.BilinearForm
        def visc(u, v, w):
            return 2 * mu * ddot(sym_grad(u), sym_grad(v))

        @skfem.BilinearForm
        def bdiv(u, q, w):
            return q * div(u)

        A = skfem.asm(visc, ub)
        B = skfem.asm(bdiv, ub, pb)
        K = sp.bmat([[A, -B.T], [-B, None]], format="csr")
        return K, ub, pb

    def reference(self) -> np.ndarray:
        """The data array of the operator assembled by scikit-fem (``skfem_full``), mapped onto
        the periodic pattern: what ``data`` is built to equal."""
        K, ub, pb = self.skfem_full()
        m = self.smesh.mesh
        nn, nr, nv = m.p.shape[1], self.nr, self.nv
        Nu = ub.N
        nmap = self.smesh.node_map
        if self.element == "p2":
            f = m.facets
            fe = nr + self.edge_id(nmap[f[0]], nmap[f[1]])
            r_full = np.concatenate([ub.nodal_dofs[0], ub.facet_dofs[0], ub.nodal_dofs[1], ub.facet_dofs[1],
                                     Nu + np.arange(nn)])
            r_red = np.concatenate([nmap, fe, nv + nmap, nv + fe, 2 * nv + nmap])
            Kc = K[r_full][:, r_full].tocoo()
        else:
            r_full = np.concatenate([ub.nodal_dofs[0], ub.nodal_dofs[1], Nu + np.arange(nn)])
            r_red = np.concatenate([nmap, nr + nmap, 2 * nr + nmap])
            b_full = ub.interior_dofs.T.ravel()  # (bx_e, by_e) pairs, element by element
            Krr = K[r_full][:, r_full]
            Krb = K[r_full][:, b_full]
            Kbb = K[b_full][:, b_full].tocsr()
            ne = m.t.shape[1]
            bb = np.zeros((ne, 2, 2))
            for a in range(2):
                for c in range(2):
                    bb[:, a, c] = np.asarray(Kbb[2 * np.arange(ne) + a, 2 * np.arange(ne) + c]).ravel()
            Kbb_inv = _block_diag(np.linalg.inv(bb))
            Kc = (Krr - Krb @ Kbb_inv @ Krb.T).tocoo()
        P = sp.csr_matrix((np.ones(len(r_red)), (np.arange(len(r_red)), r_red)), shape=(len(r_red), self.n_dof))
        Kred = (P.T @ Kc @ P).tocoo()
        pos = self.lookup(Kred.row, Kred.col)
        big = np.abs(Kred.data) > 1e-12 * np.abs(Kred.data).max()
        if np.any(pos[big] < 0):
            raise RuntimeError("scikit-fem operator has entries outside the element pattern")
        data = np.zeros(self.nnz)
        np.add.at(data, pos[pos >= 0], Kred.data[pos >= 0])
        return data

    # -- constraints -----------------------------------------------------
    def _constraints(self) -> Constraints:
        sm, box, nr, nv = self.smesh, self.smesh.box, self.nr, self.nv
        dofs, vals = [], []
        walls = []
        if not box.periodic[1]:
            walls += [("bottom", box.wall_speed[0]), ("top", box.wall_speed[1])]
        if not box.periodic[0]:
            walls += [("left", 0.0), ("right", 0.0)]
        seen = {}
        for side, speed in walls:
            nodes = np.unique(sm.node_map[sm.boundary_nodes(side)])
            ids = list(nodes)
            if self.element == "p2":
                on = np.zeros(nr, dtype=bool)
                on[nodes] = True
                e = np.nonzero(on[self.edge_nodes[:, 0]] & on[self.edge_nodes[:, 1]])[0]
                ids += list(nr + e)
            for k in ids:
                # a corner shared by a moving and a fixed wall keeps the first value
                seen.setdefault(int(k), speed)
        if seen:
            ks = np.array(sorted(seen))
            sx = np.array([seen[k] for k in ks])
            dofs += [ks, nv + ks]
            vals += [sx, np.zeros(len(ks))]
        gauge_velocity = all(box.periodic)
        if gauge_velocity:
            dofs += [np.array([0]), np.array([nv])]
            vals += [np.zeros(1), np.zeros(1)]
        dofs.append(np.array([2 * nv]))  # pressure pin; mean removed after the solve
        vals.append(np.zeros(1))
        return Constraints(np.concatenate(dofs).astype(np.int64), np.concatenate(vals), gauge_velocity)

    def wall_dofs(self, side: str) -> np.ndarray:
        """x-velocity DOFs on a wall ('bottom', 'top', 'left', 'right'): vertices, and edges for P2."""
        sm, nr = self.smesh, self.nr
        nodes = np.unique(sm.node_map[sm.boundary_nodes(side)])
        if self.element != "p2":
            return nodes
        on = np.zeros(nr, dtype=bool)
        on[nodes] = True
        e = np.nonzero(on[self.edge_nodes[:, 0]] & on[self.edge_nodes[:, 1]])[0]
        return np.concatenate([nodes, nr + e])

    def _constraint_masks(self):
        c = np.zeros(self.n_dof, dtype=bool)
        c[self.constraints.dofs] = True
        self._free_entry = None
        self._lift_rows = None
        self.diag_constrained = self.lookup(self.constraints.dofs, self.constraints.dofs)
        self.is_constrained = c
        self.g = np.zeros(self.n_dof)
        self.g[self.constraints.dofs] = self.constraints.values

    @property
    def lift_rows(self) -> np.ndarray:
        """The rows whose pattern meets a DOF with a nonzero prescribed value (the moving walls'):
        the only rows where lifting those values into the load changes it."""
        if self._lift_rows is None:
            d = self.constraints.dofs[self.constraints.values != 0]
            cols = [self.indices[self.indptr[k]:self.indptr[k + 1]] for k in d]  # the pattern is symmetric
            self._lift_rows = np.unique(np.concatenate(cols)) if cols else np.zeros(0, dtype=np.int64)
        return self._lift_rows

    @property
    def free_entry(self) -> np.ndarray:
        """Mask of the stored entries in no constrained row or column (built on first use: cut-FEM
        does not need it)."""
        if self._free_entry is None:
            c = self.is_constrained
            rows = np.repeat(np.arange(self.n_dof), np.diff(self.indptr))
            self._free_entry = ~(c[rows] | c[self.indices])
        return self._free_entry

    def apply_constraints(self, data: np.ndarray, rhs: np.ndarray):
        """Symmetric elimination of the constrained DOFs: matrix data and lifted rhs."""
        out = data * self.free_entry
        out[self.diag_constrained] = 1.0
        b = rhs.copy()
        if np.any(self.g):
            b -= self.matrix(data) @ self.g
        b[self.constraints.dofs] = self.constraints.values
        return out, b

    # -- post-processing -------------------------------------------------
    def mean_velocity(self, u_r: np.ndarray, u_b: np.ndarray | None = None) -> np.ndarray:
        """Box mean of ``u``: nodal integrals, plus the bubbles' ``(9/20)|T|`` (mini)."""
        nv = self.nv
        tot = np.array([self.vel_mass @ u_r[:nv], self.vel_mass @ u_r[nv : 2 * nv]])
        if u_b is not None:
            tot += BUBBLE_MEAN * (self.area @ u_b)
        return tot / self.smesh.box.area


def _block_diag(blocks: np.ndarray) -> sp.csr_matrix:
    ne = blocks.shape[0]
    r = (2 * np.arange(ne))[:, None, None] + np.arange(2)[None, :, None]
    c = (2 * np.arange(ne))[:, None, None] + np.arange(2)[None, None, :]
    r, c = np.broadcast_arrays(r, c)
    return sp.csr_matrix((blocks.ravel(), (r.ravel(), c.ravel())), shape=(2 * ne, 2 * ne))
