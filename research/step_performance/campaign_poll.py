"""What the progress bar of ``squirm viscosity`` costs the campaign it watches.

The bar polls every run file of the campaign every 5 s (``viscosity.run_campaign``).  Until
2026-12-17 a poll read each file whole and checked the CRC of every step
(``viscosity._recorded``, which is ``io.read``), finished runs included; now it reads the
dataset shapes only (``viscosity._written``, ``io.steps_written``) and does not open a run
again once it has reached its planned steps.

This times one poll of each kind over the ``.h5`` files of a campaign directory, alternately,
``--repeat`` times, in one process, and prints JSON with the medians, their ratio, and the
share of one core each would take at the 5 s poll interval.  Both kinds must count the same
steps on files nobody is writing (``counts_agree``)::

    python benchmarks/campaign_poll.py outputs/visc_paper --repeat 5 > docs/bench_campaign_poll.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm.studies.campaign import _recorded, _written  # noqa: E402

POLL_S = 5.0  # run_campaign's default poll interval


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("directory", type=Path)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    files = sorted(a.directory.glob("*.h5"))
    if not files:
        sys.exit(f"{a.directory}: no run files")
    t_old, t_new = [], []
    for _ in range(a.repeat):
        t = time.perf_counter()
        old = [_recorded(f)[0] for f in files]
        t_old.append(time.perf_counter() - t)
        t = time.perf_counter()
        new = [_written(f) for f in files]
        t_new.append(time.perf_counter() - t)
    mo, mn = float(np.median(t_old)), float(np.median(t_new))
    print(json.dumps({
        "directory": str(a.directory), "files": [f.name for f in files],
        "size_mb": round(sum(f.stat().st_size for f in files) / 1e6, 1),
        "steps_full_read": old, "steps_shapes": new, "counts_agree": old == new,
        "poll_s_full_read": round(mo, 4), "poll_s_shapes": round(mn, 5), "ratio": round(mo / mn, 1),
        "core_share_full_read": round(mo / POLL_S, 4), "core_share_shapes": round(mn / POLL_S, 5),
        "repeat": a.repeat,
    }, indent=1))


if __name__ == "__main__":
    main()
