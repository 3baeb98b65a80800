"""Scene builders: options -> (box, particles, mesh, method).  docs/usage.md.

Every check of the input happens here, before any work, and raises
``InputError(option, message)``; the CLI turns it into one line on stderr and
exit code 2.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError
from .fem.cutcell import RULES
from .fem.fluid import FluidOperator
from .fem.mesh import PATTERNS, structured_mesh
from .fem.penalty import EPS_RANGE, PenaltyMethod
from .fem.solvers import BACKENDS
from .geometry import Box, Particles
from .placement import PlacementError, check_configuration, place, read_init

if TYPE_CHECKING:
    from .io import Run

METHODS = ("cutfem", "penalty", "lagrange", "multipole")
MESH_FREE = ("multipole",)
SCENES = ("single", "pair", "wall", "suspension", "rheometer")
ELEMENT_CHOICES = ("auto", "p2", "mini")


def element_of(c: Common) -> str:
    """``auto``: the mini element for the paper's two methods (penalty, lagrange), Taylor-Hood
    P2/P1 for cut-FEM."""
    if c.element != "auto":
        return c.element
    return "p2" if c.method == "cutfem" else "mini"
BOUNDARIES = ("periodic", "walls")
# The contact margin h of eq. (22) and of placement: the paper's value (its mesh size at grid
# 350, sqrt(2)/350 = 0.00404 box units), a length of the physics that does not follow --grid.
PAPER_MARGIN = math.sqrt(2) / 350
# |beta| of the second squirming mode: the published 2D and 3D studies stay within |beta| <= 5-10
BETA_MAX = 10.0


@dataclass
class Common:
    """Options every scene shares (docs/usage.md).  Lengths in box units, time in
    units of box length / velocity unit, viscosity ``mu = 1``."""

    grid: int | str = "auto"  # cells per unit length, or "auto" (``resolve_grid``)
    radius: float = 0.05
    alpha: float = 1.0
    beta: float = 0.0  # second squirming mode / first: > 0 pullers, < 0 pushers (squirm.squirmer)
    eps: float = 1e-3
    method: str = "cutfem"
    element: str = "auto"
    dt: float = 0.005
    steps: int | None = 10
    t_end: float | None = None
    seed: int = 0
    mesh: str = "diagonal"
    cut_rule: str = "subcell"
    subcells: int = 4
    solver: str = "auto"
    save_fields: int = 0
    contact: str = "newton"
    integrator: str = "euler"
    margin: float = PAPER_MARGIN
    tol: float = 0.01  # the error target of --grid auto
    grid_auto: str = "no"  # what --grid auto chose and why ("no": the grid was given)

    def n_steps(self) -> int:
        return steps_planned(self.t_end, self.dt, self.steps)


def steps_planned(t_end: float | None, dt: float, steps: int | None) -> int:
    """The steps a run plans: ``ceil(t_end / dt)`` (at least one), else ``steps``."""
    if t_end is not None:
        return max(1, int(math.ceil(t_end / dt - 1e-9)))
    return int(steps)


@dataclass
class Scene:
    name: str
    box: Box
    particles: Particles
    common: Common
    extra: dict = field(default_factory=dict)

    def parameters(self) -> dict:
        return {"scene": self.name, **asdict(self.common), **self.extra}


MAX_GRID = 2000  # P2 at grid 2000: 3.2e7 unknowns, beyond this machine's memory
MAX_STEPS = 10**7


def _finite(option: str, value) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(option, f"must be a finite number (got {value})")


def _check_radius(c: Common) -> None:
    _finite("--radius", c.radius)
    if not 0 < c.radius < 0.5:
        raise InputError("--radius", f"must be in (0, 0.5) box units (got {c.radius})")


def _auto_measured(c: Common) -> bool:
    """Whether the table of ``--grid auto`` is this method's (cut-FEM with P2)."""
    return (c.method, element_of(c)) == ("cutfem", "p2")


