"""The first projection of the scaling rows of ``benchmarks/contacts.py --placement lattice``
(a shaken triangular lattice at 60 %, free swimmers, the margin and dt scaled with R as there),
at N = 300, 2,000, 10,000: wall and CPU seconds, factorisations, active gaps, one JSON line each.

Usage: ``python research/contacts/step0_scaling.py`` (from the repository root).
"""

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import H_OVER_R  # noqa: E402

from squirm.contact import Contacts  # noqa: E402
from squirm.geometry import Box, Particles  # noqa: E402
from squirm.placement import lattice_placement  # noqa: E402

for n in (300, 2000, 10000):
    R = np.sqrt(0.6 / (np.pi * n))
    h, dt = H_OVER_R * R, 0.02 * R / 0.0195
    t0 = time.perf_counter()
    x = lattice_placement(Box(), n, R, h, np.random.default_rng(0), sweeps=3)
    placed = time.perf_counter() - t0
    theta = np.random.default_rng(1).uniform(0, 2 * np.pi, n)
    v = 0.5 * np.stack([np.cos(theta), np.sin(theta)], 1)
    c = Contacts(h=h)
    t0, c0 = time.perf_counter(), time.process_time()
    c(Box(), Particles(x, 0.0, 1.0, R), v, dt)
    print(json.dumps({"n": n, "load": os.getloadavg(), "step0_wall_s": time.perf_counter() - t0,
                      "step0_cpu_s": time.process_time() - c0, "factorisations": c.iterations, "active": c.active,
                      "fallbacks": c.fallbacks, "placement_s": placed}), flush=True)
