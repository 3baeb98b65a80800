"""The contact projection alone (no fluid), each solver on the same QPs (JSON on stdout).

The QPs: disks of radius ``R`` placed at random (``squirm.placement.place``, seed 0) with random
orientations, moving as free swimmers ``V* = alpha/2 (cos theta, sin theta)`` (``alpha = 1``)
projected by the default solver, ``x <- x + dt P(V*)``, the orientation diffusing,
``theta <- theta + sqrt(2 dt) xi`` (rotational diffusion 1, ``xi ~ N(0, 1)``, seed 1), for
``--steps`` steps; the ``(x, V*)`` of every step are recorded, and every solver then projects the
same sequence through ``squirm.contact.Contacts`` (so OSQP's warm start is the one of a run).

``table``: 300 disks of R = 0.0195 (35.8 %), dt = 0.02, 0.1, 0.5: the median seconds per
projection of ``newton``, ``osqp``, ``osqp-loose`` (OSQP at eps 1e-5 with polishing and the warm
start of both primal and dual from the previous step's solution, no tightening: can OSQP get
to milliseconds?), and ``uzawa`` at the time steps up to ``--uzawa-max-dt`` (one projection:
164 s at dt 0.5); ratios against ``newton`` measured in the same run; the largest relative
difference of the projected velocities from ``osqp``'s and the KKT residuals of both
(``squirm.contact.kkt_residuals``).  ``scaling``: N = 300, 2000, 10000 disks at 60 %, the
margin at the same h/R as the table (0.207), dt scaled with R (``alpha/2 dt = 0.51 R``, the
table's dt 0.02), placed by the compression (``compressed_placement``), ``--steps`` steps timed
after ``--warmup`` steps taken (default 5: the shaken lattice starts with few contacts, and its
300 disks need 1-2 factorisations at steps 0-1 against 29-49 at steps 5-19): median seconds,
factorisations, active gaps, and the exponent of the growth.  Times are wall clock and the
process's CPU time (``time.process_time``, less sensitive to a loaded machine); ``fallbacks``
counts the projections the Newton method left to OSQP.  ``--repeat k``: each Newton projection is
made k times (it keeps no state: the same V each time) and the fastest CPU time per step is kept
too, ``median_best_cpu_s`` (the figure least moved by a shared machine; the ratios stay those of
the single timings).  Each row is printed as one JSON line
when done (with the load average then), and the whole as one JSON document at the end; the
load average is recorded at the start and the end.

Usage: ``python benchmarks/contacts.py [--steps 5] [--warmup 5] [--repeat 3] [--scaling-n 300,2000,10000]
[--uzawa-max-dt 0.1] [--no-table] [--placement compression | lattice]``.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np
from _common import emit, parser

from squirm.contact import Contacts, kkt_residuals, near_gaps
from squirm.geometry import Box, Particles
from squirm.placement import compressed_placement, lattice_placement, place

H_OVER_R = (np.sqrt(2) / 350) / 0.0195  # the paper's margin at the suspension's radius


def sequence(n: int, R: float, h: float, dt: float, steps: int, placement: str = "compression") -> list:
    """``(x, V*)`` of ``steps`` steps of projected free swimmers (module docstring); above 45 %
    placed by ``placement``: the compression, or a shaken triangular lattice (``lattice``)."""
    box = Box()
    rng0 = np.random.default_rng(0)
    if n * np.pi * R**2 < 0.45:
        x = place(box, n, R, h, rng0)
    elif placement == "lattice":
        x = lattice_placement(box, n, R, h, rng0, sweeps=3)
    else:
        x = compressed_placement(box, n, R, h, rng0)[0]
    rng = np.random.default_rng(1)
    theta = rng.uniform(0, 2 * np.pi, n)
    proj = Contacts(h=h)
    out = []
    for _ in range(steps):
        v = 0.5 * np.stack([np.cos(theta), np.sin(theta)], 1)
        out.append((x.copy(), v))
        V = proj(box, Particles(x, theta, 1.0, R), v, dt)
        x, _ = box.wrap(x + dt * V)
        theta = theta + np.sqrt(2 * dt) * rng.standard_normal(n)
    return out


def osqp_loose(Vs, gaps, warm):
    """OSQP at eps 1e-5 with polishing, warm-started in primal and dual from ``warm``
    (``{key: (lam, ...)}`` of the previous step) and the previous V; no tightening pass."""
    import osqp
    import scipy.sparse as sp

    prob = osqp.OSQP()
    prob.setup(sp.eye(len(Vs), format="csc"), -Vs, gaps.G.tocsc(), gaps.b, np.full(len(gaps.b), np.inf),
               eps_abs=1e-5, eps_rel=1e-5, polishing=True, verbose=False, max_iter=50000)
    if warm:
        y0 = -np.array([warm["lam"].get(k, 0.0) for k in gaps.keys])
        prob.warm_start(x=warm["V"], y=y0)
    res = prob.solve(raise_error=False)
    lam = np.maximum(-res.y, 0.0)
    return res.x, lam, res.info.iter


def run_solver(name: str, seq: list, R: float, h: float, dt: float, limit: int | None = None,
               repeat: int = 1) -> dict:
    """Median seconds per projection of ``name`` over ``seq``; its V and multipliers per step.
    With ``repeat > 1`` each projection is made ``repeat - 1`` times more, on a ``Contacts`` of its
    own (the Newton method keeps no state, so each gives the same V), and the fastest CPU time of
    all is kept per step as well:
    ``median_best_cpu_s``, less sensitive to a shared machine than one timing."""
    box = Box()
    proj = Contacts(h=h, solver=name) if name != "osqp-loose" else None
    times, cpu, best, Vs_out, its, act = [], [], [], [], [], []
    warm = None
    for x, v in seq[:limit]:
        P = Particles(x, 0.0, 1.0, R)
        t0, c0 = time.perf_counter(), time.process_time()
        if proj is not None:
            V = proj(box, P, v, dt)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            its.append(proj.iterations)
            act.append(proj.active)
            fastest, again = cpu[-1], Contacts(h=h, solver=name)  # its own counters
            for _ in range(repeat - 1):
                c0 = time.process_time()
                again(box, P, v, dt)
                fastest = min(fastest, time.process_time() - c0)
            best.append(fastest)
        else:
            gaps = near_gaps(box, x, R, v, dt, h)
            Vf, lam, it = osqp_loose(v.ravel(), gaps, warm)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            warm = {"lam": dict(zip(gaps.keys, lam)), "V": Vf}
            V = Vf.reshape(-1, 2)
            its.append(it)
            act.append(int((lam > 1e-12).sum()))
        Vs_out.append(V)
    return {"median_s": float(np.median(times)), "max_s": float(np.max(times)), "median_cpu_s": float(np.median(cpu)),
            "median_best_cpu_s": float(np.median(best)) if best else None, "best_cpu_s": best,
            "iterations": its, "active": act, "fallbacks": proj.fallbacks if proj is not None else 0, "V": Vs_out}


def compare(seq, ref, other, R, h, dt) -> dict:
    """Largest relative difference of ``other``'s V from ``ref``'s, and the KKT residuals of both
    (the multipliers of the gaps of the last, from the Newton method's own run)."""
    box = Box()
    diff, kk_ref, kk_oth = 0.0, [], []
    for (x, v), Vr, Vo in zip(seq, ref["V"], other["V"]):
        diff = max(diff, float(np.abs(Vo - Vr).max() / np.abs(Vr).max()))
        gaps = near_gaps(box, x, R, v, dt, h)
        for V, out in ((Vr, kk_ref), (Vo, kk_oth)):
            lam = _multipliers(v.ravel(), gaps, V.ravel())
            out.append(kkt_residuals(v.ravel(), gaps, V.ravel(), lam))
    worst = lambda ks: {k: max(d[k] for d in ks) for k in ks[0]}  # noqa: E731
    return {"max_rel_diff_V": diff, "kkt_osqp": worst(kk_ref), "kkt_other": worst(kk_oth)}


def _multipliers(Vs, gaps, V):
    """Least-squares multipliers of ``V - V* = G_A^T lam`` on the gaps at ``h`` (``|G V - b|``
    within 1e-10 of the scale), so both solvers' KKT residuals are measured the same way."""
    from scipy.sparse.linalg import lsqr

    w = gaps.G @ V - gaps.b
    A = np.flatnonzero(np.abs(w) <= 1e-10 * (1 + np.abs(gaps.b).max()))
    lam = np.zeros(len(gaps.b))
    if len(A):
        lam[A] = lsqr(gaps.G[A].T, V - Vs, atol=1e-15, btol=1e-15, iter_lim=20000)[0]
    return lam


def table(steps: int, uzawa_max_dt: float, repeat: int = 3) -> list:
    R, n = 0.0195, 300
    h = np.sqrt(2) / 350
    rows = []
    for dt in (0.02, 0.1, 0.5):
        seq = sequence(n, R, h, dt, steps)
        res = {name: run_solver(name, seq, R, h, dt, repeat=repeat if name == "newton" else 1)
               for name in ("newton", "osqp", "osqp-loose")}
        if dt <= uzawa_max_dt:
            res["uzawa"] = run_solver("uzawa", seq, R, h, dt, limit=1)
        row = {"dt": dt, "n": n, "fraction": n * np.pi * R**2, "steps": steps,
               "active_max": int(max(res["newton"]["active"]))}
        for name, r in res.items():
            row[name] = {"median_s": r["median_s"], "max_s": r["max_s"], "median_cpu_s": r["median_cpu_s"],
                         "median_best_cpu_s": r["median_best_cpu_s"],
                         "ratio_to_newton": r["median_s"] / res["newton"]["median_s"],
                         "cpu_ratio_to_newton": r["median_cpu_s"] / res["newton"]["median_cpu_s"],
                         "iterations": r["iterations"], "fallbacks": r["fallbacks"]}
            if name != "osqp":
                cmp = compare(seq[:len(r["V"])], res["osqp"], r, R, h, dt)
                row[name] |= cmp
        rows.append(row)
        _line("table", row)
    return rows


def scaling(ns: list[int], steps: int, placement: str = "compression", repeat: int = 3, warmup: int = 5) -> dict:
    """The scaling part (module docstring): ``steps`` steps timed after ``warmup`` steps taken."""
    rows = []
    for n in ns:
        R = np.sqrt(0.6 / (np.pi * n))
        h = H_OVER_R * R
        dt = 0.02 * R / 0.0195
        t0 = time.perf_counter()
        seq = sequence(n, R, h, dt, warmup + steps, placement)[warmup:]
        placed = time.perf_counter() - t0
        r = run_solver("newton", seq, R, h, dt, repeat=repeat)
        rows.append({"n": n, "R": R, "h": h, "dt": dt, "median_s": r["median_s"], "max_s": r["max_s"],
                     "median_cpu_s": r["median_cpu_s"], "median_best_cpu_s": r["median_best_cpu_s"],
                     "best_cpu_s": r["best_cpu_s"], "factorisations": r["iterations"], "active": r["active"],
                     "fallbacks": r["fallbacks"], "sequence_s": placed, "placement": placement, "warmup": warmup})
        _line("scaling", rows[-1])
    N = np.array(ns, float)

    def exponents_of(t):
        return [float(np.log(t[k + 1] / t[k]) / np.log(N[k + 1] / N[k])) for k in range(len(N) - 1)]

    def exponents(key):
        return exponents_of(np.array([r[key] for r in rows]))

    return {"rows": rows, "exponents": exponents("median_s"), "cpu_exponents": exponents("median_cpu_s"),
            "best_cpu_exponents": exponents("median_best_cpu_s"),
            "n_log_n_exponents": exponents_of(N * np.log(N))}


def _line(part: str, row: dict) -> None:
    """One row as one JSON line, printed when it is done (with the load average then)."""
    print(json.dumps({"part": part, "load": os.getloadavg(), **row}), flush=True)


def main():
    p = parser(__doc__)
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--scaling-n", default="300,2000,10000")
    p.add_argument("--uzawa-max-dt", type=float, default=0.1)
    p.add_argument("--no-table", action="store_true")
    p.add_argument("--repeat", type=int, default=3,
                   help="each Newton projection timed this many times, the fastest CPU time kept as well")
    p.add_argument("--placement", choices=("compression", "lattice"), default="compression",
                   help="placement of the scaling's 60 %%: the compression (jammed, slow to place at 10,000) "
                        "or a shaken triangular lattice")
    p.add_argument("--warmup", type=int, default=5,
                   help="steps taken before the scaling's timed steps (the lattice's contacts form over the first)")
    a = p.parse_args()
    load0 = os.getloadavg()
    tab = [] if a.no_table else table(a.steps, a.uzawa_max_dt, a.repeat)
    sc = scaling([int(s) for s in a.scaling_n.split(",")], a.steps, a.placement, a.repeat, a.warmup) \
        if a.scaling_n else {}
    emit("contacts", load_start=load0, load_end=os.getloadavg(), table=tab, scaling=sc)


if __name__ == "__main__":
    main()