def resolve_grid(c: Common, scene: str | None) -> Common:
    """``--grid auto``: the cheapest measured resolution of ``scene`` meeting its error targets at
    ``--tol`` for the run's margin / R and beta (``resolution.choose``), as a copy of ``c`` with
    that ``grid`` and the choice recorded in ``grid_auto``; a number is checked to be a whole
    number of cells.  ``c`` is not changed."""
    from . import resolution

    if isinstance(c.grid, str):
        text = c.grid.strip().lower()
        if text == "auto":
            _finite("--tol", c.tol)
            if not 0 < c.tol < 1:
                raise InputError("--tol", f"must be in (0, 1), a fraction (got {c.tol:g})")
            if scene is None:
                raise InputError("--grid", "auto needs a scene; give a number of cells per unit length")
            if not _auto_measured(c):
                raise InputError("--grid", f"auto is measured for cutfem with p2 only (not {c.method}, "
                                 f"{element_of(c)}); give a number (the paper: 350)")
            try:
                choice = resolution.choose(scene, c.radius, c.tol, c.margin, c.beta)
            except resolution.NoResolution as e:
                raise InputError("--grid", f"auto at --tol {c.tol:g}: {e}") from None
            if choice.grid > MAX_GRID:
                raise InputError("--grid", f"auto at --tol {c.tol:g} needs grid {choice.grid} ({choice.describe()}), "
                                 f"beyond the limit {MAX_GRID}: raise --tol, --radius or --margin")
            return replace(c, grid=choice.grid, grid_auto=f"tol {c.tol:g}, {choice.describe()}")
        try:
            return replace(c, grid=int(text))
        except ValueError:
            raise InputError("--grid", f"must be auto or a whole number of cells per unit length "
                                       f"(got {c.grid!r})") from None
    return c


def grid_shortfall(scene: Scene) -> str | None:
    """An explicit ``--grid`` below what ``--tol`` needs: one line with the expected error
    (``resolution.shortfall``), else ``None``."""
    from . import resolution

    c = scene.common
    if c.grid_auto != "no" or not _auto_measured(c) or not len(scene.particles):
        return None
    return resolution.shortfall(scene.name, c.grid, c.radius, c.tol, c.margin, c.beta)


def check_common(c: Common, particles: bool = True, scene: str | None = None) -> Common:
    """Every shared option against its unit and range, before any work (``scene``: whose
    targets ``--grid auto`` meets).  Returns ``c`` resolved (``resolve_grid``) as a copy; ``c`` is
    not changed."""
    for option, value in (("--radius", c.radius), ("--alpha", c.alpha), ("--beta", c.beta), ("--eps", c.eps),
                          ("--dt", c.dt), ("--margin", c.margin)):
        _finite(option, value)
    _check_radius(c)
    if not abs(c.beta) <= BETA_MAX:
        raise InputError("--beta", f"must be in [-{BETA_MAX:g}, {BETA_MAX:g}] (got {c.beta:g})")
    if not 0 < c.margin < min(0.5, c.radius):
        raise InputError("--margin", f"must be in (0, R = {c.radius:g}) box units (got {c.margin:g})")
    if c.method not in METHODS:
        raise InputError("--method", f"must be one of {', '.join(METHODS)} (got {c.method!r})")
    _check_time(c)
    from .contact import SOLVERS

    if c.contact not in SOLVERS:
        raise InputError("--contact", f"must be one of {', '.join(SOLVERS)} (got {c.contact!r})")
    if c.save_fields < 0:
        raise InputError("--save-fields", f"must be >= 0 (got {c.save_fields})")
    if c.method in MESH_FREE:
        return _check_mesh_free(c)
    return _check_mesh(c, particles, scene)


def _check_time(c: Common) -> None:
    """The time step, the length of the run, the seed and the integrator."""
    if not c.dt > 0:
        raise InputError("--dt", f"must be > 0 (got {c.dt:g})")
    if abs(c.alpha) / 2 * c.dt > 0.5:
        raise InputError("--dt", f"a free swimmer would move alpha/2 * dt = {abs(c.alpha) / 2 * c.dt:.3g} box units "
                         "in one step (more than half the box): lower --dt or --alpha")
    if c.t_end is not None:
        _finite("--t-end", c.t_end)
        if not c.t_end > 0:
            raise InputError("--t-end", f"must be > 0 (got {c.t_end:g})")
    if c.t_end is None and (c.steps is None or not 1 <= c.steps <= MAX_STEPS):
        raise InputError("--steps", f"must be in [1, {MAX_STEPS}] (got {c.steps})")
    if c.n_steps() > MAX_STEPS:
        raise InputError("--t-end", f"t_end / dt = {c.t_end / c.dt:.3g} steps; at most {MAX_STEPS} (raise --dt)")
    if not 0 <= c.seed < 2**63:
        raise InputError("--seed", f"must be in [0, 2^63) (got {c.seed})")
    from .stepper import INTEGRATORS

    if c.integrator not in INTEGRATORS:
        raise InputError("--integrator", f"must be one of {', '.join(INTEGRATORS)} (got {c.integrator!r})")


