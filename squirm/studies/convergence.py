"""Error against run time (``squirm convergence``): the Pareto front of the methods.

Space study (``--grids``, and ``--eps`` for the penalty method): one solve of a
case on each setting, timed after a first solve (which carries the one-off
symbolic analysis), and its error against

* ``single``: the exact swimming speed of a centred squirmer in the biperiodic
  unit box (docs/physics.md#exact-values), and the exterior field against the dipole flow of
  docs/physics.md#units-and-conventions
  on ``2R < r < 5R`` (relative L2 at the mesh vertices);
* ``shear-disk``: a passive disk at the centre of the rheometer (walls at
  ``-/+ 1/2 e_x``, shear rate 1) rotates at ``omega = -gamma_dot / 2`` in the
  small-R limit; the walls slow it: at ``R/H = 0.05`` the converged value is
  -0.49771 (cut-FEM, grids 50-200 agree to 3e-6), a 0.46 % floor in this column;
* ``pair`` (upper particle's omega, squirmers at ``(0.5, 0.5 -/+ 1.5 R)``) and
  ``wall`` (omega at ``1.5 R`` from the wall ``y = 0``): no exact value; the
  reference is the Richardson extrapolation of the two finest grids, with the
  order observed on the three finest (2 if not monotone), of the cut-FEM series
  when it is in the study (the method whose error against the exact single speed
  is 4e-5 at R/dx = 10), else of each series itself.  A per-method reference
  would flatter a method that converges slowly to a wrong value.

The multipole method (``--methods multipole``) has no grid: its rows are the series tolerances
``--tols`` (the terms per series follow from each, ``squirm.multipole``).  With it in the study,
every case but ``single`` takes its reference from the series at ``REFERENCE_TOL`` instead of a
Richardson extrapolation (``pair``, ``wall``) or the small-R limit (``shear-disk``): an
independent method, converged far below every row, walls included.

Time study (``--dts``): the pair trajectory to ``t_end`` on one mesh with each
integrator and step; the error of the final state (positions and orientations)
against the finest step of ``rk2`` and the observed order between steps.
"""

from __future__ import annotations

import csv
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, output_dir
from ..geometry import Box, Particles
from ..scenes import MESH_FREE, METHODS, Common, build_method, check_common, parse_list
from ..squirmer import exact_exterior, reference_speed
from ..stepper import INTEGRATORS, Simulation

CHANNEL = Box(1.0, 1.0, (True, False))
SHEAR = Box(1.0, 1.0, (True, False), (-0.5, 0.5))


@dataclass
class Case:
    box: Box
    particles: Callable[[float], Particles]
    value: Callable  # FlowSolution -> float
    label: str
    exact: Callable[[float], float | None] = lambda R: None


CASES = {
    "single": Case(Box(), lambda R: Particles([[0.5, 0.5]], 0.0, 1.0, R), lambda s: float(s.v[0, 0]),
                   "speed", lambda R: reference_speed(R, 1.0, "periodic")),
    "pair": Case(Box(), lambda R: Particles([[0.5, 0.5 - 1.5 * R], [0.5, 0.5 + 1.5 * R]], 0.0, 1.0, R),
                 lambda s: float(s.omega[1]), "omega (upper, D = 3)"),
    "wall": Case(CHANNEL, lambda R: Particles([[0.5, 1.5 * R]], 0.0, 1.0, R), lambda s: float(s.omega[0]),
                 "omega (D = 1.5)"),
    "shear-disk": Case(SHEAR, lambda R: Particles([[0.5, 0.5]], 0.0, 0.0, R), lambda s: float(s.omega[0]),
                       "omega", lambda R: -0.5),
}


REFERENCE_TOL = 1e-12  # the series tolerance of the pair and wall references


