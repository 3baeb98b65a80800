"""A treecode far field: cell multipoles, as pseudo-disks, translated to each target disk.

The disks' centres are sorted into a tree of cells (Barnes & Hut 1986, Nature 324, 446): a cell
with more than ``leaf`` disks is split in two along each side at least ``1/ASPECT`` as long as
the other.  Each cell carries one Goursat-Laurent pair in the same free-space local form as a
disk (``squirm.multipole.series``; Stokes flow by Goursat functions as in Greengard, Kropinski &
Mayo 1996, J. Comput. Phys. 125, 403), about its centre ``c`` at scale ``R``: ``F = sum A_n (R/u)^n``,
``G' = sum B_n (R/u)^n``, ``u = z - c``, ``n = 1 .. P``.

**The pseudo-disk (M2M).**  A source at ``z_s = c + delta`` with series ``f_s``, ``g'_s`` in
``zeta = z - z_s = u - delta`` has ``zeta conj(f_s') = u conj(f_s') + conj(-conj(delta) f_s')``, so::

    w_s = -f_s + u conj(f_s') + conj(g'_s - conj(delta) f_s'),

a pair in the local form about ``c`` whose first series is ``f_s`` and whose second is ``g'_s``
with ``B_n -> B_n + (conj(delta)/R)(n-1) A_{n-1}`` (as ``f_s' = -(1/R) sum_n (n-1) A_{n-1} t^n``).
Both are re-expanded about ``c`` by (the Laplace M2M of Greengard & Rokhlin 1987, J. Comput.
Phys. 73, 325)::

    (R/(u - delta))^n = sum_{q>=0} C(n+q-1, q) (delta/R)^q (R/u)^(n+q)        (|u| > |delta|),

so ``M_m = sum_{n<=m} C(m-1, m-n) (delta/R)^(m-n) c_n``.  The first ``P`` orders of a cell are
exact (order m takes only orders n <= m), from disks to leaves and again from children to
parents.  A pseudo-disk's x-periodic row is the image sum of its
free-space field, so the periodic pair formula (``squirm.multipole.translate``) applies to it
unchanged, and ``translate._translate`` sends it to a target disk like any source.

**The MAC.**  A cell of radius ``rho_c`` (its disks' centres within ``rho_c - R`` of ``c``) is
one source for target disk j (radius ``R``) at the minimum-image distance ``dist`` (each y-image
row ``i m H`` of the biperiodic box a separate source) when::

    (rho_c + R) / dist < theta,         and, x-periodic, (rho_c + R) / (L - |Re d|) < theta,

the second condition for the next x-image.  Else the cell is opened; an opened leaf's disks are
direct pairs (``translate.PairTable``).  The terms of order ``s`` a cell sends fall like
``((rho_c + R)/dist)^s`` times its disks' coefficients (the M2M's binomial sums are
``(1 - |delta|/|u|)^(-n)``, the translation's the same with the target's radius), so each
interaction keeps the orders with ``((rho_c + R)/dist)^s >= eps``, at most
``P = ceil(ln eps / ln theta)`` (``cell_order``): what is dropped is of order ``eps`` times the
coefficient scale, as for the direct pairs.  With ``theta = 0`` every cell is opened and the sums
are the direct ones.  Memory and set-up are O(N log N), an interaction list per target.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .translate import PairTable, binomials

THETA = 0.6  # the MAC's opening ratio (research/multipole/tree)
LEAF = 8  # at most this many disks in a leaf (research/multipole/tree)
ASPECT = 1.5  # a cell is split along a side at least 1/ASPECT as long as the other
P_CELL_MAX = 64  # cell orders are capped here (reached at eps 6e-15 with theta 0.6)


def cell_order(eps: float, theta: float) -> tuple[int, float]:
    """``(P, theta')``: the orders of a cell's series, ``theta^P < eps``, and the opening ratio
    used, ``theta`` or, where ``P`` would pass ``P_CELL_MAX``, the smaller ``eps^(1/P_CELL_MAX)``."""
    if theta <= 0:
        return 2, 0.0
    P = math.ceil(math.log(eps) / math.log(theta))
    if P > P_CELL_MAX:
        return P_CELL_MAX, eps ** (1 / P_CELL_MAX)
    return max(P, 2), theta


@numba.njit(cache=True)
def _m2m(src, dst, delta, R, A, B, C, outA, outB):
    """For each relation ``r``, add to cell ``dst[r]`` the series of source ``src[r]`` (``A``, ``B``)
    re-expanded about a centre ``delta[r]`` away from it (module docstring); ``outA``, ``outB``
    (n_cells, P+1).  Relations are applied in order, so a cell may be a source after its children."""
    P = outA.shape[1] - 1
    nA = A.shape[1]
    nB = B.shape[1]
    b = np.empty(P + 1, dtype=np.complex128)
    pw = np.empty(P + 1, dtype=np.complex128)
    for r in range(len(src)):
        s = src[r]
        t = dst[r]
        q = delta[r] / R
        cq = np.conj(delta[r]) / R
        for n in range(P + 1):
            b[n] = (B[s, n] if n < nB else 0.0) + (cq * (n - 1) * A[s, n - 1] if n >= 2 and n - 1 < nA else 0.0)
        pw[0] = 1.0
        for i in range(1, P + 1):
            pw[i] = pw[i - 1] * q
        for m in range(1, P + 1):
            accA = 0.0 + 0.0j
            for n in range(1, min(m, nA - 1) + 1):
                accA += C[m - 1, m - n] * pw[m - n] * A[s, n]
            accB = 0.0 + 0.0j
            for n in range(1, m + 1):
                accB += C[m - 1, m - n] * pw[m - n] * b[n]
            outA[t, m] += accA
            outB[t, m] += accB


class Tree:
    """The cells of disks ``z`` (radius ``R``), their interaction lists and tables.

    ``L`` the x-period (None: free space; centres in ``0 <= x < L``), ``H`` and ``y_images = J``
    the biperiodic box's rows ``i m H``, ``|m| <= J``; ``p`` the disks' terms (direct pairs keep
    orders up to ``2p + 2``), ``eps`` the translations' cut, ``theta`` and ``leaf`` the MAC and
    the leaf size.  ``near`` holds the direct pairs and ``far`` the cell-to-disk interactions."""

    def __init__(self, z, R: float, p: int, eps: float, L: float | None = None, H: float | None = None,
                 y_images: int = 0, theta: float = THETA, leaf: int = LEAF):
        self.z = np.asarray(z, dtype=complex).ravel()
        if L is not None:  # the cells tile 0 <= x < L; a pair's sums are periodic in x
            self.z = np.mod(self.z.real, L) + 1j * self.z.imag
        self.R, self.L, self.periodic = float(R), L, L is not None
        self.P, self.theta = cell_order(eps, float(theta))
        self._build(max(int(leaf), 1))
        Hs = H or 0.0
        tn, sn, shn, tf, cf, shf = self._interactions(y_images, Hs)
        d_near = self.z[tn] - self.z[sn] - 1j * Hs * shn
        own = (tn == sn) & (shn == 0)
        if not self.periodic:  # a disk does not act on itself in free space
            keep = ~own
            tn, sn, d_near, own = tn[keep], sn[keep], d_near[keep], own[keep]
        self.near = PairTable(tn, sn, d_near, own, R, 2 * p + 2, eps, L)
        d_far = self.z[tf] - self.centre[cf] - 1j * Hs * shf
        self.far = PairTable(tf, cf, d_far, np.zeros(len(tf), bool), R, self.P, eps, L, reach=self.rho[cf] + R)
        self._C = binomials(self.P + 1)

    # -- the cells
    def _build(self, leaf: int):
        z, R = self.z, self.R
        x, y = z.real, z.imag
        n = len(z)
        if self.periodic:
            box0 = (0.0, float(self.L), float(y.min(initial=0.0)), float(y.max(initial=0.0)))
        else:
            box0 = (float(x.min(initial=0.0)), float(x.max(initial=0.0)), float(y.min(initial=0.0)),
                    float(y.max(initial=0.0)))
        perm = np.arange(n)
        lo, hi, boxes, depth, parent = [0], [n], [box0], [0], [-1]
        children: list[list[int]] = [[]]
        i = 0
        while i < len(lo):
            a, b = lo[i], hi[i]
            if b - a > leaf:
                x0, x1, y0, y1 = boxes[i]
                w, h = x1 - x0, y1 - y0
                sx, sy = w >= h / ASPECT, h >= w / ASPECT
                if w == 0 and h == 0:  # coincident centres cannot be split
                    sx = sy = False
                idx = perm[a:b]
                qx = (x[idx] >= 0.5 * (x0 + x1)).astype(int) if sx else np.zeros(b - a, int)
                qy = (y[idx] >= 0.5 * (y0 + y1)).astype(int) if sy else np.zeros(b - a, int)
                key = 2 * qy + qx
                order = np.argsort(key, kind="stable")
                perm[a:b] = idx[order]
                key = key[order]
                for k in range(4):
                    m = np.nonzero(key == k)[0]
                    if not (sx or sy) or len(m) == 0:
                        continue
                    hx = ((x0, 0.5 * (x0 + x1)), (0.5 * (x0 + x1), x1))[k % 2] if sx else (x0, x1)
                    hy = ((y0, 0.5 * (y0 + y1)), (0.5 * (y0 + y1), y1))[k // 2] if sy else (y0, y1)
                    children[i].append(len(lo))
                    lo.append(a + int(m[0]))
                    hi.append(a + int(m[-1]) + 1)
                    boxes.append((*hx, *hy))
                    depth.append(depth[i] + 1)
                    parent.append(i)
                    children.append([])
            i += 1
        nc = len(lo)
        self.perm, self.lo, self.hi = perm, np.array(lo), np.array(hi)
        self.depth, self.parent = np.array(depth), np.array(parent)
        self.nchild = np.array([len(c) for c in children])
        self.child_start = np.concatenate([[0], np.cumsum(self.nchild)[:-1]]).astype(np.int64)
        self.child_list = np.array([c for cs in children for c in cs], dtype=np.int64)
        self.centre = np.zeros(nc, dtype=complex)
        self.rho = np.zeros(nc)
        for c in range(nc):
            zc = z[perm[lo[c]:hi[c]]]
            if len(zc):
                self.centre[c] = 0.5 * (zc.real.min() + zc.real.max()) + 0.5j * (zc.imag.min() + zc.imag.max())
                self.rho[c] = np.abs(zc - self.centre[c]).max() + R
        # the upward pass: disks into their leaves, then children into parents, deepest first
        leaves = np.nonzero(self.nchild == 0)[0]
        cnt = self.hi[leaves] - self.lo[leaves]
        self._leaf_cell = np.repeat(leaves, cnt).astype(np.int64)
        self._leaf_disk = perm[np.concatenate([np.arange(self.lo[c], self.hi[c]) for c in leaves])
                               if len(leaves) else np.zeros(0, int)].astype(np.int64)
        self._leaf_delta = z[self._leaf_disk] - self.centre[self._leaf_cell]
        kids = np.nonzero(self.parent >= 0)[0]
        kids = kids[np.argsort(-self.depth[kids], kind="stable")]
        self._up_src, self._up_dst = kids.astype(np.int64), self.parent[kids].astype(np.int64)
        self._up_delta = self.centre[kids] - self.centre[self._up_dst]

    # -- the interaction lists, level by level for all targets at once
    def _interactions(self, J: int, H: float):
        n, z, R, th, L = len(self.z), self.z, self.R, self.theta, self.L
        shifts = np.arange(-J, J + 1)
        T = np.repeat(np.arange(n), len(shifts))
        S = np.tile(shifts, n)
        Cc = np.zeros(len(T), dtype=np.int64)
        near, far = [], []
        while len(T):
            d = z[T] - self.centre[Cc] - 1j * H * S
            if self.periodic:
                d = d - L * np.round(d.real / L)
            reach = self.rho[Cc] + R
            ok = reach < th * np.abs(d)
            if self.periodic:
                ok &= reach < th * (L - np.abs(d.real))
            far.append((T[ok], Cc[ok], S[ok]))
            T, Cc, S = T[~ok], Cc[~ok], S[~ok]
            leaf = self.nchild[Cc] == 0
            # opened leaves: their disks are direct pairs
            tl, cl, sl = T[leaf], Cc[leaf], S[leaf]
            cnt = self.hi[cl] - self.lo[cl]
            start = np.repeat(self.lo[cl] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
            near.append((np.repeat(tl, cnt), self.perm[start + np.arange(cnt.sum())], np.repeat(sl, cnt)))
            # opened cells: their children
            T, Cc, S = T[~leaf], Cc[~leaf], S[~leaf]
            cnt = self.nchild[Cc]
            start = np.repeat(self.child_start[Cc] - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
            T, S = np.repeat(T, cnt), np.repeat(S, cnt)
            Cc = self.child_list[start + np.arange(cnt.sum())]
        cat = [np.concatenate([a[i] for a in near]) for i in range(3)] + \
              [np.concatenate([a[i] for a in far]) for i in range(3)]
        return tuple(c.astype(np.int64) for c in cat)

    @property
    def nbytes(self) -> int:
        """The tables' memory."""
        return self.near.nbytes + self.far.nbytes

    def multipoles(self, A: np.ndarray, B: np.ndarray):
        """The cells' pseudo-disk series ``(A_c, B_c)`` (n_cells, P+1) of the disks' series ``A``, ``B``."""
        nc = len(self.centre)
        cA = np.zeros((nc, self.P + 1), dtype=complex)
        cB = np.zeros((nc, self.P + 1), dtype=complex)
        _m2m(self._leaf_disk, self._leaf_cell, self._leaf_delta, self.R, np.ascontiguousarray(A),
             np.ascontiguousarray(B), self._C, cA, cB)
        _m2m(self._up_src, self._up_dst, self._up_delta, self.R, cA, cB, self._C, cA, cB)
        return cA, cB

    def accumulate(self, A: np.ndarray, B: np.ndarray, mf: int, mh: int, alpha: np.ndarray, gamma: np.ndarray):
        """Add the Taylor coefficients the disks' series ``A``, ``B`` send to every disk (the direct
        pairs and the cells), as ``translate.PairTable.accumulate``."""
        self.near.accumulate(A, B, mf, mh, alpha, gamma)
        if len(self.far.targets):
            cA, cB = self.multipoles(A, B)
            self.far.accumulate(cA, cB, mf, mh, alpha, gamma)