# the options of the finite-element methods, which a mesh-free method refuses when given
MESH_OPTIONS = ("grid", "element", "eps", "mesh", "cut_rule", "subcells", "solver")


def _check_mesh_free(c: Common) -> Common:
    """A method without a mesh (``multipole``): the mesh's options keep their defaults, and
    ``--tol`` is its error target."""
    for name in MESH_OPTIONS:
        if getattr(c, name) != getattr(Common, name):
            raise InputError(f"--{name.replace('_', '-')}", f"does not apply to --method {c.method}, which builds no "
                             "mesh (an option of cutfem, penalty and lagrange)")
    _finite("--tol", c.tol)
    if not 0 < c.tol < 1:
        raise InputError("--tol", f"must be in (0, 1), a fraction (got {c.tol:g})")
    return c


def _check_mesh(c: Common, particles: bool, scene: str | None) -> Common:
    """The grid (``--grid auto`` resolved), the element, the penalty, the cut rule and the sparse
    solver of the finite-element methods, and whether a diameter spans enough cells."""
    c = resolve_grid(c, scene)
    _finite("--grid", c.grid)
    if not 8 <= c.grid <= MAX_GRID:
        raise InputError("--grid", f"must be in [8, {MAX_GRID}] cells per unit length (got {c.grid})")
    lo, hi = EPS_RANGE
    if not lo <= c.eps <= hi:
        raise InputError("--eps", f"must be in [{lo:g}, {hi:g}] (got {c.eps:g})")
    if c.element not in ELEMENT_CHOICES:
        raise InputError("--element", f"must be one of {', '.join(ELEMENT_CHOICES)} (got {c.element!r})")
    if c.method == "penalty" and c.element == "p2":
        raise InputError("--element", "the penalty method is implemented for the mini element only")
    if c.mesh not in PATTERNS:
        raise InputError("--mesh", f"must be one of {', '.join(PATTERNS)} (got {c.mesh!r})")
    if c.cut_rule not in RULES:
        raise InputError("--cut-rule", f"must be one of {', '.join(RULES)} (got {c.cut_rule!r})")
    if not 1 <= c.subcells <= 16:
        raise InputError("--subcells", f"must be in [1, 16] (got {c.subcells})")
    if c.solver == "pardiso-grid":
        raise InputError("--solver", "pardiso-grid was removed; use pardiso")
    if c.solver not in BACKENDS:
        raise InputError("--solver", f"must be one of {', '.join(BACKENDS)} (got {c.solver!r})")
    cells = 2 * c.radius * c.grid
    if not particles:
        return c
    if cells < 3:
        raise InputError("--radius", f"a diameter spans {cells:.1f} cells; at least 3 are needed (raise --grid)")
    if cells < 8:
        from .resolution import coarse_error

        d, err = coarse_error(c.method, element_of(c), cells)
        warnings.warn(f"a diameter spans only {cells:.1f} cells (< 8): the speed of one squirmer is {err} off at "
                      f"{d} cells ({c.method}, {element_of(c)}; measured, tests/test_extreme.py); "
                      "see docs/accuracy.md", stacklevel=3)
    return c


def check_box(c: Common, box: Box) -> None:
    """The boxes a mesh-free method solves (``multipole.method.check_box``)."""
    if c.method == "multipole":
        from .multipole.method import check_box as supported

        supported(box)


