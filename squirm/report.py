"""What squirm prints: the end-of-run summaries, ``squirm info``, and the tables of ``squirm
viscosity``, ``squirm sweep`` and ``squirm convergence``, with rich.

Results go to ``out`` (stdout); progress, warnings and errors to ``err`` (stderr).  A summary
is a list of ``(quantity, value)`` rows, so that the same numbers can be printed or tested.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rich.console import Console
from rich.table import Table

from .rheology import describe_steady, steady_mean
from .scenes import MESH_FREE, Scene, planned_steps
from .squirmer import reference_speed, swim_direction

if TYPE_CHECKING:
    from .io import Run
    from .runner import RunResult

out = Console()
err = Console(stderr=True)


def print_wide(table: Table) -> None:
    """A results table at 160 columns at least, so that run names and numbers are not cut when
    the output is a file or a narrow terminal."""
    Console(width=max(out.width, 160)).print(table)


def print_summary(rows: list[tuple[str, str]], title: str) -> None:
    """A two-column table of ``(quantity, value)`` rows."""
    t = Table(title=title, show_header=False)
    t.add_column("quantity")
    t.add_column("value")
    for k, v in rows:
        t.add_row(k, v)
    out.print(t)


def rows_table(rows: list[dict], cols: tuple[str, ...], title: str) -> None:
    """Dict rows as a table of ``cols``, floats to 4 significant digits."""
    t = Table(title=title)
    for c in cols:
        t.add_column(c)
    for r in rows:
        t.add_row(*(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    print_wide(t)


# -- the end of a run ---------------------------------------------------------------------------

def single_summary(scene: Scene, result: RunResult) -> list[tuple[str, str]]:
    """Rows of the end-of-run summary of the ``single`` scene."""
    c = scene.common
    r0 = result.records[0]
    e = swim_direction(r0["theta"][0])
    v = r0["v"][0]
    speed = float(v @ e)
    trans = float(v @ np.array([-e[1], e[0]]))
    U = 0.5 * c.alpha
    rows = cells_rows(c.radius, result) + [
        ("speed along theta (step 0)", f"{speed:.6g}"),
        ("transverse velocity", f"{trans:.3g}" + (f"  ({trans / U:+.2%} of alpha/2)" if U else "")),
        ("angular velocity", f"{float(r0['omega'][0]):.3g}")]
    if U:
        rows.append(("speed / (alpha/2)", f"{speed / U:.5f}"))
        ref = reference_speed(c.radius, c.alpha, scene.extra.get("boundary", ""))
        if ref is not None:
            rows.append(("exact speed in this box", f"{ref:.6g}  (body-fitted FEM, docs/physics.md)"))
            rows.append(("error against exact", f"{(speed - ref) / ref:+.2%}"))
        else:
            rows.append(("error against alpha/2",
                         f"{(speed - U) / U:+.2%}  (unbounded-fluid value; box corrections not tabulated)"))
    if c.method == "penalty":
        rows.append(("constraint error int_B |D(u-u_theta)|^2", f"{float(r0['constraint_error'].sum()):.3e}"))
    rows.append(("relative residual of the solve", f"{r0['residual']:.1e}"))
    rows += time_rows(result, scene)
    return rows


def interaction_summary(scene: Scene, result: RunResult) -> list[tuple[str, str]]:
    """Rows for ``pair`` and ``wall``: initial angular velocities, orientation change, gaps."""
    r0 = result.records[0]
    th0 = result.records[0]["theta"]
    th1 = result.final.theta
    gaps = [r["min_gap"] for r in result.records] + [result.min_gap_final]
    rows = cells_rows(scene.common.radius, result)
    if scene.common.beta:
        kind = "puller" if scene.common.beta > 0 else "pusher"
        rows.append(("beta (second mode)", f"{scene.common.beta:+g} ({kind})"))
    for i in range(len(th0)):
        vx, vy = (float(c) for c in r0["v"][i])
        note = "  (vy < 0: towards the wall)" if scene.name == "wall" else ""
        rows.append((f"particle {i}: velocity at step 0", f"({vx:+.5g}, {vy:+.5g}){note}"))
        rows.append((f"particle {i}: omega at step 0", f"{float(r0['omega'][i]):+.5g}"))
        rows.append((f"particle {i}: theta change", f"{float(th1[i] - th0[i]):+.4g} rad"))
    rows += [("gap: initial -> final", f"{gaps[0]:.4g} -> {gaps[-1]:.4g}"),
             ("gap never decreased", "yes" if np.all(np.diff(gaps) >= -1e-12) else "no")]
    return rows + time_rows(result, scene)


def suspension_summary(scene: Scene, result: RunResult) -> list[tuple[str, str]]:
    act = np.array([r["active"] for r in result.records])
    gaps = np.array([r["min_gap"] for r in result.records] + [result.min_gap_final])
    rows = [("particles", f"{len(scene.particles)}"),
            ("area fraction", f"{scene.extra['area_fraction']:.4f}"),
            *cells_rows(scene.common.radius, result),
            ("contact-active steps", f"{int((act > 0).sum())} of {len(act)}"),
            ("smallest gap over the run (margin)", f"{gaps.min():.4g} ({scene.common.margin:.4g})")]
    return rows + time_rows(result, scene)


def rheometer_summary(scene: Scene, result: RunResult) -> list[tuple[str, str]]:
    eta = np.array([r["eta_app"] for r in result.records])
    rows = [("particles", f"{len(scene.particles)} ({'passive' if scene.extra['passive'] else 'active'})"),
            ("area fraction", f"{scene.extra['area_fraction']:.4f}"),
            ("shear rate gamma_dot", f"{scene.extra['shear_rate']:.4g}"),
            ("alpha (Phi)", f"{scene.extra['alpha_used']:.4g} ({scene.extra['phi']})"),
            ("eta_app: first / last", f"{eta[0]:.6f} / {eta[-1]:.6f}"),
            ("eta_eff (steady window by MSER-5, correlated error)", describe_steady(steady_mean(eta)))]
    return rows + time_rows(result, scene)


def time_rows(result: RunResult, scene: Scene | None = None) -> list[tuple[str, str]]:
    st = np.array([r["step_time"] for r in result.records])
    cs = np.array([r.get("contact_s", 0.0) for r in result.records])
    later = slice(1, None) if len(st) > 1 else slice(None)  # step 0 carries the one-off symbolic analysis
    setup = "setup (mesh, fluid operator)" if result.dx is not None else "setup (no mesh)"
    return [(setup, f"{result.setup_time:.2f} s"),
            ("time per step (median, after step 0)", f"{np.median(st[later]):.3f} s"),
            ("  of which contacts (median)", f"{np.median(cs[later]):.4f} s"),
            ("steps", f"{result.steps}")] + (
            [("h (longest edge) / dx", f"{result.h:.4g} / {result.dx:.4g}")] if result.dx is not None else []
    ) + grid_rows(scene) + series_rows(result.records, scene.common.tol if scene is not None else None)


def cells_rows(R: float, result: RunResult) -> list[tuple[str, str]]:
    """``R/dx`` of a method with a mesh; nothing for a mesh-free one."""
    return [("R/dx (cells per radius)", f"{R / result.dx:.2f}")] if result.dx is not None else []


def series_rows(records: list[dict], tol: float | None) -> list[tuple[str, str]]:
    """A mesh-free method's terms per series over the steps, the error they promise (``--tol``) and
    the largest per-disk bound of the truncation (the dropped boundary data, velocity units)."""
    p = [r["series_terms"] for r in records if r.get("series_terms") is not None]
    if not p:
        return []
    bound = max(float(np.max(r["constraint_error"])) for r in records)
    return [("terms per series p (min .. max over the steps)", f"{min(p):g} .. {max(p):g}"),
            ("error promised (--tol, of alpha/2)", f"{tol:g}" if tol is not None else "?"),
            ("largest per-disk truncation bound", f"{bound:.3g}")]


def grid_rows(scene: Scene | None) -> list[tuple[str, str]]:
    """The grid, and with --grid auto its choice and expected error (``resolution``); the margin."""
    if scene is None:
        return []
    c = scene.common
    margin = [("contact margin", f"{c.margin:.4g} box units = {c.margin / c.radius:.3g} R")]
    if c.method in MESH_FREE:
        return margin
    how = f"auto: {c.grid_auto}" if c.grid_auto != "no" else "given"
    return [("grid (cells per unit length)", f"{c.grid} ({how})")] + margin


def resolve_rows(r: dict) -> list[tuple[str, str]]:
    """``squirm info --resolve K``: the re-solved step beside what the run stored."""
    rows = [(f"step {r['step']} solved again", f"grid {r['grid']}")]
    if "velocity_difference" in r:
        rows.append(("  velocities, largest relative difference", f"{r['velocity_difference']:.3g}"))
    if "eta_app" in r:
        rows.append(("  eta_app: again / stored", f"{r['eta_app']:.10g} / {r['eta_app_stored']:.10g} "
                                                  f"(relative difference {r['eta_app_difference']:.3g})"))
    return rows


def certify_rows(r: dict) -> list[tuple[str, str]]:
    """``squirm info --resolve K --method multipole``: the stored solve's per-disk error."""
    rows = [(f"step {r['step']} against multipole", f"tol {r['tol']:g} (p = {r['p']}, truncation bound "
                                                     f"{r['bound']:.2g}); the run's method: {r['method']}"),
            ("  velocity error / mean |v|: worst (disk), median", f"{r['v_worst']:.3g} ({r['v_worst_disk']}), "
                                                                  f"{r['v_median']:.3g}"),
            ("  rotation error / mean |omega|: worst (disk), median",
             f"{r['omega_worst']:.3g} ({r['omega_worst_disk']}), {r['omega_median']:.3g}")]
    if "eta_app" in r:
        rows.append(("  eta_app: stored / multipole (relative error)",
                     f"{r['eta_app']:.8g} / {r['eta_app_reference']:.8g} ({r['eta_app_error']:+.3g})"))
    return rows


