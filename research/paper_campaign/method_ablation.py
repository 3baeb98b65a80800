"""The paper's method against the default one on the same rheometer runs (issue: the campaign).

Each argument ``label=DIR`` is a campaign directory (``squirm viscosity ... --out DIR``, or its
committed ``eta_app/*.csv``) run with one method on the same suspensions and seeds.  For every
fraction and method: eta_eff of the passive and active runs over their steady windows
(``viscosity.table``), the paper's estimator (the mean over the whole run), the active-passive
difference with the window started at t = 0, 1, 2, 4, and the step-to-step spread of eta_app.
Unfinished runs are reported with their t and kept out of the comparison.  Prints JSON and
writes ``OUT/ablation_<fraction>.png`` (eta_app(t) of both methods, active and passive) for each
fraction that every method has run::

    python benchmarks/method_ablation.py cutfem=docs/visc_paper penalty=docs/visc_paper_penalty docs
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm.studies.viscosity import collect, table  # noqa: E402

STARTS = (0.0, 1.0, 2.0, 4.0)  # window starts [time units] of the sensitivity rows
COLORS = {"passive": ("C0", "C4"), "active": ("C2", "C8")}  # by kind, then seed parity


def _pairs(runs):
    """(fraction, seed) -> {"active": run, "passive": run} for the finished neutral runs."""
    out = {}
    for r in runs:
        if r.finished and r.beta == 0.0:
            out.setdefault((r.fraction, r.seed), {})[r.kind] = r
    return {k: v for k, v in out.items() if len(v) == 2}


def compare(methods: dict[str, Path]) -> dict:
    res = {"methods": {}}
    for label, d in methods.items():
        runs = collect(Path(d))
        rows = table(runs)
        sens = {}
        for (f, seed), p in sorted(_pairs(runs).items()):
            a, q = p["active"], p["passive"]
            sens[f"{f:.3f}_s{seed}"] = {
                f"from_t{t0:g}": float(a.eta_app[int(round(t0 / a.dt)):].mean()
                                       / q.eta_app[int(round(t0 / q.dt)):].mean() - 1) for t0 in STARTS}
        res["methods"][label] = {
            "dir": str(d),
            "meta": {k: v for k, v in (runs[0].meta.items() if runs else ()) if k in ("method", "grid", "element_used")},
            "table": rows,
            "difference_by_window_start": sens,
            "step_spread": {r.id: float(np.abs(np.diff(r.eta_app)).max()) if r.eta_app.size > 1 else 0.0 for r in runs},
            "unfinished": {r.id: r.steps * r.dt for r in runs if not r.finished},
        }
    return res


def figure(methods: dict[str, Path], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {label: collect(Path(d)) for label, d in methods.items()}
    made = []
    shared = set.intersection(*({r.fraction for r in rs} for rs in runs.values()))  # a figure compares methods
    for f in sorted(shared):
        fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.2), sharey=True, squeeze=False)
        for ax, (label, rs) in zip(axes[0], runs.items()):
            for r in sorted((r for r in rs if r.fraction == f and r.beta == 0.0), key=lambda r: (r.kind, r.seed)):
                t = np.arange(len(r.eta_app)) * r.dt
                ax.plot(t, r.eta_app, lw=0.8, color=COLORS[r.kind][r.seed % 2],
                        label=f"{r.kind}, seed {r.seed}" + ("" if r.finished else f" (to t = {t[-1]:.2g})"))
            ax.set_title(f"{label}: area fraction {f:.3f}", fontsize=9)
            ax.set_xlabel("t")
            ax.legend(fontsize=7)
        axes[0][0].set_ylabel("eta_app / eta_0")
        p = Path(out) / f"ablation_{f:.3f}.png"
        fig.savefig(p, dpi=130, bbox_inches="tight")
        plt.close(fig)
        made.append(p)
    return made


def _json(x):
    """NaN (an error across one seed) as null, so that the output is strict JSON."""
    if isinstance(x, dict):
        return {k: _json(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    return x


def main(argv: list[str]) -> dict:
    *pairs, out = argv
    methods = dict(a.split("=", 1) for a in pairs)
    res = compare(methods)
    res["figures"] = [str(p) for p in figure(methods, Path(out))]
    return _json(res)


if __name__ == "__main__":
    if len(sys.argv) < 3 or any("=" not in a for a in sys.argv[1:-1]):
        sys.exit("usage: python benchmarks/method_ablation.py label=DIR [label=DIR ...] OUT")
    print(json.dumps(main(sys.argv[1:]), indent=1, allow_nan=False))
