"""Step times of campaign runs, phase by phase, when the campaign was restarted with a change
between phases (JSON on stdout).

A change to the campaign's workers (the environment their processes start with, say) is best
measured in the campaign itself: the same runs, the same machine, the code switched back and
forth between phases (A B A B), so that a drift of the shared machine shows up as a difference
between two phases of the same label.  The step times are the runs' own
(``observables/step_time`` in each HDF5 file, one per step).  The first step of every phase is
left out (a restarted worker assembles and imports first) and so are ``--skip`` more.

Usage::

    python benchmarks/campaign_phases.py --phase baseline:0:10 --phase arena:11:40 ... FILE.h5 ...

``--phase LABEL:START:STOP`` takes, per file, the steps START <= i < STOP of the step-time series
(``LABEL:S1:E1,S2:E2`` gives one range per file, in the files' order, when they differ).  Prints per
phase and file the median, the 10-90 % range and the count, then per label the median of all
its steps and the ratio of every label's median to the first label's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from squirm.io import open_file  # noqa: E402


def step_times(path: str) -> np.ndarray:
    with open_file(path) as h:
        return np.asarray(h["observables/step_time/value"][()], dtype=float)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--phase", action="append", required=True,
                    help="LABEL:START:STOP, or LABEL:START1:STOP1,START2:STOP2,... one range per file")
    ap.add_argument("--skip", type=int, default=0, help="steps left out after the first of each phase")
    args = ap.parse_args(argv)
    labels, per_label, phases = [], {}, []
    for spec in args.phase:
        label, ranges = spec.split(":", 1)
        rs = ranges.split(",")
        if len(rs) == 1:
            rs = rs * len(args.files)
        if len(rs) != len(args.files):
            ap.error(f"phase {label}: {len(rs)} ranges for {len(args.files)} files")
        if label not in per_label:
            labels.append(label)
            per_label[label] = []
        for f, r in zip(args.files, rs):
            a, b = (int(x) for x in r.split(":"))
            t = step_times(f)[a + 1 + args.skip:b]
            per_label[label].extend(t.tolist())
            phases.append({"label": label, "file": Path(f).name, "steps": [a, b], "n": int(t.size),
                           "median_s": round(float(np.median(t)), 2),
                           "p10_p90_s": [round(float(x), 2) for x in np.percentile(t, [10, 90])]})
    med = {k: float(np.median(v)) for k, v in per_label.items()}
    base = labels[0]
    out = {"phases": phases,
           "labels": {k: {"n": len(per_label[k]), "median_s": round(med[k], 2),
                          f"ratio_{base}_over_this": round(med[base] / med[k], 3)} for k in labels}}
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
