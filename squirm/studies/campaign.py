"""``squirm viscosity``: active against passive effective viscosity (paper §6.4, Figs. 9-12),
as a campaign: checked options, a plan with its wall-time estimate, runs on Dask, the results.

For each area fraction and seed, two rheometer runs from the same initial configuration
(same seed): squirmers at the shear parameter ``Phi`` (eq. 24) and passive disks, and one
active run per ``beta`` where several are asked for.  The runs are the points of a sweep
(``studies.sweep``: one file per run, a manifest, reruns that skip finished runs and resume
interrupted ones); their results are ``studies.viscosity``'s.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scenes import Common, check_common, parse_list, planned_steps
from .provenance import provenance
from .sweep import Point, file_state, run_sweep
from .viscosity import RheometerSeries, collect, figures, read_series, run_id, write_results

# Common fields passed to every run, as `squirm run rheometer` options
OPTIONS = ("grid", "tol", "margin", "radius", "method", "element", "dt", "t_end", "eps", "mesh", "solver", "contact",
           "integrator")
PAPER_COUNTS = "150,300,450"  # paper §6.4: the rheometer's suspensions


def campaign_fractions(n: str | None, fractions: str | None, radius: float) -> list[float]:
    """The area fractions of ``squirm viscosity``: ``--fractions`` as given, else the disk
    counts ``--n`` (the paper's 150, 300, 450 by default) as the fractions they fill in the
    unit box, ``k pi R^2`` (the placement rounds back to exactly ``k`` disks)."""
    if n is not None and fractions is not None:
        raise InputError("--n", "give --n or --fractions, not both")
    if fractions is not None:
        fr = parse_list(fractions, "--fractions", positive=True)
        bad = [f for f in fr if not 0 < f <= 0.5]
        if bad:
            raise InputError("--fractions", f"each must be in (0, 0.5] (got {bad[0]:g})")
        return fr
    if not (math.isfinite(radius) and radius > 0):
        raise InputError("--radius", f"must be > 0 (got {radius:g})")
    counts = parse_list(n or PAPER_COUNTS, "--n", int, positive=True, distinct=True)
    fr = [k * math.pi * radius**2 for k in counts]
    for k, f in zip(counts, fr):
        if f > 0.5:
            raise InputError("--n", f"{k} disks of R = {radius:g} fill {f:.3g} of the box, more than 0.5")
    return fr


@dataclass
class Campaign:
    """The runs of one ``squirm viscosity`` command, checked, with where and how they run."""

    points: list[Point]
    out: Path
    workers: int
    scheduler: str | None


def prepare(*, phi: float, n: str | None, fractions: str | None, seeds: str, beta: str, shear_rate: float,
            workers: int | None, scheduler: str | None, out: Path, **common) -> Campaign:
    """Every option of ``squirm viscosity`` checked (``InputError`` naming the first bad one), and
    its runs: ``common`` holds the options each run shares (``Common``'s fields: grid, tol, margin,
    radius, method, element, dt, t_end, integrator, contact)."""
    fr = campaign_fractions(n, fractions, common["radius"])
    sd = parse_list(seeds, "--seeds", int, nonnegative=True, distinct=True)
    betas = parse_list(beta, "--beta", distinct=True)
    if not phi > 0:
        raise InputError("--phi", f"must be > 0 (got {phi:g})")
    if shear_rate == 0:
        raise InputError("--shear-rate", "must not be 0 (nothing to measure)")
    if workers is not None and workers < 1:
        raise InputError("--workers", f"must be >= 1 (got {workers})")
    c = Common(**common)
    for b in betas:  # each run resolves (and records) its own grid: the checked copies are not kept
        check_common(replace(c, beta=b), scene="rheometer")
    if out.exists() and not out.is_dir():
        raise InputError("--out", f"{out} is not a directory")
    return Campaign(points(asdict(c), fr, phi, shear_rate, sd, betas), out, workers or max(1, os.cpu_count() or 1),
                    scheduler)


def estimate(c: Campaign, note=print) -> tuple[list[RunPlan], float | None, str]:
    """The plan, its wall-time estimate and how that was made.  Where no run has recorded a step,
    two steps of the densest run to go are timed first (``probe``; ``note`` says so); a failed
    timing run is a ``RuntimeError``."""
    plans = plan(c.points, c.out)
    setup, how = 0.0, "recorded step times"
    if eta_seconds(plans, c.workers) is None:
        todo = [r for r in plans if r.remaining and r.step_s is None]
        densest = max(todo, key=lambda r: r.point.options["fraction"])
        note(f"timing two steps of {densest.point.id} for the estimate ...")
        s, setup = probe(densest.point, c.workers)
        for r in todo:
            r.step_s, r.source = s, f"measured on {densest.point.id}"
        how = f"a measured step of the densest run to start, {setup:.0f} s setup per run"
    return plans, eta_seconds(plans, c.workers, setup), how


def execute(c: Campaign, plans: list[RunPlan], prov: dict, bar=None) -> list[dict]:
    """Run what the plan has left (``run_campaign``; a run finished elsewhere and kept as its CSV
    export is not run again), with ``bar(total, done0)`` a context manager yielding the callbacks
    ``progress`` and ``finished``; returns the manifest rows of the runs not done."""
    todo = [r for r in plans if r.state != "exported"]
    if not todo:
        return []
    total, done0 = sum(r.planned for r in todo), sum(r.done for r in todo)
    with (bar(total, done0) if bar else contextlib.nullcontext((None, None))) as (progress, finished):
        m = run_campaign([r.point for r in todo], c.out, c.workers, c.scheduler, progress, finished, prov=prov)
    return [r for r in m.rows.values() if r["status"] != "done"]


def results(out: Path, prov: dict) -> list[dict]:
    """The tables, exports and figures of every run in ``out`` (a campaign may be run in pieces:
    ``--n``, ``--seeds``), from ``studies.viscosity``; returns the per-fraction rows."""
    runs = collect(out)
    rows = write_results(out, runs, prov)
    figures(runs, out, {r.id: out / f"{r.id}.h5" for r in runs})
    return rows


def status(directory: Path) -> list[RheometerSeries]:
    """The runs of ``squirm viscosity --status DIR``, or an ``InputError``."""
    if not directory.is_dir():
        raise InputError("--status", f"{directory} is not a directory")
    runs = collect(directory)
    if not runs:
        raise InputError("--status", f"{directory} holds no rheometer runs (rheometer_*.h5 or eta_app/*.csv)")
    return runs


def points(common: dict, fractions: list[float], phi: float, shear_rate: float, seeds: list[int],
           betas: list[float] = (0.0,)) -> list[Point]:
    """Per fraction and seed (one seed, one initial configuration): the passive run and an active
    run for each ``beta`` (the passive disks do not depend on it)."""
    base = {k.replace("_", "-"): common[k] for k in OPTIONS if common.get(k) is not None}
    pts = []
    for f in fractions:
        for seed in seeds:
            for kind, beta in [("active", b) for b in betas] + [("passive", 0.0)]:
                opts = {**base, "fraction": f, "shear-rate": shear_rate, "phi": phi, "passive": kind == "passive"}
                if beta:
                    opts["beta"] = beta
                pts.append(Point(run_id(f, kind, seed, beta), "rheometer", opts, int(seed)))
    return pts


def point_steps(point: Point) -> int:
    """The steps a campaign's run plans, ``ceil(t_end / dt)``."""
    return planned_steps({"t_end": point.options["t-end"], "dt": point.options["dt"]})


# -- the plan -------------------------------------------------------------------------------

@dataclass
class RunPlan:
    point: Point
    path: Path
    planned: int
    done: int  # complete steps in its file
    state: str  # done, partial, missing; exported: done, kept only as its eta_app CSV (not run again)
    step_s: float | None = None  # seconds per step: recorded in its file, or borrowed (source)
    source: str = ""

    @property
    def remaining(self) -> int:
        return 0 if self.state in ("done", "exported") else self.planned - self.done


def _recorded(path: Path) -> tuple[int, float | None, float]:
    """(complete steps, median seconds per step after the first, total seconds) of a run file."""
    from ..io import DamagedFileError, load

    try:
        run = load(path)
    except (DamagedFileError, OSError, KeyError):
        return 0, None, 0.0
    st = run.observables.get("step_time", np.zeros(0))
    K = run.steps
    return K, (float(np.median(st[1:])) if len(st) > 1 else None), float(np.sum(st))


def _written(path: Path) -> int:
    """Steps a run file has rows for (``io.steps_written``: shapes only, for the progress
    bar), 0 for a missing or unreadable file."""
    from ..io import DamagedFileError, open_file, steps_written

    if not path.exists():
        return 0
    try:
        with open_file(path) as f:
            return steps_written(f)
    except (DamagedFileError, OSError, KeyError):
        return 0


# options of a campaign's run that a file found under its name must have been run with
SAME = {"dt": float, "t-end": float, "integrator": str, "radius": float, "method": str, "margin": float,
        "phi": float, "shear-rate": float, "passive": bool, "beta": float, "grid": int, "contact": str}


def mismatch(point: Point, path: Path) -> str | None:
    """The first option the run in ``path`` was made with otherwise than ``point`` asks, or None."""
    from ..io import DamagedFileError, load

    try:
        par = load(path).parameters
    except (DamagedFileError, OSError, KeyError):
        return None  # a damaged file is the sweep's to redo
    had = {key: par.get(key.replace("-", "_"), 0.0 if key == "beta" else None) for key in SAME
           if key != "contact" or "contact" in par}  # a file from before --contact is not compared on it
    return _differs(point, had, path)


def _differs(point: Point, had: dict, where) -> str | None:
    """The first ``SAME`` option that ``had`` (what a run was made with; a key it lacks is not
    compared) gives otherwise than ``point`` asks, as a sentence about ``where``, or None."""
    for key, cast in SAME.items():
        want = point.options.get(key, 0.0 if key == "beta" else None)
        if key not in had or want is None or (key == "grid" and str(want).strip().lower() == "auto"):
            continue
        have = had[key]
        try:
            if cast is float:
                same = math.isclose(float(have), float(want), rel_tol=1e-12)
            else:
                same = cast(have) == cast(want)
        except (TypeError, ValueError):
            same = False
        if not same:
            return f"{where} was run with {key} = {have}, this campaign asks for {want}"
    return None


def export_mismatch(point: Point, r: RheometerSeries, path: Path) -> str | None:
    """``mismatch`` for a run kept only as its exported series (its CSV header has no
    shear rate: that one is not compared; ``t-end`` is compared as the planned steps)."""
    m = r.meta
    had = {"dt": r.dt, "beta": r.beta, "passive": r.kind == "passive",
           **{k: m[k] for k in ("integrator", "radius", "method", "margin", "phi", "grid") if k in m}}
    if r.planned != point_steps(point):
        return f"{path} was run to {r.planned} steps of dt = {r.dt:g}, this campaign asks for {point_steps(point)}"
    return _differs(point, had, path)


def plan(pts: list[Point], out: Path) -> list[RunPlan]:
    """What each run has done and what it costs per step: its own recorded step times, else
    those of a run of the same fraction, else of any run (``source`` says which).  A file made
    with other options than its run's is an ``InputError`` (a rerun must not mix them)."""

    plans = []
    for p in pts:
        path = Path(out) / f"{p.id}.h5"
        state = file_state(path)
        if state != "missing" and (why := mismatch(p, path)):
            raise InputError("--out", f"{why}: give another --out, or the options it was run with")
        if state == "missing" and (r := _finished_export(p, Path(out))):
            plans.append(RunPlan(p, path, r.planned, r.steps, "exported", r.wall_s / max(1, r.steps), "exported"))
            continue
        K, s, _ = _recorded(path) if state != "missing" else (0, None, 0.0)
        plans.append(RunPlan(p, path, point_steps(p), K, state, s, "recorded" if s else ""))
    known = [r for r in plans if r.step_s]
    for r in plans:
        if r.step_s is None and known:
            same = [k.step_s for k in known if k.point.options["fraction"] == r.point.options["fraction"]]
            r.step_s, r.source = (float(np.median(same)), "same fraction") if same else \
                (float(np.median([k.step_s for k in known])), "other fractions")
    return plans


def _finished_export(p: Point, out: Path) -> RheometerSeries | None:
    """The run ``p`` as its exported ``eta_app/<id>.csv``, if that is finished (its run file
    gone, as on a new machine: it is done, not to be run again); an export made with other
    options is an ``InputError``, as a run file is."""

    path = out / "eta_app" / f"{p.id}.csv"
    if not path.exists():
        return None
    try:
        r = read_series(path)
    except (OSError, KeyError, ValueError, IndexError):
        return None  # not a series this code wrote: the run is missing
    if why := export_mismatch(p, r, path):
        raise InputError("--out", f"{why}: give another --out, or the options it was run with")
    return r if r.finished else None


def probe(point: Point, workers: int) -> tuple[float, float]:
    """Seconds per step and seconds of setup of ``point``, measured: two steps of it in a
    subprocess with the threads a campaign worker gets (the first step compiles kernels;
    the second is the one reported)."""
    threads = str(max(1, (os.cpu_count() or 1) // max(1, workers)))
    env = {**os.environ, **{k: threads for k in ("MKL_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                 "NUMBA_NUM_THREADS")}}
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "probe.h5"
        opts = {k: v for k, v in point.options.items() if k != "t-end"}
        args = Point(point.id, point.scene, {**opts, "steps": 2}, point.seed).args(f)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "squirm", *args], env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"the timing run of {point.id} failed: {(r.stderr.strip().splitlines() or ['?'])[-1]}")
        K, s, total = _recorded(f)
    return float(s), max(0.0, wall - total)


def eta_seconds(plans: list[RunPlan], workers: int, setup_s: float = 0.0) -> float | None:
    """Wall time left: every remaining step at its run's step time, plus a setup per run not
    done, spread over ``workers`` concurrent runs.  None if a step time is unknown."""
    todo = [r for r in plans if r.remaining]
    if any(r.step_s is None for r in todo):
        return None
    return sum(r.remaining * r.step_s + setup_s for r in todo) / max(1, min(workers, len(todo) or 1))


def hms(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "unknown"
    s = int(round(seconds))
    return f"{s // 3600} h {s % 3600 // 60:02d} min" if s >= 3600 else f"{s // 60} min {s % 60:02d} s"


def plan_lines(plans: list[RunPlan], workers: int, eta: float | None, how: str) -> list[str]:
    """The plan as printed before any run starts (and alone by ``--dry-run``)."""
    n = {s: sum(r.state == s for r in plans) for s in ("done", "exported", "partial", "missing")}
    steps = sum(r.remaining for r in plans)
    kept = f", {n['exported']} of them kept as eta_app CSV" if n["exported"] else ""
    lines = [f"plan: {len(plans)} runs ({n['done'] + n['exported']} done{kept}, {n['partial']} to continue, "
             f"{n['missing']} to start), "
             f"{steps} steps to go on {workers} worker{'s' if workers != 1 else ''}; estimated wall time "
             f"{hms(eta)} ({how})"]
    for r in plans:
        cost = f"{r.step_s:.3g} s/step ({r.source})" if r.step_s else "s/step unknown"
        lines.append(f"  {r.point.id}: {r.state}, {r.done} of {r.planned} steps, {cost}")
    return lines


# -- running ----------------------------------------------------------------------------------

def run_campaign(pts: list[Point], out: Path, workers: int, scheduler: str | None = None, on_progress=None,
                 on_finish=None, poll_s: float = 5.0, prov: dict | None = None):
    """Every run not yet done (sweep semantics), with ``on_progress(steps_done, steps_total, counts)``
    called every ``poll_s`` from the rows the files have written (``io.steps_written``; a run
    that reached its planned steps is not opened again); ``campaign.json`` records the
    provenance (``prov``, taken before the runs start) and wall time; returns the sweep's manifest."""
    prov = prov or provenance()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    total = sum(point_steps(p) for p in pts)
    counts = {"done": 0, "running": 0, "failed": 0, "pending": len(pts)}
    stop = threading.Event()

    finished_runs: set[str] = set()  # reached their planned steps: not opened again

    def written(p: Point) -> int:
        n = point_steps(p)
        if p.id not in finished_runs:
            k = _written(out / f"{p.id}.h5")
            if k < n:
                return k
            finished_runs.add(p.id)
        return n

    def poll():
        while not stop.wait(poll_s):
            if on_progress:
                on_progress(sum(written(p) for p in pts), total, dict(counts))

    def finished(c):
        counts.update(c)
        if on_finish:
            on_finish(dict(c))

    t0 = time.time()
    poller = threading.Thread(target=poll, daemon=True)
    poller.start()
    try:
        m = run_sweep(pts, out, scheduler=scheduler, workers=workers, retry_failed=True, progress=finished)
    finally:
        stop.set()
        poller.join()
        meta = out / "campaign.json"
        prev = json.loads(meta.read_text()) if meta.exists() else {}
        start = time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t0))
        sessions = prev.get("sessions", []) + [{**prov, "start": start, "wall_s": round(time.time() - t0, 1)}]
        runs = list(dict.fromkeys(prev.get("runs", []) + [p.id for p in pts]))  # a campaign run in pieces: all of them
        meta.write_text(json.dumps({"runs": runs, "sessions": sessions}, indent=1))
    return m
