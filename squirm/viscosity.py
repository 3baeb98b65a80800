"""``squirm viscosity``: active against passive effective viscosity (paper §6.4, Figs. 9-12).

For each area fraction, two rheometer runs from the same initial configuration
(same seed): squirmers at the shear parameter ``Phi`` (eq. 24) and passive disks.
The runs are independent and go in parallel over the machine's cores (one
process each, one solver thread each).  ``eta_eff`` is the mean of ``eta_app``
after the first 20 % of the steps, with the standard error of 10 block means;
the relative difference ``(eta_a - eta_p)/eta_p`` carries both errors.
"""

from __future__ import annotations

import csv
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np


def _init_worker():
    for k in ("MKL_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[k] = "1"


def _one(job: dict) -> dict:
    from .io import read
    from .rheology import eta_eff
    from .runner import run_scene
    from .scenes import Common, rheometer

    c = Common(**job["common"])
    scene = rheometer(c, fraction=job["fraction"], passive=job["passive"], shear_rate=job["shear_rate"],
                      phi=None if job["passive"] else job["phi"])
    res = run_scene(scene, Path(job["out"]), quiet=True)
    d = read(job["out"])
    eta = d["observables"]["eta_app"]["value"]
    mean, err, used = eta_eff(eta)
    st = np.array([r["step_time"] for r in res.records])
    return {**job, "n": len(scene.particles), "area_fraction": scene.extra["area_fraction"], "eta_eff": mean,
            "eta_err": err, "samples": used, "wall_s": float(st.sum()), "steps": res.steps}


def run_viscosity(common: dict, fractions: list[float], phi: float, shear_rate: float, out: Path,
                  workers: int | None = None, progress=None) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for f in fractions:
        for passive in (False, True):
            kind = "passive" if passive else "active"
            jobs.append({"common": common, "fraction": f, "passive": passive, "phi": phi, "shear_rate": shear_rate,
                         "out": str(out / f"rheometer_{f:.3f}_{kind}.h5")})
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    results = []
    with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as ex:
        for r in ex.map(_one, jobs):
            results.append(r)
            if progress:
                progress(r)
    rows = []
    for f in fractions:
        a = next(r for r in results if r["fraction"] == f and not r["passive"])
        p = next(r for r in results if r["fraction"] == f and r["passive"])
        rel = (a["eta_eff"] - p["eta_eff"]) / p["eta_eff"]
        rel_err = np.hypot(a["eta_err"] / p["eta_eff"], a["eta_eff"] * p["eta_err"] / p["eta_eff"] ** 2)
        rows.append({"fraction": f, "area_fraction": a["area_fraction"], "n": a["n"],
                     "eta_active": a["eta_eff"], "eta_active_err": a["eta_err"],
                     "eta_passive": p["eta_eff"], "eta_passive_err": p["eta_err"],
                     "relative_difference": rel, "relative_difference_err": rel_err,
                     "wall_s_active": a["wall_s"], "wall_s_passive": p["wall_s"],
                     "file_active": a["out"], "file_passive": p["out"]})
    with open(out / "viscosity.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    figures(rows, out)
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
    return asdict(c)
