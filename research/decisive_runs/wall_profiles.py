"""Near-wall profiles of rheometer runs (issue: the 30 % result against its weak links, item 3):
the area fraction and the mean orientation against the distance from the nearer wall, folded by
the channel's half-turn symmetry (squirm.studies.profiles), over frames every K steps from t0.

    python research/decisive_runs/wall_profiles.py RUN.h5 [RUN.h5 ...] --t0 2 --every 10 \
        --width 0.25 --pwidth 1 --json profiles.json --figure docs/figures/wall_profiles_30.png

Each RUN.h5 is a run file or a trajectory.  Runs with the same "passive" flag are pooled (the
seeds), each frame counting once.  One JSON document: per group the profiles, and the first
layer's (the strips with d < 2R) area fraction and polar order.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from squirm.io import box_of, read
from squirm.studies.profiles import wall_profiles


def frames(path: str, t0: float, every: int):
    d = read(path)
    K = d["complete_steps"]
    t = d["position"]["time"][:K]
    k = np.nonzero(t >= t0 - 1e-9)[0][::every]
    box = box_of(d)
    return (d["position"]["value"][k][:, :, 1], d["orientation"]["value"][k], float(d["parameters"]["radius"]),
            float(box.Lx), float(box.Ly), bool(d["parameters"]["passive"]), t[k])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--t0", type=float, default=2.0, help="first time used [time units]")
    ap.add_argument("--every", type=int, default=10, help="a frame every K steps")
    ap.add_argument("--width", type=float, default=0.25, help="strip width of the area fraction [R]")
    ap.add_argument("--pwidth", type=float, default=1.0, help="strip width of the polar order [R]")
    ap.add_argument("--json", default="")
    ap.add_argument("--figure", default="")
    a = ap.parse_args()
    groups: dict[str, list] = {}
    for p in a.runs:
        y, th, R, L, H, passive, t = frames(p, a.t0, a.every)
        groups.setdefault("passive" if passive else "active", []).append((p, y, th, R, L, H, t))
    out = {"t0": a.t0, "every": a.every, "width_R": a.width, "groups": {}}
    for name, runs in groups.items():
        R, L, H = runs[0][3:6]
        y = np.concatenate([r[1] for r in runs])
        th = np.concatenate([r[2] for r in runs])
        area = wall_profiles(y, th, R, L, H, width=a.width * R)
        polar = wall_profiles(y, th, R, L, H, width=a.pwidth * R)
        first = area["d"] < 2 * R
        fp = polar["edges"][1:] <= 2 * R + 1e-12
        n_first = polar["centres_per_frame"][fp]
        summary = {
            "runs": [r[0] for r in runs], "frames": int(len(y)), "R": R,
            "first_layer_area_fraction": float(area["area_fraction"][first].mean()),
            "bulk_area_fraction": float(area["area_fraction"][area["d"] > 4 * R].mean()),
            "first_layer_centres_per_frame": float(area["centres_per_frame"][first].sum()),
            "first_layer_p_x": float(np.nansum(polar["p_x"][fp] * n_first) / n_first.sum()),
            "first_layer_p_y": float(np.nansum(polar["p_y"][fp] * n_first) / n_first.sum()),
        }

        def listed(prof):
            return {k: [None if not np.isfinite(x) else float(x) for x in v] for k, v in prof.items()}

        out["groups"][name] = {"summary": summary, "area": listed(area), "polar": listed(polar)}
        print(json.dumps({"group": name, **summary}))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    if a.figure:
        figure(out, a.figure)


def figure(out: dict, path: str, d_max: float = 10.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8), sharex=True)
    for name, g in out["groups"].items():
        R = g["summary"]["R"]
        a = {k: np.array([np.nan if x is None else x for x in v]) for k, v in g["area"].items()}
        p = {k: np.array([np.nan if x is None else x for x in v]) for k, v in g["polar"].items()}
        k = a["d"] <= d_max * R
        ax[0].plot(a["d"][k] / R, a["area_fraction"][k], label=f"{name} ({g['summary']['frames']} frames)")
        if name == "active":  # a passive disk's orientation is a label the flow only turns
            k = p["d"] <= d_max * R
            for i, c in ((1, "p_x"), (2, "p_y")):
                ax[i].errorbar(p["d"][k] / R, p[c][k], yerr=p[c + "_stderr"][k], fmt="o-", ms=3, lw=0.8,
                               label="active")
    ax[0].set_ylabel("area fraction of the strip")
    ax[1].set_ylabel(r"$\langle p_x \rangle$  (> 0: against the wall's motion)")
    ax[2].set_ylabel(r"$\langle p_y \rangle$  (< 0: toward the wall)")
    ax[0].set_xlabel("distance from the nearer wall / R")
    for a_ in ax[1:]:
        a_.set_xlabel("centre's distance from the nearer wall / R")
    for a_ in ax:
        a_.axhline(0, color="k", lw=0.5)
        a_.legend(fontsize=8)
    fig.suptitle(f"Rheometer at 31.8 %: wall-normal profiles for t >= {out['t0']:g}, both halves folded "
                 "onto the nearer wall", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
