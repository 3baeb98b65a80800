"""Two flat no-slip walls ``y = 0`` and ``y = H`` moving at ``S_b``, ``S_t`` along x, x-periodic
with period ``L``: a Fourier strip correction, and ``eta_app`` from one coefficient per disk.

**The disks on a wall.**  Below every disk (``Im w < 0``) and above it (``Im w > 0``)::

    P_1(w) = +-(i pi/L) (1 + 2 sum_{m>=1} e^{-+i kappa m w}),   kappa = 2 pi / L,
    P_s(w) = +-(2 pi i/L) sum_{m>=1} (+-i kappa m)^(s-1)/(s-1)! e^{-+i kappa m w}   (s >= 2),

so each disk's periodised field (``squirm.multipole.series``) has closed-form x-Fourier
coefficients on each wall, ``~ e^{-kappa m gap}``.  Mode 0 is the mean velocity a row of disks
jumps by: ``U_-- = 2 pi sum Im a_1 / L`` below all disks and ``U_+ = -U_-`` above.

**The correction** ``w_c = -f_c + 2 i y conj(f_c') + conj(h_c)`` (x-periodic: ``z conj(f') =
conj(z f') + 2 i y conj(f')``) with ``f_c = sum_{q != 0} c_q e^{iqz}``, ``h_c = sum_{q != 0} d_q e^{iqz}``,
``q = kappa m``.  Its mode ``e^{iqx}`` is ``-c_q e^{-qy} + (conj(d_{-q}) - 2 q y conj(c_{-q})) e^{qy}``;
the modes ``q`` and ``-q`` share four unknowns (``c_q, conj(c_{-q}), conj(d_{-q}), d_q``),
fixed by the wall data of both modes on both walls: one 4x4 solve per ``m``, with the growing
exponentials scaled by ``e^{-qH}`` so nothing overflows.
Mode 0 is ``U_0 + G y`` (no pressure gradient is imposed; the mean ``v`` of the disks is zero on
both walls).  ``w_c`` is fed back exactly as Taylor coefficients at each centre (``zeta = z - z_j``)::

    F = f_c(z_j + zeta),    H = h_c - zeta f_c' - 2 i y_j f_c'    (+ the local form of U_0 + G y).

**eta_app.**  Above and below all disks the x-mean stress of the periodised disks is zero
(their mode 0 is a constant velocity), and the modes ``m != 0`` of ``w_c`` have zero mean, so the
mean wall stress is ``mu G`` on both plates, ``G H = S_t - S_b - (U_+ - U_-)``; with
``gamma = (S_t - S_b)/H``::

    eta_app = G / gamma = 1 + 4 pi sum_i Im a1_i / (gamma L H)         (mu = 1, a1 = R A_1).

For a passive disk in unbounded simple shear ``a_1 = i gamma R^2 / 2``: ``eta_app - 1 = 2 phi``,
the 2D Einstein coefficient.  The strip construction is the flat-wall special case of the periodic
channel of Marple, Barnett, Gillman & Veerapaneni (2016, SIAM J. Sci. Comput. 38, B740), with the
Fourier solution written for Goursat functions.
"""

from __future__ import annotations

import math

import numba
import numpy as np


def wall_modes(R: float, L: float, y_min: float, order: int, eps: float = 1e-17, cap: int = 40000) -> int:
    """Number of Fourier modes ``M`` past which every wall term ``e^{-kappa m y} (kappa m R)^n / n!``
    (``n <= order``, ``y >= y_min``, the nearest centre's height) is below ``eps``."""
    kappa = 2 * math.pi / L
    n = np.arange(order + 1)
    lf = np.array([math.lgamma(k + 1) for k in n])
    for start in range(1, cap, 2048):  # blocks of modes, the first that is below wins
        m = np.arange(start, min(start + 2048, cap))
        worst = (n[None, :] * np.log(kappa * m * R)[:, None] - lf).max(axis=1) - kappa * m * y_min
        below = np.nonzero(worst < math.log(eps))[0]
        if len(below):
            return int(m[below[0]])
    return cap