def build_method(box: Box, c: Common):
    """The method ``c.method`` for ``box``: for the finite elements the mesh, the constant operator
    and the solver; for ``multipole`` the series at ``--tol``."""
    if c.method == "multipole":
        from .multipole.method import MultipoleMethod

        return MultipoleMethod(box, tol=c.tol)
    smesh = structured_mesh(box, c.grid, c.mesh)
    fluid = FluidOperator(smesh, element=element_of(c))
    if c.method == "penalty":
        return PenaltyMethod(fluid, eps=c.eps, rule=c.cut_rule, m=c.subcells, solver=c.solver)
    if c.method == "cutfem":
        from .fem.cutfem import CutFEMMethod

        return CutFEMMethod(fluid, m=c.subcells, solver=c.solver)
    if c.method == "lagrange":
        from .fem.lagrange import LagrangeMethod

        return LagrangeMethod(fluid, solver=c.solver)
    raise InputError("--method", f"unknown method {c.method!r}")  # pragma: no cover - checked earlier


def single(c: Common, position: tuple[float, float] | None = None, theta: float = 0.0,
           boundary: str = "periodic") -> Scene:
    """One squirmer at ``position`` (default the centre) with orientation ``theta``."""
    c = check_common(c, scene="single")
    if boundary not in BOUNDARIES:
        raise InputError("--boundary", f"must be one of {', '.join(BOUNDARIES)} (got {boundary!r})")
    per = (True, True) if boundary == "periodic" else (False, False)
    box = Box(1.0, 1.0, per)
    pos = (0.5, 0.5) if position is None else position
    for v in pos:
        _finite("--position", v)
    _finite("--theta", theta)
    check_box(c, box)
    P = _checked(box, [pos], theta, c, "--position")
    return Scene("single", box, P, c, {"boundary": boundary, "theta0": theta, "position0": list(pos)})


def _checked(box: Box, x, theta, c: Common, option: str, alpha: float | None = None, source: str = "") -> Particles:
    """Squirmers of ``c`` (radius, alpha, beta) at ``x``, their gaps checked against the margin;
    ``source``, the file they were read from, heads the message of a refusal."""
    try:
        check_configuration(box, np.asarray(x, dtype=float).reshape(-1, 2), c.radius, c.margin)
    except PlacementError as e:
        raise InputError(option, f"{source}: {e}" if source else str(e)) from None
    return Particles(x, theta, c.alpha if alpha is None else alpha, c.radius, beta=c.beta)


def pair(c: Common, distance: float = 3.0) -> Scene:
    """Two squirmers at ``(0.5, 0.5 -/+ D R/2)``, both ``theta = 0``, biperiodic (paper §6.2, Fig. 4)."""
    c = check_common(c, scene="pair")
    _finite("--distance", distance)
    box = Box(1.0, 1.0, (True, True))
    R = c.radius
    x = [[0.5, 0.5 - distance * R / 2], [0.5, 0.5 + distance * R / 2]]
    check_box(c, box)
    P = _checked(box, x, 0.0, c, "--distance")
    return Scene("pair", box, P, c, {"distance": distance})


def wall(c: Common, distance: float = 2.0, theta: float = 0.0) -> Scene:
    """One squirmer at ``(0.5, D R)`` between no-slip walls ``y = 0, 1``, periodic in x (Fig. 3)."""
    c = check_common(c, scene="wall")
    _finite("--distance", distance)
    _finite("--theta", theta)
    box = Box(1.0, 1.0, (True, False))
    R = c.radius
    check_box(c, box)
    P = _checked(box, [[0.5, distance * R]], theta, c, "--distance")
    return Scene("wall", box, P, c, {"distance": distance, "theta0": theta})


def _many(c: Common, box: Box, n, fraction, init, passive: bool, n_min: int) -> Particles:
    """Particles from ``--init``, or ``--n`` / ``--fraction`` randomly placed with gaps >= the margin."""
    R = c.radius
    h = c.margin
    alpha = 0.0 if passive else c.alpha
    rng = np.random.default_rng(c.seed)
    if init is not None:
        try:
            x, theta = read_init(init)
        except PlacementError as e:
            raise InputError("--init", str(e)) from None
        return _checked(box, x, theta, c, "--init", alpha, source=str(init))
    if n is None and fraction is None:
        raise InputError("--n", "give --n N or --fraction F" + (" (--n 0: the empty channel)" if n_min == 0 else ""))
    if n is not None and fraction is not None:
        raise InputError("--fraction", "give --n or --fraction, not both")
    if fraction is not None:
        _finite("--fraction", fraction)
        if not 0 < fraction < 0.9:
            raise InputError("--fraction", f"must be in (0, 0.9) (got {fraction:g})")
        n = max(1, int(round(fraction * box.area / (np.pi * R**2))))
    if not n_min <= n <= 100_000:
        raise InputError("--n", f"must be in [{n_min}, 100000] (got {n})")
    try:
        x = place(box, n, R, h, rng) if n else np.zeros((0, 2))
    except PlacementError as e:
        raise InputError("--fraction" if fraction is not None else "--n", str(e)) from None
    return Particles(x, rng.uniform(0, 2 * np.pi, len(x)), alpha, R, beta=c.beta)


