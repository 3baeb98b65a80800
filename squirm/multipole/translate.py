"""Exact translations of Goursat-Laurent series between disks, free and x-periodic.

A source disk k carries ``f_k = sum_{n>=1} A_n t^n`` and a second Laurent series, with
``t = R/zeta_k``, ``zeta_k = z - z_k`` (``squirm.multipole.series``).  Near a target disk j,
with ``zeta = z - z_j`` and ``d = z_j - z_k``, the binomial series (the Laplace M2L rule of the
fast multipole method, Greengard & Rokhlin 1987)::

    (d + zeta)^(-n) = sum_{m>=0} C(n+m-1, m) (-zeta)^m d^(-n-m)        (|zeta| < |d|)

turns ``sum_n c_n (R/(zeta + d))^n`` into ``sum_m gamma_m (zeta/R)^m`` with::

    gamma_m = (-1)^m sum_n C(n+m-1, m) S_{n+m} c_n,      S_s = (R/d)^s.

**x-periodisation.**  For a row of images ``z_k + jL`` (all j) the same rule holds with
``S_s = R^s P_s(d)``, ``P_s(w) = sum_j (w - jL)^(-s)`` (symmetric summation for ``s = 1``,
``P_1 = (pi/L) cot(pi w / L)``).  ``P_s`` is summed here over the images ``|j| <= J`` and the
tail ``|j| > J`` by the expansion in ``w/(jL)``::

    sum_{|j|>J} (w - jL)^(-s) = sum_{q>=0} C(s+q-1, q) ((-1)^s + (-1)^q) w^q L^(-s-q) zeta(s+q, J+1),

``zeta(., J+1)`` the Hurwitz zeta function; it converges for ``|w| < (J+1) L``.  Far from the row
(``|Im w| > L/2``) the Fourier form is used instead, ``P_1 = -+(i pi/L)(1 + 2 sum_{m>=1} e^{+-2 pi i m w/L})``
for ``Im w >< 0`` and its derivatives, which converges like ``e^{-2 pi m |Im w| / L}``.  A disk's own
images are the same sum without ``j = 0`` at ``w = 0``: ``P*_s(0) = ((-1)^s + 1) zeta(s)/L^s``.

How the ``zeta conj(f')`` part of the representation is periodised, and the Taylor series on the
target it gives, is in ``squirm.multipole.series``: each source sends two Laurent series (``f``
and a combination ``h``), and this module translates both with one kernel.  Translations are
exact: the only truncation is the order, chosen per pair from ``R/|d|`` (the terms fall like
``(2R/|d|)^s``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.special import zeta as hurwitz_zeta

J_IMAGES = 10  # images summed directly on each side; the Hurwitz tail does the rest
Q_TAIL = 40  # terms of the tail's expansion in w / ((J+1) L)


def binomials(nmax: int) -> np.ndarray:
    """``C[a, b] = binomial(a, b)`` for ``0 <= b <= a <= nmax`` as floats."""
    C = np.zeros((nmax + 1, nmax + 1))
    for a in range(nmax + 1):
        C[a, 0] = 1.0
        for b in range(1, a + 1):
            C[a, b] = C[a - 1, b - 1] + C[a - 1, b]
    return C


def tail_zetas(smax: int, L: float) -> np.ndarray:
    """``Z[t] = zeta(t, J+1) / L^t`` for ``t = 0 .. smax + Q_TAIL`` (0 where it diverges)."""
    t = np.arange(smax + Q_TAIL + 1, dtype=float)
    Z = np.zeros_like(t)
    ok = t >= 2
    Z[ok] = hurwitz_zeta(t[ok], J_IMAGES + 1) / L ** t[ok]
    return Z


@numba.njit(cache=True)
def _lattice_sums(w, smax, L, R, Z, C, exclude_centre, out):
    """``out[s] = R^s P_s(w)`` for ``s = 1 .. smax`` (``out[0]`` unused)."""
    for s in range(smax + 1):
        out[s] = 0.0
    if abs(w.imag) > 0.5 * L and not exclude_centre:
        # far from the row: P_1 = -+(i pi/L)(1 + 2 sum_m e^{+-i kappa m w}) for Im w >< 0, and its derivatives
        sg = 1.0 if w.imag > 0 else -1.0
        kappa = 2.0 * np.pi / L
        M = int(math.ceil(41.5 / (kappa * max(abs(w.imag) - R, 0.25 * L)))) + 1
        # the terms of order s are (kappa m R)^(s-1)/(s-1)! e^{-kappa m |Im w|}, largest at
        # m* = (s-1)/(kappa |Im w|): for high orders (a cell's pseudo-disk, squirm.multipole.tree) the
        # sum runs on until they are e^-39 of that largest one
        y = abs(w.imag)
        ms = max(1.0, (smax - 1) / (kappa * y))
        top = (smax - 1) * math.log(ms) - kappa * y * ms
        while (smax - 1) * math.log(M) - kappa * y * M > top - 39.0:
            M += 1 + M // 8
        out[1] = -sg * 1j * np.pi / L * R
        for m in range(1, M + 1):
            e = np.exp(sg * 1j * kappa * m * w)
            term = -sg * 2j * np.pi * R / L * e  # (s = 1)
            step = -sg * 1j * kappa * m * R
            for s in range(1, smax + 1):
                out[s] += term
                term *= step / s
        return
    for j in range(-J_IMAGES, J_IMAGES + 1):
        if j == 0 and exclude_centre:
            continue
        q = R / (w - j * L)
        term = q
        for s in range(1, smax + 1):
            out[s] += term
            term *= q
    # the tail: sum_q C(s+q-1, q) ((-1)^s + (-1)^q) w^q zeta(s+q, J+1)/L^(s+q), times R^s
    Rs = 1.0
    for s in range(1, smax + 1):
        Rs *= R
        acc = 0.0 + 0.0j
        wq = 1.0 + 0.0j
        for q in range(Q_TAIL + 1):
            if (s + q) % 2 == 0:
                acc += 2.0 * (1.0 if q % 2 == 0 else -1.0) * C[s + q - 1, q] * wq * Z[s + q]
            wq *= w
        out[s] += Rs * acc


@numba.njit(cache=True, parallel=True)
def _pair_sums(own, d, smax, periodic, L, R, Z, C, offsets, S):
    """Fill ``S[offsets[i] + s - 1] = R^s P_s(d_i)`` (or ``(R/d_i)^s`` in free space); the pairs
    are independent (computed in parallel)."""
    nb = smax.max() + 2 if len(smax) else 2
    for i in numba.prange(len(d)):
        sm = smax[i]
        o = offsets[i]
        if periodic:
            buf = np.empty(nb, dtype=np.complex128)
            _lattice_sums(d[i], sm, L, R, Z, C, own[i], buf)
            for s in range(1, sm + 1):
                S[o + s - 1] = buf[s]
        else:
            q = R / d[i]
            term = q
            for s in range(1, sm + 1):
                S[o + s - 1] = term
                term *= q


def lattice_sums(w, smax: int, L: float, R: float, exclude_centre: bool = False) -> np.ndarray:
    """``R^s P_s(w)`` for ``s = 0 .. smax`` (index 0 is 0): the x-periodic lattice sums, at one
    point ``w`` (shape (smax + 1,)) or at each of the points of an array ``w`` (shape (m, smax + 1))."""
    C = binomials(smax + Q_TAIL + 1)
    Z = tail_zetas(smax, L)
    ws = np.atleast_1d(np.asarray(w, dtype=complex))
    out = np.zeros((len(ws), smax + 2), dtype=complex)
    for i, wi in enumerate(ws):
        _lattice_sums(complex(wi), smax, L, R, Z, C, exclude_centre, out[i])
    return out[:, : smax + 1] if np.ndim(w) else out[0, : smax + 1]


def source_series(A: np.ndarray, B: np.ndarray, periodic: bool):
    """The two Laurent series a source sends (``squirm.multipole.series``), for ``_translate``:
    ``fA`` its ``f`` coefficients, and the second series ``hbase + coef hshift`` with ``hbase = B``
    (free space) or ``B - n A`` (a periodic row) and ``hshift_n = -(n-1) A_{n-1}`` (the coefficient
    ``coef`` of a pair is ``PairTable.coef``).  ``A`` (n, >= 2) and ``B`` (n, >= 3), column 0 unused;
    the disks' series and the cells' pseudo-disks (``squirm.multipole.tree``) alike."""
    W = max(A.shape[1], B.shape[1])
    Af = np.zeros((A.shape[0], W), dtype=complex)
    Af[:, : A.shape[1]] = A
    Bf = np.zeros((A.shape[0], W), dtype=complex)
    Bf[:, : B.shape[1]] = B
    hbase = Bf - np.arange(W) * Af if periodic else Bf
    hshift = np.zeros_like(Bf)
    hshift[:, 2:] = -np.arange(1, W - 1) * Af[:, 1: W - 1]
    return np.ascontiguousarray(A), hbase, hshift


class PairTable:
    """Directed interactions ``source i -> target j`` with their sums ``S_s``, ``s = 1..smax``.

    Interaction ``i`` sends the series of source ``sources[i]`` from ``d[i] = z_target - z_source``
    (a periodic row: any image of it; ``own[i]``: a disk's own row, without its centre).  Its
    ``smax`` is the order past which ``(reach_i/|d_i|)^s`` falls below ``eps`` (``|d_i|`` the
    minimum-image distance), at least 2, so the non-decaying ``P_1`` of a periodic row is never
    dropped, and at most ``full``.  ``reach`` is the source's radius plus the target's, ``2R``
    for a pair of disks (the default): the terms of order ``s`` are bounded by ``(reach/|d|)^s``
    times the source's coefficients.
    """

    def __init__(self, targets, sources, d, own, R: float, full: int, eps: float, L: float | None, reach=None):
        self.periodic = L is not None
        d = np.asarray(d, dtype=complex)
        own = np.asarray(own, dtype=bool)
        if self.periodic:
            dmin = d - L * np.round(d.real / L)
            dist = np.abs(dmin)
            dist[own] = L
        else:
            dmin, dist = d, np.abs(d)
        reach = 2.0 * R if reach is None else np.asarray(reach, dtype=float)
        rho2 = np.minimum(reach / np.maximum(dist, 1e-300), 0.999999)
        sm = np.ceil(np.log(eps) / np.log(rho2)).astype(np.int64)
        sm = np.clip(sm, 2, full)
        self.targets = np.asarray(targets, dtype=np.int64)
        self.sources = np.asarray(sources, dtype=np.int64)
        self.d, self.smax = dmin, sm
        # the coefficient of the shifted f' series in the second series (squirm.multipole.series):
        # conj(d)/R in free space; (conj(d) - d)/R = -2i Im(d)/R for a periodic row
        self.coef = (np.conj(dmin) - dmin) / R if self.periodic else np.conj(dmin) / R
        self.offsets = np.concatenate([[0], np.cumsum(sm)[:-1]]).astype(np.int64)
        self.S = np.zeros(int(sm.sum()), dtype=complex)
        Lv = float(L) if self.periodic else 1.0
        Cbig = binomials(max(full, 2) + Q_TAIL + 1)
        Z = tail_zetas(full, Lv) if self.periodic else np.zeros(full + Q_TAIL + 1)
        _pair_sums(np.ascontiguousarray(own), self.d.astype(complex), self.smax, self.periodic, Lv, float(R),
                   Z, Cbig, self.offsets, self.S)
        self.C = binomials(full + 1)

    @property
    def nbytes(self) -> int:
        """The table's memory."""
        return sum(a.nbytes for a in (self.targets, self.sources, self.d, self.smax, self.coef, self.offsets, self.S))

    def accumulate(self, A: np.ndarray, B: np.ndarray, mf: int, mh: int, alpha: np.ndarray, gamma: np.ndarray):
        """Add every interaction's Taylor coefficients (``_translate``) of the sources' series
        ``A``, ``B`` to ``alpha`` (n_targets, mf) and ``gamma`` (n_targets, mh)."""
        fA, hbase, hshift = source_series(A, B, self.periodic)
        _translate(self.targets, self.sources, self.coef, self.smax, self.offsets, self.S, self.C, fA, hbase, hshift,
                   mf, mh, alpha, gamma)


def all_pairs(z: np.ndarray, R: float, p: int, eps: float, L: float | None, H: float | None = None,
              y_images: int = 0) -> PairTable:
    """Every pair of disks (``z``, radius ``R``, ``p`` terms): in free space each ordered pair
    ``j != k``; x-periodic (period ``L``), every ``(j, k)`` including a disk's own row, and with
    ``y_images = J`` the rows shifted by ``i j H``, ``|j| <= J``.  Orders up to ``2p + 2``."""
    n = len(z)
    periodic = L is not None
    tj, sk = np.nonzero(np.ones((n, n), dtype=bool) if periodic else ~np.eye(n, dtype=bool))
    shifts = np.arange(-y_images, y_images + 1)
    d = (z[tj] - z[sk])[None, :] - 1j * (H or 0.0) * shifts[:, None]
    own = np.broadcast_to((tj == sk)[None, :] & (shifts == 0)[:, None], d.shape)
    keep = np.ones(d.shape, dtype=bool)
    if y_images > 1:
        # a row's modes m >= 1 are below (2 pi R/L) e^{-kappa m (|Im d| - R)}: the rows |j| >= 2 that
        # send less than eps (both j and -j, so their constant modes still cancel) are left out
        kappa = 2 * np.pi / L
        far = np.abs(d.imag) - R
        bound = 4 * np.pi * R / L * np.exp(-kappa * np.minimum(far, far[::-1]))
        keep = (np.abs(shifts) <= 1)[:, None] | (bound >= eps)
    tj, sk = np.tile(tj, len(shifts))[keep.ravel()], np.tile(sk, len(shifts))[keep.ravel()]
    return PairTable(tj, sk, d[keep], own[keep], R, 2 * p + 2, eps, L)


# pair blocks summed separately then in order: the result is the same at any thread count; numba's
# parallel lowering also compiles these loops 2.8x faster than a plain loop at one thread
# (research/multipole/speed)
CHUNKS = 8


@numba.njit(cache=True, parallel=True, fastmath=True)
def _translate(targets, sources, coef, smax, offsets, S, C, fA, hbase, hshift, mf, mh, alpha, gamma):
    """Accumulate, over all pairs ``i`` (target j, source k), the Taylor coefficients::

        alpha[j, m] += (-1)^m sum_n C(n+m-1, m) S_{n+m} fA[k, n]                       (m < mf)
        gamma[j, m] += (-1)^m sum_n C(n+m-1, m) S_{n+m} (hbase[k, n] + coef_i hshift[k, n])  (m < mh)

    (column 0 of the coefficient arrays is unused).  With ``C(n+m-1, m) = (n+m-1)!/(m! (n-1)!)``
    each sum is a Hankel product ``(1/m!) sum_n T_{n+m} c_n/(n-1)!``, ``T_s = (s-1)! S_s``, with
    every factorial scaled as ``k!/G^k`` (the powers of ``G`` cancel in the binomial), ``G`` chosen
    so that ``k!/G^k`` stays within about ``e^{-G}`` and 1 up to the largest order: unscaled,
    ``171!`` overflows, which p = 77 and more reach.  The pairs are cut into ``CHUNKS`` blocks,
    each summed into its own array (in parallel), and the blocks are added in order, so the result
    does not depend on the number of threads.  ``C`` is unused (kept for the callers' signature)."""
    nf = fA.shape[1]
    nh = hbase.shape[1]
    npairs = len(targets)
    size = (npairs + CHUNKS - 1) // CHUNKS
    acc_a = np.zeros((CHUNKS, alpha.shape[0], alpha.shape[1]), dtype=np.complex128)
    acc_g = np.zeros((CHUNKS, gamma.shape[0], gamma.shape[1]), dtype=np.complex128)
    top = (smax.max() if npairs else 1) + max(nf, nh, mf, mh) + 2
    G = max(1.0, top / np.e)  # Stirling: top!/G^top ~ sqrt(2 pi top)
    fact = np.ones(top + 1)
    for s in range(1, top + 1):
        fact[s] = fact[s - 1] * (s / G)
    fs = np.zeros_like(fA)
    for k in range(fA.shape[0]):
        for n in range(1, nf):
            fs[k, n] = fA[k, n] / fact[n - 1]
    for ch in numba.prange(CHUNKS):
        h = np.empty(nh, dtype=np.complex128)
        T = np.empty(top + 1, dtype=np.complex128)
        a_loc = acc_a[ch]
        g_loc = acc_g[ch]
        for i in range(ch * size, min(npairs, (ch + 1) * size)):
            j = targets[i]
            k = sources[i]
            o = offsets[i]
            sm = smax[i]
            c = coef[i]
            for s in range(1, sm + 1):
                T[s] = S[o + s - 1] * fact[s - 1]
            for n in range(1, min(nh, sm + 1)):  # only orders n < sm reach the target
                h[n] = (hbase[k, n] + c * hshift[k, n]) / fact[n - 1]
            for m in range(min(mf, sm)):
                acc = 0.0 + 0.0j
                for n in range(1, min(nf, sm - m + 1)):
                    acc += T[n + m] * fs[k, n]
                a_loc[j, m] += (acc if m % 2 == 0 else -acc) / fact[m]
            for m in range(min(mh, sm)):
                acc = 0.0 + 0.0j
                for n in range(1, min(nh, sm - m + 1)):
                    acc += T[n + m] * h[n]
                g_loc[j, m] += (acc if m % 2 == 0 else -acc) / fact[m]
    for ch in range(CHUNKS):
        alpha += acc_a[ch]
        gamma += acc_g[ch]


@numba.njit(cache=True)
def _own_flux(z, A, B, R, L, H, J, Nq, Z, C, out):
    """``out[k]`` = the flux of disk k's rows (all y-images ``|j| <= J``) through ``x = x_k + L/2``,
    ``0 <= y < H``, by the ``Nq``-point trapezoid rule (``squirm.multipole.biperiodic``).  It lives
    beside ``_lattice_sums``: numba's cache of a caller in another file is not renewed when the
    callee changes."""
    p = A.shape[1] - 1
    nB = B.shape[1]
    smax = max(p + 2, nB)
    buf = np.empty(smax + 2, dtype=np.complex128)
    for k in range(len(z)):
        acc = 0.0
        for q in range(Nq):
            pt = complex(z[k].real + 0.5 * L, (q + 0.5) * H / Nq)
            for j in range(-J, J + 1):
                w = pt - z[k] - 1j * j * H
                _lattice_sums(w, smax, L, R, Z, C, False, buf)
                f = 0.0 + 0.0j
                fp = 0.0 + 0.0j
                for n in range(1, p + 1):
                    f += A[k, n] * buf[n]
                    fp -= n * A[k, n] * buf[n + 1]
                gq = 0.0 + 0.0j
                for n in range(1, nB):
                    an = A[k, n] if n <= p else 0.0
                    gq += (B[k, n] - n * an) * buf[n]
                wv = -f + np.conj(gq) + 2j * w.imag * np.conj(fp / R)
                acc += wv.real
        out[k] = acc * H / Nq
