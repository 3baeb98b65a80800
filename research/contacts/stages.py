"""Which stage of the contact projection buys what: ``project_newton`` with its stages switched off
in turn, on the QPs of ``benchmarks/contacts.py``'s table (300 disks of R = 0.0195 at 35.8 %, 5 steps
of free swimmers at dt 0.02, 0.1, 0.5).

Rows: ``al`` the augmented Lagrangian alone (no sweeps, no active-set steps: the previous default's
algorithm, with the factorisations of today), ``al+sweeps``, ``al+active-set``, ``all`` (the
default).  Each QP is solved 3 times and the fastest kept (the machine is shared); printed: the
median over the 5 steps, the factorisations per step, and the largest difference of V from the
default's, relative to the largest speed; and the gap search alone (``near_gaps``), which a
projection through ``Contacts`` adds.  One JSON line per row.

Usage: ``python research/contacts/stages.py`` (one thread: ``OMP_NUM_THREADS=1 ...``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import sequence  # noqa: E402

from squirm.contact import near_gaps, project_newton  # noqa: E402
from squirm.geometry import Box  # noqa: E402

STAGES = {"al": dict(sweeps=0, active_steps=0), "al+sweeps": dict(active_steps=0),
          "al+active-set": dict(sweeps=0), "all": {}}


def main():
    R, n, h = 0.0195, 300, np.sqrt(2) / 350
    for dt in (0.02, 0.1, 0.5):
        seq = sequence(n, R, h, dt, 5)
        qps = [(v.ravel(), near_gaps(Box(), x, R, v, dt, h)) for x, v in seq]
        search = []
        for x, v in seq:  # the gap search of each step alone, the fastest of three
            best = np.inf
            for _ in range(3):
                t0 = time.process_time()
                near_gaps(Box(), x, R, v, dt, h)
                best = min(best, time.process_time() - t0)
            search.append(best)
        print(json.dumps({"dt": dt, "stages": "gap search (near_gaps)", "median_cpu_ms": 1e3 * float(np.median(search)),
                          "gaps": [len(g.b) for _, g in qps], "load": os.getloadavg()}), flush=True)
        ref = [project_newton(Vs, g)[0] for Vs, g in qps]
        for name, kw in STAGES.items():
            times, facts, diff = [], [], 0.0
            for (Vs, g), Vr in zip(qps, ref):
                best = np.inf
                for _ in range(3):
                    t0 = time.process_time()
                    V, _, f = project_newton(Vs, g, **kw)
                    best = min(best, time.process_time() - t0)
                times.append(best)
                facts.append(f)
                diff = max(diff, float(np.abs(V - Vr).max() / np.abs(Vr).max()))
            print(json.dumps({"dt": dt, "stages": name, "median_cpu_ms": 1e3 * float(np.median(times)),
                              "factorisations": facts, "max_rel_diff_V": diff, "load": os.getloadavg()}), flush=True)


if __name__ == "__main__":
    main()
