"""The constant fluid operator on a fixed, bubble-condensed, periodic sparsity pattern.

Weak form (paper eq. 14 without the particle term), mini element::

    2 mu int_Omega D(u):D(v) - int_Omega p div v - int_Omega q div u

assembled once by scikit-fem, the bubbles condensed (they are element-interior:
``K_c = K_rr - K_rb K_bb^-1 K_br``), the periodic copies of nodes identified, and
the values laid on a CSR pattern that holds every element's 9x9 stencil, so a
per-step particle term only adds values (the pattern, and a direct solver's
symbolic analysis, stay fixed).

Reduced unknowns: ``ux[r] = r``, ``uy[r] = nr + r``, ``p[r] = 2 nr + r``.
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

from .mesh import StructuredMesh
from .mini import BUBBLE_MEAN, element_geometry, fluid_local

R_IDX = np.array([0, 1, 2, 3, 4, 5, 8, 9, 10])  # condensed local DOFs in the 11-vector
B_IDX = np.array([6, 7])  # bubbles


def local_saddle(A: np.ndarray, Bdiv: np.ndarray) -> np.ndarray:
    """11x11 symmetric saddle matrix ``[[A, -B^T], [-B, 0]]``."""
    K = np.zeros(A.shape[:-2] + (11, 11))
    K[..., :8, :8] = A
    K[..., 8:, :8] = -Bdiv
    K[..., :8, 8:] = -np.swapaxes(Bdiv, -1, -2)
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

    def __init__(self, smesh: StructuredMesh, mu: float = 1.0):
        self.smesh = smesh
        self.mu = mu
        m = smesh.mesh
        nr = smesh.n_reduced
        self.nr = nr
        self.n_dof = 3 * nr
        self.V, self.G, self.area = element_geometry(m.p, m.t)
        # element -> condensed global DOFs (ne, 9)
        red = smesh.node_map[m.t].T  # (ne, 3)
        self.edofs = np.hstack([red, nr + red, 2 * nr + red]).astype(np.int64)
        # per shape class: local fluid matrices (the mesh is structured)
        ntype = smesh.per_cell
        rep = np.array([np.nonzero(smesh.etype == k)[0][0] for k in range(ntype)])
        self.K_loc = np.stack([local_saddle(*fluid_local(self.V[e], mu)) for e in rep])  # (ntype, 11, 11)
        self.C_loc, _, self.Kbb_inv_loc, self.Kbr_loc = condense(self.K_loc)
        self._build_pattern()
        self.data = self._assemble_skfem()
        # P1 integrals of the reduced nodes, for means
        w = np.zeros(nr)
        np.add.at(w, red.ravel(), np.repeat(self.area / 3.0, 3))
        self.node_mass = w
        self.constraints = self._constraints()
        self._constraint_masks()

    # -- pattern ---------------------------------------------------------
    def _build_pattern(self):
        ed = self.edofs
        rows = np.repeat(ed, 9, axis=1).ravel()
        cols = np.tile(ed, (1, 9)).ravel()
        n = self.n_dof
        # scipy's COO -> CSR sums duplicates in C; ones keep every entry (no explicit zeros)
        S = sp.coo_matrix((np.ones(len(rows), dtype=np.float32), (rows, cols)), shape=(n, n)).tocsr()
        S.sum_duplicates()
        self.indices = S.indices.astype(np.int32)
        self.indptr = S.indptr.astype(np.int32)
        self.nnz = len(self.indices)
        r = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.indptr))
        self._keys = r * n + self.indices
        self.elem_idx = np.searchsorted(self._keys, rows * n + cols).astype(np.int32).reshape(-1, 81)

    def lookup(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Positions in the data array of entries (rows, cols); -1 if not in the pattern."""
        k = rows.astype(np.int64) * self.n_dof + cols
        pos = np.searchsorted(self._keys, k)
        pos = np.minimum(pos, self.nnz - 1)
        return np.where(self._keys[pos] == k, pos, -1)

    def scatter(self, elems: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Data array of ``sum_e`` of local 9x9 matrices ``C`` placed at elements ``elems``."""
        return np.bincount(self.elem_idx[elems].ravel(), weights=C.reshape(-1), minlength=self.nnz)

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_dof, self.n_dof))

    # -- assembly --------------------------------------------------------
    def skfem_full(self):
        """The uncondensed, non-periodic system assembled by scikit-fem, and its bases."""
        m = self.smesh.mesh
        ub = skfem.Basis(m, skfem.ElementVector(skfem.ElementTriMini()), intorder=4)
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

    def _assemble_skfem(self) -> np.ndarray:
        K, ub, pb = self.skfem_full()
        m = self.smesh.mesh
        nn, nr = m.p.shape[1], self.nr
        Nu = ub.N
        # full-system DOF -> (kind, reduced index): nodal velocity/pressure are 'r', bubbles 'b'
        r_full = np.concatenate([ub.nodal_dofs[0], ub.nodal_dofs[1], Nu + np.arange(nn)])
        r_red = np.concatenate([self.smesh.node_map, nr + self.smesh.node_map, 2 * nr + self.smesh.node_map])
        b_full = ub.interior_dofs.T.ravel()  # (bx_e, by_e) pairs, element by element
        Krr = K[r_full][:, r_full]
        Krb = K[r_full][:, b_full]
        Kbb = K[b_full][:, b_full]
        ne = m.t.shape[1]
        bb = np.zeros((ne, 2, 2))
        Kbb = Kbb.tocsr()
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
        sm, box, nr = self.smesh, self.smesh.box, self.nr
        dofs, vals = [], []
        walls = []
        if not box.periodic[1]:
            walls += [("bottom", box.wall_speed[0]), ("top", box.wall_speed[1])]
        if not box.periodic[0]:
            walls += [("left", 0.0), ("right", 0.0)]
        seen = {}
        for side, speed in walls:
            for n in sm.node_map[sm.boundary_nodes(side)]:
                # a corner shared by a moving and a fixed wall keeps the first value
                seen.setdefault(int(n), speed if side in ("bottom", "top") else 0.0)
        if seen:
            nodes = np.array(sorted(seen))
            sx = np.array([seen[n] for n in nodes])
            dofs += [nodes, nr + nodes]
            vals += [sx, np.zeros(len(nodes))]
        gauge_velocity = all(box.periodic)
        if gauge_velocity:
            dofs += [np.array([0]), np.array([nr])]
            vals += [np.zeros(1), np.zeros(1)]
        dofs.append(np.array([2 * nr]))  # pressure pin; mean removed after the solve
        vals.append(np.zeros(1))
        return Constraints(np.concatenate(dofs).astype(np.int64), np.concatenate(vals), gauge_velocity)

    def _constraint_masks(self):
        c = np.zeros(self.n_dof, dtype=bool)
        c[self.constraints.dofs] = True
        rows = np.repeat(np.arange(self.n_dof), np.diff(self.indptr))
        self.row_of_entry = rows
        self.free_entry = ~(c[rows] | c[self.indices])
        self.diag_constrained = self.lookup(self.constraints.dofs, self.constraints.dofs)
        self.is_constrained = c
        self.g = np.zeros(self.n_dof)
        self.g[self.constraints.dofs] = self.constraints.values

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
    def mean_velocity(self, u_r: np.ndarray, u_b: np.ndarray) -> np.ndarray:
        """Box mean of ``u``: P1 part by nodal integrals, bubbles by ``(9/20)|T|``."""
        nr = self.nr
        tot = np.array([self.node_mass @ u_r[:nr], self.node_mass @ u_r[nr : 2 * nr]])
        tot += BUBBLE_MEAN * (self.area @ u_b)
        return tot / self.smesh.box.area


def _block_diag(blocks: np.ndarray) -> sp.csr_matrix:
    ne = blocks.shape[0]
    r = (2 * np.arange(ne))[:, None, None] + np.arange(2)[None, :, None]
    c = (2 * np.arange(ne))[:, None, None] + np.arange(2)[None, None, :]
    r, c = np.broadcast_arrays(r, c)
    return sp.csr_matrix((blocks.ravel(), (r.ravel(), c.ravel())), shape=(2 * ne, 2 * ne))
