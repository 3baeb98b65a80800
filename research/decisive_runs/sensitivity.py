"""One numerical or model parameter changed on one seed's pair: eta_eff of each run and the
active-vs-passive difference, in the reference and in the variant, and their changes.

    python research/decisive_runs/sensitivity.py REF_DIR VARIANT_DIR [--seed 0] [--fraction 0.318] [--json OUT]

Each directory holds a campaign's run files (``rheometer_*.h5``) or its exported
``eta_app/*.csv`` (``squirm.studies.viscosity.collect``); only the runs of ``--seed`` (and of
``--fraction``, where a directory holds more than one) are used, finished or not (a run in
progress is reported with its steps).  eta_eff is the campaign's
estimator (``rheology.steady_mean``: MSER-5 window, ``sqrt(2 tau_int var / n)``).  A change is
variant minus reference, its error the two errors added in quadrature: the two runs share their
initial configuration (or not, if the parameter changes the placement) but not their
fluctuations after a few tau_int, so they are treated as independent, which overstates the
error where the runs stay correlated.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from squirm.studies.viscosity import collect, table


def pair(directory: Path, seed: int, fraction: float | None = None) -> dict:
    """eta_eff (mean, stderr, steps, t) of the passive and the neutral active run of ``seed``."""
    runs = [r for r in collect(directory) if r.seed == seed and r.beta == 0.0
            and (fraction is None or abs(r.fraction - fraction) < 5e-4)]
    if len({r.fraction for r in runs}) > 1:
        raise SystemExit(f"{directory}: runs at fractions {sorted({r.fraction for r in runs})}; give --fraction")
    out = {}
    for r in runs:
        s = r.steady
        out[r.kind] = {"eta": s["mean"], "err": s["stderr"], "steps": r.steps, "planned": r.planned,
                       "t": r.steps * r.dt, "dt": r.dt, "start": s["start"], "tau_int": s["tau_int"],
                       "series": r.eta_app}
    if set(out) != {"active", "passive"}:
        raise SystemExit(f"{directory}: no active and passive run of seed {seed}")
    row = table(runs, finished_only=False)[0]
    return {**out, "diff": row["active_vs_passive"], "diff_err": row["active_vs_passive_err"]}


def paired(ref: dict, var: dict, times=(0.1, 0.5, 1, 2, 4, 8)) -> dict | None:
    """Where both runs start from the same configuration (eta_app at t = 0 equal to 1e-9), the
    largest relative difference of eta_app at the times both runs hit, up to each of ``times``:
    how long the two trajectories stay the same one, and how far apart they are while they do."""
    a, b = ref["series"], var["series"]
    if abs(b[0] / a[0] - 1) > 1e-9:
        return None
    dt = max(ref["dt"], var["dt"])
    ka, kb = round(dt / ref["dt"]), round(dt / var["dt"])
    n = min((len(a) - 1) // ka, (len(b) - 1) // kb) + 1
    rel = np.abs(b[: n * kb : kb] / a[: n * ka : ka] - 1)
    ends = [t for t in times if round(t / dt) < n - 1] + [(n - 1) * dt]
    return {f"t<={t:g}": float(rel[: int(round(t / dt)) + 1].max()) for t in ends}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ref", type=Path)
    ap.add_argument("variant", type=Path)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fraction", type=float, help="area fraction of the runs compared, e.g. 0.318")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    ref, var = pair(a.ref, a.seed, a.fraction), pair(a.variant, a.seed, a.fraction)
    change = {k: {"d": var[k]["eta"] - ref[k]["eta"], "err": math.hypot(var[k]["err"], ref[k]["err"]),
                  "rel": var[k]["eta"] / ref[k]["eta"] - 1} for k in ("active", "passive")}
    change["diff"] = {"d": var["diff"] - ref["diff"], "err": math.hypot(var["diff_err"], ref["diff_err"])}
    change["same_trajectory"] = {k: paired(ref[k], var[k]) for k in ("active", "passive")}
    for k in ("active", "passive"):
        del ref[k]["series"], var[k]["series"]
    res = {"ref": str(a.ref), "variant": str(a.variant), "seed": a.seed,
           "reference": ref, "varied": var, "change": change}
    text = json.dumps(res, indent=1)
    if a.json:
        a.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
