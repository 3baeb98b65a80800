"""``squirm viscosity``: active against passive effective viscosity (paper §6.4, Figs. 9-12),
as a campaign: a plan with its wall-time estimate, runs on Dask, a status table, provenance.

For each area fraction and seed, two rheometer runs from the same initial configuration
(same seed): squirmers at the shear parameter ``Phi`` (eq. 24) and passive disks.  The runs
are the points of a sweep (``squirm.sweep``: one file per run, a manifest, reruns that skip
finished runs and resume interrupted ones).

Statistics (``rheology.steady_mean``): within a run, ``eta_eff`` is the mean of ``eta_app``
over the steady window detected by MSER-5, with the standard error of a correlated series
``sqrt(2 tau_int var / n)``.  Across the seeds of one fraction and activity::

    eta    = mean_i eta_i
    err_in = sqrt(sum_i s_i^2) / n          (the runs' own errors, propagated)
    err_x  = std_i(eta_i) / sqrt(n)         (the scatter of independent seeds, n >= 2)
    err    = max(err_in, err_x)

and the seeds a 5 % error bar needs, ``ceil((sigma_1 / (0.05 eta))^2)`` with ``sigma_1`` the
error of one run (the larger of the rms ``s_i`` and the seeds' standard deviation).
``eta_whole`` is the paper's own estimator beside it: the mean of ``eta_app`` over the whole
run, transient included ("computed as the average of the apparent viscosity over the whole
simulation", §6.4), averaged over the seeds.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .rheology import steady_mean
from .sweep import Point, file_state, run_sweep
from .sweep import planned_steps as planned_steps_of

# Common fields passed to every run, as `squirm run rheometer` options
OPTIONS = ("grid", "tol", "margin", "radius", "method", "element", "dt", "t_end", "eps", "mesh", "solver", "contact",
           "integrator")
def label(kind: str, beta: float = 0.0) -> str:
    """``passive``, ``active`` (neutral squirmers) or ``active_b<beta>`` (pushers, pullers)."""
    return kind if kind == "passive" or beta == 0 else f"{kind}_b{beta:g}"


def run_id(fraction: float, kind: str, seed: int, beta: float = 0.0) -> str:
    return f"rheometer_{fraction:.3f}_{label(kind, beta)}_s{seed}"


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


def planned_steps(point: Point) -> int:
    o = point.options
    return max(1, int(math.ceil(float(o["t-end"]) / float(o["dt"]) - 1e-9)))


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
    from .io import DamagedFileError, read

    try:
        d = read(path)
    except (DamagedFileError, OSError, KeyError):
        return 0, None, 0.0
    st = d["observables"].get("step_time", {}).get("value", np.zeros(0))
    K = d["complete_steps"]
    return K, (float(np.median(st[1:])) if len(st) > 1 else None), float(np.sum(st))


def _written(path: Path) -> int:
    """Steps a run file has rows for (``io.steps_written``: shapes only, for the progress
    bar), 0 for a missing or unreadable file."""
    from .io import DamagedFileError, open_file, steps_written

    if not path.exists():
        return 0
    try:
        with open_file(path) as f:
            return steps_written(f)
    except (DamagedFileError, OSError, KeyError):
        return 0


# options of a campaign's run that a file found under its name must have been run with
SAME = {"dt": float, "t-end": float, "integrator": str, "radius": float, "method": str, "margin": float,
        "phi": float, "shear-rate": float, "passive": bool, "beta": float, "grid": int}


def mismatch(point: Point, path: Path) -> str | None:
    """The first option the run in ``path`` was made with otherwise than ``point`` asks, or None."""
    from .io import DamagedFileError, read

    try:
        par = read(path)["parameters"]
    except (DamagedFileError, OSError, KeyError):
        return None  # a damaged file is the sweep's to redo
    return _differs(point, {key: par.get(key.replace("-", "_"), 0.0 if key == "beta" else None) for key in SAME}, path)


def _differs(point: Point, had: dict, where) -> str | None:
    """The first ``SAME`` option that ``had`` (what a run was made with; a key it lacks is not
    compared) gives otherwise than ``point`` asks, as a sentence about ``where``, or None."""
    for key, cast in SAME.items():
        want = point.options.get(key, 0.0 if key == "beta" else None)
        if key not in had or want is None or (key == "grid" and str(want).strip().lower() == "auto"):
            continue
        have = had[key]
        try:
            same = cast(have) == cast(want) if cast is not float else math.isclose(float(have), float(want), rel_tol=1e-12)
        except (TypeError, ValueError):
            same = False
        if not same:
            return f"{where} was run with {key} = {have}, this campaign asks for {want}"
    return None


def export_mismatch(point: Point, r: "RunResult", path: Path) -> str | None:
    """``mismatch`` for a run kept only as its exported series (its CSV header has no
    shear rate: that one is not compared; ``t-end`` is compared as the planned steps)."""
    m = r.meta
    had = {"dt": r.dt, "beta": r.beta, "passive": r.kind == "passive",
           **{k: m[k] for k in ("integrator", "radius", "method", "margin", "phi", "grid") if k in m}}
    if r.planned != planned_steps(point):
        return f"{path} was run to {r.planned} steps of dt = {r.dt:g}, this campaign asks for {planned_steps(point)}"
    return _differs(point, had, path)


def plan(pts: list[Point], out: Path) -> list[RunPlan]:
    """What each run has done and what it costs per step: its own recorded step times, else
    those of a run of the same fraction, else of any run (``source`` says which).  A file made
    with other options than its run's is an ``InputError`` (a rerun must not mix them)."""
    from .scenes import InputError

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
        plans.append(RunPlan(p, path, planned_steps(p), K, state, s, "recorded" if s else ""))
    known = [r for r in plans if r.step_s]
    for r in plans:
        if r.step_s is None and known:
            same = [k.step_s for k in known if k.point.options["fraction"] == r.point.options["fraction"]]
            r.step_s, r.source = (float(np.median(same)), "same fraction") if same else \
                (float(np.median([k.step_s for k in known])), "other fractions")
    return plans