def check_line(scene: Scene, path) -> str:
    """What ``--check`` prints: the scene, its grid (with --grid auto's promise) and the output."""
    c = scene.common
    auto = f" (auto: {c.grid_auto})" if c.grid_auto != "no" else ""
    return f"ok: {scene.name}, {len(scene.particles)} particles, grid {c.grid}{auto}, {c.n_steps()} steps -> {path}"


def summary(scene: Scene, result: RunResult) -> list[tuple[str, str]]:
    """The end-of-run summary rows of ``scene``."""
    return {"single": single_summary, "pair": interaction_summary, "wall": interaction_summary,
            "suspension": suspension_summary, "rheometer": rheometer_summary}[scene.name](scene, result)


# -- squirm info --------------------------------------------------------------------------------

SHOWN = ("scene", "method", "element_used", "grid", "radius", "alpha", "eps", "dt", "integrator", "steps", "t_end",
         "seed", "beta", "n_particles", "area_fraction", "passive", "wall_speed", "shear_rate", "phi", "distance",
         "margin", "grid_auto", "h",
         "n_dof", "solver_backend", "multipole_tol", "code_version")
MESH_SHOWN = ("element_used", "grid", "eps", "grid_auto", "h", "n_dof", "solver_backend")  # not of a mesh-free method


