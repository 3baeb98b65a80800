"""Pushers, neutral squirmers and pullers at a wall and side by side (issue: the second mode).

For beta in --betas, through the command line (``squirm run wall`` / ``squirm run pair``):

* wall: one squirmer parallel to the wall (theta = 0) at 2 R; its velocity normal to the
  wall, its rotation at step 0, and its trajectory (height, orientation) to --t-end;
* pair: two squirmers side by side (theta = 0) at 3 R between centres; the velocity along
  the line of centres (the rate of change of the gap), the rotations, the gap over time.

Prints JSON, writes ``--out/beta_wall.png`` and ``--out/beta_pair.png``::

    python benchmarks/beta_physics.py --grid 100 --t-end 1.5 --out docs
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm.io import read  # noqa: E402


def run(scene: str, beta: float, a, tmp: Path) -> dict:
    out = tmp / f"{scene}_{beta:g}.h5"
    args = [sys.executable, "-m", "squirm", "run", scene, "--grid", str(a.grid), "--radius", str(a.radius),
            "--beta", str(beta), "--t-end", str(a.t_end), "--dt", str(a.dt), "--integrator", "ab2",
            "--distance", "2" if scene == "wall" else "3", "--quiet", "--out", str(out), "--overwrite"]
    subprocess.run(args, check=True)
    d = read(out)
    x, th = d["position"]["value"], d["orientation"]["value"]
    v, w = d["velocity"]["value"], d["angular_velocity"]["value"]
    t = np.asarray(d["position"]["time"])
    R = a.radius
    if scene == "wall":
        return {"beta": beta, "v_normal_0": float(v[0, 0, 1]), "v_parallel_0": float(v[0, 0, 0]),
                "omega_0": float(w[0, 0]), "t": t.tolist(), "height_over_R": (x[:, 0, 1] / R).tolist(),
                "theta": th[:, 0].tolist(), "min_gap": float(np.min(d["observables"]["min_gap"]["value"]))}
    gap = np.abs(x[:, 1, 1] - x[:, 0, 1]) - 2 * R
    return {"beta": beta, "v_centres_0": float(v[0, 1, 1] - v[0, 0, 1]), "v_along_0": float(v[0, 0, 0]),
            "omega_0": [float(w[0, 0]), float(w[0, 1])], "t": t.tolist(), "gap_over_R": (gap / R).tolist(),
            "theta": th.tolist()}


def figures(res: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = {-1: "pusher", 0: "neutral", 1: "puller"}
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    for r in res["wall"]:
        lab = f"beta = {r['beta']:g} ({name[int(np.sign(r['beta']))]})"
        ax[0].plot(r["t"], r["height_over_R"], label=lab)
        ax[1].plot(r["t"], r["theta"], label=lab)
    ax[0].set(xlabel="t", ylabel="height of the centre / R", title="parallel at 2 R from the wall")
    ax[1].set(xlabel="t", ylabel="theta [rad] (> 0: away from the wall)")
    ax[0].legend(fontsize=7)
    fig.savefig(out / "beta_wall.png", dpi=130, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    for r in res["pair"]:
        lab = f"beta = {r['beta']:g} ({name[int(np.sign(r['beta']))]})"
        ax[0].plot(r["t"], r["gap_over_R"], label=lab)
        ax[1].plot(r["t"], np.asarray(r["theta"])[:, 1], label=lab)
    ax[0].set(xlabel="t", ylabel="gap / R", title="side by side, 3 R between centres")
    ax[1].set(xlabel="t", ylabel="theta of the upper squirmer [rad]")
    ax[0].legend(fontsize=7)
    fig.savefig(out / "beta_pair.png", dpi=130, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--betas", default="-2,0,2")
    p.add_argument("--grid", type=int, default=100)
    p.add_argument("--radius", type=float, default=0.05)
    p.add_argument("--t-end", type=float, default=1.5)
    p.add_argument("--dt", type=float, default=0.005)
    p.add_argument("--out", type=Path, default=Path("outputs/beta"))
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    betas = [float(b) for b in a.betas.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        res = {scene: [run(scene, b, a, Path(tmp)) for b in betas] for scene in ("wall", "pair")}
    figures(res, a.out)
    brief = {s: [{k: v for k, v in r.items() if k not in ("t", "height_over_R", "theta", "gap_over_R")}
                 | ({"height_over_R_end": r["height_over_R"][-1], "theta_end": r["theta"][-1]} if s == "wall" else
                    {"gap_over_R_end": r["gap_over_R"][-1]}) for r in rs] for s, rs in res.items()}
    print(json.dumps({"settings": vars(a) | {"out": str(a.out)}, **brief}, indent=1))


if __name__ == "__main__":
    main()
