"""The tree's opening ratio theta and leaf size, measured on the rheometer-like channel (JSON lines).

The configuration of ``benchmarks/multipole_scaling.py`` (the 30 % rheometer's channel made larger
at its density and aspect, the square of side ``sqrt(N/450)``).  For each (theta, leaf):
the set-up time of the tree, the time of the disks' interactions alone (``accumulate``, the far
field the tree replaces) and of one application of the system's operator (``apply_T``: with the
walls' correction, which the tree leaves as it is), the tables' memory, and the operator's error
against the every-pair sums at the same cut (``error``) and at the cut 1e-16 (``error_exact``),
relative to the largest entry of the result; ``work`` is the sum of the interactions' squared
orders, the kernel's operation count up to a constant.  The direct rows first.  One thread.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python research/multipole/tree/tune.py --n 2000 --tol 1e-6
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from squirm.multipole.method import MultipoleMethod
from squirm.multipole.solve import EXTRA_ORDERS, System
from squirm.multipole.tree import Tree

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
from multipole_scaling import R, channel  # noqa: E402


def best(f, repeat=3):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--thetas", default="0.3,0.4,0.5,0.6,0.7")
    ap.add_argument("--leaves", default="8,16,32,64")
    a = ap.parse_args()
    box, P = channel(a.n)
    m = MultipoleMethod(box, tol=a.tol)
    p = m.modes(P)
    z = P.x[:, 0] + 1j * P.x[:, 1]
    t0 = time.perf_counter()
    sysm = System(z, P.theta, P.alpha, P.beta, R, p, L=box.Lx, channel=(box.Ly, box.wall_speed), eps=m.eps,
                  order_extra=EXTRA_ORDERS, far_field="direct")
    setup = time.perf_counter() - t0
    x = sysm.apply_T(np.zeros(2 * a.n * (2 * p + 1)), True)  # the one-body coefficients: a realistic x
    A, B = sysm.unpack(x)
    mf, mh = p + 3, p + 1

    def interactions():
        al, ga = np.zeros((a.n, mf), complex), np.zeros((a.n, mh), complex)
        sysm.pairs.accumulate(A, B, mf, mh, al, ga)

    t_dir, y_dir = best(lambda: sysm.apply_T(x, False))
    ti_dir, _ = best(interactions)
    direct_pairs = sysm.pairs
    exact = System(z, P.theta, P.alpha, P.beta, R, p, L=box.Lx, channel=(box.Ly, box.wall_speed), eps=1e-16,
                   order_extra=EXTRA_ORDERS, far_field="direct").apply_T(x, False)
    print(json.dumps({"row": "direct", "n": a.n, "tol": a.tol, "eps": m.eps, "p": p, "setup_s": setup,
                      "interactions_s": ti_dir, "apply_s": t_dir, "table_MB": direct_pairs.nbytes / 2**20,
                      "work": float((direct_pairs.smax.astype(float) ** 2).sum()),
                      "error_exact": float(np.abs(y_dir - exact).max() / np.abs(exact).max())}), flush=True)
    for leaf in map(int, a.leaves.split(",")):
        for th in map(float, a.thetas.split(",")):
            t0 = time.perf_counter()
            sysm.pairs = Tree(z, R, p + EXTRA_ORDERS, m.eps, box.Lx, theta=th, leaf=leaf)
            tset = time.perf_counter() - t0
            t, y = best(lambda: sysm.apply_T(x, False))
            ti, _ = best(interactions)
            tr = sysm.pairs
            print(json.dumps({"row": "tree", "n": a.n, "tol": a.tol, "p": p, "theta": th, "leaf": leaf, "P": tr.P,
                              "setup_s": tset, "interactions_s": ti, "interactions_over_direct": ti / ti_dir,
                              "apply_s": t,
                              "apply_over_direct": t / t_dir,
                              "table_MB": tr.nbytes / 2**20,
                              "work": float(sum((t.smax.astype(float) ** 2).sum() for t in (tr.near, tr.far))),
                              "far": len(tr.far.targets), "near": len(tr.near.targets),
                              "error": float(np.abs(y - y_dir).max() / np.abs(y_dir).max()),
                              "error_exact": float(np.abs(y - exact).max() / np.abs(exact).max())}), flush=True)


if __name__ == "__main__":
    main()
