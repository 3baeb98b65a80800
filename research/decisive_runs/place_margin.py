"""The 30 % rheometer's initial configuration at a contact margin where the default placement
gives up: the same random sequential addition (``squirm.placement.random_placement``), the same
random stream and the same orientations as ``squirm viscosity``'s run of ``--seed``, with more
attempts per particle before it gives up.

    python research/decisive_runs/place_margin.py --margin 0.008081220356417687 --seed 0 \
        --out research/decisive_runs/init_margin2_s0.csv [--check-against RUN.h5]

At h = 2 sqrt(2)/350 = 0.54 R, 450 disks of R = 0.015 (31.8 %) are close to the jamming limit of
random sequential addition in this channel: with the default 2000 consecutive failed attempts
the placement stops at 410 disks (29 %), with 200000 it places all 450.  The attempt budget
only decides when a failing placement gives up, so wherever the default placement succeeds the
larger budget gives the same configuration bit for bit; ``--check-against`` asserts that on a
run file's step 0 (a run placed at the default margin).

The file is ``squirm run rheometer --init``'s format (``x,y,theta``, full precision); the active
and the passive run of one seed share it, as they share their placement in a campaign.
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import numpy as np

import squirm.scenes as scenes
from squirm.placement import check_configuration, random_placement


def place(margin: float, seed: int, n: int = 450, radius: float = 0.015, phi: float = 0.06,
          attempts: int = 200_000) -> tuple[np.ndarray, np.ndarray]:
    """Positions and orientations of ``scenes.rheometer``'s placement with ``attempts`` per particle,
    every gap (pairs and walls) checked to be at least ``margin``."""
    default = scenes.random_placement
    scenes.random_placement = functools.partial(random_placement, attempts_per_particle=attempts)
    try:
        s = scenes.rheometer(scenes.Common(radius=radius, margin=margin, seed=seed, grid=367), n=n, phi=phi)
    finally:
        scenes.random_placement = default
    x = np.asarray(s.particles.x)
    check_configuration(s.box, x, radius, margin)
    return x, np.asarray(s.particles.theta)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--margin", type=float, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--check-against", type=Path, help="a run file placed at the default margin")
    a = ap.parse_args()
    if a.check_against:
        from squirm.io import read

        d = read(a.check_against)
        p = d["parameters"]
        x, theta = place(float(p["margin"]), int(p["seed"]), int(p["n_particles"]), float(p["radius"]))
        x0, th0 = d["initial"]
        assert np.array_equal(x, x0) and np.array_equal(theta, th0), "placement differs from the run's step 0"
        print(f"{a.check_against}: step 0 reproduced bit for bit ({len(x)} disks)")
    if a.out:
        x, theta = place(a.margin, a.seed)
        rows = "".join(f"{xi!r},{yi!r},{ti!r}\n" for (xi, yi), ti in zip(x.tolist(), theta.tolist()))
        a.out.write_text("x,y,theta\n" + rows)
        print(f"{a.out}: {len(x)} disks, every gap >= the margin {a.margin:.6g}")


if __name__ == "__main__":
    main()
