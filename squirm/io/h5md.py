"""HDF5 output after the H5MD layout (docs/output.md), appended and flushed step by step.

::

    /h5md                         attrs version; creator/{name, version}
    /particles/squirmers/box      attrs dimension, boundary, wall_speed; edges
    /particles/squirmers/{position, image, orientation, velocity, angular_velocity}/{step, time, value}
    /particles/squirmers/radius   (n,)
    /observables/<name>/{step, time, value}   step_time, min_gap, fluid_velocity, ...
    /integrity/crc32/{step, time, value}      CRC-32 of every per-step value of step k
    /parameters                   every input of the run as attributes
    /fields/{velocity, pressure}/{step, time, value}, /fields/mesh/{nodes, triangles}

``velocity.value[k]`` is the velocity of the update from configuration ``k`` to
``k + 1``.  Crash safety: the file is written in HDF5's SWMR mode (from the
first flushed step on), whose ordered metadata writes leave a file that opens
whenever the writer is killed, SIGKILL included; the CRC of step ``k`` is
written after all of its values, so a reader trusts step ``k`` only if its CRC
is there and matches (a truncated or half-written step is dropped, not shown).
"""

from __future__ import annotations

import json
import os
import zlib
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from .._version import __version__
from ..errors import DamagedFileError
from . import trajectory
from .repair import needs_repair, repaired_copy, superblock