def exterior_l2(method, sol, R: float, beta: float = 0.0) -> float:
    """Relative L2 error of the vertex velocities on ``2R < r < 5R`` against the exact exterior
    flow (the dipole, and with ``beta`` the second mode's stresslet and quadrupole) plus a
    smooth background, a quadratic polynomial in ``x - x_0`` fitted by least squares.

    In the biperiodic box the images of the dipole add, near the particle, a smooth
    flow of order ``U R^2 / L^2`` times a lattice sum (uniform, then quadratic in
    ``r``): against the bare unbounded dipole the relative error has a floor of
    ~15 % at R = 0.05 and ~50 % at R = 0.1 that no refinement removes (0.9 % with
    an affine fit); the fitted background takes out its Taylor expansion to second
    order, and what is left is the discretisation error.
    """
    if hasattr(sol, "velocity_at"):  # a mesh-free method: a polar grid of the ring
        r, a = np.meshgrid(np.linspace(2 * R, 5 * R, 41)[1:-1], np.linspace(0, 2 * np.pi, 96, endpoint=False))
        x = np.c_[0.5 + (r * np.cos(a)).ravel(), 0.5 + (r * np.sin(a)).ravel()]
        u = sol.velocity_at(x)
        sel = np.ones(len(x), dtype=bool)
    else:
        smesh = method.fluid.smesh
        x = smesh.p.T
        r = np.hypot(x[:, 0] - 0.5, x[:, 1] - 0.5)
        sel = (r > 2 * R) & (r < 5 * R)
        u = sol.u[smesh.node_map[sel]]
    ue = exact_exterior(x[sel], np.array([0.5, 0.5]), 0.0, 1.0, R, beta)
    d = u - ue
    X, Y = x[sel, 0] - 0.5, x[sel, 1] - 0.5
    A = np.column_stack([np.ones_like(X), X, Y, X * X, X * Y, Y * Y])
    d -= A @ np.linalg.lstsq(A, d, rcond=None)[0]
    return float(np.sqrt((d**2).sum() / (ue**2).sum()))


def settings(methods, grids, eps_list, tols=()):
    """(method, grid, eps, tol) of a space study: eps only varies for the penalty method; the
    multipole method has no grid, its setting is the series tolerance ``tol``."""
    for m in methods:
        if m in MESH_FREE:
            for t in tols:
                yield m, None, None, t
            continue
        for e in (eps_list if m == "penalty" else [None]):
            for g in grids:
                yield m, g, e, None


def space_point(case: str, method: str, grid: int | None, eps: float | None, R: float, element: str = "auto",
                tol: float | None = None) -> dict:
    """One setting: value, time per solve (after the first), setup time, size (unknowns of the
    mesh, or the terms per series of the multipole method)."""
    cs = CASES[case]
    if method in MESH_FREE:
        c = Common(radius=R, method=method, tol=tol)
    else:
        c = Common(grid=grid, radius=R, method=method, element=element, eps=eps if eps is not None else 1e-3)
    t0 = time.perf_counter()
    m = build_method(cs.box, c)
    setup = time.perf_counter() - t0
    P = cs.particles(R)
    m.solve(P)
    t0 = time.perf_counter()
    s = m.solve(P)
    fluid = getattr(m, "fluid", None)
    row = {"case": case, "method": method, "element": fluid.element if fluid else "",
           "grid": grid if fluid else "", "eps": eps if eps is not None else "", "tol": tol if tol is not None else "",
           "series_terms": s.p if fluid is None else "", "R_over_dx": R * grid if fluid else "", "value": cs.value(s),
           "time_per_step_s": time.perf_counter() - t0, "setup_s": setup, "n_dof": fluid.n_dof if fluid else "",
           "residual": float(s.residual)}
    if case == "single":
        row["exterior_L2"] = exterior_l2(m, s, R)
    return row


def richardson(grids, values) -> tuple[float, float]:
    """Extrapolated value and the order used (observed on the three finest, else 2)."""
    h = 1.0 / np.asarray(grids, dtype=float)
    v = np.asarray(values, dtype=float)
    p = 2.0
    if len(v) >= 3:
        d1, d2 = v[-2] - v[-3], v[-1] - v[-2]
        if d1 * d2 > 0 and abs(d2) < abs(d1):
            p = float(np.log(abs(d1 / d2)) / np.log(h[-3] / h[-2]))
    r = (h[-2] / h[-1]) ** p
    return float(v[-1] + (v[-1] - v[-2]) / (r - 1)), p


def series_reference(case: str, R: float) -> tuple[float, str]:
    """The case's value by the multipole series at ``REFERENCE_TOL``, and its label."""
    cs = CASES[case]
    m = build_method(cs.box, Common(radius=R, method="multipole", tol=REFERENCE_TOL))
    s = m.solve(cs.particles(R))
    return cs.value(s), f"multipole at {REFERENCE_TOL:g} (p = {s.p})"


