"""The campaign's time step by measured error: the runs of ``scenarios/sweeps/dt_study.toml`` against
the finest (ab2, dt 0.0025).  Prints JSON.

For each run: the largest distance of a particle from its place in the reference at t = 0.25,
0.5, 1 (in R; a suspension with contacts is chaotic, so this grows with t whatever dt is),
the largest orientation difference, the mean of eta_app over the run and its difference to
the reference's, the rms of the pointwise eta_app difference (at the reference's times), and
the reference run's own correlated standard error of its mean (``rheology.steady_mean`` over
the whole run), the yardstick the dt error must stay well inside::

    squirm sweep scenarios/sweeps/dt_study.toml --workers 1 --out outputs/dt_study
    python benchmarks/dt_study.py outputs/dt_study
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm.io import read  # noqa: E402
from squirm.rheology import integrated_autocorrelation_time  # noqa: E402


def main(directory: Path) -> dict:
    runs = {}
    for f in sorted(directory.glob("*.h5")):
        d = read(f)
        p = d["parameters"]
        runs[(p["integrator"], float(p["dt"]))] = d
    ref_key = min(runs, key=lambda k: (k[1], k[0] != "ab2"))
    ref = runs[ref_key]
    R = float(ref["parameters"]["radius"])
    t_ref = np.asarray(ref["observables"]["eta_app"]["time"])
    e_ref = np.asarray(ref["observables"]["eta_app"]["value"])
    tau = integrated_autocorrelation_time(e_ref)
    se = float(np.sqrt(2 * tau * e_ref.var(ddof=1) / len(e_ref)))
    out = {"reference": {"integrator": ref_key[0], "dt": ref_key[1], "eta_mean": float(e_ref.mean()),
                         "eta_stderr_correlated": se, "tau_int_steps": tau, "steps": len(e_ref)}, "runs": []}
    x_ref, th_ref = ref["position"]["value"], ref["orientation"]["value"]
    tx_ref = np.asarray(ref["position"]["time"])
    box = float(ref["box"]["edges"][0])
    for key, d in sorted(runs.items()):
        if key == ref_key:
            continue
        t = np.asarray(d["position"]["time"])
        row = {"integrator": key[0], "dt": key[1]}
        for tt in (0.25, 0.5, 1.0):
            i, j = int(np.argmin(abs(t - tt))), int(np.argmin(abs(tx_ref - tt)))
            if abs(t[i] - tt) > 1e-9 or abs(tx_ref[j] - tt) > 1e-9:
                continue
            dx = d["position"]["value"][i] - x_ref[j]
            dx[:, 0] -= box * np.round(dx[:, 0] / box)  # periodic in x
            row[f"max_dx_over_R_t{tt:g}"] = float(np.max(np.linalg.norm(dx, axis=1)) / R)
            row[f"max_dtheta_t{tt:g}"] = float(np.max(np.abs(d["orientation"]["value"][i] - th_ref[j])))
        te = np.asarray(d["observables"]["eta_app"]["time"])
        e = np.asarray(d["observables"]["eta_app"]["value"])
        common = np.isin(np.round(t_ref, 9), np.round(te, 9))
        mine = np.isin(np.round(te, 9), np.round(t_ref, 9))
        row["eta_mean"] = float(e.mean())
        row["eta_mean_minus_reference"] = float(e.mean() - e_ref.mean())
        row["eta_rms_pointwise_difference"] = float(np.sqrt(np.mean((e[mine] - e_ref[common]) ** 2)))
        row["in_reference_stderr"] = abs(row["eta_mean_minus_reference"]) / se
        row["median_step_s"] = float(np.median(d["observables"]["step_time"]["value"][1:]))
        out["runs"].append(row)
    return out


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/dt_study")), indent=1))
