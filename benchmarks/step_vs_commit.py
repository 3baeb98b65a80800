"""One step of a scene at this tree against the same step at another commit, in the same run (JSON).

The baseline commit is checked out as a git worktree (``--baseline``: the main of before the
incremental cut-FEM step, ``eafb6c4``, by default), and ``benchmarks/step.py --scene-row ROW``
of each tree runs in its own process with that tree first on ``PYTHONPATH``, alternately ``--alternate`` times each, so
that a shared, noisy machine loads both alike.  Reported: each run's full step, phases, peak
memory and particle velocities; the medians per tree; the ratios baseline / this tree; the
largest relative difference of the particle velocities (step 0, same configuration).

Usage: ``OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python
benchmarks/step_vs_commit.py [--baseline eafb6c4] [--row rheometer,auto,pardiso,2]
[--alternate 2] [--side-by-side]``.  The thread count is the environment's (one thread: campaign
mode); ``--side-by-side`` runs the two trees at once, as a campaign runs two one-thread runs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _common import emit, parser

HERE = Path(__file__).resolve().parent.parent


def _start(tree: Path, row: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.Popen([sys.executable, str(tree / "benchmarks" / "step.py"), "--scene-row", row],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tree)


def _result(tree: Path, p: subprocess.Popen) -> dict:
    out, err = p.communicate()
    if p.returncode:
        raise SystemExit(f"{tree}: {err[-2000:]}")
    return json.loads(out)


def main():
    ap = parser(__doc__)
    ap.add_argument("--baseline", default="eafb6c4", help="the commit to compare against")
    ap.add_argument("--row", default="rheometer,auto,pardiso,2", help="scene,grid,solver,repeat of step.py")
    ap.add_argument("--alternate", type=int, default=2, help="runs of each tree, alternating")
    ap.add_argument("--side-by-side", action="store_true",
                    help="run the two trees at the same time (a campaign's two one-thread runs), not in turn")
    a = ap.parse_args()
    git = dict(capture_output=True, text=True, cwd=HERE)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], **git).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "squirm"], capture_output=True, text=True,
                                cwd=HERE).stdout.strip())
    with tempfile.TemporaryDirectory() as d:
        base = Path(d) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), a.baseline], check=True, cwd=HERE)
        try:
            runs = {"baseline": [], "this": []}
            for _ in range(a.alternate):
                if a.side_by_side:  # both at once: each loads the machine as a campaign's other run does
                    pb, pt = _start(base, a.row), _start(HERE, a.row)
                    runs["baseline"].append(_result(base, pb))
                    runs["this"].append(_result(HERE, pt))
                else:
                    runs["baseline"].append(_result(base, _start(base, a.row)))
                    runs["this"].append(_result(HERE, _start(HERE, a.row)))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=HERE)
    med = {k: {"step_s": float(np.median([r["step_s"] for r in v])),
               "peak_memory_GB": float(np.median([r["peak_memory_GB"] for r in v])),
               "phases_s": {p: float(np.median([r["phases_s"][p] for r in v])) for p in v[0]["phases_s"]}}
           for k, v in runs.items()}
    Va, Vb = np.array(runs["this"][0]["V_step0"]), np.array(runs["baseline"][0]["V_step0"])
    out = {"row": a.row, "side_by_side": a.side_by_side, "baseline": a.baseline,
           "this": head + ("+dirty" if dirty else ""),
           "threads": os.environ.get("MKL_NUM_THREADS", "all"), "alternate": a.alternate, "median": med,
           "ratio_step_baseline_to_this": med["baseline"]["step_s"] / med["this"]["step_s"],
           "ratio_memory_baseline_to_this": med["baseline"]["peak_memory_GB"] / med["this"]["peak_memory_GB"],
           "max_rel_velocity_difference": float(np.abs(Va - Vb).max() / np.abs(Vb).max()),
           "runs": {k: [{key: r[key] for key in ("step_s", "phases_s", "peak_memory_GB", "perturbed_pivots",
                                                 "max_residual")} for r in v] for k, v in runs.items()}}
    emit("step_vs_commit", **out)


if __name__ == "__main__":
    main()
