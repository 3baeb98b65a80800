"""Two (or more) versions of ``squirm/contact.py`` timed interleaved on the same QPs: the 300-disk
table's 5 steps at dt 0.1 and 0.5 (``benchmarks/contacts.py``'s free swimmers at 35.8 %, the
trajectory of the tree this script runs in), or with ``CASE=lattice`` or ``CASE=compression``
(and ``N``, default 300) the scaling's 5 timed steps at 60 % after its 5 warm-up steps; each tree's ``project_newton`` on all of them in
turn, ``REPS`` rounds, the median and fastest CPU time per projection, the factorisations, and
the largest difference of V from the first tree's.  Interleaving puts every tree in the same
minutes of a noisy machine.

Usage (a tree: a directory holding ``squirm/``, e.g. ``git worktree add /tmp/base 899648a``)::

    NUMBA_CACHE_DIR=/tmp/nbc OMP_NUM_THREADS=1 python research/contacts/interleaved.py /tmp/base .

(``NUMBA_CACHE_DIR``: each tree's module is loaded under a name of its own, which numba's cache
would otherwise record beside the tree's sources.)
"""

import importlib.util
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import H_OVER_R, sequence  # noqa: E402

from squirm.contact import near_gaps  # noqa: E402
from squirm.geometry import Box  # noqa: E402


def load(tree: str):
    """``tree/squirm/contact.py`` as a module of its own (its relative imports from this squirm)."""
    name = "contact_" + "".join(c if c.isalnum() else "_" for c in str(Path(tree).resolve()))
    spec = importlib.util.spec_from_file_location(name, Path(tree) / "squirm" / "contact.py")
    m = importlib.util.module_from_spec(spec)
    m.__package__ = "squirm"
    sys.modules[name] = m
    spec.loader.exec_module(m)
    return m


def main(trees: list[str], reps: int = 15, case: str = "table", n: int = 300):
    if case == "table":
        R, n, h = 0.0195, 300, np.sqrt(2) / 350
        qps = {dt: [(v.ravel(), near_gaps(Box(), x, R, v, dt, h)) for x, v in sequence(n, R, h, dt, 5)]
               for dt in (0.1, 0.5)}
    else:  # benchmarks/contacts.py's scaling
        R = np.sqrt(0.6 / (np.pi * n))
        h, dt = H_OVER_R * R, 0.02 * R / 0.0195
        qps = {dt: [(v.ravel(), near_gaps(Box(), x, R, v, dt, h)) for x, v in sequence(n, R, h, dt, 10, case)[5:]]}
    mods = [load(t) for t in trees]
    for m in mods:  # compiled and warm
        for dt in qps:
            for Vs, g in qps[dt]:
                m.project_newton(Vs, g)
    times = {(t, dt): [] for t in trees for dt in qps}
    for _ in range(reps):
        for t, m in zip(trees, mods):
            for dt in qps:
                t0 = time.process_time()
                for Vs, g in qps[dt]:
                    m.project_newton(Vs, g)
                times[t, dt].append((time.process_time() - t0) / len(qps[dt]))
    first = {dt: [mods[0].project_newton(Vs, g)[0] for Vs, g in qps[dt]] for dt in qps}
    for t, m in zip(trees, mods):
        for dt in qps:
            out = [m.project_newton(Vs, g) for Vs, g in qps[dt]]
            diff = max(float(np.abs(o[0] - f).max() / np.abs(f).max()) for o, f in zip(out, first[dt]))
            print(json.dumps({"tree": t, "case": case, "n": len(qps[dt][0][0]) // 2, "dt": dt, "median_cpu_s": float(np.median(times[t, dt])),
                              "best_cpu_s": float(min(times[t, dt])), "factorisations": [o[2] for o in out],
                              "max_rel_diff_V_from_first": diff, "reps": reps, "load": os.getloadavg()}),
                  flush=True)


if __name__ == "__main__":
    main(sys.argv[1:], int(os.environ.get("REPS", 15)), os.environ.get("CASE", "table"), int(os.environ.get("N", 300)))
