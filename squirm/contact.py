"""Contacts: projection of the translational velocities onto the admissible set.

Paper eq. (22) with the margin ``h`` of §6.1 (Maury 2006)::

    V = argmin 1/2 |V - V*|^2   subject to   D_k + dt G_k . V >= h   for every gap k,

``D_ij = |x_i - x_j| - 2R`` (minimum image) with ``G_ij . V = e_ij . (v_j - v_i)``,
``e_ij`` the unit vector from i to j, and ``D = y_i - R`` (``G . V = v_y``) for the
wall ``y = 0`` and its mirror images for the other walls.  Only gaps that can
reach ``h`` within the step are kept (a neighbour search with ``cKDTree``); with
none, the QP is not called.  Rotations are not projected (frictionless).

Solvers (``SOLVERS``, the first the default):

* ``newton``: projected Gauss-Seidel sweeps on the dual for a start, then active-set steps on
  the dual; where those do not end, the augmented Lagrangian method with a semismooth Newton
  inner solve, each Newton matrix ``I + rho G_A^T G_A`` (``A`` the gaps active in the penalty)
  factorised sparse, finished by the active-set steps once its residuals are small
  (``project_newton``);
* ``osqp``: OSQP (ADMM to 1e-9 then polishing, so that the constraints hold to round-off; warm
  start from the previous step's multipliers of the same gaps, and a cold start where that fails);
* ``uzawa``: the paper's Uzawa iteration on the dual,
  ``lambda <- max(0, lambda + rho (b - G V(lambda)))``, ``V(lambda) = V* + G^T lambda``.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .geometry import Box, Particles

SOLVERS = ("newton", "osqp", "uzawa")
SWEEP_BAND = 2.0  # the start's sweeps see the gaps whose slack at V* is within twice the working set's window
NEAR = 0.2  # a Newton matrix's pattern, when made, takes the gaps within 0.2 windows of entering A too
INCONSISTENT = 1e-2  # the active-set step gives up where its last refinement moves lam_A by more than 1e-2 of it
LOOP_FLOOR = 1e-3  # a multiplier update's entries below 1e-3 of its largest belong to no loop (_extrapolate)
MAX_JUMP = 1e3  # a loop's Aitken jump (_extrapolate) sums at most 1e3 updates unless the ratio test bounds it


@dataclass
class Gaps:
    """Linearised constraints ``G V >= b``: first the pairs ``pairs[k] = (i, j)``, then the wall
    gaps ``walls[k] = (axis, side, i)``; ``keys`` name each gap for warm starts."""

    G: sp.csr_matrix
    b: np.ndarray
    D: np.ndarray
    pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), int))
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), int))

    @functools.cached_property
    def keys(self) -> list:
        """``("p", i, j)`` per pair and ``("w", axis, side, i)`` per wall gap, in row order."""
        return ([("p", int(a), int(c)) for a, c in self.pairs]
                + [("w", int(a), int(s_), int(i)) for a, s_, i in self.walls])


def near_gaps(box: Box, x: np.ndarray, R: float, v: np.ndarray, dt: float, h: float,
              vmax: float | None = None) -> Gaps:
    """The gaps that can come within ``h`` during the step at speeds up to ``2 vmax``
    (``vmax`` the largest speed of ``v`` unless given): those with ``D < h + 4 dt vmax``, as a
    gap changes by at most ``dt (|V_i| + |V_j|)``.  ``G`` is assembled row by row in CSR form:
    four entries ``-e, e`` in the columns ``2i, 2i + 1, 2j, 2j + 1`` per pair (``i < j``), then one
    ``+-1`` per wall gap."""
    n = len(x)
    if vmax is None:
        vmax = float(np.max(np.linalg.norm(v, axis=1))) if n else 0.0
    reach = h + 2.0 * (2.0 * dt * vmax) + 1e-12
    cols, vals, b, D, walls = [], [], [], [], []
    pairs = np.zeros((0, 2), int)
    if n > 1:
        tree = box.kdtree(x)  # minimum-image distances
        pairs = tree.query_pairs(2 * R + reach, output_type="ndarray")
        if len(pairs):
            c, val, Dp = _pair_rows(np.ascontiguousarray(x, float), pairs, box.lengths,
                                    np.array(box.periodic, np.bool_), R)
            cols.append(c)
            vals.append(val)
            D.append(Dp)
            b.append((h - Dp) / dt)
    m = len(pairs)
    for axis, Lx in ((0, box.Lx), (1, box.Ly)):
        if box.periodic[axis]:
            continue
        for side, (gap, sign) in enumerate(((x[:, axis] - R, 1.0), (Lx - x[:, axis] - R, -1.0))):
            near = np.nonzero(gap < reach)[0]
            if not near.size:
                continue
            cols.append(2 * near + axis)
            vals.append(np.full(len(near), sign))
            D.append(gap[near])
            b.append((h - gap[near]) / dt)
            walls.append(np.stack([np.full(len(near), axis), np.full(len(near), side), near], 1))
    k = m + sum(len(w) for w in walls)
    if k == 0:
        return Gaps(sp.csr_matrix((0, 2 * n)), np.zeros(0), np.zeros(0))
    indptr = np.concatenate([np.arange(0, 4 * m + 1, 4), 4 * m + np.arange(1, k - m + 1)])
    join = (lambda a: a[0]) if len(cols) == 1 else np.concatenate  # no copy of the pairs' arrays alone
    G = sp.csr_matrix((join(vals), join(cols), indptr), shape=(k, 2 * n))
    return Gaps(G, join(b), join(D), pairs, np.concatenate(walls) if walls else np.zeros((0, 3), int))


@numba.njit(cache=True, error_model="numpy")
def _pair_rows(x, pairs, L, periodic, R):  # pragma: no cover - compiled
    """For each pair ``(i, j)``: the minimum-image separation ``d = x_j - x_i`` (reduced by
    ``L round(d / L)`` along the periodic axes: ``Box.minimum_image``, compiled), its unit vector
    ``e`` and the gap ``D = |d| - 2R``; the row's columns ``2i, 2i + 1, 2j, 2j + 1`` and entries
    ``-e, e``.  IEEE arithmetic: coincident centres give ``nan`` entries, as NumPy did, not an
    exception."""
    m = len(pairs)
    cols = np.empty(4 * m, np.int64)
    vals = np.empty(4 * m)
    D = np.empty(m)
    for k in range(m):
        i, j = pairs[k, 0], pairs[k, 1]
        d0 = x[j, 0] - x[i, 0]
        d1 = x[j, 1] - x[i, 1]
        if periodic[0]:
            d0 = d0 - L[0] * np.round(d0 / L[0])
        if periodic[1]:
            d1 = d1 - L[1] * np.round(d1 / L[1])
        dist = np.sqrt(d0 * d0 + d1 * d1)
        e0, e1 = d0 / dist, d1 / dist
        cols[4 * k], cols[4 * k + 1], cols[4 * k + 2], cols[4 * k + 3] = 2 * i, 2 * i + 1, 2 * j, 2 * j + 1
        vals[4 * k], vals[4 * k + 1], vals[4 * k + 2], vals[4 * k + 3] = -e0, -e1, e0, e1
        D[k] = dist - 2 * R
    return cols, vals, D


def _solve(make):
    """``make().solve()``, with every SIGINT that OSQP catches handed on to the process's
    handler (``squirm run``: finish the step, close the file).  OSQP takes SIGINT for itself
    while it solves: one between two iterations stops it ("interrupted"), and the problem is
    then made and solved again from the same start, so that the result is the uninterrupted
    solve's; one after its last check (the polish) is only recorded (``osqp_is_interrupted``,
    set until the next solve)."""
    import signal

    caught = False
    while True:
        prob = make()
        res = prob.solve(raise_error=False)
        is_interrupted = _osqp_is_interrupted(prob.ext.__file__)
        caught |= bool(is_interrupted and is_interrupted())
        if res.info.status != "interrupted":
            break
    if caught:
        signal.raise_signal(signal.SIGINT)
    return res


@functools.cache
def _osqp_is_interrupted(path: str):
    """``osqp_is_interrupted`` of the loaded OSQP extension at ``path`` (``dlopen`` of a loaded
    library returns it, statics and all); None if this build has no interrupt listener."""
    import ctypes

    return getattr(ctypes.CDLL(path), "osqp_is_interrupted", None)


def project_osqp(Vs: np.ndarray, gaps: Gaps, warm: dict | None = None, tol: float = 1e-9,
                 max_iter: int = 50000):
    """``argmin 1/2 |V - V*|^2, G V >= b`` by OSQP; returns V, the multipliers (>= 0) and
    the iteration count.  ADMM to ``tol``, then OSQP's polishing solves the KKT system
    of the identified active set, which makes the constraints hold to round-off; if
    they do not (polishing failed), the QP is solved again with ``tol = 1e-13``.  With a
    warm start, both passes start from the previous step's multipliers; if neither ends
    feasible to round-off (a warm start can leave the polish an active set it cannot solve,
    and the tight pass stalls), both are repeated from a cold start.  Only if no pass
    converges is it an error; otherwise the last converged pass is returned."""
    import osqp

    n2 = len(Vs)
    P = sp.eye(n2, format="csc")
    G = gaps.G.tocsc()
    scale = 1.0 + np.abs(gaps.b).max()
    x, y, its, status = None, None, 0, ""
    for start in ([warm, None] if warm else [None]):
        for t in (tol, 1e-13):
            def make(t=t, start=start):
                prob = osqp.OSQP()
                prob.setup(P, -Vs, G, gaps.b, np.full(len(gaps.b), np.inf), eps_abs=t, eps_rel=t,
                           polishing=True, verbose=False, max_iter=max_iter, scaling=10)
                if start:
                    y0 = -np.array([start.get(k, 0.0) for k in gaps.keys])
                    prob.warm_start(x=Vs + gaps.G.T @ (-y0), y=y0)
                return prob

            res = _solve(make)
            its += res.info.iter
            status = res.info.status
            if status not in ("solved", "solved inaccurate"):
                continue
            x, y = res.x, res.y
            if (gaps.b - gaps.G @ x).max() <= 1e-12 * scale:
                return x, np.maximum(-y, 0.0), its
    if x is None:
        raise RuntimeError(f"contact QP failed: {status}")
    return x, np.maximum(-y, 0.0), its


def kkt_residuals(Vs: np.ndarray, gaps: Gaps, V: np.ndarray, lam: np.ndarray) -> dict:
    """The KKT conditions of ``min 1/2 |V - V*|^2, G V >= b`` at ``(V, lam)``, each a
    dimensionless residual (``s = 1 + max |b|``, ``l = 1 + max lam``):

    * primal feasibility ``max(0, max_k (b_k - G_k V)) / s``;
    * dual sign ``max(0, -min_k lam_k) / l``;
    * complementarity ``max_k |lam_k (G_k V - b_k)| / (s l)``;
    * stationarity ``|V - V* - G^T lam|_inf / (1 + |V*|_inf)``.
    """
    return _kkt(gaps.G @ V - gaps.b, lam, V - Vs - gaps.G.T @ lam, Vs, gaps.b)


def _kkt(w: np.ndarray, lam: np.ndarray, r: np.ndarray, Vs: np.ndarray, b: np.ndarray) -> dict:
    """``kkt_residuals`` from the slacks ``w = G V - b``, the multipliers and the stationarity
    residual ``r = V - V* - G^T lam``."""
    s = 1.0 + (np.abs(b).max() if len(b) else 0.0)
    l_ = 1.0 + (max(float(lam.max()), 0.0) if len(lam) else 0.0)
    return {
        "primal": float(max(0.0, (-w).max() if len(w) else 0.0) / s),
        "dual": float(max(0.0, -lam.min() if len(lam) else 0.0) / l_),
        "complementarity": float(np.abs(lam * w).max() / (s * l_) if len(w) else 0.0),
        "stationarity": float(np.abs(r).max() / (1.0 + np.abs(Vs).max())),
    }


@numba.njit(cache=True, error_model="numpy")
def _line_search(Vd, dd, r, q, rho):  # pragma: no cover - compiled
    """The exact minimiser ``t > 0`` of ``phi(V + t d)`` along a descent direction ``d``: the
    root of ``psi(t) = Vd + t dd - (1/rho) sum_k q_k max(0, r_k - t q_k)``, increasing and
    piecewise linear (``Vd = d . (V - V*)``, ``dd = |d|^2``, ``r = lam + rho (b - G V)``,
    ``q = rho G d``).  Term ``k`` is on where ``r_k - t q_k > 0``: from ``t = 0`` to
    ``t_k = r_k / q_k`` if ``q_k > 0 < r_k``, from ``t_k`` on if ``q_k < 0 > r_k``, always if
    ``q_k < 0 <= r_k``.  On a piece ``psi = a + c t`` with ``a = Vd - sum_on q_k r_k / rho``,
    ``c = dd + sum_on q_k^2 / rho``; through the breakpoints in increasing order, ``(a, c)``
    updated at each, the root is ``-a / c`` on the first piece whose right end has ``psi >= 0``.
    Only the breakpoints below an upper bound of the root are kept, in a binary heap (the root is
    mostly within the first few of some hundreds), and the loops over the terms select rather
    than branch (their signs are random, so branches on them are mispredicted half the time;
    docs/methods.md#contacts).  Distinct breakpoints are taken in the order a sort gives; tied
    ones in the heap's order, which changes the sums by round-off only."""
    m = len(r)
    a0, c0, up = Vd, dd, -Vd
    for k in range(m):
        qk, rk = q[k], r[k]
        falls = (qk > 0.0) & (rk > 0.0)
        on = falls | ((qk < 0.0) & (rk >= 0.0))
        qr = qk * rk / rho
        a0 -= qr if on else 0.0
        c0 += qk * qk / rho if on else 0.0
        up += qr if falls else 0.0
    # the terms that only switch off contribute >= -q_k r_k / rho and the others >= 0, so the
    # root is at most t_up = (sum_{q_k > 0 < r_k} q_k r_k / rho - Vd) / dd: later breakpoints are left out
    t_up = up / dd
    tk = np.empty(m)
    kk = np.empty(m, np.int64)
    nb = 0
    for k in range(m):
        qk, rk = q[k], r[k]
        t = rk / qk
        keep = (((qk > 0.0) & (rk > 0.0)) | ((qk < 0.0) & (rk < 0.0))) & (t <= t_up)
        tk[nb], kk[nb] = t, k
        nb += 1 if keep else 0
    for i in range(nb // 2 - 1, -1, -1):
        _sift_down(tk, kk, i, nb)
    a, c = a0, c0
    while nb > 0:
        t, k = tk[0], kk[0]  # the smallest breakpoint left
        if a + c * t >= 0.0:  # psi at the right end of this piece
            break
        sign = 1.0 if q[k] < 0.0 else -1.0  # +1: the term comes on
        a -= sign * q[k] * r[k] / rho
        c += sign * q[k] * q[k] / rho
        nb -= 1
        tk[0], kk[0] = tk[nb], kk[nb]
        _sift_down(tk, kk, 0, nb)
    return -a / c


@numba.njit(cache=True, inline="always")
def _sift_down(t, k, i, n):  # pragma: no cover - compiled
    """Restore the heap order (``t[parent] <= t[child]``) of ``t[:n]`` below ``i``, ``k`` moved alike."""
    while True:
        c = 2 * i + 1
        if c >= n:
            return
        if c + 1 < n and t[c + 1] < t[c]:
            c += 1
        if t[c] >= t[i]:
            return
        t[i], t[c] = t[c], t[i]
        k[i], k[c] = k[c], k[i]
        i = c


@numba.njit(cache=True)
def _gram_pattern(indptr, indices, data, rows, n):  # pragma: no cover - compiled
    """The upper triangle of ``I + sum_t w_t B_{k_t}^T B_{k_t}`` (``B_k`` row ``k`` of the CSR
    ``B``, ``n`` columns, ``k_t = rows[t]``) as a pattern and a linear map of the weights ``w``:
    the CSC arrays ``indptr, indices`` (sorted), the positions of the diagonal, and the map in COO
    form, entry ``(pos, t, B_ki B_kj)`` for each product that lands at ``pos = (i, j)``, ``i <= j``
    (Gustavson's product, one column at a time)."""
    count = np.zeros(n + 1, np.int64)
    for k in rows:
        for p in range(indptr[k], indptr[k + 1]):
            count[indices[p] + 1] += 1
    start = np.cumsum(count)
    col_t = np.empty(start[n], np.int64)
    col_v = np.empty(start[n])
    fill = start[:n].copy()
    bound = 0
    for t in range(len(rows)):
        k = rows[t]
        m = indptr[k + 1] - indptr[k]
        for p in range(indptr[k], indptr[k + 1]):
            j = indices[p]
            col_t[fill[j]] = t
            col_v[fill[j]] = data[p]
            fill[j] += 1
            bound += m
    out_ptr = np.zeros(n + 1, np.int64)
    out_idx = np.empty(bound + n, np.int64)
    p_pos = np.empty(bound, np.int64)
    p_t = np.empty(bound, np.int64)
    p_val = np.empty(bound)
    mark = np.full(n, -1, np.int64)
    where = np.zeros(n, np.int64)
    nnz, c = 0, 0
    for j in range(n):
        first = nnz
        mark[j] = j
        out_idx[nnz] = j
        nnz += 1
        for q in range(start[j], start[j + 1]):
            k = rows[col_t[q]]
            for p in range(indptr[k], indptr[k + 1]):
                i = indices[p]
                if i <= j and mark[i] != j:
                    mark[i] = j
                    out_idx[nnz] = i
                    nnz += 1
        for u in range(first + 1, nnz):  # insertion sort: a column holds a few entries
            val = out_idx[u]
            v = u - 1
            while v >= first and out_idx[v] > val:
                out_idx[v + 1] = out_idx[v]
                v -= 1
            out_idx[v + 1] = val
        for u in range(first, nnz):
            where[out_idx[u]] = u
        for q in range(start[j], start[j + 1]):
            t = col_t[q]
            k = rows[t]
            for p in range(indptr[k], indptr[k + 1]):
                i = indices[p]
                if i <= j:
                    p_pos[c] = where[i]
                    p_t[c] = t
                    p_val[c] = col_v[q] * data[p]
                    c += 1
        out_ptr[j + 1] = nnz
    return out_ptr, out_idx[:nnz], out_ptr[1:] - 1, p_pos[:c], p_t[:c], p_val[:c]


class _Gram:
    """``shift I + scale B_A^T B_A`` for subsets ``A`` of a set ``S`` of rows of the CSR ``B``
    (the Newton matrix ``I + rho G_A^T G_A`` with ``B = G``; ``G_A G_A^T + delta I`` with
    ``B = G_A^T``), factorised by QDLDL (``LDL^T``, AMD order).  The pattern of ``I + B_S^T B_S``
    is ordered and analysed once; a subset of ``S`` then refactorises numerically only, its rows
    outside ``A`` entering with weight 0.  A row outside ``S`` joins ``S``, and the pattern is
    made again.  ``budget``: a numeric refactorisation's cost in solves with the factor, estimated
    as ``sum_j c_j^2 / (3 sum_j c_j)`` from the column counts ``c_j`` of ``L``: ``sum c_j^2 /
    sum c_j`` is the factorisation's flops per entry of ``L`` (16.7 / 37.4 / 75.6 at 600 / 4,000 /
    20,000 unknowns), and the measured time of a refactorisation over a solve's was a third of it
    or a little less (5.9 / 12.8 / 20.2)."""

    def __init__(self, B: sp.csr_matrix):
        self.B, self.S, self.lu, self._budget = B, None, None, None
        self.slot = np.full(B.shape[0], -1)

    def factor(self, A: np.ndarray, shift: float, scale: float, near: np.ndarray | None = None):
        """The factorisation of ``shift I + scale B_A^T B_A``; ``.solve(r)`` solves with it.  Where
        the pattern is made again, the rows ``near`` (likely to join ``A`` soon) join ``S`` too."""
        import qdldl

        if self.S is None or np.any(self.slot[A] < 0):
            new = A if near is None else np.union1d(A, near)
            self.S = new if self.S is None else np.union1d(self.S, new)
            self.slot[self.S] = np.arange(len(self.S))
            n = self.B.shape[1]
            indptr, indices, self.diag, pos, t, val = _gram_pattern(
                self.B.indptr, self.B.indices, self.B.data, self.S.astype(np.int64), n)
            self.map, self.nnz = (pos, t, val), len(indices)
            self.U = sp.csc_matrix((self._values(A, shift, scale), indices, indptr), shape=(n, n))
            self.lu = qdldl.Solver(self.U, upper=True)
            self._budget = None
        else:
            self.U.data[:] = self._values(A, shift, scale)
            self.lu.update(self.U, upper=True)
        return self.lu

    @property
    def budget(self) -> float:
        """A numeric refactorisation's cost in solves (class docstring), for the pattern made last."""
        if self._budget is None:
            c = np.diff(self.lu.factors()[0].indptr) + 1.0  # the column counts of L
            self._budget = float(c @ c) / (3.0 * c.sum())
        return self._budget

    def _values(self, A, shift, scale):
        """The entries of the upper triangle (``_gram_values`` of the map of ``_gram_pattern``),
        ``w_t = scale`` for the rows of ``A`` and 0 for the rest of ``S``."""
        w = np.zeros(len(self.S))
        w[self.slot[A]] = scale
        return _gram_values(*self.map, w, self.nnz, self.diag, shift)


class _Woodbury:
    """Solves with the Newton matrix ``M = I + rho G_A^T G_A`` from the factorisation of
    ``M_0 = I + rho G_{A_0}^T G_{A_0}``, the last one made at this ``rho`` and working set, where
    ``A`` differs from ``A_0`` in a few gaps ``C``: ``M = M_0 + G_C^T S G_C`` with
    ``S = diag(+rho)`` for a gap that joined and ``-rho`` for one that left, and

        M^{-1} r = M_0^{-1} r - Z (S^{-1} + G_C Z)^{-1} G_C M_0^{-1} r,    Z = M_0^{-1} G_C^T

    (Sherman-Morrison-Woodbury), each column of ``Z`` solved once and kept while ``M_0`` serves.
    ``_Gram.factor`` refactorises its QDLDL solver in place, so a ``_Woodbury`` is valid until
    the next ``factor`` of its ``_Gram`` only: ``project_newton`` makes a new one at each.
    A gap that left makes ``S^{-1} + G_C Z`` a difference of nearly equal terms, so each solve is
    refined once with ``M`` itself (on three steps of a 10,000-disk packing the stall rule ended
    them at 9e-9, 2e-9 and 2e-12 unrefined, at 2e-12, 1e-10 and 9e-11 refined, with about the
    same factorisations).  A step costs up to ``|C| + 2`` solves; ``modify`` declines where that
    exceeds half the factorisation's ``budget`` (``_Gram``: its cost in solves), and a
    refactorisation is made instead.  At the end of the
    augmented Lagrangian, where outer iterations at ``rho`` move a few gaps each, this halves the
    refactorisations of a 10,000-disk step (budget about 25: up to 10 gaps); at 300 disks (budget
    5-11: up to 1-3 gaps) it takes some steps and the time stays as it was."""

    def __init__(self, lu, budget: float, G: sp.csr_matrix, GT: sp.csr_matrix, inA: np.ndarray, rho: float):
        self.lu, self.budget, self.G, self.GT, self.rho = lu, budget, G, GT, rho
        self.in0, self.w, self.C = inA, rho * inA, np.empty(0, np.int64)
        self.Z, self.ZC, self.cap = {}, None, None

    def modify(self, inA: np.ndarray) -> bool:
        """Solve from now on with ``A = {inA}``; False (and nothing changed) where it differs from
        ``A_0`` in gaps ``C`` whose step, ``|C| + 2`` solves, would cost more than half a
        refactorisation (``budget / 2``)."""
        C = np.flatnonzero(inA != self.in0)
        if len(C) and len(C) + 2 > 0.5 * self.budget:
            return False
        G = self.G
        for k in C:
            if k not in self.Z:
                g = np.zeros(G.shape[1])
                g[G.indices[G.indptr[k]:G.indptr[k + 1]]] = G.data[G.indptr[k]:G.indptr[k + 1]]
                self.Z[k] = self.lu.solve(g)
        self.C, self.w = C, self.rho * inA
        if len(C):
            self.ZC = np.column_stack([self.Z[k] for k in C])
            cap = _rows_times(G.indptr, G.indices, G.data, C, self.ZC)
            cap[np.diag_indices(len(C))] += np.where(inA[C], 1.0, -1.0) / self.rho
            self.cap = np.linalg.inv(cap)
        return True

    def _apply(self, r: np.ndarray) -> np.ndarray:
        """The Woodbury formula's ``M^{-1} r``, unrefined."""
        x = self.lu.solve(r)
        if len(self.C):
            G = self.G
            x -= self.ZC @ (self.cap @ _rows_times(G.indptr, G.indices, G.data, self.C, x[:, None])[:, 0])
        return x

    def solve(self, r: np.ndarray) -> np.ndarray:
        """``M^{-1} r``."""
        x = self._apply(r)
        if len(self.C):
            x += self._apply(r - x - self.GT @ (self.w * (self.G @ x)))
        return x


@numba.njit(cache=True)
def _rows_times(indptr, indices, data, rows, Z):  # pragma: no cover - compiled
    """``G_rows Z`` for the CSR ``G`` and a dense ``Z``."""
    out = np.zeros((len(rows), Z.shape[1]))
    for a in range(len(rows)):
        for p in range(indptr[rows[a]], indptr[rows[a] + 1]):
            for b in range(Z.shape[1]):
                out[a, b] += data[p] * Z[indices[p], b]
    return out


@numba.njit(cache=True)
def _gram_values(pos, t, val, w, nnz, diag, shift):  # pragma: no cover - compiled
    """``sum_c w_{t_c} val_c`` at each position ``pos_c`` of the pattern (``nnz`` entries), and
    ``shift`` added at the diagonal positions ``diag``."""
    data = np.zeros(nnz)
    for c in range(len(pos)):
        data[pos[c]] += val[c] * w[t[c]]
    for i in diag:
        data[i] += shift
    return data


@numba.njit(cache=True, error_model="numpy")
def _gauss_seidel(indptr, indices, data, b, rows, V, lam, sweeps):  # pragma: no cover - compiled
    """``sweeps`` projected Gauss-Seidel sweeps on the dual of the projection over the gaps
    ``rows`` (in that order), in place: for each gap ``k`` the exact minimiser of the dual in
    ``lam_k >= 0`` with the others held,

        lam_k <- max(0, lam_k + (b_k - G_k V) / |G_k|^2),    V <- V + G_k^T (its change),

    so that ``V = V* + G^T lam`` throughout (``G`` in CSR arrays, ``rows`` distinct).  A pair's
    row ``(-e, e)`` in the columns ``2i, 2i + 1, 2j, 2j + 1`` (the form ``near_gaps`` makes) is
    first copied as ``(i, j, e)``, and every row's ``1 / |G_k|^2``, ``b_k`` and ``lam_k`` into
    arrays in sweep order; a pair is then swept from those, any other row (a wall's) from the CSR
    arrays (a sweep over the CSR arrays alone was three times slower).  IEEE arithmetic (a zero row
    gives ``inf``, then ``nan``, not an exception)."""
    m = len(rows)
    pi = np.empty(m, np.int64)  # i of a pair, -1 for another row
    pj = np.empty(m, np.int64)
    e = np.empty((m, 2))
    inv = np.empty(m)
    bb = np.empty(m)
    ll = np.empty(m)
    for t in range(m):
        k = rows[t]
        p0, p1 = indptr[k], indptr[k + 1]
        gg = 0.0
        for p in range(p0, p1):
            gg += data[p] * data[p]
        inv[t], bb[t], ll[t] = 1.0 / gg, b[k], lam[k]
        pi[t] = -1
        if p1 - p0 == 4:
            c0, c2 = indices[p0], indices[p0 + 2]
            if c0 % 2 == 0 and c2 % 2 == 0 and indices[p0 + 1] == c0 + 1 and indices[p0 + 3] == c2 + 1 \
                    and data[p0] == -data[p0 + 2] and data[p0 + 1] == -data[p0 + 3]:
                pi[t], pj[t] = c0 // 2, c2 // 2
                e[t, 0], e[t, 1] = data[p0 + 2], data[p0 + 3]
    for _ in range(sweeps):
        for t in range(m):
            i = pi[t]
            if i >= 0:
                j = pj[t]
                e0, e1 = e[t, 0], e[t, 1]
                gv = e0 * (V[2 * j] - V[2 * i]) + e1 * (V[2 * j + 1] - V[2 * i + 1])
                new = max(0.0, ll[t] + (bb[t] - gv) * inv[t])
                dl = new - ll[t]
                if dl != 0.0:
                    ll[t] = new
                    V[2 * i] -= e0 * dl
                    V[2 * i + 1] -= e1 * dl
                    V[2 * j] += e0 * dl
                    V[2 * j + 1] += e1 * dl
            else:
                k = rows[t]
                gv = 0.0
                for p in range(indptr[k], indptr[k + 1]):
                    gv += data[p] * V[indices[p]]
                new = max(0.0, ll[t] + (bb[t] - gv) * inv[t])
                dl = new - ll[t]
                if dl != 0.0:
                    ll[t] = new
                    for p in range(indptr[k], indptr[k + 1]):
                        V[indices[p]] += data[p] * dl
    for t in range(m):
        lam[rows[t]] = ll[t]


def _active_set(Vs: np.ndarray, G: sp.csr_matrix, b: np.ndarray, lam0: np.ndarray, max_iter: int, tol: float,
                delta: float = 1e-12, whole: tuple | None = None):
    """Primal-dual active-set steps on the dual (semismooth Newton on ``min(lam, G V - b) = 0``):
    from ``A = {lam0 > 0} u {G V(lam0) < b}``, solve the projection onto ``G_A V = b_A``,

        (G_A G_A^T) lam_A = b_A - G_A V*,    V = V* + G_A^T lam_A,

    then ``A <- {k in A: lam_k > 0} u {k not in A: G_k V < b_k}``, until no multiplier is negative
    and no gap violated.  ``G_A G_A^T`` is singular where the active gaps hold a self-balanced
    loop of forces: it is factorised with ``delta (1 + max diag)`` added and the solve refined
    three times (the proximal iteration, which leaves the loop's component as it is).  Where the
    loop's gaps can hold together (no component of the right-hand side along the loop) the
    refinements converge, by ``delta / sigma`` a step (``sigma`` the smallest eigenvalue off the
    loop), down to the round-off along the loop (1e-5 of ``lam_A`` a step on a ring of contacts,
    ``eps |G_A G_A^T| / delta`` at most);
    where they cannot, ``G_A V = b_A`` has no solution and each refinement adds the same
    ``1/delta``-sized loop component (the last of four a quarter of ``lam_A``): ``A`` holds a gap
    too many, and it stops there (the last correction above ``INCONSISTENT`` of ``lam_A``).  The
    steps from such an ``A`` can still end it on a small network (drop the negative multipliers,
    solve again), but on dense packings they mostly wander off, and stopping at once saves more
    factorisations than they win.  Quadratic near the solution, it can diverge from far
    away, so it stops (returns None) as soon as the count of wrong signs (negative multipliers,
    violated gaps) fails to fall below its smallest so far, where ``A`` would exceed the ``2N``
    rank of ``G``, or after ``max_iter`` steps; its result is returned only where every KKT
    residual (``kkt_residuals``) is ``<= tol``.  ``whole = (G_all, b_all, W)``: ``G, b, lam0``
    are the rows ``W`` of a larger set of gaps (the working set of ``project_newton``), the steps
    look for violated gaps among them only, and the KKT residuals are those of the whole set
    (``lam = 0`` outside ``W``), one product with ``G_all`` for each result checked: a result
    that violates a gap outside ``W`` is refused (where ``W`` is the Newton method's, the
    augmented Lagrangian then goes on and its check of ``W`` takes such a gap in: rare with its
    default window, research/contacts/README.md).
    Returns ``(V, lam)`` (``lam`` on the whole set) or None, and the factorisations made."""

    def checked(V, lam, r, w):
        """``(V, lam)`` on the whole set where its KKT residuals (``r``: the stationarity
        residual, ``w = G V - b`` the slacks of these rows) are all ``<= tol``, else None."""
        if whole is not None:
            Gw, bw, W = whole
            lam_w = np.zeros(len(bw))
            lam_w[W] = lam
            lam, w, b_all = lam_w, Gw @ V - bw, bw
        else:
            b_all = b
        return (V, lam) if max(_kkt(w, lam, r, Vs, b_all).values()) <= tol else None

    lam0 = np.asarray(lam0, float)
    V = _velocities(Vs, G, lam0)
    w = G @ V - b
    inA = (lam0 > 0) | (w < 0)
    wrong, made = np.inf, 0
    for _ in range(max_iter):
        A = np.flatnonzero(inA)
        if len(A) > len(Vs):
            break
        if not len(A):  # no gap held: V* itself, if it is feasible
            return checked(Vs.copy(), np.zeros(len(b)), np.zeros(len(Vs)), G @ Vs - b), made
        GA = G[A]
        GAt = GA.T.tocsr()
        d = delta * (1.0 + float(GA.multiply(GA).sum(1).max()))  # the largest diagonal entry, |G_k|^2
        lu = _Gram(GAt).factor(np.arange(GAt.shape[0]), d, 1.0)
        made += 1
        rhs = b[A] - GA @ Vs
        x = lu.solve(rhs)
        for _ in range(3):
            dx = lu.solve(rhs - GA @ (GAt @ x))
            x = x + dx
        if np.abs(dx).max() > INCONSISTENT * (1.0 + np.abs(x).max()):
            break  # G_A V = b_A has no solution: a loop of A's contacts that cannot all hold
        lam = np.zeros(len(b))
        lam[A] = x
        V = Vs + GA.T @ x
        w = G @ V - b
        bad = np.where(inA, lam < 0, w < 0)
        n_bad = int(bad.sum())
        if n_bad == 0:
            return checked(V, lam, V - Vs - GAt @ x, w), made
        if n_bad >= wrong:
            break
        wrong = n_bad
        inA = np.where(inA, lam > 0, w < 0)
    return None, made


def _velocities(Vs: np.ndarray, G: sp.csr_matrix, lam: np.ndarray) -> np.ndarray:
    """``V = V* + G^T lam``, the velocities of the multipliers ``lam`` (a copy of ``V*`` where all
    are 0)."""
    return Vs + G.T @ lam if lam.any() else Vs.copy()


@functools.cache
def _blas():
    """The process's thread pools (``threadpoolctl``), found once: the BLAS libraries loaded then,
    numpy's among them, whose dot products are the projection's."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _one_blas_thread(f):
    """``f`` run with one BLAS thread: its dot products then sum in one order whatever the thread
    count, so a projection repeats bit for bit (a threaded sum of long vectors changes the round-off,
    and with it the path of the iteration: docs/methods.md#contacts)."""
    @functools.wraps(f)
    def one_thread(*args, **kwargs):
        with _blas().limit(limits=1, user_api="blas"):
            return f(*args, **kwargs)

    return one_thread


@_one_blas_thread
def project_newton(Vs: np.ndarray, gaps: Gaps, rho: float = 1e4, rho0: float = 3.0, growth: float = 10.0,
                   tol: float = 1e-13, max_outer: int = 100, max_inner: int = 100, window: float = 0.5,
                   lam0: np.ndarray | None = None, stalled_tol: float = 1e-8, sweeps: int = 30,
                   polish_at: float = 1e-2, active_steps: int = 3):
    """``argmin 1/2 |V - V*|^2, G V >= b`` in three stages.

    Start: ``sweeps`` projected Gauss-Seidel sweeps on the dual (``_gauss_seidel``, over the gaps
    whose slack at ``V*`` is within ``SWEEP_BAND`` windows of the working set below), from
    ``lam = 0``.  Then up to ``active_steps`` active-set steps
    (``_active_set``, on the working set below, the result checked on all gaps) from there: at
    small steps, where few gaps meet, these end it.  Where they
    do not, the augmented Lagrangian method with a semismooth Newton inner solve goes on from the
    sweeps' multipliers, and after each outer iteration whose KKT residual is at most
    ``polish_at`` the active-set steps are tried again from its multipliers (the sweeps and the
    Newton iterations find the active set; the active-set step solves on it exactly).

    Outer iteration (the method of multipliers; the proximal point method on the dual):
    ``V^{k+1} = argmin phi_k``, ``lam^{k+1} = max(0, lam^k + rho (b - G V^{k+1}))``, with

        phi_k(V) = 1/2 |V - V*|^2 + 1/(2 rho) |max(0, lam^k + rho (b - G V))|^2,

    convex, piecewise quadratic, with gradient ``V - V* - G^T max(0, lam^k + rho (b - G V))``.
    Inner: Newton steps ``(I + rho G_A^T G_A) d = -grad phi_k`` (``A`` the terms of the max
    that are positive, so the generalised Hessian is symmetric positive definite whatever
    the contact network) with the exact line search (``_line_search``); on a piecewise
    quadratic this ends when the active pieces repeat.  Each Newton matrix is factorised by a
    sparse ``LDL^T`` (``_Gram``: the pattern analysed once for the active sets met), which serves
    again while ``rho`` and the working set stay, through the Woodbury formula where ``A`` moved
    by a few gaps (``_Woodbury``).  ``rho`` grows
    from ``rho0`` by ``growth`` per outer iteration up to ``rho``: a small ``rho`` first, where
    ``phi`` is nearly quadratic and Newton takes few steps, then a large one, where each
    multiplier update gains a factor ``1 + rho sigma`` (``sigma`` an eigenvalue of
    ``G_A G_A^T``).  Where ``sigma`` is tiny (a nearly self-balanced loop of contacts in a
    jammed packing) the updates at ``rho`` shrink slowly, or drift, along the loop; where two
    updates in a row are parallel on a loop (cosine >= 0.99, the second no longer), the loop's
    are summed as a geometric series (``_extrapolate``, each loop on its own), the ratio test
    stopping its jump at the first of its multipliers to reach 0.

    Working set: the inner solve sees only the gaps ``W`` whose slack ``G_k V - b_k`` was below
    ``window max|V*|`` (at ``V*``, then at each check), the others having ``lam_k = 0``.  When an
    inner solve ends, every gap is checked; where one outside ``W`` is violated (its term of the
    max positive), ``W`` takes the gaps now within the window and the inner solve goes on.  So
    each ``V^{k+1}`` minimises the whole ``phi_k``: the terms outside ``W`` are zero there with
    zero gradient.

    Stops when the KKT residuals (``kkt_residuals``, all gaps) of ``(V, lam^{k+1})`` are
    ``<= tol`` (primal, dual, complementarity) and the stationarity residual, which is the inner
    gradient, within ``max(tol, 16 eps rho)``, the round-off of ``rho (b - G V)`` (or, from the
    active-set steps, every residual ``<= tol``).  Where the
    largest of the first three has not fallen tenfold in 10 outer iterations (a loop of contacts
    the extrapolation does not resolve), it stops at ``stalled_tol`` in their place, and so it
    does where ``max_outer`` passes with the last iterate within ``stalled_tol``.  The sweeps start
    from ``lam = 0`` and the augmented Lagrangian from their multipliers (or from ``lam0`` where
    given, then without sweeps: a warm start, which ``Contacts`` does not use), so the result
    depends on ``(V*, G, b)`` only.  Returns
    V, lam (every gap) and the number of factorisations; ``None`` for V if ``max_outer`` passed
    first."""
    Gf, bf = gaps.G.tocsr(), gaps.b
    s = 1.0 + np.abs(bf).max()
    band = window * max(float(np.abs(Vs).max()), np.finfo(float).tiny)
    lam_f = np.zeros(len(bf)) if lam0 is None else np.maximum(0.0, np.asarray(lam0, float))
    if lam0 is None and sweeps:
        rows = np.flatnonzero(Gf @ Vs - bf < SWEEP_BAND * band)
        _gauss_seidel(Gf.indptr, Gf.indices, Gf.data, bf, rows, Vs.copy(), lam_f, sweeps)
    V = _velocities(Vs, Gf, lam_f)
    W = np.flatnonzero((Gf @ V - bf < band) | (lam_f > 0))

    def on_all(lam_W):
        """The multipliers of all gaps from those of ``W`` (0 outside it)."""
        out = np.zeros(len(bf))
        out[W] = lam_W
        return out

    G, b, lam = Gf[W], bf[W], lam_f[W]
    done, factorisations = _active_set(Vs, G, b, lam, active_steps, tol, whole=(Gf, bf, W))
    if done:
        return done[0], done[1], factorisations
    GT = G.T.tocsr()
    newton = _Gram(G)
    rho_max = rho
    rho = rho0
    lu, lu_key = None, None
    last = None  # the last multiplier update at rho_max
    best, stall = np.inf, 0  # the smallest KKT residual so far, outer iterations since it fell tenfold
    within = None  # the last iterate within stalled_tol
    for _ in range(max_outer):
        floor = 16 * np.finfo(float).eps * rho  # the round-off of rho (b - G V) relative to |b|
        while True:
            A = None
            GV = G @ V
            for _ in range(max_inner):
                r = lam + rho * (b - GV)
                A_new = np.flatnonzero(r > 0)
                grad = V - Vs - GT @ np.maximum(0.0, r)
                if A is not None and np.array_equal(A_new, A) or np.abs(grad).max() <= floor * s:
                    break  # the last step was exact on its piece (or the gradient is round-off)
                A = A_new
                key = (rho, W.tobytes())
                if key != lu_key or not lu.modify(r > 0):  # the last factorisation serves, modified
                    lu = _Woodbury(newton.factor(A, 1.0, rho, np.flatnonzero(r > -NEAR * rho * band)),
                                   newton.budget, G, GT, r > 0, rho)
                    lu_key = key
                    factorisations += 1
                d = -lu.solve(grad)
                Gd = G @ d
                t = _line_search(float(d @ (V - Vs)), float(d @ d), r, rho * Gd, rho)
                V = V + t * d
                GV = G @ V
            w_f = Gf @ V - bf
            out = np.ones(len(bf), bool)
            out[W] = False
            if not np.any(out & (w_f < 0)):
                break  # no term outside W is positive: V minimises the whole phi_k
            lam_f[W] = lam
            W = np.flatnonzero(~out | (w_f < band))
            G, b, lam = Gf[W], bf[W], lam_f[W]
            GT = G.T.tocsr()
            newton = _Gram(G)
            lu_key = None
        lam_new = np.maximum(0.0, lam + rho * (b - GV))
        step = lam_new - lam
        lam = lam_new
        # the KKT residuals of all gaps from those of W: outside it lam = 0 and no gap is violated
        k = _kkt(w_f[W], lam, V - Vs - GT @ lam, Vs, bf)  # w_f: the slacks at this V, from the check of W
        res = max(k["primal"], k["dual"], k["complementarity"])
        if res <= tol and k["stationarity"] <= max(tol, floor * s):
            return V, on_all(lam), factorisations
        if res <= polish_at:  # tried again once the residual has fallen tenfold
            polish_at = 0.1 * res
            done, made = _active_set(Vs, G, b, lam, active_steps, tol, whole=(Gf, bf, W))
            factorisations += made
            if done:
                return done[0], done[1], factorisations
        best, stall = (res, 0) if res <= 0.1 * best else (best, stall + 1)
        if res <= stalled_tol and k["stationarity"] <= max(stalled_tol, floor * s):
            if stall >= 10:
                return V, on_all(lam), factorisations
            within = V, on_all(lam)
        if rho == rho_max and last is not None and len(last) == len(step):
            lam, jumped = _extrapolate(lam, step, last, G)
            last = None if jumped else step
        else:
            last = step if rho == rho_max else None
        rho = min(rho * growth, rho_max)
    if within is not None:  # max_outer passed, the last iterate within stalled_tol
        return within[0], within[1], factorisations
    return None, on_all(lam), factorisations


def _extrapolate(lam: np.ndarray, step: np.ndarray, last: np.ndarray, G: sp.csr_matrix) -> tuple[np.ndarray, bool]:
    """The multipliers where the updates ``last, step`` of each loop of contacts lead, and whether
    any loop was extrapolated.

    A loop: a connected group of the gaps (rows of ``G``) where ``|step|`` exceeds ``LOOP_FLOOR``
    of its largest entry, two gaps connected where they share a disk.  The slow directions of the
    method of multipliers at ``rho`` are the nearly self-balanced loops of a jammed packing, each
    on a few tens of gaps and independent of the others (measured: some 20 loops of up to 26 gaps
    in a 10,000-disk packing).  Where a loop's updates are parallel (cosine >= 0.99) and shrink by
    ``c = |step_L| / |last_L| <= 1``, the updates ``step_L, c step_L, c^2 step_L, ...`` lead to
    ``lam_L + tau step_L`` with ``tau = c / (1 - c)`` (Aitken), stopped by the ratio test where a
    multiplier reaches 0; where ``c`` is within ``1 / MAX_JUMP`` of 1 (a loop whose gaps cannot
    all hold, drifting until one of them lets go, or a series too slow to sum from two terms) it
    jumps only as far as the ratio test bounds it, and a jump of 0 (a multiplier already at 0
    and falling) is none.  Each loop jumps on its own: a jump along the whole update stops at the
    first multiplier of any loop to reach 0, which lets one gap go per two outer iterations (a
    10,000-disk packing did not end in 50)."""
    a = np.abs(step)
    if not a.max(initial=0.0) > 0:
        return lam, False
    rows = np.flatnonzero(a > LOOP_FLOOR * a.max())
    Gr = G[rows]
    disks = sp.csr_matrix((np.ones(Gr.nnz), Gr.indices // 2, Gr.indptr), shape=(len(rows), G.shape[1] // 2))
    n, label = connected_components(disks @ disks.T, directed=False)
    order = np.argsort(label, kind="stable")
    ends = np.searchsorted(label[order], np.arange(n + 1))
    out, jumped = lam.copy(), False
    for g in range(n):
        k = rows[order[ends[g]:ends[g + 1]]]
        sk, lk = step[k], last[k]
        ss, ll = float(sk @ sk), float(lk @ lk)
        if not (0 < ss <= ll and sk @ lk >= 0.99 * np.sqrt(ss * ll)):
            continue
        c = np.sqrt(ss / ll)
        tau = c / (1.0 - c) if c <= 1.0 - 1.0 / MAX_JUMP else np.inf
        dec = sk < 0
        if np.any(dec):
            tau = min(tau, float(np.min(lam[k][dec] / -sk[dec])))
        if 0.0 < tau < np.inf:
            out[k] = np.maximum(0.0, lam[k] + tau * sk)
            jumped = True
    return out, jumped


def project_uzawa(Vs: np.ndarray, gaps: Gaps, tol: float = 1e-13, max_iter: int = 200000):
    """The paper's Uzawa iteration on the dual of the projection (fixed step ``1/|G G^T|``)."""
    G, b = gaps.G, gaps.b
    GGt = (G @ G.T).toarray() if G.shape[0] <= 2000 else None
    rho = 1.0 / (np.linalg.eigvalsh(GGt).max() if GGt is not None else 2.0 * np.abs(G @ G.T).sum(1).max())
    lam = np.zeros(len(b))
    V = Vs.copy()
    for it in range(max_iter):
        lam_new = np.maximum(0.0, lam + rho * (b - G @ V))
        V = Vs + G.T @ lam_new
        if np.abs(lam_new - lam).max() * rho < tol * max(1.0, np.abs(V).max()):
            return V, lam_new, it + 1
        lam = lam_new
    return V, lam, max_iter


WIDENINGS = 10  # searches of the gaps, each twice as far as the projected speeds reach, at most


@dataclass
class Contacts:
    """The projection operation the stepper applies after each fluid solve.

    ``solver`` one of ``SOLVERS``; ``fallbacks`` counts the projections the Newton method
    left unfinished (``max_outer``), which OSQP then solved from a cold start.  The warm start
    of OSQP (``_warm``, the last step's multipliers) is the only state carried between steps;
    the Newton method keeps none, so its projection is a function of the step's own inputs."""

    h: float
    solver: str = SOLVERS[0]
    calls: int = 0
    fallbacks: int = 0
    skipped: int = 0
    active: int = 0
    iterations: int = 0
    seconds: float = 0.0
    _warm: dict = field(default_factory=dict)

    def __call__(self, box: Box, particles: Particles, v: np.ndarray, dt: float) -> np.ndarray:
        t0 = time.perf_counter()
        Vs = v.reshape(-1)
        speed = float(np.linalg.norm(v, axis=1).max()) if len(v) else 0.0
        for _ in range(WIDENINGS):  # the gaps of speeds up to 2 speed; widened where the projection is faster
            gaps = near_gaps(box, particles.x, particles.R, v, dt, self.h, vmax=speed)
            if len(gaps.b) == 0 or np.all(gaps.G @ Vs >= gaps.b):
                self.skipped += 1
                self.active = 0
                self._warm = {}
                self.seconds = time.perf_counter() - t0
                return v
            V = None
            if self.solver == "newton":
                V, lam, it = project_newton(Vs, gaps)
                self.fallbacks += V is None
            elif self.solver == "uzawa":
                V, lam, it = project_uzawa(Vs, gaps)
            if V is None:  # osqp, or where the Newton method did not end
                V, lam, it = project_osqp(Vs, gaps, self._warm if self.solver == "osqp" else None)
            speed_new = float(np.linalg.norm(V.reshape(-1, 2), axis=1).max())
            if not speed_new > 2.0 * speed:  # a non-finite speed ends it too (the stepper reports it)
                break
            speed = speed_new
        self.calls += 1
        self.iterations = it
        act = lam > 1e-12
        self.active = int(act.sum())
        if self.solver == "osqp":
            self._warm = {k: float(val) for k, val, a in zip(gaps.keys, lam, act) if a}
        self.seconds = time.perf_counter() - t0
        return V.reshape(-1, 2)