PARTICLES = "particles/squirmers"
SERIES = ("position", "image", "orientation", "velocity", "angular_velocity")
CRC = "integrity/crc32"
META_BLOCK = 2**20  # metadata aggregated at the front, so the tail of a file holds the newest steps' data


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def is_hdf5(path: Path) -> bool:
    """The HDF5 format signature at offset 0, 512, 1024, 2048, ... (the places the format
    allows for the superblock)."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        off = 0
        while off + 8 <= size:
            fh.seek(off)
            if fh.read(8) == HDF5_SIGNATURE:
                return True
            off = 512 if off == 0 else 2 * off
    return False


def _time_series(group: h5py.Group, name: str, shape: tuple, dtype=float) -> h5py.Group:
    g = group.require_group(name)
    if "value" not in g:
        g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(256,))
        g.create_dataset("time", shape=(0,), maxshape=(None,), dtype=float, chunks=(256,))
        chunk = (1,) + tuple(max(1, k) for k in shape)  # one step per chunk: the newest data at the end of the file
        maxshape = (None,) + tuple(k if k else None for k in shape)  # an empty axis (no particle) may not chunk
        g.create_dataset("value", shape=(0,) + shape, maxshape=maxshape, dtype=dtype, chunks=chunk)
    return g


def _append(g: h5py.Group, step: int, time: float, value) -> None:
    n = g["step"].shape[0]
    for name, v in (("value", value), ("time", time), ("step", step)):  # step last
        d = g[name]
        d.resize(n + 1, axis=0)
        d[n] = v


def _crc(step: int, time: float, values) -> int:
    """CRC-32 of a step: its number, time and every per-step value (in a fixed order)."""
    c = zlib.crc32(np.array([step], np.int64).tobytes() + np.array([time], float).tobytes())
    for v in values:
        c = zlib.crc32(np.ascontiguousarray(v).tobytes(), c)
    return c


def _attr(v):
    if v is None:
        return "none"
    if isinstance(v, (list, tuple)):
        return json.dumps(list(v))
    if isinstance(v, Path):
        return str(v)
    return v


class Writer:
    """Appends a run to one HDF5 file; after every ``flush`` the file is complete up to
    the last recorded step, and stays readable if the process dies at any moment."""

    def __init__(self, path: str | Path, box, particles, parameters: dict, mesh=None, mode: str = "w"):
        self.path = Path(path)
        self.f = h5py.File(self.path, mode, libver="latest", meta_block_size=META_BLOCK)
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
            b.attrs["wall_speed"] = np.array(box.wall_speed, dtype=float)
            b.create_dataset("edges", data=box.lengths)
            pg.create_dataset("radius", data=np.full(len(particles), particles.R))
            pg.create_dataset("alpha", data=particles.alpha)
            ini = pg.create_group("initial")  # configuration 0, for a resume before step 0 completed
            ini.create_dataset("position", data=particles.x.reshape(-1, 2))
            ini.create_dataset("orientation", data=particles.theta)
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
        self.crc = _time_series(f, CRC, (), np.int64)
        self.swmr = False
        if mode != "w" and self.crc["step"].shape[0]:  # appending after step 0: every series exists
            self._start_swmr()

    def _start_swmr(self) -> None:
        self.f.swmr_mode = True
        self.swmr = True

    def configuration(self, step: int, time: float, particles) -> None:
        _append(self.g["image"], step, time, particles.image)
        _append(self.g["orientation"], step, time, particles.theta)
        _append(self.g["position"], step, time, particles.x)

    def velocities(self, step: int, time: float, v, omega) -> None:
        _append(self.g["angular_velocity"], step, time, omega)
        _append(self.g["velocity"], step, time, v)

    def _series(self, group: str, name: str, value: np.ndarray) -> h5py.Group:
        if self.swmr and name not in self.f.get(group, {}):
            raise RuntimeError(f"{group}/{name} first written after step 0: every series must start at step 0")
        return _time_series(self.f.require_group(group), name, value.shape)

    def observable(self, name: str, step: int, time: float, value) -> None:
        value = np.asarray(value, dtype=float)
        _append(self._series("observables", name, value), step, time, value)

    def field(self, name: str, step: int, time: float, value) -> None:
        value = np.asarray(value, dtype=float)
        _append(self._series("fields", name, value), step, time, value)

    def record(self, rec, observables: dict | None = None) -> None:
        """One step: configuration k, the velocities of the update, observables; its CRC last."""
        self.configuration(rec.step, rec.time, rec.particles)
        self.velocities(rec.step, rec.time, rec.v, rec.omega)
        obs = {k: np.asarray(v, dtype=float) for k, v in (observables or {}).items()}
        for k, v in obs.items():
            self.observable(k, rec.step, rec.time, v)
        values = [np.asarray(x) for x in (rec.particles.x, rec.particles.image, rec.particles.theta, rec.v, rec.omega)]
        values += [obs[k] for k in sorted(obs)]
        _append(self.crc, rec.step, rec.time, _crc(rec.step, rec.time, values))

    def flush(self) -> None:
        self.f.flush()
        if not self.swmr:  # every series now exists (step 0 written): switch to crash-safe appends
            self._start_swmr()

    def close(self) -> None:
        """Close the file, after writing the XDMF side file of its field snapshots (if any)."""
        if self.f.id.valid:
            from .xdmf import write_xdmf

            self.f.flush()
            write_xdmf(self.path, self.f)
            self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@contextmanager
def open_file(path: str | Path):
    """Open a run read-only: also while it is being written, after its writer was
    killed (SWMR read) and after its tail was cut (a padded copy, ``h5repair``)."""
    path = Path(path)
    tmp = None
    try:
        hdf5 = is_hdf5(path)
    except OSError as e:
        raise DamagedFileError(f"{path}: cannot be read ({e.strerror or e})") from None
    if not hdf5:
        raise DamagedFileError(f"{path}: not an HDF5 file")
    sb = superblock(path)
    if sb is not None and not sb.intact:  # HDF5's SWMR read of it retries without end
        raise DamagedFileError(f"{path}: an HDF5 file whose superblock is damaged (its checksum fails)")
    try:
        if needs_repair(path):
            tmp = repaired_copy(path, path.with_name(f".{path.name}.repair-tmp"))
            f = h5py.File(tmp, "r", locking=False)
        else:
            f = h5py.File(path, "r", swmr=bool(sb and sb.flags), locking=False)
    except OSError as e:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise DamagedFileError(f"{path}: an HDF5 file that HDF5 cannot open ({e})") from None
    try:
        yield f
    finally:
        f.close()
        if tmp is not None:
            tmp.unlink(missing_ok=True)


def _step_groups(f: h5py.File) -> list[h5py.Group]:
    obs = f.get("observables", {})
    return [f[PARTICLES][s] for s in SERIES] + [obs[name] for name in sorted(obs)]


def steps_written(f: h5py.File) -> int:
    """Number of leading steps every series has a row for, from the dataset shapes alone
    (no value read, no CRC checked): ``complete_steps`` unless a step is damaged, never
    less.  Cheap enough to poll the files of a running campaign every few seconds."""
    pg = f[PARTICLES]
    if CRC not in f:  # written before the integrity record existed: trust the step counters
        return int(min(pg[n]["step"].shape[0] for n in ("velocity", "angular_velocity")))
    return int(min([f[CRC]["step"].shape[0]] + [g[d].shape[0] for g in _step_groups(f) for d in ("step", "value")]))


def complete_steps(f: h5py.File) -> int:
    """Number of leading steps whose every value is present and matches its CRC."""
    n = steps_written(f)
    if CRC not in f:
        return n
    groups = _step_groups(f)
    steps, times, crcs = (f[CRC][d][:n] for d in ("step", "time", "value"))
    values = [g["value"][:n] for g in groups]
    for k in range(n):
        if steps[k] != steps[0] + k or _crc(int(steps[k]), float(times[k]), [v[k] for v in values]) != crcs[k]:
            return k
    return n


def _read_series(g: h5py.Group, n: int | None = None) -> dict:
    m = g["step"].shape[0] if n is None else min(n, g["step"].shape[0])
    return {"step": g["step"][:m], "time": g["time"][:m], "value": g["value"][:m]}


def read(path: str | Path) -> dict:
    """Everything a run wrote, as numpy arrays and dicts: the complete steps only (a trajectory
    file of ``io.trajectory`` gives the same dict, without fields).

    ``position`` etc. hold configurations ``0..K-1`` plus, for a run that ended
    normally, the final configuration ``K``; ``velocity`` and the observables the
    ``K`` complete steps; ``complete_steps = K``; ``damaged`` is true if entries
    after the last complete step were dropped.
    """
    with open_file(path) as f:
        try:
            compact = trajectory.is_trajectory(f)
        except Exception as e:  # its attributes cannot be read
            raise DamagedFileError(f"{path}: an HDF5 file damaged beyond reading its attributes ({e})") from None
        if compact:  # a run's compact trajectory (``io.trajectory``)
            try:
                return trajectory.read(f)
            except Exception as e:  # any content that is not what ``trajectory.write`` writes
                raise DamagedFileError(f"{path}: a squirm trajectory file damaged ({type(e).__name__}: {e})") from None
        try:
            missing = [g for g in (PARTICLES, "parameters") if g not in f]
        except Exception as e:  # the links themselves cannot be read
            raise DamagedFileError(f"{path}: an HDF5 file damaged beyond reading its groups ({e})") from None
        if missing:
            raise DamagedFileError(f"{path}: an HDF5 file but not a squirm run (no /{missing[0]})")
        try:
            return _read(f)
        except Exception as e:  # any content that is not what the writer writes
            try:
                K = complete_steps(f)
            except Exception:
                K = 0
            raise DamagedFileError(f"{path}: a squirm run damaged beyond step {K} "
                                   f"({type(e).__name__}: {e})") from None


def export_trajectory(path: str | Path, out: str | Path) -> Path:
    """The trajectory file (``io.trajectory``) of the run file ``path``, written to ``out``."""
    return trajectory.write(read(path), out)


def box_of(d: dict):
    """The ``Box`` of a run read by ``read``."""
    from ..geometry import Box

    b = d["box"]
    return Box(float(b["edges"][0]), float(b["edges"][1]), tuple(s == "periodic" for s in b["boundary"]),
               tuple(b["wall_speed"]))


def _final_is_valid(out: dict, K: int) -> bool:
    """The configuration after the last step (not covered by a CRC) must be the one the
    stepper computes from step ``K - 1``: ``wrap(x + dt v)``, bit for bit."""
    x, img = out["position"]["value"], out["image"]["value"]
    if len(x) != K + 1 or K == 0:
        return len(x) <= K + 1  # nothing to check beyond the complete steps
    box = box_of(out)
    if not box.is_finite:
        return False  # a damaged box (a cut file reads zeros): the step cannot be recomputed
    dt = float(out["parameters"]["dt"])
    xn, di = box.wrap(x[K - 1] + dt * out["velocity"]["value"][K - 1])
    th = out["orientation"]["value"][K - 1] + dt * out["angular_velocity"]["value"][K - 1]
    return (np.array_equal(xn, x[K]) and np.array_equal(img[K - 1] + di, img[K])
            and np.array_equal(th, out["orientation"]["value"][K])
            and out["position"]["step"][K] == K + out["position"]["step"][0])


def _read(f: h5py.File) -> dict:
    K = complete_steps(f)
    pg = f[PARTICLES]
    written = f[CRC]["step"].shape[0] if CRC in f else K
    out: dict = {"complete_steps": K, "damaged": K < written}
    out["box"] = {
        "edges": pg["box/edges"][()],
        "boundary": [b.decode() for b in pg["box"].attrs["boundary"]],
        "dimension": int(pg["box"].attrs["dimension"]),
        "wall_speed": tuple(float(s) for s in pg["box"].attrs.get("wall_speed", (0.0, 0.0))),
    }
    out["radius"] = pg["radius"][()]
    out["alpha"] = pg["alpha"][()]
    if "initial" in pg:
        out["initial"] = (pg["initial/position"][()], pg["initial/orientation"][()])
    out["parameters"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in f["parameters"].attrs.items()}
    for name in ("position", "image", "orientation"):  # + the configuration after the last step, if sound
        out[name] = _read_series(pg[name], K + 1)
    for name in ("velocity", "angular_velocity"):
        out[name] = _read_series(pg[name], K)
    if not _final_is_valid(out, K):
        out["damaged"] = out["damaged"] or len(out["position"]["step"]) > K
        for name in ("position", "image", "orientation"):
            out[name] = {k: v[:K] for k, v in out[name].items()}
    out["observables"] = {k: _read_series(g, K) for k, g in f.get("observables", {}).items()}
    out["fields"] = {}
    if "fields" in f:
        last = int(out["velocity"]["step"][-1]) if K else -1
        for k, g in f["fields"].items():
            if k == "mesh":
                out["mesh"] = {kk: g[kk][()] for kk in g}
            else:
                s = _read_series(g)
                keep = s["step"] <= last
                out["fields"][k] = {kk: vv[keep] for kk, vv in s.items()}
    out["h5md"] = {"version": f["h5md"].attrs["version"], "creator": dict(f["h5md/creator"].attrs)}
    return out


def rewrite_prefix(path: str | Path, K: int) -> None:
    """Replace ``path`` by a copy holding its first ``K`` complete steps (for ``--resume``).

    The copy is written beside the file and renamed over it only when closed, so an
    interruption here leaves the original untouched.  Configurations are cut to
    ``K`` (configuration ``K`` is recomputed from step ``K - 1``).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.resume-tmp")
    try:
        _copy_prefix(path, tmp, K)
    except (OSError, RuntimeError, KeyError, ValueError) as e:  # objects the writer did not write
        tmp.unlink(missing_ok=True)
        if isinstance(e, DamagedFileError):
            raise
        raise DamagedFileError(f"{path}: a squirm run damaged beyond step {K}: it cannot be copied "
                               f"({type(e).__name__}: {e})") from None
    os.replace(tmp, path)


def _copy_prefix(path: Path, tmp: Path, K: int) -> None:
    """The copy of ``rewrite_prefix``, written to ``tmp``."""
    with open_file(path) as src, h5py.File(tmp, "w", libver="latest") as dst:
        for name in src:
            src.copy(src[name], dst, name=name)
        first = {}

        def trim(name, obj):
            if isinstance(obj, h5py.Group) and "step" in obj and "value" in obj and not name.startswith("fields"):
                for d in ("step", "time", "value"):
                    obj[d].resize(min(K, obj[d].shape[0]), axis=0)
            elif isinstance(obj, h5py.Group) and name.startswith("fields/") and "step" in obj:
                first[name] = obj

        dst.visititems(trim)
        last = int(dst[PARTICLES]["velocity"]["step"][K - 1]) if K else -1
        for g in first.values():
            m = int(np.searchsorted(g["step"][:], last, side="right"))
            for d in ("step", "time", "value"):
                g[d].resize(m, axis=0)