def info_rows(run: Run) -> list[tuple[str, str]]:
    """Parameters, progress, time span, gaps, contacts, eta_eff of a loaded run file."""
    p = run.parameters
    hidden = MESH_SHOWN if p.get("method") in MESH_FREE else ("multipole_tol",)
    rows = [(k, str(p[k])) for k in SHOWN if k in p and p[k] != "none" and k not in hidden]
    K = run.steps
    planned = planned_steps(p, default=K)
    dropped = "  (damaged entries after them were dropped)" if run.damaged else ""
    rows.append(("complete steps", f"{K} of {planned}{dropped}"))
    if K:
        t = run.time
        rows.append(("time span", f"{t[0]:.6g} .. {t[-1] + float(p['dt']):.6g}"))
    obs = run.observables
    if "min_gap" in obs and K:
        g = obs["min_gap"]
        margin = float(p.get("margin", p.get("h", np.nan)))
        rows.append(("smallest gap over the run (margin)", f"{np.min(g):.4g} ({margin:.4g})"))
    if "active_contacts" in obs and K:
        a = obs["active_contacts"]
        rows.append(("contact-active steps", f"{int((a > 0).sum())} of {K} (at most {int(a.max())} active)"))
    if "step_time" in obs and K:
        st = obs["step_time"]
        rows.append(("time per step (median)", f"{np.median(st[1:] if K > 1 else st):.3f} s"))
    if "series_terms" in obs and K:
        p_used = obs["series_terms"]
        rows.append(("terms per series p (min .. max)", f"{p_used.min():g} .. {p_used.max():g}"))
        if "constraint_error" in obs:
            rows.append(("largest per-disk truncation bound", f"{np.max(obs['constraint_error']):.3g}"))
    if "eta_app" in obs and K:
        rows.append(("eta_eff (steady window by MSER-5, correlated error)",
                     describe_steady(steady_mean(obs["eta_app"]))))
    if run.fields:
        rows.append(("field snapshots", ", ".join(f"{k}: {len(v.step)}" for k, v in run.fields.items())))
    if K < planned:
        rows.append(("continue with", "squirm run --resume FILE"))
    return rows

