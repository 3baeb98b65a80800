"""What glibc's allocator settings do to one step of the 30 % rheometer (JSON on stdout).

A campaign worker spent ~19 % of its CPU time in the kernel (``/proc/PID/stat``: 361 system
against 1528 user ticks in 20 s), taking ~32 000 minor page faults a second: every step
allocates and frees large arrays (the system, the factor, the cut elements' blocks), glibc
hands blocks above its mmap threshold back to the kernel on ``free``, and the next step faults
them in again, 4 KiB at a time.  This runs ``benchmarks/step.py --scene-row ROW`` (450 disks,
grid auto, one warm-up step, then ``repeat`` steps) in a fresh process under each variant of
``GLIBC_TUNABLES``, alternately ``--alternate`` times each, so that the shared machine loads
them alike, and reports per run the median step, the child's user and system CPU seconds and
minor faults (``getrusage(RUSAGE_CHILDREN)`` around it), its peak memory, and the particle
velocities of the warm-up step.  ``step.py`` calls ``runner.keep_freed_memory`` as a run does;
every variant but ``mallopt`` turns it off (``SQUIRM_GLIBC_DEFAULTS=1``).  Then the medians per variant, the step ratio baseline /
variant, and the largest relative difference of the velocities against the baseline (an
allocator must not change a single bit of the result).

Usage: ``OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python
benchmarks/malloc_env.py [--row rheometer,auto,pardiso,3] [--alternate 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent

#: The variants: glibc tunables (glibc >= 2.35).  ``reuse`` keeps freed memory in the heap
#: (no mmap'd chunks, never trimmed), so a step reuses the pages of the step before it;
#: ``thp`` asks for transparent huge pages on what malloc maps (one fault per 2 MiB).
VARIANTS = {
    "baseline": "",
    "thp": "glibc.malloc.hugetlb=1",
    "reuse": "glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=1099511627776",
    "reuse+thp": "glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=1099511627776:glibc.malloc.hugetlb=1",
    "mallopt": "mallopt",  # squirm's own default: runner.keep_freed_memory (the same as reuse)
}


def _run(row: str, tunables: str) -> dict:
    env = dict(os.environ)
    env.pop("GLIBC_TUNABLES", None)
    env["SQUIRM_GLIBC_DEFAULTS"] = "0" if tunables == "mallopt" else "1"
    if tunables and tunables != "mallopt":
        env["GLIBC_TUNABLES"] = tunables
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run([sys.executable, str(HERE / "benchmarks" / "step.py"), "--scene-row", row],
                       capture_output=True, text=True, env=env, cwd=HERE)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode:
        raise SystemExit(f"{tunables or 'baseline'}: {r.stderr[-2000:]}")
    out = json.loads(r.stdout)
    return {"step_s": out["step_s"], "setup_s": out["setup_s"], "peak_memory_GB": out["peak_memory_GB"],
            "user_s": after.ru_utime - before.ru_utime, "system_s": after.ru_stime - before.ru_stime,
            "minor_faults": after.ru_minflt - before.ru_minflt, "V_step0": out["V_step0"],
            "max_residual": out["max_residual"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--row", default="rheometer,auto,pardiso,3", help="scene,grid,solver,repeat of step.py")
    ap.add_argument("--alternate", type=int, default=2, help="runs of each variant, alternating")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="which of " + ", ".join(VARIANTS))
    a = ap.parse_args()
    names = a.variants.split(",")
    runs = {k: [] for k in names}
    for _ in range(a.alternate):
        for k in names:
            runs[k].append(_run(a.row, VARIANTS[k]))
    V0 = np.asarray(runs[names[0]][0]["V_step0"])
    med = {}
    for k, v in runs.items():
        med[k] = {q: float(np.median([r[q] for r in v]))
                  for q in ("step_s", "setup_s", "user_s", "system_s", "minor_faults", "peak_memory_GB")}
        med[k]["system_share"] = med[k]["system_s"] / (med[k]["system_s"] + med[k]["user_s"])
        med[k]["velocity_rel_diff_vs_first"] = max(
            float(np.abs(np.asarray(r["V_step0"]) - V0).max() / np.abs(V0).max()) for r in v)
    base = med[names[0]]["step_s"]
    for r in runs.values():
        for x in r:
            del x["V_step0"]
    print(json.dumps({"benchmark": "malloc_env", "row": a.row, "threads": os.environ.get("MKL_NUM_THREADS"),
                      "tunables": {k: VARIANTS[k] for k in names}, "medians": med,
                      "step_ratio_first_over_variant": {k: base / med[k]["step_s"] for k in names},
                      "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