def _finished_export(p: Point, out: Path) -> "RunResult | None":
    """The run ``p`` as its exported ``eta_app/<id>.csv``, if that is finished (its run file
    gone, as on a new machine: it is done, not to be run again); an export made with other
    options is an ``InputError``, as a run file is."""
    from .scenes import InputError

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

def provenance(argv: list[str] | None = None) -> dict:
    """Commit, command, machine: what a campaign's files carry so that a table can be traced."""
    from . import __version__

    try:
        commit = subprocess.run(["git", "-C", str(Path(__file__).parent), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip() or "unknown"
        dirty = subprocess.run(["git", "-C", str(Path(__file__).parent), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"commit": commit, "version": __version__,
            "command": " ".join(["squirm", *(sys.argv[1:] if argv is None else argv)]),
            "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} cores, {platform.system()})",
            "cpu": cpu_model(), "packages": package_versions()}


# the numerical stack whose versions decide a step's time (and, at round-off, its arithmetic)
STACK = ("numpy", "scipy", "scikit-fem", "mkl", "pypardiso", "numba", "pymetis", "osqp", "h5py", "dask")


def package_versions(names: tuple[str, ...] = STACK) -> str:
    """``name version`` of each installed package of ``names``, comma-separated (``importlib.metadata``;
    absent ones left out), so that step times of two sessions can be told apart by the software
    as well as by ``cpu_model``."""
    from importlib import metadata

    out = []
    for n in names:
        try:
            out.append(f"{n} {metadata.version(n)}")
        except metadata.PackageNotFoundError:
            pass
    return ", ".join(out)


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere), so
    that recorded step times can be told apart by the machine that took them (README)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_campaign(pts: list[Point], out: Path, workers: int, scheduler: str | None = None, on_progress=None,
                 on_finish=None, poll_s: float = 5.0, prov: dict | None = None):
    """Every run not yet done (sweep semantics), with ``on_progress(steps_done, steps_total, counts)``
    called every ``poll_s`` from the rows the files have written (``io.steps_written``; a run
    that reached its planned steps is not opened again); ``campaign.json`` records the
    provenance (``prov``, taken before the runs start) and wall time; returns the sweep's manifest."""
    prov = prov or provenance()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    total = sum(planned_steps(p) for p in pts)
    counts = {"done": 0, "running": 0, "failed": 0, "pending": len(pts)}
    stop = threading.Event()

    finished_runs: set[str] = set()  # reached their planned steps: not opened again

    def written(p: Point) -> int:
        n = planned_steps(p)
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
        sessions = prev.get("sessions", []) + [{**prov, "start": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t0)),
                                                "wall_s": round(time.time() - t0, 1)}]
        runs = list(dict.fromkeys(prev.get("runs", []) + [p.id for p in pts]))  # a campaign run in pieces: all of them
        meta.write_text(json.dumps({"runs": runs, "sessions": sessions}, indent=1))
    return m