# -- squirm viscosity, sweep ----------------------------------------------------------------------

def campaign_failed(failed: list[dict], plans: list) -> None:
    """The first failed run of a campaign and how many are not done, one line on stderr."""
    n_run = sum(p.state != "exported" for p in plans)
    err.print(f"squirm: error: run {failed[0]['id']} failed: {failed[0].get('error', '')} "
              f"({len(failed)} of {n_run} not done; rerun to continue)", markup=False, soft_wrap=True)


def viscosity_table(rows: list[dict], title: str) -> None:
    """One line per fraction and group (passive, active, active_b<beta>): eta_eff over the seeds,
    from how many runs and steps, its difference to the passive runs, the seeds a 5 % bar needs."""
    t = Table(title=title)
    for col in ("fraction", "N", "runs", "eta_eff", "vs passive", "seed by seed", "from", "seeds for 5 %",
                "whole-run mean (paper)"):
        t.add_column(col)
    for r in rows:
        groups = [k[:-4] for k in r if k.endswith("_eta")]
        for lab in groups:
            frac, n = r[f"{lab}_area_fraction"], r[f"{lab}_n"]
            rel = (f"{100 * r[f'{lab}_vs_passive']:+.1f} % +/- {100 * r[f'{lab}_vs_passive_err']:.2g} %"
                   if f"{lab}_vs_passive" in r else "")
            seeds = r.get(f"{lab}_vs_passive_seeds", "")
            by_seed = ", ".join(f"{100 * float(x):+.1f} %" for x in seeds.split())
            if by_seed and math.isfinite(r[f"{lab}_vs_passive_seed_err"]):
                by_seed += f" (scatter +/- {100 * r[f'{lab}_vs_passive_seed_err']:.2g} %)"
            t.add_row(f"{frac:.3f}", str(n), lab, f"{r[f'{lab}_eta']:.4f} +/- {r[f'{lab}_err']:.2g}", rel, by_seed,
                      f"{r[f'{lab}_runs']} run{'s' if r[f'{lab}_runs'] != 1 else ''}, {r[f'{lab}_samples']} of "
                      f"{r[f'{lab}_steps']} steps",
                      str(r[f"{lab}_seeds_for_5pct"]), f"{r[f'{lab}_eta_whole']:.4f}")
    print_wide(t)


