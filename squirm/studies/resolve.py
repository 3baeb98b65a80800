"""Solve a stored step of a run file again: the configuration ``k`` (positions, orientations)
with the run's own parameters, grid and method, against what the run recorded on it (the fluid
velocities ``u_k, w_k`` and, in the rheometer, ``eta_app``; docs/output.md).  A re-analysis of
a run (another grid, the passive solve of an active configuration) starts from here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry import Particles
from ..io import read
from ..rheology import eta_app
from ..scenes import build_method, scene_from_file


def resolve_step(path: str | Path, k: int) -> dict:
    """Re-solve configuration ``k`` of the run in ``path``: ``eta_app`` (rheometer) and the
    particle velocities, each beside the stored value and their largest relative difference."""
    d = read(path)
    K = d["complete_steps"]
    if not 0 <= k < K:
        raise InputError("--resolve", f"step {k} is not a complete step of this run (0 .. {K - 1})")
    scene = scene_from_file(d)
    c = scene.common
    P = Particles(d["position"]["value"][k], d["orientation"]["value"][k], d["alpha"], c.radius, beta=c.beta)
    method = build_method(scene.box, c)
    sol = method.solve(P)
    obs = d["observables"]
    out = {"step": k, "grid": c.grid}
    if "fluid_velocity" in obs:
        u, w = obs["fluid_velocity"]["value"][k], obs["fluid_angular_velocity"]["value"][k]
        scale = max(float(np.abs(u).max()), float(np.abs(w).max()), 1e-300)
        out["velocity_difference"] = float(max(np.abs(sol.v - u).max(), np.abs(sol.omega - w).max()) / scale)
    if scene.name == "rheometer" and "eta_app" in obs:
        m_eta = eta_app(method.fluid, sol.reaction, scene.box)
        stored = float(obs["eta_app"]["value"][k])
        out.update(eta_app=m_eta, eta_app_stored=stored, eta_app_difference=abs(m_eta - stored) / abs(stored))
    return out
