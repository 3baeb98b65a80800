"""The ``squirm`` command line (typer).  It only parses, builds a scene and runs it."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table

from . import __version__
from .scenes import Common, InputError, output_path, single

try:  # typer >= 0.2x vendors click
    from typer._click import exceptions as _cx
except ImportError:  # pragma: no cover - older typer on top of click
    import click.exceptions as _cx

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None, help="Fictitious-domain FEM simulator of 2D Stokesian squirmers.")
run_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                      help="Run a scene and write its trajectory to HDF5 (H5MD layout).")
app.add_typer(run_app, name="run")
err = Console(stderr=True)
out = Console()

# -- options every scene shares (one place: DESIGN §6) ---------------------------
Grid = Annotated[int, typer.Option(help="Mesh cells per unit length; cell size dx = 1/grid [box units]. Paper: 350.")]
Radius = Annotated[float, typer.Option(help="Particle radius R [box units].")]
Alpha = Annotated[float, typer.Option(help="Slip amplitude alpha [velocity]; free swimming speed alpha/2; 0 = passive.")]
Eps = Annotated[float, typer.Option(help="Penalty parameter eps of eq. (14) [dimensionless], in [1e-10, 1e-1], --method penalty only. Paper: 1e-3.")]
MethodOpt = Annotated[str, typer.Option("--method", help="Squirming constraint: cutfem (fluid outside the disks, Nitsche; default) or penalty (paper eq. 14).")]
ElementOpt = Annotated[str, typer.Option("--element", help="Finite element: auto (p2 for cutfem, mini for penalty), p2 (Taylor-Hood P2/P1), mini (P1+bubble/P1).")]
Dt = Annotated[float, typer.Option(help="Time step [box length / velocity unit].")]
Steps = Annotated[Optional[int], typer.Option(help="Number of time steps (ignored when --t-end is given).")]
TEnd = Annotated[Optional[float], typer.Option("--t-end", help="Final time [time units]; steps = ceil(t_end / dt).")]
Seed = Annotated[int, typer.Option(help="Random seed (recorded in the output).")]
Out = Annotated[Path, typer.Option("--out", help="Output HDF5 file.")]
Overwrite = Annotated[bool, typer.Option("--overwrite", help="Replace an existing output file.")]
Quiet = Annotated[bool, typer.Option("--quiet", help="No progress bar and no summary.")]
MeshOpt = Annotated[str, typer.Option("--mesh", help="Mesh pattern: diagonal (one diagonal per square, the paper's) or crisscross (four triangles per square).")]
CutRule = Annotated[str, typer.Option("--cut-rule", help="Integration of cut elements: subcell (linear level set on sub-triangles) or indicator (disk indicator at the quadrature points).")]
Subcells = Annotated[int, typer.Option(help="Sub-triangles per edge of a cut element for --cut-rule subcell.")]
Solver = Annotated[str, typer.Option(help="Sparse direct solver: auto (PARDISO if MKL loads, else SuperLU), pardiso, superlu.")]
SaveFields = Annotated[int, typer.Option("--save-fields", help="Write velocity and pressure every N steps (0: never).")]


def _common(**kw) -> Common:
    return Common(**kw)


def _fail(msg: str, code: int = 2):
    err.print(f"squirm: error: {msg}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def _parse_pair(text: str, option: str) -> tuple[float, float]:
    try:
        a, b = (float(s) for s in text.split(","))
    except ValueError:
        raise InputError(option, f"expected two numbers X,Y (got {text!r})") from None
    return a, b


def _print_summary(rows, title):
    t = Table(title=title, show_header=False)
    t.add_column("quantity")
    t.add_column("value")
    for k, v in rows:
        t.add_row(k, v)
    out.print(t)


@run_app.command("single")
def run_single(
    position: Annotated[Optional[str], typer.Option(help="Centre X,Y [box units]; default the box centre.")] = None,
    theta: Annotated[float, typer.Option(help="Orientation theta [radians]; swims along (cos, sin).")] = 0.0,
    boundary: Annotated[str, typer.Option(help="periodic (biperiodic box) or walls (closed box, no-slip).")] = "periodic",
    grid: Grid = 100, radius: Radius = 0.05, alpha: Alpha = 1.0, eps: Eps = 1e-3, method: MethodOpt = "cutfem",
    element: ElementOpt = "auto",
    dt: Dt = 0.005, steps: Steps = 10, t_end: TEnd = None, seed: Seed = 0,
    out_path: Out = Path("outputs/single.h5"), overwrite: Overwrite = False, quiet: Quiet = False,
    mesh: MeshOpt = "diagonal", cut_rule: CutRule = "subcell", subcells: Subcells = 4, solver: Solver = "auto",
    save_fields: SaveFields = 0,
):
    """One squirmer in the unit box (paper §6.2, Fig. 2)."""
    from .runner import run_scene, single_summary

    c = _common(grid=grid, radius=radius, alpha=alpha, eps=eps, method=method, element=element, dt=dt, steps=steps, t_end=t_end,
                seed=seed, mesh=mesh, cut_rule=cut_rule, subcells=subcells, solver=solver, save_fields=save_fields)
    pos = _parse_pair(position, "--position") if position else None
    scene = single(c, pos, theta, boundary)
    path = output_path(out_path, overwrite)
    res = run_scene(scene, path, quiet=quiet, console=err)
    if not quiet:
        _print_summary(single_summary(scene, res), f"squirm run single -> {path}")
    if res.interrupted:
        err.print(f"interrupted after {res.steps} steps; {path} holds them", markup=False)
        raise typer.Exit(130)


@app.command("plot")
def plot_cmd(
    file: Annotated[Path, typer.Argument(help="A run's HDF5 file.")],
    kind: Annotated[str, typer.Option(help="field, trajectories or all.")] = "all",
    step: Annotated[int, typer.Option(help="Index of the field snapshot (-1: the last).")] = -1,
    out_dir: Annotated[Optional[Path], typer.Option("--out", help="Directory for the figures (default: beside FILE).")] = None,
    fmt: Annotated[str, typer.Option("--format", help="png or pdf.")] = "png",
):
    """Draw figures of a run (PNG by default)."""
    from .plot import KINDS, plot_file

    if not file.exists():
        raise InputError("FILE", f"{file} does not exist")
    if kind not in KINDS:
        raise InputError("--kind", f"must be one of {', '.join(KINDS)} (got {kind!r})")
    if fmt not in ("png", "pdf"):
        raise InputError("--format", f"must be png or pdf (got {fmt!r})")
    try:
        made = plot_file(file, kind, out_dir, step, fmt)
    except ValueError as e:
        raise InputError("--kind", str(e)) from None
    for p in made:
        out.print(str(p), markup=False)


@app.command("version")
def version():
    """Print the version."""
    out.print(__version__)


def main(argv: list[str] | None = None) -> int:
    """Entry point: one-line errors with exit code 2 for bad input, never a traceback."""
    def showwarning(message, category, filename, lineno, file=None, line=None):
        err.print(f"squirm: warning: {message}", markup=False, highlight=False, soft_wrap=True)

    warnings.showwarning = showwarning
    try:
        app(args=argv, prog_name="squirm", standalone_mode=False)
    except InputError as e:
        err.print(f"squirm: error: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except _cx.NoArgsIsHelpError as e:
        if e.ctx is not None:
            out.print(e.ctx.get_help(), markup=False, highlight=False)
        return 0
    except _cx.UsageError as e:
        err.print(f"squirm: error: {e.format_message()}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        err.print("squirm: aborted", markup=False)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