def suspension(c: Common, n: int | None = None, fraction: float | None = None, init: Path | None = None,
               passive: bool = False) -> Scene:
    """Random suspension in the biperiodic unit box (paper §6.3, Figs. 5-7)."""
    c = check_common(c, scene="suspension")
    box = Box(1.0, 1.0, (True, True))
    check_box(c, box)
    P = _many(c, box, n, fraction, init, passive, n_min=1)
    frac = len(P) * np.pi * c.radius**2 / box.area
    return Scene("suspension", box, P, c, {"n": len(P), "area_fraction": frac, "passive": passive,
                                           "init": str(init) if init else "none"})


def rheometer(c: Common, n: int | None = None, fraction: float | None = None, init: Path | None = None,
              passive: bool = False, wall_speed: float | None = None, shear_rate: float | None = None,
              phi: float | None = None) -> Scene:
    """The 2D rheometer (paper §6.4): periodic in x, walls y = 0 at -S e_x and y = 1 at +S e_x.

    ``gamma_dot = 2 S / H``; ``phi`` is the paper's eq. (24), ``alpha = 2 gamma_dot R / Phi``.
    ``n = 0`` is the empty channel.
    """
    if wall_speed is not None and shear_rate is not None:
        raise InputError("--shear-rate", "give --wall-speed or --shear-rate, not both")
    for option, v in (("--wall-speed", wall_speed), ("--shear-rate", shear_rate), ("--phi", phi)):
        if v is not None:
            _finite(option, v)
    if wall_speed is not None:
        S = wall_speed
    else:
        S = 0.5 if shear_rate is None else 0.5 * shear_rate
    if S == 0:
        raise InputError("--wall-speed" if wall_speed is not None else "--shear-rate",
                         "must not be 0 (nothing to measure)")
    gamma_dot = 2 * S / 1.0
    if phi is not None:
        if not phi > 0:
            raise InputError("--phi", f"must be > 0 (got {phi:g})")
        c = replace(c, alpha=2 * gamma_dot * c.radius / phi)
    c = check_common(c, particles=not (n == 0 and init is None and fraction is None), scene="rheometer")
    box = Box(1.0, 1.0, (True, False), (-S, S))
    check_box(c, box)
    P = _many(c, box, n, fraction, init, passive, n_min=0)
    frac = len(P) * np.pi * c.radius**2 / box.area
    return Scene("rheometer", box, P, c, {"n": len(P), "area_fraction": frac, "passive": passive, "wall_speed": S,
                                          "shear_rate": gamma_dot, "phi": phi if phi is not None else "none",
                                          "alpha_used": P.alpha.max() if len(P) else c.alpha,
                                          "init": str(init) if init else "none"})


# Per-scene defaults that differ from ``Common``'s (the command line shows the same ones)
SCENE_DEFAULTS = {"suspension": {"radius": 0.0195}, "rheometer": {"radius": 0.015}}


def parse_pair(text: str, option: str) -> tuple[float, float]:
    """``"X,Y"`` -> ``(X, Y)``, or a one-line error naming ``option``."""
    try:
        a, b = (float(s) for s in str(text).split(","))
    except ValueError:
        raise InputError(option, f"expected two numbers X,Y (got {text!r})") from None
    return a, b


