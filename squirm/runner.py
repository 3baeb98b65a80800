"""Glue between a scene, the stepper and the writer: builds, runs, records.

The stepper does no I/O; the writer knows no physics; this module is the only
place where the two meet (Dedalus-style: problem, solver and output handlers
apart, output cadence declared once).
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from .geometry import Particles
from .io import Run, Writer
from .scenes import Scene, build_method
from .stepper import Simulation, min_gap


@dataclass
class RunResult:
    """What a run did: ``steps`` done now (``records``: their summary numbers, one dict a step),
    whether a signal (``signal``) interrupted it, the step index and configuration it ended at
    (``final_step``, ``final``) and that configuration's smallest gap."""

    path: Path
    steps: int
    interrupted: bool
    records: list
    h: float | None  # the mesh's (None for a mesh-free method)
    dx: float | None
    setup_time: float
    signal: int | None
    final_step: int
    final: Particles
    min_gap_final: float


@contextmanager
def _graceful():
    """SIGINT/SIGTERM finish the current step; the loop checks ``flag``.  Off the main
    thread (a Dask worker's executor) signals stay with the host process."""
    flag = {"sig": None}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        flag["sig"] = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def keep_freed_memory() -> bool:
    """Keep the memory a step frees in the process for the next step (glibc only).

    By default glibc returns every block above its mmap threshold to the kernel on ``free``,
    so each step faults the same large arrays in again, 4 KiB at a time (measured in
    research/step_performance/README.md).  ``mallopt(M_MMAP_MAX, 0)`` puts every block in the heap and
    ``mallopt(M_TRIM_THRESHOLD, -1)`` never gives its free top back (a finite threshold still gives
    back what PARDISO frees after each solve once the setup left a small heap, and the next
    factorisation faults it in again); the arithmetic is untouched (bit-identical velocities),
    the memory held is the peak.  No-op off
    glibc or with ``SQUIRM_GLIBC_DEFAULTS=1`` (the benchmark's baseline).  True if both took."""
    import ctypes
    import ctypes.util
    import os

    if os.environ.get("SQUIRM_GLIBC_DEFAULTS") == "1":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    M_TRIM_THRESHOLD, M_MMAP_MAX = -1, -4  # malloc.h
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, -1))


def run_scene(scene: Scene, out: Path, quiet: bool = False, console: Console | None = None,
              resumed: Run | None = None, n_steps: int | None = None) -> RunResult:
    """Run ``scene`` and write it to ``out``; with ``resumed`` (``out`` loaded, cut to its complete
    steps), append to ``out`` after its last complete step (``Simulation.resume``).

    ``n_steps``: steps to do now (default: the scene's total minus those done).
    A ``DivergenceError`` closes the file (valid up to the last good step) and propagates.
    """
    console = console or Console(stderr=True)
    c = scene.common
    keep_freed_memory()
    t0 = time.perf_counter()
    method = build_method(scene.box, c)
    method.check(scene.particles)  # before the file is written
    setup = time.perf_counter() - t0
    params = {**scene.parameters(), **method.parameters(), "n_particles": len(scene.particles)}
    contacts = None
    if len(scene.particles) > 1 or not all(scene.box.periodic):  # nothing to collide with otherwise
        from .contact import Contacts

        contacts = Contacts(h=c.margin, solver=c.contact)
    K = resumed.steps if resumed is not None else 0
    sim = Simulation.resume(resumed, K, scene.box, scene.particles, method, c.dt, project=contacts,
                            integrator=c.integrator)
    n = c.n_steps() - K if n_steps is None else n_steps
    records = []
    signum = None
    writer = (Writer(out, scene.box, scene.particles, params, mesh=method.mesh if c.save_fields else None)
              if resumed is None else Writer(out, scene.box, scene.particles, params, mode="a"))
    with writer as w, _graceful() as flag:
        progress = Progress(
            TextColumn(f"[bold]{scene.name}"), BarColumn(), MofNCompleteColumn(), TextColumn("steps"),
            TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[info]}"),
            console=console, disable=quiet, transient=False,
        )
        try:
            with progress:
                task = progress.add_task("run", total=max(n, 0), info="")
                for rec in sim.run(max(n, 0)):
                    records.append(_write_step(w, rec, method, contacts, c))
                    speed = float(np.max(np.linalg.norm(rec.v, axis=1))) if len(rec.v) else 0.0
                    progress.update(task, advance=1, info=f"min gap {rec.min_gap:.3g}  max speed {speed:.4g}  "
                                                          f"{rec.step_time:.2f} s/step")
                    if flag["sig"] is not None:
                        signum = flag["sig"]
                        break
        finally:  # also after a DivergenceError: the file ends with the last good step
            w.configuration(sim.step_index, sim.time, sim.particles)
            w.flush()
    return RunResult(Path(out), len(records), signum is not None, records, params.get("h"), params.get("dx"), setup,
                     signum, sim.step_index, sim.particles, min_gap(scene.box, sim.particles))


def _write_step(w: Writer, rec, method, contacts, c) -> dict:
    """Observables of one step to the file (then flush); the summary numbers returned."""
    sol = rec.solution
    obs = {
        "step_time": rec.step_time,
        "min_gap": rec.min_gap,
        "constraint_error": sol.constraint_error,
        "solve_residual": sol.residual,
        "fluid_velocity": rec.u,
        "fluid_angular_velocity": rec.w,
    }
    if sol.eta_app is not None:
        obs["eta_app"] = sol.eta_app
    obs.update(method.observables(sol))
    contact_s = 0.0
    if contacts is not None:
        obs["active_contacts"] = contacts.active
        contact_s = contacts.seconds
    w.record(rec, obs)
    if c.save_fields and rec.step % c.save_fields == 0:
        for name, values in method.fields(sol).items():
            w.field(name, rec.step, rec.time, values)
    w.flush()
    return {"v": rec.v, "omega": rec.omega, "step_time": rec.step_time, "contact_s": contact_s,
            "active": contacts.active if contacts is not None else 0,
            "constraint_error": sol.constraint_error, "residual": sol.residual,
            "theta": rec.particles.theta,
            "timings": sol.timings, "min_gap": rec.min_gap, "eta_app": sol.eta_app,
            "series_terms": obs.get("series_terms")}


def resume(path: Path, t_end: float | None = None, steps: int | None = None, quiet: bool = False,
           console: Console | None = None) -> tuple[Scene, RunResult]:
    """Continue the run in ``path`` from its last complete step (``squirm run --resume``).

    The scene is rebuilt from the parameters stored in the file and the stepper continues
    from its last complete step ``K`` (``Simulation.resume``), so the continuation equals an
    uninterrupted run.  ``t_end`` / ``steps`` replace the stored total.
    """
    from .io import DamagedFileError, load, rewrite_prefix
    from .scenes import InputError, scene_from_file

    run = load(path)
    try:
        scene = scene_from_file(run, t_end, steps)
    except InputError as e:
        if e.option == "--resume":
            raise
        raise InputError("--resume", f"{path}: a stored parameter is refused ({e})") from None
    except (KeyError, ValueError, TypeError) as e:  # parameters the writer does not write
        raise DamagedFileError(f"{path}: a squirm run whose /parameters cannot be read "
                               f"({type(e).__name__}: {e})") from None
    rewrite_prefix(path, run.steps)
    return scene, run_scene(scene, path, quiet=quiet, console=console, resumed=run)