def add_errors(case: str, rows: list[dict], R: float, reference: tuple[float, str] | None = None) -> list[dict]:
    """Reference, relative error and observed order (in the grid) per (method, eps) series, in
    place.  ``reference``: a value and its label that replace the Richardson extrapolation where
    the case has no exact value."""
    exact = CASES[case].exact(R)
    series: dict = {}
    for r in rows:
        series.setdefault((r["method"], r["eps"]), []).append(r)
    for rs in series.values():
        rs.sort(key=lambda r: -r["tol"] if r["grid"] == "" else r["grid"])
    if reference is not None:
        exact = None  # the series replace a limit value (shear-disk's small-R -1/2) too
    common = reference
    if common is None and exact is None and len(series.get(("cutfem", ""), [])) >= 2:
        rs = series[("cutfem", "")]
        ref, p = richardson([r["grid"] for r in rs], [r["value"] for r in rs])
        common = ref, f"Richardson of cutfem (order {p:.2f})"
    for rs in series.values():
        if exact is not None:
            ref, kind = exact, "exact"
        elif common is not None:
            ref, kind = common
        elif len(rs) >= 2:
            ref, p = richardson([r["grid"] for r in rs], [r["value"] for r in rs])
            kind = f"Richardson (order {p:.2f})"
        else:
            ref, kind = np.nan, "none (one grid)"
        for i, r in enumerate(rs):
            r["reference"], r["reference_kind"] = ref, kind
            r["rel_error"] = abs(r["value"] - ref) / abs(ref) if ref else np.nan
            r["order"] = ""
            if i and r["grid"] != "" and r["rel_error"] > 0 and rs[i - 1]["rel_error"] > 0:
                prev = rs[i - 1]
                r["order"] = float(np.log(prev["rel_error"] / r["rel_error"]) / np.log(r["grid"] / prev["grid"]))
    return rows


def time_point(integrator: str, dt: float, t_end: float, grid: int, R: float, method: str = "cutfem") -> dict:
    """The pair trajectory to ``t_end``: final state and time per step."""
    from ..contact import Contacts

    cs = CASES["pair"]
    c = Common(grid=grid, radius=R, method=method)
    m = build_method(cs.box, c)
    sim = Simulation(cs.box, cs.particles(R), m, dt, project=Contacts(h=c.margin), integrator=integrator)
    n = int(round(t_end / dt))
    t0 = time.perf_counter()
    for _ in sim.run(n):
        pass
    P = sim.particles
    return {"integrator": integrator, "dt": dt, "steps": n, "t_end": n * dt,
            "time_per_step_s": (time.perf_counter() - t0) / n,
            "state": np.concatenate([P.unwrapped(cs.box).ravel(), P.theta])}


def add_time_errors(rows: list[dict]) -> list[dict]:
    """Error of each final state against the finest rk2 (else the finest) run; orders in dt."""
    ref_rows = [r for r in rows if r["integrator"] == "rk2"] or rows
    ref = min(ref_rows, key=lambda r: r["dt"])
    for r in rows:
        r["error"] = float(np.abs(r["state"] - ref["state"]).max()) if r is not ref else 0.0
    for integ in {r["integrator"] for r in rows}:
        rs = sorted((r for r in rows if r["integrator"] == integ and r is not ref), key=lambda r: -r["dt"])
        for i, r in enumerate(rs):
            r["order"] = ""
            if i and r["error"] > 0 and rs[i - 1]["error"] > 0:
                r["order"] = float(np.log(rs[i - 1]["error"] / r["error"]) / np.log(rs[i - 1]["dt"] / r["dt"]))
        ref.setdefault("order", "")
    return rows


def write_csv(rows: list[dict], path: Path) -> Path:
    keys = [k for k in rows[0] if k != "state"]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return path


