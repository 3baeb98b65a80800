"""Steady-state steps at 10,000 disks: 20 steps of ``benchmarks/contacts.py``'s free swimmers at
60 % (a shaken lattice or the compression, seed 0), each projection's factorisations, outer
iterations (at most the calls of ``squirm.contact._kkt``: one per outer iteration, one more for
each active-set try that reaches a set with no wrong signs), CPU time and largest KKT residual,
one line a step.  The trajectory is the current code's own (its steps through ``Contacts``).

Usage: ``OMP_NUM_THREADS=1 python research/contacts/steady_state.py lattice | compression [N] [STEPS]``
(the outputs ``outer_10000_{lattice,compression}_<commit>.txt`` list steps 5-19 and 0-19).
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from contacts import H_OVER_R  # noqa: E402

import squirm.contact as C  # noqa: E402
from squirm.geometry import Box, Particles  # noqa: E402
from squirm.placement import compressed_placement, lattice_placement  # noqa: E402

calls = [0]
_kkt = C._kkt


def counted(*a, **k):
    calls[0] += 1
    return _kkt(*a, **k)


def main(placement: str, n: int = 10000, steps: int = 20):
    C._kkt = counted
    R = np.sqrt(0.6 / (np.pi * n))
    h, dt, box = H_OVER_R * R, 0.02 * R / 0.0195, Box()
    rng0 = np.random.default_rng(0)
    x = lattice_placement(box, n, R, h, rng0, sweeps=3) if placement == "lattice" else \
        compressed_placement(box, n, R, h, rng0)[0]
    rng = np.random.default_rng(1)
    theta = rng.uniform(0, 2 * np.pi, n)
    for s in range(steps):
        v = 0.5 * np.stack([np.cos(theta), np.sin(theta)], 1)
        gaps = C.near_gaps(box, x, R, v, dt, h)
        calls[0] = 0
        t0 = time.process_time()
        V, lam, f = C.project_newton(v.ravel(), gaps)
        t, outer = time.process_time() - t0, calls[0]
        k = max(C.kkt_residuals(v.ravel(), gaps, V, lam).values()) if V is not None else np.inf
        print(s, "f", f, "outer<=", outer, f"{t * 1e3:.0f} ms", f"kkt {k:.0e}", flush=True)
        V = C.Contacts(h=h)(box, Particles(x, theta, 1.0, R), v, dt)  # the step as the benchmark takes it
        x, _ = box.wrap(x + dt * V)
        theta = theta + np.sqrt(2 * dt) * rng.standard_normal(n)


if __name__ == "__main__":
    main(sys.argv[1], *[int(a) for a in sys.argv[2:]])
