"""Where one application of the operator goes, with the tree, as N grows (JSON lines).

The configuration of ``benchmarks/multipole_scaling.py``; for each N at ``--tol``: the best of 3
times of the direct pairs of the opened leaves (``near``), the cells' multipoles (``m2m``), the
cell-to-disk translations (``far``), the walls' Fourier correction (``walls``) and the whole
``apply_T``, on the one-body coefficients.  One thread.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python research/multipole/tree/profile.py --n 1000,2000,4000,8000
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from squirm.multipole.method import MultipoleMethod
from squirm.multipole.solve import EXTRA_ORDERS, System

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
from multipole_scaling import R, channel  # noqa: E402


def best(f, repeat=3):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", default="1000,2000,4000,8000")
    ap.add_argument("--tol", type=float, default=1e-6)
    a = ap.parse_args()
    for n in map(int, a.n.split(",")):
        box, P = channel(n)
        m = MultipoleMethod(box, tol=a.tol)
        p = m.modes(P)
        z = P.x[:, 0] + 1j * P.x[:, 1]
        s = System(z, P.theta, P.alpha, P.beta, R, p, L=box.Lx, channel=(box.Ly, box.wall_speed), eps=m.eps,
                   order_extra=EXTRA_ORDERS, far_field="tree")
        x = s.apply_T(np.zeros(2 * n * (2 * p + 1)), True)
        A, B = s.unpack(x)
        mf, mh = p + 3, p + 1
        al, ga = np.zeros((n, mf), complex), np.zeros((n, mh), complex)
        t = s.pairs
        cA, cB = t.multipoles(A, B)
        row = {"n": n, "tol": a.tol, "p": p, "P": t.P, "cells": len(t.centre), "near_pairs": len(t.near.targets),
               "cell_interactions": len(t.far.targets), "tables_MB": t.nbytes / 2**20,
               "near_s": best(lambda: t.near.accumulate(A, B, mf, mh, al, ga)),
               "m2m_s": best(lambda: t.multipoles(A, B)),
               "far_s": best(lambda: t.far.accumulate(cA, cB, mf, mh, al, ga)),
               "walls_s": best(lambda: s.channel.correction(A, B, mf, mh, False)),
               "apply_s": best(lambda: s.apply_T(x, False)), "load": os.getloadavg()}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