@numba.njit(cache=True)
def _disk_wall_coeffs(z, R, L, H, M, C, top, eps, out):
    """Wall sums over the disks k, for m = 1..M, of ``c_k(m) = sum_n C[., k, n] (s kappa m R)^(n-1)/(n-1)!
    e^{-kappa m gap_k} e^{i s kappa m x_k}`` with ``s = +1`` on the bottom (``gap = y_k``) and ``-1``
    on the top (``gap = H - y_k``): ``out[0] = sum c(C[0])``, ``out[1] = sum conj(c(C[1]))``,
    ``out[2] = sum gap_k conj(c(C[2]))``."""
    kappa = 2.0 * np.pi / L
    nC = C.shape[2]
    for k in range(len(z)):
        xk = z[k].real
        yk = z[k].imag
        gap = H - yk if top else yk
        sgn = -1.0 if top else 1.0
        for m in range(1, M + 1):
            x = kappa * m * R
            if -kappa * m * (gap - R) < math.log(eps):
                break
            base = math.exp(-kappa * m * gap)
            term = base * complex(math.cos(sgn * kappa * m * xk), math.sin(sgn * kappa * m * xk))
            step = 1j * sgn * x
            a0 = 0.0 + 0.0j
            a1 = 0.0 + 0.0j
            a2 = 0.0 + 0.0j
            for n in range(1, nC):
                a0 += C[0, k, n] * term
                a1 += C[1, k, n] * term
                a2 += C[2, k, n] * term
                term *= step / n
            out[0, m] += a0
            out[1, m] += np.conj(a1)
            out[2, m] += gap * np.conj(a2)


@numba.njit(cache=True)
def _taylor_of_modes(z, R, L, H, M, X1, Y2, X4, Y3, mf, eps, alpha, delta):
    """Taylor coefficients (in ``zeta/R``) at each centre of ``f_c`` (alpha) and ``h_c`` (delta)."""
    kappa = 2.0 * np.pi / L
    for j in range(len(z)):
        xj = z[j].real
        yj = z[j].imag
        for m in range(1, M + 1):
            q = kappa * m
            x = q * R
            lo = -q * (yj - R) < math.log(eps)  # e^{iqz}: e^{-q y_j}
            hi = -q * (H - yj - R) < math.log(eps)  # e^{-iqz} scaled: e^{-q (H - y_j)}
            if lo and hi:  # both only grow with m
                break
            if not lo:
                t = math.exp(-q * yj) * complex(math.cos(q * xj), math.sin(q * xj))
                for mm in range(mf):
                    alpha[j, mm] += X1[m] * t
                    delta[j, mm] += X4[m] * t
                    t *= 1j * x / (mm + 1)
            if not hi:
                t = math.exp(-q * (H - yj)) * complex(math.cos(q * xj), -math.sin(q * xj))
                for mm in range(mf):
                    alpha[j, mm] += np.conj(Y2[m]) * t
                    delta[j, mm] += np.conj(Y3[m]) * t
                    t *= -1j * x / (mm + 1)


