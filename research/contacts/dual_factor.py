"""The Newton step's matrix in primal form, ``I + rho G_A^T G_A`` (what ``project_newton``
factorises), against its dual form ``G_A G_A^T + I / rho`` (``(I + rho G^T G)^{-1} = I - G^T
(I / rho + G G^T)^{-1} G``), both by QDLDL with its AMD order, ``A`` the active gaps of the
solution, rho = 1e4: the unknowns, the entries of ``L``, the factorisation's flops (``sum_j c_j^2``,
``c_j`` the column counts of ``L``), and the fastest of three numeric refactorisations, solves and
fresh factorisations.  The QPs: the 300-disk table's fourth step at dt 0.5, and step 5 of the
scaling's lattice at 60 % for 2,000 and 10,000 disks (``benchmarks/contacts.py``).

Usage: ``OMP_NUM_THREADS=1 python research/contacts/dual_factor.py`` (one JSON line per QP and form).
"""

import json
import sys
import timeit
from pathlib import Path

import numpy as np
import qdldl
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import H_OVER_R, sequence  # noqa: E402

from squirm.contact import near_gaps, project_newton  # noqa: E402
from squirm.geometry import Box  # noqa: E402


def qps():
    R, h, dt = 0.0195, np.sqrt(2) / 350, 0.5
    x, v = sequence(300, R, h, dt, 4)[3]
    yield "table dt 0.5", 300, v.ravel(), near_gaps(Box(), x, R, v, dt, h)
    for n in (2000, 10000):
        R = np.sqrt(0.6 / (np.pi * n))
        h, dt = H_OVER_R * R, 0.02 * R / 0.0195
        x, v = sequence(n, R, h, dt, 6, "lattice")[5]
        yield "lattice 60 %", n, v.ravel(), near_gaps(Box(), x, R, v, dt, h)


def best(f, number):
    return min(timeit.repeat(f, number=number, repeat=3)) / number


def main(rho: float = 1e4):
    for case, n, Vs, gaps in qps():
        V, lam, _ = project_newton(Vs, gaps)
        A = np.flatnonzero(lam > 0)
        GA = gaps.G.tocsr()[A]
        forms = {"primal": sp.identity(GA.shape[1]) + rho * (GA.T @ GA),
                 "dual": GA @ GA.T + sp.identity(len(A)) / rho}
        for form, M in forms.items():
            U = sp.triu(M).tocsc()
            s = qdldl.Solver(U, upper=True)
            c = np.diff(s.factors()[0].indptr) + 1.0
            b = np.ones(U.shape[0])
            print(json.dumps({"case": case, "n": n, "active": len(A), "form": form, "unknowns": U.shape[0],
                              "nnz_L": int(c.sum() - len(c)), "flops": float(c @ c),
                              "refactor_s": best(lambda: s.update(U, upper=True), 3),
                              "solve_s": best(lambda: s.solve(b), 5),
                              "fresh_s": best(lambda: qdldl.Solver(U, upper=True), 1)}), flush=True)


if __name__ == "__main__":
    main()