def viscosity_status(directory: Path, runs: list) -> None:
    """``squirm viscosity --status DIR``: every run so far, then the table of the finished ones."""
    from .studies import viscosity as V

    t = Table(title=f"squirm viscosity --status {directory}")
    for col in ("run", "N", "steps", "t", "eta_eff (steady window so far)", "window", "tau_int", "second half",
                "whole run (paper)"):
        t.add_column(col)
    for r in V.status_rows(runs):
        star = "" if r["steps"] >= r["planned"] else " *"
        drifting = " drifting?" if r["drifting"] else ""
        t.add_row(r["id"], str(r["n"]), f"{r['steps']} of {r['planned']}{star}",
                  f"{r['t']:.3g}", f"{r['eta']:.4f} +/- {r['err']:.2g}",
                  f"from step {r['start']} ({r['samples']} samples){drifting}",
                  f"{r['tau_int']:.1f}", f"{r['eta_late']:.4f}", f"{r['eta_whole']:.4f}")
    print_wide(t)
    rows = V.table(runs)
    if rows:
        viscosity_table(rows, "finished runs")
    unfinished = [r for r in runs if not r.finished]
    if unfinished:
        out.print(f"* {len(unfinished)} run(s) not finished (running or stopped), kept out of the table: "
                  + ", ".join(f"{r.id} at t = {r.steps * r.dt:.3g}" for r in unfinished), markup=False, soft_wrap=True)


@contextmanager
def campaign_bar(total: int, done0: int, estimate: float | None):
    """One progress bar over every step of a campaign's runs; yields the two callbacks of
    ``studies.campaign.execute``: ``progress(done, total, counts)`` (the time left at this
    session's rate once steps come in, the plan's ``estimate`` before) and ``finished(counts)``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .studies.campaign import hms

    with Progress(TextColumn("[bold]campaign"), BarColumn(), MofNCompleteColumn(), TextColumn("steps"),
                  TimeElapsedColumn(), TextColumn("{task.fields[info]}"), console=err) as bar:
        task = bar.add_task("campaign", total=total, completed=done0, info="")
        t0 = time.perf_counter()

        def progress(done, total, n):
            elapsed = time.perf_counter() - t0
            left = elapsed * (total - done) / (done - done0) if done > done0 else \
                (None if estimate is None else max(0.0, estimate - elapsed))
            bar.update(task, completed=done, info=f"runs done {n['done']}, queued or running {n['running']}, failed "
                                                   f"{n['failed']}; about {hms(left)} left")

        def finished(n):
            bar.console.print(f"runs: done {n['done']}, queued or running {n['running']}, failed {n['failed']}",
                              markup=False)

        yield progress, finished


@contextmanager
def sweep_bar(total: int):
    """The progress bar of ``squirm sweep``; yields ``progress(counts)``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                  TimeElapsedColumn(), console=err) as pr:
        task = pr.add_task("points", total=total, info="")

        def progress(c):
            pr.update(task, completed=c["done"] + c["failed"],
                      info=f"done {c['done']}  running {c['running']}  failed {c['failed']}")

        yield progress


def sweep_table(rows: list[dict], title: str) -> None:
    """One line per point of a sweep's manifest."""
    cols = ("id", "status", "complete_steps", "eta_eff", "wall_s", "error")
    t = Table(title=title)
    for col in cols:
        t.add_column(col)
    for r in rows:
        t.add_row(*(f"{r.get(c):.5g}" if isinstance(r.get(c), float) else str(r.get(c, "")) for c in cols))
    print_wide(t)


@contextmanager
def counter(label: str, total: int | None):
    """A plain progress bar; yields ``advance(completed=None, total=None)``: one more, or set."""
    from rich.progress import Progress

    with Progress(console=err) as pr:
        task = pr.add_task(label, total=total)

        def advance(completed=None, total=None):
            if completed is None:
                pr.advance(task)
            else:
                pr.update(task, completed=completed, total=total)

        yield advance