def parse_list(text: str, option: str, kind: type = float, positive: bool = False, distinct: bool = False,
               nonnegative: bool = False) -> list:
    """Comma-separated numbers of ``kind`` (``float``: finite), or a one-line error naming
    ``option``; ``positive`` / ``nonnegative`` / ``distinct`` restrict them further."""
    what = "whole numbers" if kind is int else "numbers"
    try:
        vals = [kind(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise InputError(option, f"expected {what} separated by commas (got {text!r})") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InputError(option, f"expected finite {what} separated by commas (got {text!r})")
    if positive and not all(v > 0 for v in vals):
        raise InputError(option, f"expected positive {what} separated by commas (got {text!r})")
    if nonnegative and not all(v >= 0 for v in vals):
        raise InputError(option, f"expected {what} >= 0 separated by commas (got {text!r})")
    if distinct and len(set(vals)) != len(vals):
        raise InputError(option, f"expected distinct {what} separated by commas (got {text!r})")
    return vals


def build(scene: str, options: dict) -> Scene:
    """The scene ``squirm run SCENE`` builds from ``options``: names as on the command line
    without the dashes (``t-end`` or ``t_end``), values typed as in a --config file.  The
    library call behind a sweep's point and a campaign's run (the command line's own
    conversions are typer's; both end in the same builder and ``check_common``)."""
    builders = dict(zip(SCENES, (single, pair, wall, suspension, rheometer)))
    if scene not in builders:
        raise InputError("scene", f"must be one of {', '.join(builders)} (got {scene!r})")
    fn = builders[scene]
    own = [n for n in inspect.signature(fn).parameters if n != "c"]
    shared = {f.name for f in fields(Common)} - {"grid_auto"}
    ckw, skw = dict(SCENE_DEFAULTS.get(scene, {})), {}
    for key, value in options.items():
        name = key.replace("-", "_")
        if name in shared:
            ckw[name] = value
        elif name in own:
            skw[name] = value
        else:
            raise InputError(f"--{name.replace('_', '-')}", f"is not an option of squirm run {scene}")
    if "phi" in skw and "alpha" in options:
        raise InputError("--alpha", "give --phi or --alpha, not both")
    if isinstance(skw.get("position"), str):
        skw["position"] = parse_pair(skw["position"], "--position")
    if skw.get("init") is not None:
        skw["init"] = Path(skw["init"])
    return fn(Common(**ckw), **skw)


def scene_from_file(run: Run, t_end: float | None = None, steps: int | None = None) -> Scene:
    """The scene a run file was made from (``io.load(path)``), its configuration 0 included.

    ``t_end`` / ``steps`` replace the stored length of the run.
    """
    par = dict(run.parameters)
    if par.get("scene") not in SCENES:
        raise InputError("--resume", f"{run.path}: the file does not name a scene (scene = {par.get('scene')!r})")
    cast = {"int": int, "float": float, "str": str, "int | None": int, "float | None": float,
            "int | str": lambda v: int(v) if str(v).lstrip("-").isdigit() else str(v)}  # a mesh-free run keeps "auto"
    kw = {}
    for f in fields(Common):
        if f.name in par:
            v = par.pop(f.name)
            kw[f.name] = None if isinstance(v, str) and v == "none" else cast[f.type](v)
    if "margin" not in kw and "h" in par:  # runs before --margin: their margin was the mesh size
        kw["margin"] = float(par["h"])
    c = Common(**kw)
    if t_end is not None:
        c = replace(c, t_end=float(t_end), steps=None)
    elif steps is not None:
        c = replace(c, t_end=None, steps=int(steps))
    c = check_common(c, particles=False)
    box = run.box
    if not box.is_finite:  # e.g. a truncated file read as zeros
        raise InputError("--resume", f"{run.path}: the file's box is damaged (edges {box.Lx:g} x {box.Ly:g})")
    x0, theta0 = run.initial_configuration
    try:
        check_configuration(box, np.asarray(x0, dtype=float).reshape(-1, 2), c.radius, c.margin)
    except PlacementError as e:
        raise InputError("--resume", f"{run.path}: the file's initial configuration is damaged: {e}") from None
    P = Particles(x0, theta0, run.alpha, c.radius, beta=c.beta)
    for k in ("scene", "h", "dx", "n_dof", "solver_backend", "element_used", "mu", "n_particles", "code_version"):
        par.pop(k, None)
    return Scene(run.parameters["scene"], box, P, c, par)


def planned_steps(par: dict, default: int | None = None) -> int:
    """The steps a run file's ``/parameters`` plan: ``ceil(t_end / dt)``, else ``steps``."""
    if par.get("t_end", "none") != "none":
        return steps_planned(float(par["t_end"]), float(par["dt"]), None)
    return int(par["steps"]) if default is None else int(par.get("steps", default))
