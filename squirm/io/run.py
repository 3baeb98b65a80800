"""``squirm.load(path)``: a run file as numpy arrays, for analysis in Python.

For a run of ``K`` complete steps of ``n`` particles (``read`` has the whole file as dicts):

    time              (K,)        t_k = k dt, the time at the start of step k [time units]
    position          (K', n, 2)  configurations 0 .. K' - 1, box units, wrapped into the box
    unwrapped         (K', n, 2)  position + image * box lengths: continuous trajectories
    orientation       (K', n)     theta [radians]; the swimming direction is (cos, sin)
    velocity          (K, n, 2)   the velocity of the update from configuration k to k + 1
    angular_velocity  (K, n)      omega [radians / time]
    eta_app           (K,)        the rheometer's apparent viscosity per step, else None

``K' = K + 1`` for a run that ended normally (the final configuration is kept) and ``K``
for one that was interrupted.  ``parameters`` holds every input of the run (``/parameters``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .h5md import read


@dataclass(frozen=True)
class Run:
    path: Path
    parameters: dict
    radius: np.ndarray
    box_lengths: np.ndarray
    time: np.ndarray
    position: np.ndarray
    unwrapped: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    eta_app: np.ndarray | None
    observables: dict

    @property
    def steps(self) -> int:
        """Complete steps ``K``."""
        return len(self.time)


def load(path: str | Path) -> Run:
    """The complete steps of the run file ``path`` (module docstring); a damaged or foreign file
    raises ``DamagedFileError``."""
    d = read(path)
    L = np.asarray(d["box"]["edges"], float)
    x = np.asarray(d["position"]["value"], float)
    obs = {k: np.asarray(v["value"]) for k, v in d["observables"].items()}
    return Run(path=Path(path), parameters=dict(d["parameters"]), radius=np.asarray(d["radius"], float),
               box_lengths=L, time=np.asarray(d["velocity"]["time"], float), position=x,
               unwrapped=x + np.asarray(d["image"]["value"], float) * L,
               orientation=np.asarray(d["orientation"]["value"], float),
               velocity=np.asarray(d["velocity"]["value"], float),
               angular_velocity=np.asarray(d["angular_velocity"]["value"], float),
               eta_app=obs.get("eta_app"), observables=obs)
