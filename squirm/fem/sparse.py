"""Compiled sparse bookkeeping of one step's system (numba): one pass over the entries.

SciPy's general tools (COO -> CSR, ``A + B``, masks over every entry, ``eliminate_zeros``,
the upper triangle) each walk all ~3e7 entries of the rheometer's matrix and allocate as
much again; at grid 350 with 450 disks they were 4-6 s of the 13 s assembly
(``benchmarks/step.py``).  These kernels do the same arithmetic in place or in one merge.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp


@numba.njit(cache=True)
def _scatter_add(out, idx, vals):  # pragma: no cover - compiled
    for k in range(idx.size):
        out[idx[k]] += vals[k]


def scatter_add(out: np.ndarray, idx: np.ndarray, vals: np.ndarray) -> np.ndarray:
    """``out[idx[k]] += vals[k]`` for every k (repeated indices summed), in place."""
    _scatter_add(out, np.ascontiguousarray(idx).ravel(), np.ascontiguousarray(vals, dtype=np.float64).ravel())
    return out


@numba.njit(cache=True)
def _merge_upper(n, na, a_ptr, a_idx, a_val, e_ptr, e_idx, e_val, keep, count_only, u_ptr, u_idx, u_val):  # pragma: no cover
    for r in range(n):
        if count_only:
            pos = 0
        else:
            pos = u_ptr[r]
        if not keep[r]:
            if not count_only:
                u_idx[pos] = r
                u_val[pos] = 1.0
            else:
                u_ptr[r + 1] = 1
            continue
        i, i1 = (a_ptr[r], a_ptr[r + 1]) if r < na else (0, 0)
        j, j1 = e_ptr[r], e_ptr[r + 1]
        while i < i1 or j < j1:
            if j >= j1 or (i < i1 and a_idx[i] < e_idx[j]):
                col, v = a_idx[i], a_val[i]
                i += 1
            elif i >= i1 or e_idx[j] < a_idx[i]:
                col, v = e_idx[j], e_val[j]
                j += 1
            else:
                col, v = a_idx[i], a_val[i] + e_val[j]
                i += 1
                j += 1
            if col >= r and keep[col]:
                if not count_only:
                    u_idx[pos] = col
                    u_val[pos] = v
                pos += 1
        if count_only:
            u_ptr[r + 1] = pos


def merge_upper(n: int, a: sp.csr_matrix, e: sp.csr_matrix, keep: np.ndarray) -> sp.csr_matrix:
    """The upper triangle of ``a + e`` (``a``: the leading rows, sorted indices; ``e``: n x n,
    sorted, no duplicates) with every row and column ``i`` where ``keep[i]`` is False replaced
    by the identity: the constrained system as PARDISO's symmetric mode reads it."""
    u_ptr = np.zeros(n + 1, dtype=np.int64)
    z = np.zeros(0, dtype=np.int32)
    args = (n, a.shape[0], a.indptr.astype(np.int64), a.indices.astype(np.int32), a.data,
            e.indptr.astype(np.int64), e.indices.astype(np.int32), e.data, keep)
    _merge_upper(*args, True, u_ptr, z, np.zeros(0))
    np.cumsum(u_ptr, out=u_ptr)
    u_idx = np.empty(u_ptr[-1], dtype=np.int32)
    u_val = np.empty(u_ptr[-1])
    _merge_upper(*args, False, u_ptr, u_idx, u_val)
    return sp.csr_matrix((u_val, u_idx, u_ptr.astype(np.int32)), shape=(n, n))


def symmetric_matvec(U: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """``A x`` for the symmetric ``A`` whose upper triangle is ``U``."""
    return U @ x + U.T @ x - U.diagonal() * x
