"""``squirm viscosity``: active against passive effective viscosity (paper §6.4, Figs. 9-12).

For each area fraction, two rheometer runs from the same initial configuration
(same seed): squirmers at the shear parameter ``Phi`` (eq. 24) and passive disks.
The runs are the points of a sweep (``squirm.sweep``: Dask workers, one file per
run, a manifest, reruns that skip finished runs and resume interrupted ones).
``eta_eff`` is the mean of ``eta_app`` after the first 20 % of the steps, with
the standard error of 10 block means; the relative difference
``(eta_a - eta_p)/eta_p`` carries both errors.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .sweep import Point, run_sweep

# Common fields passed to every run, as `squirm run rheometer` options
OPTIONS = ("grid", "tol", "margin", "radius", "method", "element", "dt", "t_end", "eps", "mesh", "solver", "contact", "integrator")


def points(common: dict, fractions: list[float], phi: float, shear_rate: float) -> list[Point]:
    """An active and a passive rheometer run per fraction, same seed (same configuration)."""
    base = {k.replace("_", "-"): common[k] for k in OPTIONS if common.get(k) is not None}
    pts = []
    for f in fractions:
        for passive in (False, True):
            opts = {**base, "fraction": f, "shear-rate": shear_rate, "phi": phi, "passive": passive}
            kind = "passive" if passive else "active"
            pts.append(Point(f"rheometer_{f:.3f}_{kind}", "rheometer", opts, int(common["seed"])))
    return pts


def run_viscosity(common: dict, fractions: list[float], phi: float, shear_rate: float, out: Path,
                  workers: int | None = None, progress=None, scheduler: str | None = None) -> list[dict]:
    pts = points(common, fractions, phi, shear_rate)
    m = run_sweep(pts, Path(out), scheduler=scheduler, workers=workers, retry_failed=True, progress=progress)
    res = {p.id: m.rows[p.id] for p in pts}
    failed = [r for r in res.values() if r["status"] != "done"]
    if failed:
        raise RuntimeError(f"run {failed[0]['id']} failed: {failed[0].get('error', '')}")
    rows = []
    for f in fractions:
        a, p = (res[f"rheometer_{f:.3f}_{k}"] for k in ("active", "passive"))
        ea, sa, ep, sp = (float(x) for x in (a["eta_eff"], a["eta_err"], p["eta_eff"], p["eta_err"]))
        rel = (ea - ep) / ep
        rel_err = np.hypot(sa / ep, ea * sp / ep**2)
        rows.append({"fraction": f, "area_fraction": float(a["area_fraction"]), "n": int(a["n_particles"]),
                     "eta_active": ea, "eta_active_err": sa, "eta_passive": ep, "eta_passive_err": sp,
                     "relative_difference": rel, "relative_difference_err": rel_err,
                     "wall_s_active": float(a["wall_s"]), "wall_s_passive": float(p["wall_s"]),
                     "file_active": a["file"], "file_passive": p["file"]})
    with open(Path(out) / "viscosity.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    figures(rows, Path(out))
    return rows


def figures(rows: list[dict], out: Path) -> list[Path]:
    """eta_app/eta0 against time, active and passive side by side, with the eta_eff line
    (paper Figs. 9-11), and a few trajectories of the most dilute active run (Fig. 12)."""
    import matplotlib.pyplot as plt

    from .plot import eta_axes  # (Agg backend)

    from .io import read

    made = []
    for r in rows:
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
        for ax, key, name in ((axes[0], "active", "squirmers"), (axes[1], "passive", "passive disks")):
            eta_axes(ax, read(r[f"file_{key}"]), f"{name}, area fraction {r['area_fraction']:.2f}: ")
        axes[0].set_ylabel("eta_app / eta_0")
        p = out / f"eta_{r['fraction']:.3f}.png"
        fig.savefig(p, dpi=130, bbox_inches="tight")
        plt.close(fig)
        made.append(p)
    from .plot import trajectories

    d = read(rows[0]["file_active"])
    made.append(trajectories(d, out, n_max=8))
    return made


def common_dict(c) -> dict:
    from dataclasses import asdict

    return asdict(c)
