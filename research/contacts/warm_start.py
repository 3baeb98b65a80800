"""Does a warm start from the previous step's multipliers help the Newton projection?

The QP sequences of ``benchmarks/contacts.py`` (300 disks of R = 0.0195, 35.8 %, 5 steps of
free swimmers at dt 0.02, 0.1, 0.5): each projection by ``squirm.contact.project_newton`` from
``lam = 0`` (as ``Contacts`` does), and from the previous step's multipliers of the same gaps
(``Gaps.keys``) with ``rho`` starting at 3, 30 and 1e4.  Printed: the factorisations per step
(independent of the machine's load) and the largest difference of V from the cold start's.

Usage: ``python research/contacts/warm_start.py`` (from the repository root).
"""

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import sequence  # noqa: E402

from squirm.contact import near_gaps, project_newton  # noqa: E402
from squirm.geometry import Box  # noqa: E402

R, N, H = 0.0195, 300, np.sqrt(2) / 350
for dt in (0.02, 0.1, 0.5):
    qps = [(v.ravel(), near_gaps(Box(), x, R, v, dt, H)) for x, v in sequence(N, R, H, dt, 5)]
    cold = [project_newton(Vs, g) for Vs, g in qps]
    row = {"dt": dt, "cold": [c[2] for c in cold]}
    for rho0 in (3.0, 30.0, 1e4):
        facts, diff = [], 0.0
        for k, (Vs, g) in enumerate(qps):
            prev = dict(zip(qps[k - 1][1].keys, cold[k - 1][1])) if k else {}
            lam0 = np.array([prev.get(key, 0.0) for key in g.keys])
            V, _, f = project_newton(Vs, g, rho0=rho0, lam0=lam0)
            facts.append(f if V is not None else -f)
            diff = max(diff, float(np.abs(V - cold[k][0]).max())) if V is not None else np.inf
        row[f"warm_rho0_{rho0:g}"] = facts
        row[f"warm_rho0_{rho0:g}_max_diff_V"] = diff
    print(json.dumps(row), flush=True)
