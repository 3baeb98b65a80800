"""Orientation decorrelation in dilute and dense suspensions (paper §6.3, Fig. 7); JSON on stdout.

Runs ``squirm run suspension`` at each area fraction (same seed, same grid) and
computes ``C(t) = < cos(theta_i(t) - theta_i(0)) >_i`` and the time ``tau`` at
which ``C`` first drops below ``1/e`` (or, if it never does, the decay rate of a
fit ``C = exp(-t / tau)`` over the run).  Writes ``orientation.png`` under ``--out``.
Usage: ``python benchmarks/orientation.py --fractions 0.12,0.36 --grid 100 --radius 0.05 --t-end 1``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from squirm.cli import main as squirm
from squirm.io import read


def decorrelation(path: Path):
    d = read(path)
    th = d["orientation"]["value"]
    t = d["orientation"]["time"]
    C = np.cos(th - th[0]).mean(axis=1)
    below = np.nonzero(C < np.exp(-1))[0]
    if below.size:
        tau, kind = float(t[below[0]]), "first crossing of 1/e"
    else:
        slope = np.polyfit(t, np.log(np.clip(C, 1e-12, None)), 1)[0]
        tau, kind = (float(-1 / slope) if slope < 0 else float("inf")), "exponential fit"
    return t, C, tau, kind, d["parameters"]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--fractions", default="0.12,0.36")
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--radius", type=float, default=0.05)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="outputs/orientation")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, curves = [], []
    for f in (float(s) for s in a.fractions.split(",")):
        path = out / f"suspension_{f:.2f}.h5"
        if not path.exists():
            rc = squirm(["run", "suspension", "--fraction", str(f), "--grid", str(a.grid), "--radius", str(a.radius),
                         "--dt", str(a.dt), "--t-end", str(a.t_end), "--seed", str(a.seed), "--quiet",
                         "--out", str(path)])
            if rc:
                raise SystemExit(rc)
        t, C, tau, kind, p = decorrelation(path)
        curves.append((f, t, C))
        rows.append({"fraction": p["area_fraction"], "n": p["n"], "grid": a.grid, "R": a.radius, "t_end": float(t[-1]),
                     "tau": tau, "tau_kind": kind, "tau_R_over_U": tau / (a.radius / 0.5), "C_end": float(C[-1])})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for f, t, C in curves:
        ax.plot(t, C, label=f"area fraction {f:.2f}")
    ax.set_xlabel("t [time units]")
    ax.set_ylabel("<cos(theta(t) - theta(0))>")
    ax.legend()
    fig.savefig(out / "orientation.png", dpi=130, bbox_inches="tight")
    print(json.dumps({"benchmark": "orientation", "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
