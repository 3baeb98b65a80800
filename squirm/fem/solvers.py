"""Sparse direct solvers for the symmetric indefinite system, one pattern per run.

* ``pardiso``: MKL PARDISO (through pypardiso's ctypes binding) in symmetric
  indefinite mode (``mtype = -2``) on the upper triangle; the symbolic analysis
  (ordering, phase 11) is done once for the pattern, each step only refactors
  numerically (phase 22) and solves (phase 33).  Weighted matching and scaling
  are on (recommended for saddle-point systems), with two steps of iterative
  refinement, and conditional numerical reproducibility (``iparm[34]``): without
  it two identical runs differ by ~1e-12 in the angular velocities (threaded
  round-off), which would make a resumed run differ from an uninterrupted one.
* ``superlu``: SciPy's SuperLU on the full matrix; the pure-SciPy fallback, used
  automatically when MKL cannot be loaded.  SciPy exposes no reuse of the
  symbolic analysis, so each step factors from scratch.
"""

from __future__ import annotations

import functools
import os

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

BACKENDS = ("auto", "pardiso", "superlu")


def _threads() -> int:
    """MKL's thread count: MKL_NUM_THREADS, else OMP_NUM_THREADS, else the cores."""
    for k in ("MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        v = os.environ.get(k, "")
        if v.isdigit() and int(v) > 0:
            return int(v)
    return max(1, os.cpu_count() or 1)


class _Base:
    name = "base"

    def __init__(self, indptr, indices, n):
        self.indptr, self.indices, self.n = indptr, indices, n
        rows = np.repeat(np.arange(n), np.diff(indptr))
        self.upper = indices >= rows
        self.n_factor = 0

    def factorize(self, data):  # pragma: no cover - interface
        raise NotImplementedError

    def solve(self, b):  # pragma: no cover - interface
        raise NotImplementedError


class SuperLUSolver(_Base):
    name = "superlu"

    def factorize(self, data):
        A = sp.csc_matrix(sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n)))
        self._lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
        self.n_factor += 1

    def solve(self, b):
        return self._lu.solve(b)


class PardisoSolver(_Base):
    name = "pardiso"

    def __init__(self, indptr, indices, n):
        super().__init__(indptr, indices, n)
        from pypardiso.pardiso_wrapper import PyPardisoSolver

        up = self.upper
        rows = np.repeat(np.arange(n), np.diff(indptr))
        counts = np.bincount(rows[up], minlength=n)
        self.u_indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.u_indices = indices[up].astype(np.int32)
        ps = PyPardisoSolver(mtype=-2)
        ps.set_iparm(1, 1)  # user parameters
        ps.set_iparm(2, 3)  # nested dissection (METIS, OpenMP-parallel: 1.3x faster analysis, benchmarks/cut_assembly.py)
        ps.set_iparm(8, 2)  # iterative refinement steps
        ps.set_iparm(10, 8)  # pivot perturbation 1e-8
        ps.set_iparm(11, 1)  # scaling
        ps.set_iparm(13, 1)  # weighted matching
        ps.set_iparm(34, _threads())  # reproducible results (CNR) for this thread count
        ps.set_iparm(35, 0)  # one-based (pypardiso adds 1)
        self._ps = ps
        self._analysed = False

    def _mat(self, data):
        return sp.csr_matrix((data[self.upper], self.u_indices, self.u_indptr), shape=(self.n, self.n))

    def factorize(self, data):
        A = self._mat(data)
        b = np.zeros((self.n, 1))
        if not self._analysed:
            self._ps.set_phase(11)
            self._ps._call_pardiso(A, b)
            self._analysed = True
        self._ps.set_phase(22)
        self._ps._call_pardiso(A, b)
        self._A = A
        self.n_factor += 1

    def solve(self, b):
        self._ps.set_phase(33)
        x = self._ps._call_pardiso(self._A, np.asfortranarray(b.reshape(-1, 1)))
        return x.ravel()

    def __del__(self):
        try:
            self._ps.free_memory(everything=True)
        except Exception:
            pass


@functools.lru_cache(maxsize=1)
def pardiso_available() -> bool:
    try:
        from pypardiso.pardiso_wrapper import PyPardisoSolver

        PyPardisoSolver()
        return True
    except Exception:
        return False


def resolved_solver(name: str) -> str:
    """The backend ``name`` stands for (``auto``: PARDISO when MKL loads, else SuperLU)."""
    if name not in BACKENDS:
        raise ValueError(f"unknown solver {name!r}")
    if name == "auto":
        return "pardiso" if pardiso_available() else "superlu"
    return name


def make_solver(name: str, indptr, indices, n):
    """The solver ``name`` (see ``resolved_solver``)."""
    name = resolved_solver(name)
    return (PardisoSolver if name == "pardiso" else SuperLUSolver)(indptr, indices, n)