def figure(rows: list[dict], path: Path, title: str, time_study: bool = False) -> Path:
    """Log-log error against time per step, one line per method (and eps) or integrator."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))

    def key(r):
        if time_study:
            return r["integrator"]
        return f"{r['method']}" + (f" eps={r['eps']:g}" if r["eps"] != "" else "")

    err = "error" if time_study else "rel_error"
    for name in dict.fromkeys(key(r) for r in rows):
        rs = [r for r in rows if key(r) == name and np.isfinite(r[err]) and r[err] > 0]
        if not rs:
            continue
        ax.loglog([r["time_per_step_s"] for r in rs], [r[err] for r in rs], "o-", label=name)
        for r in rs:
            label = f"dt={r['dt']:g}" if time_study else (f"{r['grid']}" if r["grid"] != "" else f"tol {r['tol']:g}")
            ax.annotate(label, (r["time_per_step_s"], r[err]),
                        fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("wall time per step [s]")
    ax.set_ylabel("max error of the final state [box units, rad]" if time_study else "relative error")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


@dataclass
class Study:
    """A checked ``squirm convergence`` command: the solves to make and how to report them."""

    case: str
    methods: list[str]
    grids: list[int]
    eps: list[float]
    tols: list[float]
    radius: float
    dts: list[float] | None
    integrators: list[str]
    t_end: float
    out: Path
    jobs: list[tuple]
    label: str


def check_study(case: str, methods: str, grids: str, eps: str, radius: float, dts: str | None, integrators: str,
                t_end: float, out: Path, tols: str = "1e-2,1e-4,1e-6,1e-8") -> Study:
    """Every option of ``squirm convergence`` checked (``InputError`` naming the first bad one) and
    the solves it asks for: the space study (methods x grids x eps, the multipole method x tols)
    or, with ``dts``, the pair trajectory's time study (integrators x dts, and the reference rk2
    at ``min(dts) / 4``)."""
    if case not in CASES:
        raise InputError("--case", f"must be one of {', '.join(CASES)} (got {case!r})")
    ms = [m.strip() for m in methods.split(",") if m.strip()]
    if not ms or any(m not in METHODS for m in ms):
        raise InputError("--methods", f"each must be one of {', '.join(METHODS)} (got {methods!r})")
    gs = parse_list(grids, "--grids", int, positive=True)
    es = parse_list(eps, "--eps", positive=True)
    ts = parse_list(tols, "--tols", positive=True)
    if any(t >= 1 for t in ts):
        raise InputError("--tols", f"each must be below 1 (got {tols!r})")
    if dts is None and any(m in MESH_FREE for m in ms):  # before any solve: the case's gaps at each tol
        cs = CASES[case]
        for t in [*ts, REFERENCE_TOL]:
            build_method(cs.box, Common(radius=radius, method="multipole", tol=t)).check(cs.particles(radius))
    with warnings.catch_warnings():  # coarse grids are the point of a convergence study
        warnings.simplefilter("ignore")
        for g in gs:
            check_common(Common(grid=g, radius=radius))
    for e in es:
        check_common(Common(grid=100, eps=e), particles=False)  # only eps is checked
    if dts is None:
        output_dir(out)
        return Study(case, ms, gs, es, ts, radius, None, [], t_end, out, list(settings(ms, gs, es, ts)),
                     f"{case}: solves")
    ds = parse_list(dts, "--dts", positive=True)
    ints = [i.strip() for i in integrators.split(",") if i.strip()]
    if not ints or any(i not in INTEGRATORS for i in ints):
        raise InputError("--integrators", f"each must be one of {', '.join(INTEGRATORS)} (got {integrators!r})")
    if case != "pair":
        raise InputError("--dts", "the time study runs the pair trajectory: use --case pair")
    if not t_end > 0 or any(t_end / d < 2 for d in ds):
        raise InputError("--t-end", f"must hold at least 2 steps of every --dts (got {t_end:g})")
    output_dir(out)
    jobs = [(i, d) for i in ints for d in ds] + [("rk2", min(ds) / 4)]  # the reference
    return Study(case, ms, gs, es, ts, radius, ds, ints, t_end, out, jobs, "pair trajectories")


@dataclass
class StudyResult:
    rows: list[dict]
    columns: tuple[str, ...]
    title: str
    csv: Path
    figure: Path


def run_study(s: Study, advance=lambda: None) -> StudyResult:
    """The solves of ``s`` (``advance()`` after each), their errors, ``convergence.csv`` and the
    error-against-time figure in ``s.out``."""
    rows = []
    if s.dts is not None:
        for i, d in s.jobs:
            rows.append(time_point(i, d, s.t_end, s.grids[0], s.radius, s.methods[0]))
            advance()
        add_time_errors(rows)
        cols = ("integrator", "dt", "steps", "error", "order", "time_per_step_s")
        title = (f"pair trajectory to t = {s.t_end:g}, {s.methods[0]}, grid {s.grids[0]}, R = {s.radius:g} "
                 f"(reference: rk2 at dt = {min(s.dts) / 4:g})")
    else:
        for m, g, e, t in s.jobs:
            rows.append(space_point(s.case, m, g, e, s.radius, tol=t))
            advance()
        ref = None
        if any(m in MESH_FREE for m in s.methods) and s.case != "single":
            ref = series_reference(s.case, s.radius)
        add_errors(s.case, rows, s.radius, ref)
        series = any(m in MESH_FREE for m in s.methods)
        cols = (("method", "element", "eps", "grid") + (("tol", "series_terms") if series else ())
                + ("R_over_dx", "value", "reference", "rel_error", "order", "time_per_step_s")
                + (("exterior_L2",) if s.case == "single" else ()))
        title = f"{s.case}: {CASES[s.case].label}, R = {s.radius:g} (reference: {rows[-1]['reference_kind']})"
    csv_path = write_csv(rows, s.out / "convergence.csv")
    fig = figure(rows, s.out / "convergence.png", title, time_study=s.dts is not None)
    return StudyResult(rows, cols, title, csv_path, fig)
