"""HDF5 output after the H5MD layout (DESIGN §5), appended and flushed step by step.

::

    /h5md                         attrs version; creator/{name, version}
    /particles/squirmers/box      attrs dimension, boundary; edges
    /particles/squirmers/{position, image, orientation, velocity, angular_velocity}/{step, time, value}
    /particles/squirmers/radius   (n,)
    /observables/<name>/{step, time, value}   step_time, min_gap, constraint_error, ...
    /parameters                   every input of the run as attributes
    /fields/{velocity, pressure}/{step, time, value}, /fields/mesh/{nodes, triangles}

``velocity.value[k]`` is the velocity computed on configuration ``k``.  Within an
appended step the ``step`` dataset is written last, so a reader that trusts only
``len(step)`` never sees a half-written entry.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from . import __version__

PARTICLES = "particles/squirmers"


def _time_series(group: h5py.Group, name: str, shape: tuple, dtype=float) -> h5py.Group:
    g = group.require_group(name)
    if "value" not in g:
        g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(256,))
        g.create_dataset("time", shape=(0,), maxshape=(None,), dtype=float, chunks=(256,))
        chunk = (max(1, min(64, 2**20 // max(1, int(np.prod(shape)) * 8))),) + tuple(max(1, k) for k in shape)
        maxshape = (None,) + tuple(k if k else None for k in shape)  # an empty axis (no particle) may not chunk
        g.create_dataset("value", shape=(0,) + shape, maxshape=maxshape, dtype=dtype, chunks=chunk)
    return g


def _append(g: h5py.Group, step: int, time: float, value) -> None:
    n = g["step"].shape[0]
    for name, v in (("value", value), ("time", time), ("step", step)):  # step last
        d = g[name]
        d.resize(n + 1, axis=0)
        d[n] = v


def _attr(v):
    if v is None:
        return "none"
    if isinstance(v, (list, tuple)):
        return json.dumps(list(v))
    if isinstance(v, Path):
        return str(v)
    return v


class Writer:
    """Appends a run to one HDF5 file; the file is valid after every ``flush``."""

    def __init__(self, path: str | Path, box, particles, parameters: dict, mesh=None, mode: str = "w"):
        self.path = Path(path)
        self.f = h5py.File(self.path, mode)
        f = self.f
        if mode == "w":
            h = f.create_group("h5md")
            h.attrs["version"] = np.array([1, 1])
            c = h.create_group("creator")
            c.attrs["name"] = "squirm"
            c.attrs["version"] = __version__
            a = h.create_group("author")
            a.attrs["name"] = "squirm user"
            pg = f.create_group(PARTICLES)
            b = pg.create_group("box")
            b.attrs["dimension"] = 2
            b.attrs["boundary"] = np.array(box.boundary, dtype="S8")
            b.create_dataset("edges", data=box.lengths)
            pg.create_dataset("radius", data=np.full(len(particles), particles.R))
            pg.create_dataset("alpha", data=particles.alpha)
            par = f.create_group("parameters")
            for k, v in parameters.items():
                par.attrs[k] = _attr(v)
            par.attrs["code_version"] = __version__
            if mesh is not None:
                m = f.create_group("fields/mesh")
                m.create_dataset("nodes", data=mesh.p.T)
                m.create_dataset("triangles", data=mesh.t.T.astype(np.int64))
                m.create_dataset("node_map", data=mesh.node_map)
        self.n = len(particles)
        pg = f[PARTICLES]
        self.g = {
            "position": _time_series(pg, "position", (self.n, 2)),
            "image": _time_series(pg, "image", (self.n, 2), np.int64),
            "orientation": _time_series(pg, "orientation", (self.n,)),
            "velocity": _time_series(pg, "velocity", (self.n, 2)),
            "angular_velocity": _time_series(pg, "angular_velocity", (self.n,)),
        }

    def configuration(self, step: int, time: float, particles) -> None:
        _append(self.g["image"], step, time, particles.image)
        _append(self.g["orientation"], step, time, particles.theta)
        _append(self.g["position"], step, time, particles.x)

    def velocities(self, step: int, time: float, v, omega) -> None:
        _append(self.g["angular_velocity"], step, time, omega)
        _append(self.g["velocity"], step, time, v)

    def observable(self, name: str, step: int, time: float, value) -> None:
        value = np.asarray(value, dtype=float)
        g = _time_series(self.f.require_group("observables"), name, value.shape)
        _append(g, step, time, value)

    def field(self, name: str, step: int, time: float, value) -> None:
        value = np.asarray(value, dtype=float)
        g = _time_series(self.f.require_group("fields"), name, value.shape)
        _append(g, step, time, value)

    def record(self, rec, observables: dict | None = None) -> None:
        """One step: configuration k, the velocities computed on it, observables."""
        self.configuration(rec.step, rec.time, rec.particles)
        self.velocities(rec.step, rec.time, rec.v, rec.omega)
        for k, v in (observables or {}).items():
            self.observable(k, rec.step, rec.time, v)

    def flush(self) -> None:
        self.f.flush()

    def close(self) -> None:
        if self.f.id.valid:
            self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _read_series(g: h5py.Group) -> dict:
    n = g["step"].shape[0]
    return {"step": g["step"][:n], "time": g["time"][:n], "value": g["value"][:n]}


def read(path: str | Path) -> dict:
    """Everything a run wrote, as numpy arrays and dicts (complete steps only)."""
    out: dict = {}
    with h5py.File(path, "r") as f:
        pg = f[PARTICLES]
        out["box"] = {
            "edges": pg["box/edges"][()],
            "boundary": [b.decode() for b in pg["box"].attrs["boundary"]],
            "dimension": int(pg["box"].attrs["dimension"]),
        }
        out["radius"] = pg["radius"][()]
        out["alpha"] = pg["alpha"][()]
        for name in ("position", "image", "orientation", "velocity", "angular_velocity"):
            out[name] = _read_series(pg[name])
        out["observables"] = {k: _read_series(g) for k, g in f.get("observables", {}).items()}
        out["parameters"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in f["parameters"].attrs.items()}
        out["fields"] = {}
        if "fields" in f:
            for k, g in f["fields"].items():
                if k == "mesh":
                    out["mesh"] = {kk: g[kk][()] for kk in g}
                else:
                    out["fields"][k] = _read_series(g)
        out["h5md"] = {"version": f["h5md"].attrs["version"], "creator": dict(f["h5md/creator"].attrs)}
    return out