# -- results ----------------------------------------------------------------------------------

@dataclass
class RunResult:
    id: str
    fraction: float
    kind: str
    seed: int
    n: int
    area_fraction: float
    steps: int  # complete
    planned: int
    dt: float
    eta_app: np.ndarray
    wall_s: float
    meta: dict
    beta: float = 0.0
    exported: bool = False  # read from a campaign's exported eta_app CSV, not from its run file

    @property
    def label(self) -> str:
        return label(self.kind, self.beta)

    @property
    def finished(self) -> bool:
        return self.steps >= self.planned

    @functools.cached_property
    def steady(self) -> dict:
        """``rheology.steady_mean`` of the series, computed once (the table reads it per group and seed)."""
        return steady_mean(self.eta_app)

    @property
    def eta_whole(self) -> float:
        """The paper's estimator: the mean of eta_app over the whole run (§6.4)."""
        return float(np.mean(self.eta_app)) if self.eta_app.size else float("nan")


def _from_h5(path: Path) -> RunResult | None:
    from .io import DamagedFileError, read

    try:
        d = read(path)
    except (DamagedFileError, OSError, KeyError):
        return None
    p = d["parameters"]
    if p.get("scene") != "rheometer" or "eta_app" not in d["observables"]:
        return None
    planned = planned_steps_of(p)
    name = path.stem.split("_")
    try:
        fraction = float(name[1])
    except (IndexError, ValueError):
        fraction = round(float(p["area_fraction"]), 3)
    beta = 0.0 if p["passive"] else float(p.get("beta", 0.0))
    meta = {k: str(p[k]) for k in ("grid", "grid_auto", "method", "element_used", "radius", "margin", "phi",
                                   "integrator", "code_version") if k in p}
    return RunResult(path.stem, fraction, "passive" if p["passive"] else "active", int(p["seed"]), int(p["n_particles"]),
                     float(p["area_fraction"]), d["complete_steps"], planned, float(p["dt"]),
                     np.asarray(d["observables"]["eta_app"]["value"], float),
                     float(np.sum(d["observables"]["step_time"]["value"])), meta, beta)


CSV_KEYS = ("id", "fraction", "kind", "beta", "seed", "n", "area_fraction", "steps", "planned", "dt", "wall_s")


def write_series(r: RunResult, path: Path, prov: dict) -> None:
    """``eta_app(t)`` of one run as CSV: ``# key: value`` header lines (the run's parameters and
    the campaign's provenance), then ``step,time,eta_app``."""
    with open(path, "w", newline="") as f:
        for k in CSV_KEYS:
            f.write(f"# {k}: {getattr(r, k)}\n")
        for k, v in {**r.meta, **prov}.items():
            f.write(f"# {k}: {v}\n")
        w = csv.writer(f)
        w.writerow(("step", "time", "eta_app"))
        for i, e in enumerate(r.eta_app):
            w.writerow((i, f"{i * r.dt:.6g}", repr(float(e))))


def read_series(path: Path) -> RunResult:
    meta, rows = {}, []
    with open(path) as f:
        for line in f:
            if line.startswith("# "):
                k, _, v = line[2:].partition(": ")
                meta[k] = v.strip()
            elif line.strip() and not line.startswith("step"):
                rows.append(float(line.rsplit(",", 1)[1]))
    conv = {"fraction": float, "seed": int, "n": int, "area_fraction": float, "steps": int, "planned": int, "dt": float,
            "wall_s": float, "beta": float}
    meta.setdefault("beta", "0")  # series written before --beta
    kw = {k: conv.get(k, str)(meta.pop(k)) for k in CSV_KEYS}
    return RunResult(**kw, eta_app=np.asarray(rows), meta=meta, exported=True)


def collect(directory: Path) -> list[RunResult]:
    """Every rheometer run in ``directory``: its HDF5 files (finished or in progress), and the
    ``eta_app/*.csv`` series a campaign exported (what the repository keeps; else
    ``rheometer_*.csv``) of the runs with no HDF5 file there.  So a campaign continued on another
    machine, its finished runs kept as CSV and its unfinished ones carried as run files
    (``scripts/carry.sh``), reports all of them."""
    directory = Path(directory)
    h5 = sorted(directory.glob("rheometer_*.h5"))
    runs = [r for r in (_from_h5(p) for p in h5) if r is not None]
    csvs = sorted((directory / "eta_app").glob("*.csv")) or sorted(directory.glob("rheometer_*.csv"))
    have = {p.stem for p in h5}  # a run file, readable or not, is the run: never its older export
    return runs + [r for r in (read_series(p) for p in csvs) if r.id not in have]


