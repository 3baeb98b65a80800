"""Where a steady-state 10,000-disk step's factorisations go, and why its active-set tries fail:
steps 5-7 of ``benchmarks/contacts.py``'s lattice at 60 % (``N`` to change), each projection's
factorisations by kind (the active-set steps' dual matrices; the Newton matrices by ``rho``,
fresh pattern or numeric refactorisation; the Woodbury steps taken and refused, with the refused
``|C|``, and the budgets), then each active-set try replayed: its first ``A``, the last of its three refinements
relative to the solution (an inconsistent ``A`` when it is large), and the wrong signs of its
first step (negative multipliers, violated gaps).

Usage: ``OMP_NUM_THREADS=1 python research/contacts/where_10000.py [N]``.
"""

import collections
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import H_OVER_R, sequence  # noqa: E402

import squirm.contact as C  # noqa: E402
from squirm.geometry import Box  # noqa: E402

events, tries = [], []
_modify, _factor, _active_set = C._Woodbury.modify, C._Gram.factor, C._active_set


def modify(self, inA):
    ok = _modify(self, inA)
    events.append(("woodbury " + ("taken" if ok else "refused"), self.rho, int((inA != self.in0).sum()), self.budget))
    return ok


def factor(self, A, shift, scale, near=None):
    fresh = self.S is None or np.any(self.slot[A] < 0)
    events.append(("active-set dual" if scale == 1.0 else "newton", scale, "fresh" if fresh else "numeric"))
    return _factor(self, A, shift, scale, near)


def active_set(*a, **k):
    tries.append(a)
    return _active_set(*a, **k)


def replay(Vs, G, b, lam0):
    """The first step of an active-set try, as ``_active_set`` takes it."""
    V = C._velocities(Vs, G, lam0)
    inA = (lam0 > 0) | (G @ V - b < 0)
    A = np.flatnonzero(inA)
    GA = G[A]
    GAt = GA.T.tocsr()
    lu = C._Gram(GAt).factor(np.arange(GAt.shape[0]), 1e-12 * (1.0 + float(GA.multiply(GA).sum(1).max())), 1.0)
    rhs = b[A] - GA @ Vs
    x = lu.solve(rhs)
    for _ in range(3):
        dx = lu.solve(rhs - GA @ (GAt @ x))
        x = x + dx
    lam = np.zeros(len(b))
    lam[A] = x
    w = G @ (Vs + GA.T @ x) - b
    return {"A": len(A), "last refinement": float(np.abs(dx).max() / (1 + np.abs(x).max())),
            "negative": int((x < 0).sum()), "violated": int(((w < 0) & ~inA).sum()), "min lam": float(x.min())}


def main(n: int = 10000):
    C._Woodbury.modify, C._Gram.factor, C._active_set = modify, factor, active_set
    R = np.sqrt(0.6 / (np.pi * n))
    h, dt = H_OVER_R * R, 0.02 * R / 0.0195
    for s, (x, v) in enumerate(sequence(n, R, h, dt, 8, "lattice")[5:]):
        events.clear()
        tries.clear()
        gaps = C.near_gaps(Box(), x, R, v, dt, h)
        _, _, f = C.project_newton(v.ravel(), gaps)
        count = collections.Counter(e[:2] if e[0].startswith("woodbury") else e for e in events)
        print(f"step {s + 5}: {f} factorisations;", ", ".join(f"{k}: {c}" for k, c in sorted(count.items(), key=str)))
        print("  refused |C|:", [e[2] for e in events if e[0] == "woodbury refused"])
        print("  budgets (a refactorisation in solves):", sorted({round(e[3], 1) for e in events if e[0].startswith("woodbury")}))
        for a in tries:
            print("  active-set try:", replay(*a[:4]))


if __name__ == "__main__":
    main(*[int(a) for a in sys.argv[1:]])
