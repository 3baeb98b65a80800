"""Contacts: projection of the translational velocities onto the admissible set.

Paper eq. (22) with the margin ``h`` of §6.1 (Maury 2006)::

    V = argmin 1/2 |V - V*|^2   subject to   D_k + dt G_k . V >= h   for every gap k,

``D_ij = |x_i - x_j| - 2R`` (minimum image) with ``G_ij . V = e_ij . (v_j - v_i)``,
``e_ij`` the unit vector from i to j, and ``D = y_i - R`` (``G . V = v_y``) for the
wall ``y = 0`` and its mirror images for the other walls.  Only gaps that can
reach ``h`` within the step are kept (a neighbour search with ``cKDTree``); with
none, the QP is not called.  Rotations are not projected (frictionless).

Solvers (``SOLVERS``, the first the default):

* ``newton``: the augmented Lagrangian method with a semismooth Newton inner solve, each
  Newton matrix ``I + rho G_A^T G_A`` (``A`` the gaps active in the penalty) factorised sparse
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

import numpy as np
import scipy.sparse as sp

from .geometry import Box, Particles

SOLVERS = ("newton", "osqp", "uzawa")


@dataclass
class Gaps:
    """Linearised constraints ``G V >= b``; ``keys`` name each gap for warm starts."""

    G: sp.csr_matrix
    b: np.ndarray
    D: np.ndarray
    keys: list


def near_gaps(box: Box, x: np.ndarray, R: float, v: np.ndarray, dt: float, h: float) -> Gaps:
    """The gaps that can come within ``h`` during the step (with a factor-2 safety)."""
    n = len(x)
    vmax = float(np.max(np.linalg.norm(v, axis=1))) if n else 0.0
    reach = h + 2.0 * (2.0 * dt * vmax) + 1e-12
    rows, cols, vals, b, D, keys = [], [], [], [], [], []
    k = 0
    if n > 1:
        tree = box.kdtree(x)  # minimum-image distances
        pairs = tree.query_pairs(2 * R + reach, output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d = box.minimum_image(x[j] - x[i])
            dist = np.linalg.norm(d, axis=1)
            e = d / dist[:, None]
            m = len(i)
            r = np.arange(m)
            rows += [np.repeat(r, 2), np.repeat(r, 2)]
            cols += [np.stack([2 * i, 2 * i + 1], 1).ravel(), np.stack([2 * j, 2 * j + 1], 1).ravel()]
            vals += [(-e).ravel(), e.ravel()]
            Dp = dist - 2 * R
            D.append(Dp)
            b.append((h - Dp) / dt)
            keys += [("p", int(a), int(c)) for a, c in zip(i, j)]
            k = m
    for axis, Lx in ((0, box.Lx), (1, box.Ly)):
        if box.periodic[axis]:
            continue
        for side, (gap, sign) in enumerate(((x[:, axis] - R, 1.0), (Lx - x[:, axis] - R, -1.0))):
            near = np.nonzero(gap < reach)[0]
            if not near.size:
                continue
            r = k + np.arange(len(near))
            rows.append(r)
            cols.append(2 * near + axis)
            vals.append(np.full(len(near), sign))
            D.append(gap[near])
            b.append((h - gap[near]) / dt)
            keys += [("w", axis, side, int(a)) for a in near]
            k += len(near)
    if k == 0:
        return Gaps(sp.csr_matrix((0, 2 * n)), np.zeros(0), np.zeros(0), [])
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(k, 2 * n))
    return Gaps(G, np.concatenate(b), np.concatenate(D), keys)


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
    s = 1.0 + (np.abs(gaps.b).max() if len(gaps.b) else 0.0)
    l_ = 1.0 + (max(float(lam.max()), 0.0) if len(lam) else 0.0)
    w = gaps.G @ V - gaps.b
    return {
        "primal": float(max(0.0, (-w).max() if len(w) else 0.0) / s),
        "dual": float(max(0.0, -lam.min() if len(lam) else 0.0) / l_),
        "complementarity": float(np.abs(lam * w).max() / (s * l_) if len(w) else 0.0),
        "stationarity": float(np.abs(V - Vs - gaps.G.T @ lam).max() / (1.0 + np.abs(Vs).max())),
    }


def _line_search(Vd: float, dd: float, r: np.ndarray, q: np.ndarray, rho: float) -> float:
    """The exact minimiser ``t > 0`` of ``phi(V + t d)`` along a descent direction ``d``: the
    root of ``psi(t) = Vd + t dd - (1/rho) sum_k q_k max(0, r_k - t q_k)``, increasing and
    piecewise linear (``Vd = d . (V - V*)``, ``dd = |d|^2``, ``r = lam + rho (b - G V)``,
    ``q = rho G d``), found between its breakpoints ``t_k = r_k / q_k``."""
    keep = (r > 0) | (q < 0)  # the others stay at max(...) = 0 for every t > 0
    r, q = r[keep], q[keep]

    def psi(t):
        return Vd + t * dd - q @ np.maximum(0.0, r - t * q) / rho

    nz = q != 0
    tk = r[nz] / q[nz]
    tk = tk[tk > 0]
    on = r > 0  # the piece at t = 0+; its root, if no breakpoint comes first
    t0 = -(Vd - q[on] @ r[on] / rho) / (dd + q[on] @ q[on] / rho)
    if not len(tk) or tk.min() >= t0:
        return float(t0)
    tk = np.sort(tk)
    lo, hi = 0, len(tk)  # the first breakpoint with psi >= 0, by bisection
    while lo < hi:
        m = (lo + hi) // 2
        if psi(tk[m]) >= 0:
            hi = m
        else:
            lo = m + 1
    a = tk[lo - 1] if lo > 0 else 0.0
    z = tk[lo] if lo < len(tk) else a + 1.0
    on = (r - 0.5 * (a + z) * q) > 0  # the linear piece of psi that holds its root
    return float(-(Vd - q[on] @ r[on] / rho) / (dd + q[on] @ q[on] / rho))


def project_newton(Vs: np.ndarray, gaps: Gaps, rho: float = 1e4, rho0: float = 3.0, growth: float = 10.0,
                   tol: float = 1e-13, max_outer: int = 50, max_inner: int = 100):
    """``argmin 1/2 |V - V*|^2, G V >= b`` by the augmented Lagrangian method with a
    semismooth Newton inner solve.

    Outer iteration (the method of multipliers; the proximal point method on the dual):
    ``V^{k+1} = argmin phi_k``, ``lam^{k+1} = max(0, lam^k + rho (b - G V^{k+1}))``, with

        phi_k(V) = 1/2 |V - V*|^2 + 1/(2 rho) |max(0, lam^k + rho (b - G V))|^2,

    convex, piecewise quadratic, with gradient ``V - V* - G^T max(0, lam^k + rho (b - G V))``.
    Inner: Newton steps ``(I + rho G_A^T G_A) d = -grad phi_k`` (``A`` the terms of the max
    that are positive, so the generalised Hessian is symmetric positive definite whatever
    the contact network: a sparse LU of a ``2N x 2N`` matrix) with the exact line search
    (``_line_search``); on a piecewise quadratic this ends when the active pieces repeat.
    The last factorisation serves again while ``rho`` and ``A`` stay.  ``rho`` grows from
    ``rho0`` by ``growth`` per outer iteration up to ``rho``: a small ``rho`` first, where
    ``phi`` is nearly quadratic and Newton takes few steps, then a large one, where each
    multiplier update gains a factor ``1 + rho sigma`` (``sigma`` an eigenvalue of
    ``G_A G_A^T``).  Stops when the KKT residuals (``kkt_residuals``) of ``(V, lam^{k+1})`` are
    ``<= tol`` (primal, dual, complementarity) and the stationarity residual, which is the inner
    gradient, within ``max(tol, 16 eps rho)``, the round-off of ``rho (b - G V)``.  Starts from
    ``lam = 0, V = V*``, so the result depends on ``(V*, G, b)`` only.  Returns V, lam and the number of factorisations;
    ``None`` for V if ``max_outer`` passed first."""
    from scipy.sparse.linalg import splu

    G, b = gaps.G.tocsr(), gaps.b
    n2 = len(Vs)
    I = sp.eye(n2, format="csc")
    s = 1.0 + np.abs(b).max()
    lam = np.zeros(len(b))
    V = Vs.copy()
    rho_max = rho
    rho = rho0
    lu, lu_key, factorisations = None, None, 0
    for _ in range(max_outer):
        floor = 16 * np.finfo(float).eps * rho  # the round-off of rho (b - G V) relative to |b|
        A = None
        for _ in range(max_inner):
            r = lam + rho * (b - G @ V)
            A_new = np.flatnonzero(r > 0)
            grad = V - Vs - G.T @ np.maximum(0.0, r)
            if A is not None and np.array_equal(A_new, A) or np.abs(grad).max() <= floor * s:
                break  # the last step was exact on its piece (or the gradient is round-off)
            A = A_new
            key = (rho, A.tobytes())
            if key != lu_key:  # the last factorisation serves again at the same rho and pieces
                GA = G[A]
                lu = splu((I + rho * (GA.T @ GA)).tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                          options={"SymmetricMode": True})
                lu_key = key
                factorisations += 1
            d = -lu.solve(grad)
            t = _line_search(float(d @ (V - Vs)), float(d @ d), r, rho * (G @ d), rho)
            V = V + t * d
        lam = np.maximum(0.0, lam + rho * (b - G @ V))
        rho = min(rho * growth, rho_max)
        k = kkt_residuals(Vs, gaps, V, lam)
        if max(k["primal"], k["dual"], k["complementarity"]) <= tol and k["stationarity"] <= max(tol, floor * s):
            return V, lam, factorisations
    return None, lam, factorisations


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
        vref = v
        for _ in range(5):  # the projected velocities may be faster: widen the search until stable
            gaps = near_gaps(box, particles.x, particles.R, vref, dt, self.h)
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
            if self.solver == "osqp" or V is None:  # OSQP also where the Newton method did not end
                V, lam, it = project_osqp(Vs, gaps, self._warm if self.solver == "osqp" else None)
            elif self.solver == "uzawa":
                V, lam, it = project_uzawa(Vs, gaps)
            vmax_new = np.abs(V).max()
            if vmax_new <= np.abs(vref).max() * (1 + 1e-12):
                break
            vref = np.maximum(np.abs(v), vmax_new)
        self.calls += 1
        self.iterations = it
        act = lam > 1e-12
        self.active = int(act.sum())
        self._warm = {k: float(val) for k, val, a in zip(gaps.keys, lam, act) if a}
        self.seconds = time.perf_counter() - t0
        return V.reshape(-1, 2)