def aggregate(runs: list[RunResult]) -> dict:
    """eta_eff of one fraction and activity over its seeds (module docstring)."""
    st = [r.steady for r in runs]
    m = np.array([s["mean"] for s in st])
    s = np.array([s["stderr"] for s in st])
    n = len(runs)
    eta = float(m.mean())
    err_in = float(np.sqrt(np.sum(s**2)) / n)
    err_x = float(m.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    err = float(np.nanmax([err_in, err_x]))
    sigma1 = float(np.nanmax([np.sqrt(np.mean(s**2)), m.std(ddof=1) if n > 1 else np.nan]))
    need = int(math.ceil((sigma1 / (0.05 * abs(eta))) ** 2)) if eta and np.isfinite(sigma1) else 0
    return {"eta": eta, "err": err, "err_within": err_in, "err_seeds": err_x, "runs": n,
            "eta_whole": float(np.mean([r.eta_whole for r in runs])),
            "samples": int(sum(x["n"] for x in st)), "steps": int(sum(r.steps for r in runs)),
            "seeds_for_5pct": max(1, need), "windows": ", ".join(f"{x['start']}" for x in st),
            "tau_int": ", ".join(f"{x['tau_int']:.0f}" for x in st)}


def labels(runs: list[RunResult]) -> list[str]:
    """The groups of a campaign: passive first, then the active runs by beta."""
    keys = sorted({(r.kind != "passive", r.beta) for r in runs})
    return [label("active" if a else "passive", b) for a, b in keys]


def table(runs: list[RunResult], finished_only: bool = True) -> list[dict]:
    """One row per area fraction: eta_eff of each group (``labels``) over its seeds, and each
    active group's relative difference to the passive one, ``<label>_vs_passive``."""
    use = [r for r in runs if r.finished or not finished_only]
    rows = []
    for f in sorted({r.fraction for r in use}):
        row = {"fraction": f}
        for lab in labels(use):
            group = [r for r in use if r.fraction == f and r.label == lab]
            if group:
                row.update({f"{lab}_{k}": v for k, v in aggregate(group).items()})
                row[f"{lab}_n"] = group[0].n
                row[f"{lab}_area_fraction"] = group[0].area_fraction
        for lab in labels(use):
            if lab != "passive" and f"{lab}_eta" in row and "passive_eta" in row:
                ea, sa, ep, sp = row[f"{lab}_eta"], row[f"{lab}_err"], row["passive_eta"], row["passive_err"]
                row[f"{lab}_vs_passive"] = (ea - ep) / ep
                row[f"{lab}_vs_passive_err"] = float(np.hypot(sa / ep, ea * sp / ep**2))
                row.update(_by_seed(use, f, lab))
        rows.append(row)
    return rows


def _by_seed(runs: list[RunResult], fraction: float, lab: str) -> dict:
    """The active-vs-passive difference seed by seed, ``d_s = (eta_a,s - eta_p,s) / eta_p,s`` over
    the seeds with both runs, and their scatter ``std_s(d_s) / sqrt(n)`` (n >= 2): a check of the
    propagated ``<lab>_vs_passive_err`` that assumes nothing about the runs' own errors (with two
    seeds it has one degree of freedom, so it is itself uncertain by a factor of about 2)."""
    eta = {(r.label, r.seed): r.steady["mean"] for r in runs if r.fraction == fraction}
    seeds = sorted(s for (l, s) in eta if l == lab and ("passive", s) in eta)
    d = np.array([(eta[lab, s] - eta["passive", s]) / eta["passive", s] for s in seeds])
    return {f"{lab}_vs_passive_seeds": " ".join(f"{x:+.4f}" for x in d),
            f"{lab}_vs_passive_seed_err": float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else float("nan")}


def status_rows(runs: list[RunResult]) -> list[dict]:
    """One row per run (finished or not): steps, eta_eff over its steady window so far."""
    out = []
    for r in sorted(runs, key=lambda r: (r.fraction, r.kind, r.beta, r.seed)):
        s = r.steady
        out.append({"id": r.id, "fraction": r.fraction, "kind": r.kind, "beta": r.beta, "seed": r.seed, "n": r.n,
                    "steps": r.steps, "planned": r.planned, "t": r.steps * r.dt, "eta": s["mean"], "err": s["stderr"],
                    "start": s["start"], "samples": s["n"], "tau_int": s["tau_int"], "eta_late": s["mean_late"],
                    "eta_whole": r.eta_whole,
                    "drifting": s["drifting"],
                    "wall_s": r.wall_s})
    return out


def write_results(out: Path, runs: list[RunResult], prov: dict) -> list[dict]:
    """``viscosity.csv`` (finished runs, per fraction), ``runs.csv`` (every run) and
    ``eta_app/<id>.csv``, each with the provenance (``commit`` is the code that writes them;
    ``campaign_commits`` every commit of ``campaign.json``'s sessions, the code that ran the steps)."""
    out = Path(out)
    (out / "eta_app").mkdir(parents=True, exist_ok=True)
    meta = out / "campaign.json"
    if meta.exists():  # a campaign run over several sessions: every commit that stepped its runs
        commits = [x.get("commit", "unknown") for x in json.loads(meta.read_text()).get("sessions", [])]
        prov = {**prov, "campaign_commits": " ".join(dict.fromkeys(commits))}
    for r in runs:
        if not r.exported:  # an exported series keeps its own provenance
            write_series(r, out / "eta_app" / f"{r.id}.csv", prov)
    rows = table(runs)
    for name, data in (("viscosity.csv", rows), ("runs.csv", status_rows(runs))):
        if not data:
            continue
        keys = list(dict.fromkeys(k for d in data for k in d))
        with open(out / name, "w", newline="") as fh:
            for k, v in prov.items():
                fh.write(f"# {k}: {v}\n")
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(data)
    return rows


def figures(runs: list[RunResult], out: Path, files: dict | None = None) -> list[Path]:
    """eta_app/eta0 against time, active and passive on one axis per fraction (paper Figs. 9-11),
    eta_eff against the area fraction, and ``trajectories_<fraction>.png`` of one active run per
    fraction (a finished one, the lowest seed; paper Fig. 12 is the 10 % one)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    made = []
    colour = {lab: ("C0" if lab == "passive" else f"C{k + 1}") for k, lab in enumerate(labels(runs))}
    for f in sorted({r.fraction for r in runs}):
        fig, ax = plt.subplots(figsize=(6, 3.2))
        for r in sorted((r for r in runs if r.fraction == f), key=lambda r: (r.label, r.seed)):
            t = np.arange(len(r.eta_app)) * r.dt
            ax.plot(t, r.eta_app, lw=0.8, color=colour[r.label],
                    alpha=1.0 if r.seed == min(x.seed for x in runs) else 0.5, label=f"{r.label}, seed {r.seed}")
            s = r.steady
            if np.isfinite(s["mean"]) and s["n"]:
                ax.hlines(s["mean"], s["start"] * r.dt, t[-1], color=colour[r.label], ls="--", lw=1)
        ax.set_xlabel("t")
        ax.set_ylabel("eta_app / eta_0")
        ax.set_title(f"area fraction {f:.2f} (dashed: eta_eff over the steady window)", fontsize=9)
        ax.legend(fontsize=7)
        p = out / f"eta_{f:.3f}.png"
        fig.savefig(p, dpi=130, bbox_inches="tight")
        plt.close(fig)
        made.append(p)
    rows = table(runs)
    if rows:
        fig, ax = plt.subplots(figsize=(4.5, 3.2))
        for lab, c in colour.items():
            pts = [(r[f"{lab}_area_fraction"], r[f"{lab}_eta"], r[f"{lab}_err"]) for r in rows if f"{lab}_eta" in r]
            if pts:
                x, y, e = zip(*pts)
                ax.errorbar(x, y, yerr=e, fmt="o-", color=c, capsize=3, label=lab)
        ax.set_xlabel("area fraction")
        ax.set_ylabel("eta_eff / eta_0")
        ax.legend()
        p = out / "eta_eff.png"
        fig.savefig(p, dpi=130, bbox_inches="tight")
        plt.close(fig)
        made.append(p)
    for f in sorted({r.fraction for r in runs}):  # one active run per fraction: finished first, then the lowest seed
        act = sorted((r for r in runs if r.fraction == f and r.kind == "active"),
                     key=lambda r: (not r.finished, abs(r.beta), r.seed))
        h5 = (files or {}).get(act[0].id) if act else None
        if h5 is not None and Path(h5).exists():
            from .io import read
            from .plot import trajectories

            p = trajectories(read(h5), out, n_max=8)
            made.append(p.replace(p.with_name(f"trajectories_{f:.3f}{p.suffix}")))
    return made
