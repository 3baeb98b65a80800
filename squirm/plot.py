"""Figures with matplotlib on the Agg backend (no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.tri as mtri  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from .errors import InputError, index_in, output_dir  # noqa: E402
from .io import read  # noqa: E402

KINDS = ("field", "snapshot", "trajectories", "eta", "all")
FORMATS = ("png", "pdf")


def _caption(d: dict) -> str:
    p = d["parameters"]
    return (f"{p.get('scene', '?')}: grid {p.get('grid')}, R = {p.get('radius')}, alpha = {p.get('alpha')}, "
            f"eps = {p.get('eps')}, method {p.get('method')}, dt = {p.get('dt')}")


def _particles(ax, x, theta, R, edges):
    for (cx, cy), th in zip(x, theta):
        for sx in (-edges[0], 0.0, edges[0]):
            for sy in (-edges[1], 0.0, edges[1]):
                ax.add_patch(Circle((cx + sx, cy + sy), R, fill=False, color="k", lw=0.8))
                ax.plot([cx + sx, cx + sx + R * np.cos(th)], [cy + sy, cy + sy + R * np.sin(th)], "k-", lw=0.8)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _axes_box(ax):
    ax.set_aspect("equal")
    ax.set_xlabel("x [box units]")
    ax.set_ylabel("y [box units]")


def _field_panel(ax, fig, d, tri, u, x, th, title):
    speed = np.hypot(u[:, 0], u[:, 1])
    tc = ax.tripcolor(tri, speed, shading="gouraud", cmap="viridis")
    fig.colorbar(tc, ax=ax, label="|u| [velocity units]", shrink=0.8)
    Lx, Ly = d["box"]["edges"]
    gx, gy = np.meshgrid(np.linspace(0, Lx, 32)[1:-1], np.linspace(0, Ly, 32)[1:-1])
    ux = mtri.LinearTriInterpolator(tri, u[:, 0])(gx, gy)
    uy = mtri.LinearTriInterpolator(tri, u[:, 1])(gx, gy)
    nrm = np.hypot(ux, uy) + 1e-300
    ax.quiver(gx, gy, ux / nrm, uy / nrm, color="w", width=0.003, scale=40)  # directions; |u| in colour
    _particles(ax, x, th, float(d["radius"][0]) if len(d["radius"]) else 0.0, d["box"]["edges"])
    ax.set_xlim(0, Lx)
    ax.set_ylim(0, Ly)
    _axes_box(ax)
    ax.set_title(title, fontsize=8)


def field(d: dict, out: Path, k: int = -1, fmt: str = "png") -> Path:
    """Speed colour map and velocity directions at saved field snapshot ``k`` (paper Figs.
    2-4); with one particle also in its frame (``u - v``, paper Fig. 2 bottom)."""
    if "velocity" not in d["fields"]:
        raise ValueError("no field snapshots in this file (run with --save-fields N)")
    fv = d["fields"]["velocity"]
    u = fv["value"][k]
    step = int(fv["step"][k])
    m = d["mesh"]
    tri = mtri.Triangulation(m["nodes"][:, 0], m["nodes"][:, 1], m["triangles"])
    pos = d["position"]
    i = int(np.searchsorted(pos["step"], step))
    x, th = pos["value"][i], d["orientation"]["value"][i]
    one = x.shape[0] == 1 and i < len(d["velocity"]["value"])
    fig, axes = plt.subplots(1, 2 if one else 1, figsize=(12, 5.2) if one else (6.4, 5.6), squeeze=False)
    _field_panel(axes[0, 0], fig, d, tri, u, x, th, f"lab frame, step {step}, t = {fv['time'][k]:.4g}")
    if one:
        v = d["velocity"]["value"][i][0]
        _field_panel(axes[0, 1], fig, d, tri, u - v, x, th,
                     f"frame of the squirmer (u - v, v = ({v[0]:.4g}, {v[1]:.4g}))")
    fig.suptitle(_caption(d), fontsize=8)
    return _save(fig, out / f"field_{step:06d}.{fmt}")


def trajectories(d: dict, out: Path, n_max: int = 15, fmt: str = "png") -> Path:
    """Unwrapped centre trajectories of up to ``n_max`` particles (paper Figs. 7, 12)."""
    pos, img = d["position"]["value"], d["image"]["value"]
    X = pos + img * d["box"]["edges"]
    fig, ax = plt.subplots(figsize=(5.6, 5.6))
    for i in range(min(n_max, X.shape[1])):
        ax.plot(X[:, i, 0], X[:, i, 1], "-", lw=1)
        ax.plot(X[0, i, 0], X[0, i, 1], "o", ms=3, color="k")
    _axes_box(ax)
    ax.set_title(f"trajectories, t in [0, {d['position']['time'][-1]:.4g}]\n{_caption(d)}", fontsize=8)
    return _save(fig, out / f"trajectories.{fmt}")


def snapshot(d: dict, out: Path, k: int = -1, fmt: str = "png") -> Path:
    """The particles at configuration ``k`` (default: the last), orientation marks (Figs. 5-6)."""
    pos = d["position"]
    x, th = pos["value"][k], d["orientation"]["value"][k]
    step = int(pos["step"][k])
    R = float(d["radius"][0]) if len(d["radius"]) else 0.0
    edges = d["box"]["edges"]
    fig, ax = plt.subplots(figsize=(5.6, 5.6))
    _particles(ax, x, th, R, edges)
    ax.set_xlim(0, edges[0])
    ax.set_ylim(0, edges[1])
    _axes_box(ax)
    frac = len(x) * np.pi * R**2 / (edges[0] * edges[1])
    ax.set_title(f"{len(x)} particles ({frac:.1%}) at step {step}, t = {pos['time'][k]:.4g}\n{_caption(d)}", fontsize=8)
    return _save(fig, out / f"snapshot_{step:06d}.{fmt}")


def eta_axes(ax, d: dict, label: str = "") -> float:
    """``eta_app / eta_0`` against time and ``eta_eff`` over its steady window
    (``rheology.steady_mean``) on ``ax``; returns eta_eff."""
    from .rheology import steady_mean

    o = d["observables"]["eta_app"]
    s = steady_mean(o["value"])
    mean, err = s["mean"], s["stderr"]
    ax.plot(o["time"], o["value"], lw=1)
    if s["n"]:
        ax.hlines(mean, o["time"][s["start"]], o["time"][-1], color="k", lw=1, ls="--")
    ax.set_xlabel("t [time units]")
    ax.set_ylabel("eta_app / eta_0")
    ax.set_title(f"{label}eta_eff = {mean:.4f}" + (f" +/- {err:.1g}" if np.isfinite(err) else ""), fontsize=8)
    return mean


def eta(d: dict, out: Path, fmt: str = "png") -> Path:
    """Apparent viscosity against time with the effective viscosity (paper Figs. 9-11)."""
    if "eta_app" not in d["observables"]:
        raise ValueError("no eta_app in this file (a rheometer run writes it)")
    fig, ax = plt.subplots(figsize=(5.6, 3.4))
    eta_axes(ax, d, f"{_caption(d)}\n")
    return _save(fig, out / f"eta.{fmt}")


def plot_file(path: str | Path, kind: str = "all", out: str | Path | None = None, step: int = -1,
              fmt: str = "png") -> list[Path]:
    """The figures ``kind`` of the run file ``path`` in ``out`` (default: beside it); ``step`` indexes
    the field snapshots or configurations (an ``InputError`` of ``--step`` outside them)."""
    if kind not in KINDS:
        raise InputError("--kind", f"must be one of {', '.join(KINDS)} (got {kind!r})")
    if fmt not in FORMATS:
        raise InputError("--format", f"must be {' or '.join(FORMATS)} (got {fmt!r})")
    d = read(path)
    out = output_dir(Path(out) if out is not None else Path(path).parent)
    if kind in ("field", "all") and "velocity" in d["fields"]:
        index_in(step, len(d["fields"]["velocity"]["step"]), "--step", "field snapshots")
    if kind in ("snapshot", "all"):
        index_in(step, len(d["position"]["step"]), "--step", "configurations")
    if kind == "eta" and "eta_app" not in d["observables"]:
        raise InputError("--kind", "no eta_app in this file (a rheometer run writes it)")
    made = []
    if kind in ("field", "all") and "velocity" in d["fields"]:
        made.append(field(d, out, step, fmt))
    elif kind == "field":
        raise InputError("--kind", "no field snapshots in this file (run with --save-fields N)")
    if kind in ("snapshot", "all"):
        made.append(snapshot(d, out, step, fmt))
    if kind in ("trajectories", "all"):
        made.append(trajectories(d, out, fmt=fmt))
    if kind == "eta" or (kind == "all" and "eta_app" in d["observables"]):
        made.append(eta(d, out, fmt))
    return made
