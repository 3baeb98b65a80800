"""Orientation decorrelation in dilute and dense suspensions (paper §6.3, Fig. 7); JSON on stdout.

Runs ``squirm run suspension`` at each area fraction (same seed, same grid), or
reads finished runs given with ``--files``, and computes
``C(t) = < cos(theta_i(t) - theta_i(0)) >_i`` with its standard error over
particles (particles treated as independent), ``C`` at t = 0.2, 0.4, ... and the
time ``tau`` at which ``C`` first drops below ``1/e`` (or, if it never does, the
decay time of a fit ``C = exp(-t / tau)`` over the run).  Grid and radius of each
row are read from its file.  Writes ``orientation.png`` under ``--out``.
Usage: ``python benchmarks/orientation.py --fractions 0.12,0.36 --grid 100 --radius 0.05 --t-end 1``
or ``python benchmarks/orientation.py --files a.h5,b.h5 --out outputs/orientation_paper``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from squirm.cli import main as squirm
from squirm.io import read


def decorrelation(path: Path):
    """``t, C, C_se, tau, kind, parameters`` of one run; ``C_se`` is the standard error over particles."""
    d = read(path)
    th = d["orientation"]["value"]
    t = d["orientation"]["time"]
    c = np.cos(th - th[0])
    C = c.mean(axis=1)
    C_se = c.std(axis=1, ddof=1) / np.sqrt(c.shape[1]) if c.shape[1] > 1 else np.zeros_like(C)
    below = np.nonzero(C < np.exp(-1))[0]
    if below.size:
        tau, kind = float(t[below[0]]), "first crossing of 1/e"
    else:
        slope = np.polyfit(t, np.log(np.clip(C, 1e-12, None)), 1)[0]
        tau, kind = (float(-1 / slope) if slope < 0 else float("inf")), "exponential fit"
    return t, C, C_se, tau, kind, d["parameters"]


def row(path: Path):
    t, C, C_se, tau, kind, p = decorrelation(path)
    at = {f"{s:.1f}": (float(np.interp(s, t, C)), float(np.interp(s, t, C_se)))
          for s in np.arange(0.2, t[-1] + 1e-9, 0.2)}
    R = float(p["radius"])
    return {"file": str(path), "fraction": p["area_fraction"], "n": p["n_particles"], "grid": p["grid"], "R": R,
            "method": p["method"], "seed": p["seed"], "t_end": float(t[-1]), "C_at": at, "tau": tau,
            "tau_kind": kind, "tau_R_over_U": tau * 0.5 * p["alpha"] / R, "C_end": float(C[-1]),
            "C_end_se": float(C_se[-1])}, (p["area_fraction"], p["n_particles"], t, C)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--fractions", default="0.12,0.36")
    ap.add_argument("--files", default="", help="comma-separated finished runs to analyse instead of running")
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--radius", type=float, default=0.05)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="outputs/orientation")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.files:
        paths = [Path(s) for s in a.files.split(",")]
    else:
        paths = []
        for f in (float(s) for s in a.fractions.split(",")):
            path = out / f"suspension_{f:.2f}.h5"
            if not path.exists():
                rc = squirm(["run", "suspension", "--fraction", str(f), "--grid", str(a.grid),
                             "--radius", str(a.radius), "--dt", str(a.dt), "--t-end", str(a.t_end),
                             "--seed", str(a.seed), "--quiet", "--out", str(path)])
                if rc:
                    raise SystemExit(rc)
            paths.append(path)
    rows, curves = zip(*(row(p) for p in paths))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for f, n, t, C in curves:
        ax.plot(t, C, label=f"area fraction {f:.2f} ({n} squirmers)")
    ax.set_xlabel("t [time units]")
    ax.set_ylabel("<cos(theta(t) - theta(0))>")
    ax.legend()
    fig.savefig(out / "orientation.png", dpi=130, bbox_inches="tight")
    print(json.dumps({"benchmark": "orientation", "rows": list(rows)}, indent=1))


if __name__ == "__main__":
    main()
