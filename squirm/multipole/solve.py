"""The R-linear system of many disks, solved by real GMRES with exact one-body preconditioning.

Every disk's unknowns are its Laurent coefficients ``A_1..A_p``, ``B_2..B_{p+2}``
(``squirm.multipole.series``).  With ``T`` the exact one-body map applied to the slip minus the
field every other disk (and the walls, and the background) sends::

    x = T(x) = b + L x,       b = T(0),   L x = T(x) - T(0),

a second-kind system whose diagonal blocks are the identity: the one-body inverse is applied
exactly (block-Jacobi preconditioning, as in the second-kind mobility formulations of Rachh &
Greengard 2016, SIAM J. Numer. Anal. 54, 2889).  ``L`` involves ``conj``, so it is only R-linear:
GMRES runs on the real and imaginary parts as one real vector.  The rigid velocities follow from
the converged coefficients by the one-body map (modes 0 and 1).

The per-disk error bound is the boundary data the truncation drops: the root-sum-square of the
incoming modes ``|k| > p`` (``k < -p`` or ``k > p + 2``), computed with 16 more orders.  Rigid
velocities converge like ``r*^(2p)`` where this residual falls like ``r*^p`` (``r*`` the pair's
bipolar focus radius, ``1 - sqrt(gap/R)`` for a small gap), so it bounds their error with margin.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.linalg import LinearOperator, gmres
from threadpoolctl import threadpool_limits

from .biperiodic import closing_shear, mean_velocity, y_images
from .series import modes_of_taylor, one_body, shear_taylor, slip_modes
from .translate import all_pairs
from .tree import Tree
from .walls import Channel

EXTRA_ORDERS = 16  # orders past p used for the dropped-mode residual
# far_field="auto" uses the tree from this many disks: on the rheometer's channel at its density
# it was 1.3-1.5x faster than every pair at 200 disks, 1.2-2.5x at 100, 0.8x at 60
# (research/multipole/tree)
TREE_MIN_N = 200
FAR_FIELDS = ("auto", "direct", "tree")


def uses_tree(far_field: str, n: int) -> bool:
    """Whether ``far_field`` (``"direct"``: every pair; ``"tree"``: ``squirm.multipole.tree``;
    ``"auto"``: the tree from ``TREE_MIN_N`` disks) means the tree for ``n`` disks (never for
    fewer than two: there is no far field)."""
    if far_field not in FAR_FIELDS:
        raise ValueError(f"far_field must be one of {FAR_FIELDS}, got {far_field!r}")
    return n > 1 and (far_field == "tree" or (far_field == "auto" and n >= TREE_MIN_N))


@dataclass
class DiskSolution:
    """Rigid velocities ``V`` (n,) complex and ``Omega`` (n,), the coefficients ``A``, ``B``, the
    stresslet coefficients ``a1 = R A_1``, the per-disk dropped-mode residual ``bc_residual``, the
    GMRES relative residual and iteration count, ``G`` the channel's mean wall shear (or None), and
    the far field used (``far_field``)."""

    V: np.ndarray
    Omega: np.ndarray
    A: np.ndarray
    B: np.ndarray
    a1: np.ndarray
    bc_residual: np.ndarray
    residual: float
    iterations: int
    p: int
    breathing: float
    G: float | None = None
    timings: dict = field(default_factory=dict)
    far_field: str = "direct"  # what the solve used: "direct" (every pair) or "tree"


def gap_factor(gap: float, wall: bool = False) -> float:
    """``r*`` of an equal pair at gap ``gap`` (in R), or of a disk at ``gap`` from a flat wall."""
    e = max(gap, 1e-12)
    if wall:
        return 1 + e - math.sqrt(2 * e + e * e)
    return 1 + e / 2 - math.sqrt(e + e * e / 4)


def modes_for(tol: float, gap: float, wall_gap: float = math.inf, margin: int = 6) -> int:
    """Terms per series for rigid velocities to ``tol``: ``ln(1/tol) / (2 |ln r*|)`` at the nearest
    gap (pair or wall, in R), plus ``margin`` (measured: tests/test_multipole.py)."""
    r = max(gap_factor(gap) if math.isfinite(gap) else 0.0, gap_factor(wall_gap, True) if math.isfinite(wall_gap)
            else 0.0, 0.2)
    return int(math.ceil(math.log(1 / tol) / (2 * abs(math.log(r))))) + margin


class System:
    """The disks' R-linear system: geometry, pair sums and the wall correction, for one order ``p``.

    ``L`` the x-period (None: free space); ``channel = (H, (S_b, S_t))`` adds the walls ``y = 0, H``
    (with ``L``); ``biperiodic = H`` makes the box ``L x H`` periodic in y too
    (``squirm.multipole.biperiodic``); ``shear`` a background ``u = shear * y e_x`` (free space only);
    ``far_field`` how the disks reach each other: every pair directly (``translate.all_pairs``) or
    through the cells of a tree (``squirm.multipole.tree``), ``uses_tree``."""

    def __init__(self, z, theta, alpha, beta, R: float, p: int, L: float | None = None,
                 channel: tuple | None = None, shear: float = 0.0, eps: float = 1e-16, order_extra: int = 0,
                 biperiodic: float | None = None, far_field: str = "auto"):
        self.z = np.asarray(z, dtype=complex).ravel()
        self.n = len(self.z)
        self.R, self.p, self.L, self.shear = float(R), int(p), L, float(shear)
        self.us = slip_modes(theta, alpha, beta, p)
        t0 = time.perf_counter()
        self.H_bi = biperiodic
        J = y_images(L, biperiodic) if biperiodic else 0
        self.tree = uses_tree(far_field, self.n)
        table = Tree if self.tree else all_pairs
        self.pairs = table(self.z, R, p + order_extra, eps, L, biperiodic, J)
        self.channel = (Channel(L, channel[0], channel[1], R, self.z, p + order_extra, eps=eps)
                        if channel else None)
        self.t_setup = time.perf_counter() - t0

    # -- packing: (A_1..A_p, B_2..B_{p+2}) per disk as one real vector
    @staticmethod
    def pack(A, B):
        c = np.concatenate([A[:, 1:], B[:, 2:]], axis=1).ravel()
        return np.concatenate([c.real, c.imag])

    def unpack(self, x):
        p, n = self.p, self.n
        c = (x[: len(x) // 2] + 1j * x[len(x) // 2:]).reshape(n, 2 * p + 1)
        A = np.zeros((n, p + 1), dtype=complex)
        B = np.zeros((n, p + 3), dtype=complex)
        A[:, 1:] = c[:, :p]
        B[:, 2:] = c[:, p:]
        return A, B

    def incoming(self, A, B, affine: bool, mf: int | None = None, mh: int | None = None):
        """Taylor coefficients ``(alpha, beta)`` at each centre of everything but the disk itself."""
        p, n, pr = self.p, self.n, self.pairs
        mf = p + 3 if mf is None else mf
        mh = p + 1 if mh is None else mh
        al = np.zeros((n, mf), dtype=complex)
        ga = np.zeros((n, mh), dtype=complex)
        pr.accumulate(A, B, mf, mh, al, ga)
        if pr.periodic:
            ga -= np.arange(mh) * al[:, :mh]
        if self.channel is not None:
            ca, cb, _ = self.channel.correction(A, B, mf, mh, affine)
            al += ca
            ga += cb
        elif self.H_bi:  # the shear that closes the rows in y: linear in A_1
            G = closing_shear(A, self.R, self.L, self.H_bi).sum()
            sa, sb = shear_taylor(self.z, self.R, G, mf=mf, mh=mh)
            al += sa
            ga += sb
        elif affine and self.shear:
            sa, sb = shear_taylor(self.z, self.R, self.shear, mf=mf, mh=mh)
            al += sa
            ga += sb
        return al, ga

    def apply_T(self, x, affine: bool):
        A, B = self.unpack(x)
        al, be = self.incoming(A, B, affine)
        d = (self.us if affine else 0.0) - modes_of_taylor(al, be, self.p)
        A1, B1, _, _ = one_body(d, self.R, self.p)
        return self.pack(A1, B1)


def solve_disks(z, theta, alpha, beta, R: float, p: int, *, L: float | None = None, channel: tuple | None = None,
                shear: float = 0.0, tol: float = 1e-12, maxiter: int = 400, x0=None,
                eps: float = 1e-16, biperiodic: float | None = None, far_field: str = "auto") -> DiskSolution:
    """Solve the disks' flow at ``p`` terms per series to GMRES tolerance ``tol`` (relative); pair
    translations (``translate.PairTable``) and the walls' Fourier modes (``walls.Channel``) are
    cut where their terms fall below ``eps``.  ``x0``: a first guess, ``System.pack(A, B)`` of an
    earlier solve with the same disks and ``p``; ``far_field`` as ``System``'s."""
    t0 = time.perf_counter()
    # one table for the iteration and the dropped-mode check: the iteration reads only s <= 2p + 2
    sysm = System(z, theta, alpha, beta, R, p, L=L, channel=channel, shear=shear, eps=eps, order_extra=EXTRA_ORDERS,
                  biperiodic=biperiodic, far_field=far_field)
    n = sysm.n
    b = sysm.apply_T(np.zeros(2 * n * (2 * p + 1)), True)
    op = LinearOperator((len(b), len(b)), matvec=lambda x: x - sysm.apply_T(x, False), dtype=float)
    its = [0]

    def count(_):
        its[0] += 1

    t1 = time.perf_counter()
    if np.linalg.norm(b) == 0:
        x = np.zeros_like(b)
    else:
        # GMRES's vector operations are too small for threaded BLAS: two threads made a solve 2.5x
        # slower on a loaded machine (research/multipole/speed)
        with threadpool_limits(1, user_api="blas"):
            x, info = gmres(op, b, x0=x0, rtol=tol, atol=0.0, restart=min(len(b), 300), maxiter=maxiter,
                            callback=count, callback_type="pr_norm")
    t2 = time.perf_counter()
    res = float(np.linalg.norm(b - op.matvec(x)) / max(np.linalg.norm(b), 1e-300))
    A, B = sysm.unpack(x)
    # the rigid velocities, and the dropped modes with EXTRA_ORDERS more orders
    al, be = sysm.incoming(A, B, True, mf=p + 3 + EXTRA_ORDERS, mh=p + 1 + EXTRA_ORDERS)
    w_in, dropped = modes_of_taylor(al, be, p, dropped=True)
    d = sysm.us - w_in
    _, _, V, Omega = one_body(d, R, p)
    if biperiodic and n:
        V = V - mean_velocity(sysm.z, A, B, R, L, biperiodic)  # the gauge: zero mean over the box
    G = None
    if channel is not None:
        G = sysm.channel.correction(A, B, 1, 1, True)[2]
    t3 = time.perf_counter()
    return DiskSolution(V=V, Omega=Omega, A=A, B=B, a1=R * A[:, 1], bc_residual=dropped, residual=res,
                        iterations=its[0], p=p, breathing=float(np.abs(d[:, p + 1].real).max(initial=0.0)), G=G,
                        timings={"setup": t1 - t0, "gmres": t2 - t1, "finish": t3 - t2, "total": t3 - t0},
                        far_field="tree" if sysm.tree else "direct")
