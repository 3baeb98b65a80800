"""One numerical or model parameter changed on one seed's pair: eta_eff of each run and the
active-vs-passive difference, in the reference and in the variant, and their changes.

    python research/decisive_runs/sensitivity.py REF_DIR VARIANT_DIR [--seed 0] [--json OUT]

Each directory holds a campaign's run files (``rheometer_*.h5``) or its exported
``eta_app/*.csv`` (``squirm.studies.viscosity.collect``); only the runs of ``--seed`` are used,
finished or not (a run in progress is reported with its steps).  eta_eff is the campaign's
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

from squirm.studies.viscosity import collect, table


def pair(directory: Path, seed: int) -> dict:
    """eta_eff (mean, stderr, steps, t) of the passive and the neutral active run of ``seed``."""
    out = {}
    for r in collect(directory):
        if r.seed == seed and r.beta == 0.0:
            s = r.steady
            out[r.kind] = {"eta": s["mean"], "err": s["stderr"], "steps": r.steps, "planned": r.planned,
                           "t": r.steps * r.dt, "dt": r.dt, "start": s["start"], "tau_int": s["tau_int"]}
    if set(out) != {"active", "passive"}:
        raise SystemExit(f"{directory}: no active and passive run of seed {seed}")
    row = table([r for r in collect(directory) if r.seed == seed and r.beta == 0.0], finished_only=False)[0]
    return {**out, "diff": row["active_vs_passive"], "diff_err": row["active_vs_passive_err"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ref", type=Path)
    ap.add_argument("variant", type=Path)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    ref, var = pair(a.ref, a.seed), pair(a.variant, a.seed)
    change = {k: {"d": var[k]["eta"] - ref[k]["eta"], "err": math.hypot(var[k]["err"], ref[k]["err"]),
                  "rel": var[k]["eta"] / ref[k]["eta"] - 1} for k in ("active", "passive")}
    change["diff"] = {"d": var["diff"] - ref["diff"], "err": math.hypot(var["diff_err"], ref["diff_err"])}
    res = {"ref": str(a.ref), "variant": str(a.variant), "seed": a.seed,
           "reference": ref, "varied": var, "change": change}
    text = json.dumps(res, indent=1)
    if a.json:
        a.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