class Channel:
    """The walls of an x-periodic channel ``0 < y < H`` of period ``L`` moving at ``(S_b, S_t)``."""

    def __init__(self, L: float, H: float, wall_speed: tuple[float, float], R: float, z: np.ndarray, p: int,
                 eps: float = 1e-17):
        self.L, self.H, self.R = float(L), float(H), float(R)
        self.Sb, self.St = (float(s) for s in wall_speed)
        self.z = np.asarray(z, dtype=complex)
        self.p = p
        y = self.z.imag
        y_min = min(y.min(), (self.H - y).min()) if len(y) else self.H / 2  # nearest centre to a wall
        self.eps = eps
        self.M = wall_modes(self.R, self.L, y_min, 2 * p + 4, eps)
        q = 2 * math.pi / self.L * np.arange(self.M + 1)
        E = np.exp(-q * self.H)
        qH = q * self.H
        # unknowns (X1, Y2, Y3, X4), rows: mode q at y = 0, y = H; conj mode -q at y = 0, y = H
        K = np.zeros((self.M + 1, 4, 4), dtype=complex)
        K[:, 0, 0], K[:, 0, 2] = -1, E
        K[:, 1, 0], K[:, 1, 1], K[:, 1, 2] = -E, -2 * qH, 1
        K[:, 2, 1], K[:, 2, 3] = -E, 1
        K[:, 3, 0], K[:, 3, 1], K[:, 3, 3] = 2 * qH * E, -1, E
        K[0] = np.eye(4)
        self.Kinv = np.linalg.inv(K)

    def wall_data(self, A: np.ndarray, B: np.ndarray):
        """The disks' velocity modes on the walls: ``(Wb, Wt)``, each (2M+1,), index ``M + m`` for
        the coefficient of ``e^{i kappa m x}``."""
        R, L, H, M = self.R, self.L, self.H, self.M
        p = A.shape[1] - 1
        n = len(self.z)
        nn = np.arange(B.shape[1])
        Af = np.zeros((n, B.shape[1]), dtype=complex)
        Af[:, : p + 1] = A
        Bq = B - nn * Af  # scaled coefficients of G_per + Q_per
        Ad = np.zeros_like(Af)  # of F_per': -n A_n / R on P_{n+1}
        Ad[:, 2: p + 2] = -np.arange(1, p + 1) * A[:, 1:] / R
        pref = 2j * math.pi * R / L
        Cs = np.ascontiguousarray(np.stack([Af, Bq, Ad]))
        m = np.arange(1, M + 1)
        Wb = np.zeros(2 * M + 1, dtype=complex)
        Wt = np.zeros(2 * M + 1, dtype=complex)
        # bottom: the row's coefficient of e^{-i kappa m x} is pref * c; -F_per, conj(G+Q), -2i y_k conj(F_per')
        out = np.zeros((3, M + 1), dtype=complex)
        _disk_wall_coeffs(self.z, R, L, H, M, Cs, False, self.eps, out)
        Wb[M - m] = -pref * out[0, 1:]
        Wb[M + m] = np.conj(pref) * (out[1, 1:] - 2j * out[2, 1:])
        Wb[M] = (2 * math.pi * R / L) * A[:, 1].imag.sum()
        # top: the coefficient of e^{+i kappa m x} is -pref * c; +2i (H - y_k) conj(F_per')
        out[:] = 0
        _disk_wall_coeffs(self.z, R, L, H, M, Cs, True, self.eps, out)
        Wt[M + m] = pref * out[0, 1:]
        Wt[M - m] = -np.conj(pref) * (out[1, 1:] + 2j * out[2, 1:])
        Wt[M] = -(2 * math.pi * R / L) * A[:, 1].imag.sum()
        return Wb, Wt

    def correction(self, A, B, mf: int, mh: int, affine: bool = True):
        """Taylor coefficients ``(alpha, beta)`` at every centre of the correction ``w_c`` that makes
        the total velocity the wall speeds on both walls (``affine=False``: the disks' part only),
        and the mode-0 slope ``G``."""
        M, R, H = self.M, self.R, self.H
        n = len(self.z)
        Wb, Wt = self.wall_data(A, B) if A is not None else (np.zeros(2 * M + 1, complex),) * 2
        Tb, Tt = -Wb, -Wt
        if affine:
            Tb[M] += self.Sb
            Tt[M] += self.St
        m = np.arange(1, M + 1)
        rhs = np.stack([Tb[M + m], Tt[M + m], np.conj(Tb[M - m]), np.conj(Tt[M - m])], axis=-1)
        X = np.zeros((M + 1, 4), dtype=complex)
        X[1:] = np.einsum("mij,mj->mi", self.Kinv[1:], rhs)
        mfe = max(mf, mh + 1) + 1
        al = np.zeros((n, mfe), dtype=complex)
        de = np.zeros((n, mfe), dtype=complex)
        _taylor_of_modes(self.z, R, self.L, H, M, X[:, 0].copy(), X[:, 1].copy(), X[:, 3].copy(),
                         X[:, 2].copy(), mfe, self.eps, al, de)
        mm = np.arange(mfe)
        beta = de.copy()
        beta -= mm * al
        beta[:, : mfe - 1] -= 2j * self.z.imag[:, None] * (mm[1:] * al[:, 1:]) / R
        # mode 0: U_0 + G y (the imaginary parts of the targets vanish: the mean v is 0)
        U0 = Tb[M].real
        G = (Tt[M].real - U0) / H
        al[:, 0] += -(U0 + G * self.z.imag)
        al[:, 1] += 1j * G * R / 4
        beta[:, 1] += -1j * G * R / 2
        return al[:, :mf], beta[:, :mh], G

    def evaluate(self, points, A, B):
        """``w_c`` at points (complex) inside the strip, for checks and field plots."""
        M, H = self.M, self.H
        Wb, Wt = self.wall_data(A, B)
        Tb, Tt = -Wb, -Wt
        Tb[M] += self.Sb
        Tt[M] += self.St
        m = np.arange(1, M + 1)
        rhs = np.stack([Tb[M + m], Tt[M + m], np.conj(Tb[M - m]), np.conj(Tt[M - m])], axis=-1)
        X = np.einsum("mij,mj->mi", self.Kinv[1:], rhs)
        X1, Y2, Y3, X4 = X.T
        q = 2 * math.pi / self.L * m
        pts = np.asarray(points, dtype=complex).ravel()
        x, y = pts.real[:, None], pts.imag[:, None]
        ex = np.exp(1j * q * x)
        em, ep = np.exp(-q * y), np.exp(q * (y - H))
        wq = ((-X1 * em + (Y3 - 2 * q * y * Y2) * ep) * ex).sum(1)
        wmq = np.conj(-Y2 * ep + (X4 + 2 * q * y * X1) * em) * np.conj(ex)
        U0 = Tb[M].real
        G = (Tt[M].real - U0) / H
        return wq + wmq.sum(1) + U0 + G * pts.imag
