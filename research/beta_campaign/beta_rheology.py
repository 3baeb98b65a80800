"""Where the active part of eta_app comes from, for pushers and pullers (issue: the second mode).

For every rheometer run of a campaign directory (``squirm viscosity --beta ...``): the fit
``eta_app(t) = a + k S(t)`` with ``S = sum_i sin 2 theta_i`` the orientational order that
carries the xy part of the squirmers' intrinsic stresslets (mode 2: ``S_xy ~ alpha beta
R sin 2 theta``), the correlation of the two, the residual spread, and the run mean of ``S``
with its correlated standard error (``rheology.steady_mean`` machinery).  Then ``eta_eff =
a + k <S>``: the active contribution's sign is the sign of ``k <S>``, and it follows beta only
if the shear orders the orientations (``<S> > 0``).  Prints JSON::

    python benchmarks/beta_rheology.py outputs/visc_beta docs    # and docs/beta_eta.png
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm.io import read  # noqa: E402
from squirm.rheology import integrated_autocorrelation_time  # noqa: E402
from squirm.scenes import planned_steps  # noqa: E402


def _mean_err(x: np.ndarray) -> tuple[float, float]:
    tau = integrated_autocorrelation_time(x)
    return float(x.mean()), float(np.sqrt(2 * tau * x.var(ddof=1) / len(x)))


def main(directory: Path) -> dict:
    rows = []
    for f in sorted(directory.glob("rheometer_*.h5")):
        d = read(f)
        p = d["parameters"]
        K = d["complete_steps"]
        e = np.asarray(d["observables"]["eta_app"]["value"])[:K]
        th = d["orientation"]["value"][:K]
        S = np.sin(2 * th).sum(axis=1)
        beta = 0.0 if p["passive"] else float(p.get("beta", 0.0))
        row = {"run": f.stem, "beta": beta, "passive": bool(p["passive"]), "steps": int(K),
               "planned": planned_steps(p)}
        row["eta_mean"], row["eta_err"] = _mean_err(e)
        row["S_mean"], row["S_err"] = _mean_err(S)
        if not p["passive"] and K > 2 and S.std() > 0:
            A = np.column_stack([np.ones(K), S])
            (a, k), *_ = np.linalg.lstsq(A, e, rcond=None)
            r = e - A @ np.array([a, k])
            row.update(a=float(a), k=float(k), k_over_alpha_beta=float(k / (float(p["alpha_used"]) * beta)) if beta else None,
                       corr=float(np.corrcoef(e, S)[0, 1]), eta_std=float(e.std()), residual_std=float(r.std()),
                       active_part=float(k * S.mean()))
        rows.append(row)
    return {"runs": rows}


def figure(directory: Path, res: dict, out: Path) -> Path:
    """eta_eff against beta (seeds' mean, campaign error; passive as a band), and eta_app against
    S for the pushers and pullers (the stresslet line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from squirm.studies.viscosity import collect, table

    (row,) = table(collect(directory))
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.3))
    ep, sp = row["passive_eta"], row["passive_err"]
    ax[0].axhspan(ep - sp, ep + sp, color="C0", alpha=0.3, label=f"passive {ep:.3f} +/- {sp:.2g}")
    for lab, b in (("active_b-2", -2.0), ("active", 0.0), ("active_b2", 2.0)):
        if f"{lab}_eta" in row:
            ax[0].errorbar([b], [row[f"{lab}_eta"]], yerr=[row[f"{lab}_err"]], fmt="o", color="C3", capsize=3)
    ax[0].set(xlabel="beta (< 0 pushers, > 0 pullers)", ylabel="eta_eff / eta_0",
              title=f"rheometer, area fraction {row['passive_area_fraction']:.3f}, {row['passive_runs']} seeds", )
    ax[0].legend(fontsize=7)
    for f in sorted(directory.glob("rheometer_*_active_b*.h5")):
        d = read(f)
        K = d["complete_steps"]
        S = np.sin(2 * d["orientation"]["value"][:K]).sum(axis=1)
        b = float(d["parameters"]["beta"])
        ax[1].plot(S, d["observables"]["eta_app"]["value"][:K], ".", ms=2, color="C2" if b < 0 else "C4",
                   label=f"beta = {b:g}" if "s0" in f.stem else None)
    ax[1].set(xlabel="S = sum_i sin 2 theta_i", ylabel="eta_app / eta_0", title="eta_app follows the stresslets' order")
    ax[1].legend(fontsize=7)
    p = out / "beta_eta.png"
    fig.savefig(p, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return p


if __name__ == "__main__":
    d = Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/visc_beta")
    res = main(d)
    if len(sys.argv) > 2:
        figure(d, res, Path(sys.argv[2]))
    print(json.dumps(res, indent=1))
