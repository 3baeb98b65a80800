"""The ``squirm`` command line (typer): each command parses its options, calls one library function
and prints through ``report``; the shared options are ``options``'s (docs/usage.md)."""

from __future__ import annotations

import contextlib
import contextvars
import signal
import sys
import warnings
from pathlib import Path
from typing import Annotated, Optional

import typer
from typer._click import exceptions as _cx  # typer >= 0.29 (pyproject.toml) vendors click

from . import options as opt
from . import report, scenes
from ._version import __version__
from .errors import DamagedFileError, DivergenceError, InputError, PlacementError, input_file, output_path
from .errors import user_file as _user_file
from .report import err, out
from .scenes import Common

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None, help="Fictitious-domain FEM simulator of 2D Stokesian squirmers.")
run_app = typer.Typer(rich_markup_mode=None)
app.add_typer(run_app, name="run")
_ARGV = contextvars.ContextVar("argv", default=None)  # the command line main() was given (provenance)

EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}
EXIT_DIVERGED = 3


def _finish(scene, res, path, quiet):
    if not quiet and res.steps:
        report.print_summary(report.summary(scene, res), f"squirm run {scene.name} -> {path}")
    if res.interrupted:
        err.print(f"interrupted by {signal.Signals(res.signal).name} after step {res.final_step - 1}; {path} holds "
                  f"every step up to it. Continue with: squirm run --resume {path}", markup=False, soft_wrap=True)
        raise typer.Exit(EXIT_SIGNAL.get(res.signal, 130))


def _diverged(e, path):
    err.print(f"squirm: error: the run diverged at {e}; {path} is valid up to the step before.",
              markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_DIVERGED)


def _execute(scene, out_path, overwrite, quiet):
    from .runner import run_scene

    path = output_path(out_path, overwrite)
    if word := scenes.grid_shortfall(scene):
        warnings.warn(word, stacklevel=1)
    if opt.CHECK_ONLY.get():
        if not quiet:
            out.print(report.check_line(scene, path), markup=False, soft_wrap=True)
        return
    try:
        res = run_scene(scene, path, quiet=quiet, console=err)
    except DivergenceError as e:
        _diverged(e, path)
    _finish(scene, res, path, quiet)


@run_app.callback(invoke_without_command=True)
def run_group(
    ctx: typer.Context,
    resume: Annotated[Optional[Path], typer.Option("--resume", help="Continue the run in this HDF5 file from its last complete step, with the parameters stored in it (only --t-end / --steps may change).")] = None,
    t_end: Annotated[Optional[float], typer.Option("--t-end", help="With --resume: new final time [time units].")] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="With --resume: new total number of steps.")] = None,
    quiet: opt.QuietOpt = False,
):
    """Run a scene and write its trajectory to HDF5 (H5MD layout); --resume FILE continues one."""
    if ctx.invoked_subcommand is not None:
        if resume is not None or t_end is not None or steps is not None:
            raise InputError("--resume", "give `squirm run --resume FILE [--t-end T | --steps N]` without a scene")
        return
    if resume is None:
        out.print(ctx.get_help(), markup=False, highlight=False)
        return
    from . import runner

    input_file(resume, "--resume")
    if t_end is not None and steps is not None:
        raise InputError("--steps", "give --t-end or --steps, not both")
    try:
        with _user_file("--resume"):
            scene, res = runner.resume(resume, t_end, steps, quiet=quiet, console=err)
    except DivergenceError as e:
        _diverged(e, resume)
    _finish(scene, res, resume, quiet)


@opt.scene_command(run_app, "single")
def run_single(
    common: Common,
    out_path: Path, overwrite: bool, quiet: bool,
    position: Annotated[Optional[str], typer.Option(help="Centre X,Y [box units]; default the box centre.")] = None,
    theta: Annotated[float, typer.Option(help="Orientation theta [radians]; swims along (cos, sin).")] = 0.0,
    boundary: Annotated[str, typer.Option(help="periodic (biperiodic box) or walls (closed box, no-slip).")] = "periodic",
):
    """One squirmer in the unit box (paper §6.2, Fig. 2)."""
    pos = scenes.parse_pair(position, "--position") if position else None
    _execute(scenes.single(common, pos, theta, boundary), out_path, overwrite, quiet)


@opt.scene_command(run_app, "pair")
def run_pair(
    common: Common,
    out_path: Path, overwrite: bool, quiet: bool,
    distance: Annotated[float, typer.Option(help="Centre-to-centre distance D [radii]; squirmers at (0.5, 0.5 -/+ D R/2), theta = 0.")] = 3.0,
):
    """Two squirmers side by side in the biperiodic unit box (paper §6.2, Fig. 4)."""
    _execute(scenes.pair(common, distance), out_path, overwrite, quiet)


@opt.scene_command(run_app, "wall")
def run_wall(
    common: Common,
    out_path: Path, overwrite: bool, quiet: bool,
    distance: Annotated[float, typer.Option(help="Centre-to-wall distance D [radii]; squirmer at (0.5, D R).")] = 2.0,
    theta: Annotated[float, typer.Option(help="Orientation theta [radians]; 0 swims parallel to the wall.")] = 0.0,
):
    """One squirmer near a no-slip wall; walls at y = 0 and y = 1, periodic in x (paper §6.2, Fig. 3)."""
    _execute(scenes.wall(common, distance, theta), out_path, overwrite, quiet)


@opt.scene_command(run_app, "suspension", **scenes.SCENE_DEFAULTS["suspension"])
def run_suspension(
    common: Common,
    out_path: Path, overwrite: bool, quiet: bool,
    n: Annotated[Optional[int], typer.Option("--n", help="Number of squirmers (paper: 100 dilute, 300 dense).")] = None,
    fraction: opt.FractionOpt = None,
    init: opt.InitOpt = None,
    passive: opt.PassiveOpt = False,
):
    """Random suspension in the biperiodic unit box (paper §6.3, Figs. 5-7); paper defaults grid 350, R 0.0195.

    The paper's §6.3 gives no radius, but 100 squirmers at 12 % and 300 at 36 % fix it:
    R = sqrt(0.36 / (300 pi)) = 0.0195 (the rheometer's R = 0.015 of §7 would give 7 % and 21 %).
    """
    _execute(scenes.suspension(common, n, fraction, init, passive), out_path, overwrite, quiet)


@opt.scene_command(run_app, "rheometer", exclusive=(("phi", "alpha"),), **scenes.SCENE_DEFAULTS["rheometer"])
def run_rheometer(
    common: Common,
    out_path: Path, overwrite: bool, quiet: bool,
    n: Annotated[Optional[int], typer.Option("--n", help="Number of particles (0: the empty channel; paper: 150, 300, 450).")] = None,
    fraction: opt.FractionOpt = None,
    init: opt.InitOpt = None,
    passive: opt.PassiveOpt = False,
    wall_speed: Annotated[Optional[float], typer.Option("--wall-speed", help="Wall speed S [velocity]: y = 0 at -S e_x, y = 1 at +S e_x (default 0.5).")] = None,
    shear_rate: Annotated[Optional[float], typer.Option("--shear-rate", help="Shear rate gamma_dot = 2 S / H [1/time] instead of --wall-speed.")] = None,
    phi: Annotated[Optional[float], typer.Option("--phi", help="Shear parameter Phi = 2 gamma_dot R / alpha (paper eq. 24); sets alpha.")] = None,
):
    """The 2D rheometer (paper §6.4): eta_app(t) from the wall reactions, eta_eff at the end."""
    scene = scenes.rheometer(common, n, fraction, init, passive, wall_speed, shear_rate, phi)
    _execute(scene, out_path, overwrite, quiet)


@app.command("viscosity")
def viscosity_cmd(
    phi: Annotated[float, typer.Option("--phi", help="Shear parameter Phi = 2 gamma_dot R / alpha (paper eq. 24; paper: 0.06).")] = 0.06,
    n: Annotated[Optional[str], typer.Option("--n", help="Disk counts, comma separated, one suspension each (paper §6.4: 150,300,450 disks of R = 0.015, 'about 10 %, 20 % and 30 %', exactly 10.6 / 21.2 / 31.8 %); the default when --fractions is not given.")] = None,
    fractions: Annotated[Optional[str], typer.Option(help="Area fractions, comma separated, each in (0, 0.5], instead of --n (the count is the nearest whole number of disks; 0.1,0.2,0.3 gives 141 / 283 / 424 disks of R = 0.015, not the paper's).")] = None,
    seeds: Annotated[str, typer.Option(help="Seeds, comma separated: each gives an independent initial configuration, run active and passive.")] = "0",
    beta: Annotated[str, typer.Option("--beta", help="Second squirming mode of the active runs, comma separated (a sweep axis; one passive run serves them all): > 0 pullers, < 0 pushers, 0 neutral (the paper's), each in [-10, 10].")] = "0",
    t_end: Annotated[float, typer.Option("--t-end", help="Final time of each run [time units].")] = 8.0,
    dt: Annotated[float, typer.Option(help="Time step [time units]; with the default ab2, 0.01 is as accurate in the trajectories as Euler at 0.005 (docs/campaigns.md#the-time-step-of-a-campaign). The paper: Euler (eq. 21), no time step stated.")] = 0.01,
    integrator: opt.IntegratorOpt = "ab2", contact: opt.ContactOpt = Common.contact,
    grid: opt.GridOpt = "auto", tol: opt.TolOpt = 0.01, margin: opt.MarginOpt = Common.margin,
    radius: opt.RadiusOpt = 0.015, method: opt.MethodOpt = "cutfem", element: opt.ElementOpt = "auto",
    shear_rate: Annotated[float, typer.Option("--shear-rate", help="Shear rate gamma_dot [1/time] (walls at -/+ gamma_dot/2).")] = 1.0,
    workers: Annotated[Optional[int], typer.Option(help="Dask LocalCluster worker processes, one run each at a time, the cores shared out (default: one per core).")] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a running Dask scheduler (tcp://host:8786) instead of a LocalCluster. Its workers keep their own environment and Dask config: set MALLOC_ARENA_MAX=1 there (docs/performance.md#what-to-set).")] = None,
    out_dir: Annotated[Path, typer.Option("--out", help="Directory for the runs, manifest.csv, viscosity.csv, runs.csv, eta_app/*.csv, campaign.json and the figures; a rerun skips finished runs and continues interrupted ones.")] = Path("outputs/viscosity"),
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan and its wall-time estimate (measuring two steps if no run has recorded any), and stop.")] = False,
    status: Annotated[Optional[Path], typer.Option("--status", help="Print the table of the runs in this directory (HDF5 files, finished or in progress, and a campaign's exported eta_app/*.csv of runs without one) and stop; every other option is ignored.")] = None,
):
    """Effective viscosity of active against passive suspensions (paper §6.4, Figs. 9-12), as a campaign."""
    from .studies import campaign
    from .studies.provenance import provenance

    if status is not None:
        return report.viscosity_status(status, campaign.status(status))
    c = campaign.prepare(phi=phi, n=n, fractions=fractions, seeds=seeds, beta=beta, shear_rate=shear_rate,
                         workers=workers, scheduler=scheduler, out=out_dir, grid=grid, tol=tol, margin=margin,
                         radius=radius, method=method, element=element, dt=dt, t_end=t_end, integrator=integrator,
                         contact=contact)
    try:
        plans, est, how = campaign.estimate(c, note=lambda s: err.print(s, markup=False))
    except RuntimeError as e:
        err.print(f"squirm: error: {e}", markup=False, soft_wrap=True)
        raise typer.Exit(1)
    for line in campaign.plan_lines(plans, c.workers, est, how):
        out.print(line, markup=False, highlight=False, soft_wrap=True)
    if dry_run:
        return
    prov = provenance(_ARGV.get())  # of the code that runs, before any run starts
    with _ensemble_interrupts(out_dir, "squirm viscosity"):
        failed = campaign.execute(c, plans, prov, bar=lambda total, done0: report.campaign_bar(total, done0, est))
    report.viscosity_table(campaign.results(out_dir, prov), f"squirm viscosity --phi {phi:g} -> {out_dir}")
    if failed:
        report.campaign_failed(failed, plans)
        raise typer.Exit(1)


@contextlib.contextmanager
def _ensemble_interrupts(out_dir: Path, command: str):
    """SIGTERM (and SIGINT) of a sweep or campaign: its workers are stopped, every run file keeps
    its complete steps, and one line says how to continue; exit 143 (130)."""
    def handler(signum, frame):
        raise KeyboardInterrupt(signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    except KeyboardInterrupt as e:
        signum = e.args[0] if e.args else signal.SIGINT
        err.print(f"interrupted by {signal.Signals(signum).name}: the run files in {out_dir} keep every complete "
                  f"step; rerun the same {command} command to continue", markup=False, soft_wrap=True)
        raise typer.Exit(EXIT_SIGNAL.get(signum, 130))
    finally:
        signal.signal(signal.SIGTERM, old)


@app.command("convergence")
def convergence_cmd(
    case: Annotated[str, typer.Option(help="single (exact speed), pair, wall (Richardson), shear-disk (omega = -gamma_dot/2).")] = "single",
    methods: Annotated[str, typer.Option(help="Methods, comma separated: cutfem, penalty, lagrange, multipole.")] = "cutfem,penalty,lagrange",
    grids: Annotated[str, typer.Option(help="Cells per unit length, comma separated (the space study).")] = "40,80,160",
    eps: Annotated[str, typer.Option("--eps", help="Penalty parameters eps [dimensionless], comma separated (penalty only).")] = "1e-2,1e-3,1e-4",
    tols: Annotated[str, typer.Option(help="Series tolerances [fraction of alpha/2], comma separated (multipole only: the terms per series follow).")] = "1e-2,1e-4,1e-6,1e-8",
    radius: opt.RadiusOpt = 0.05,
    dts: Annotated[Optional[str], typer.Option(help="Time steps [time units], comma separated: instead of the space study, the pair trajectory's error in dt on the first grid.")] = None,
    integrators: Annotated[str, typer.Option(help="With --dts: integrators, comma separated (euler, ab2, rk2).")] = "euler,ab2,rk2",
    t_end: Annotated[float, typer.Option("--t-end", help="With --dts: final time of the pair trajectory [time units].")] = 0.2,
    out_dir: Annotated[Path, typer.Option("--out", help="Directory for convergence.csv and the error-against-time figure.")] = Path("outputs/convergence"),
):
    """Error against run time: the table, CSV and figure a user reads to pick --grid, --eps and --dt."""
    from .studies import convergence as cv

    study = cv.check_study(case, methods, grids, eps, radius, dts, integrators, t_end, out_dir, tols)
    with report.counter(study.label, len(study.jobs)) as advance:
        res = cv.run_study(study, advance)
    report.rows_table(res.rows, res.columns, res.title)
    out.print(f"{res.csv}\n{res.figure}", markup=False)


@app.command("plot")
def plot_cmd(
    file: Annotated[Path, typer.Argument(help="A run's HDF5 file.")],
    kind: Annotated[str, typer.Option(help="field (velocity snapshot, needs --save-fields), snapshot (particles), trajectories (unwrapped), eta (rheometer eta_app), or all.")] = "all",
    step: Annotated[int, typer.Option(help="Index of the field snapshot or configuration (-1: the last).")] = -1,
    out_dir: Annotated[Optional[Path], typer.Option("--out", help="Directory for the figures (default: beside FILE).")] = None,
    fmt: Annotated[str, typer.Option("--format", help="png or pdf.")] = "png",
):
    """Draw figures of a run (PNG by default)."""
    from .plot import plot_file

    with _user_file("FILE"):
        made = plot_file(input_file(file, "FILE"), kind, out_dir, step, fmt)
    for p in made:
        out.print(str(p), markup=False)


@app.command("animate")
def animate_cmd(
    file: Annotated[Path, typer.Argument(help="A run's HDF5 file.")],
    out_path: Annotated[Path, typer.Option("--out", help="movie.mp4 (ffmpeg from imageio-ffmpeg) or movie.gif (Pillow).")] = Path("outputs/movie.mp4"),
    fps: Annotated[int, typer.Option(help="Frames per second [1/s of movie].")] = 10,
    every: Annotated[int, typer.Option(help="Use every N-th configuration as a frame.")] = 1,
    overwrite: opt.OverwriteOpt = False,
):
    """A movie of the particles at every configuration (with the field where it was saved)."""
    from .animate import animate, check
    from .io import load

    input_file(file, "FILE")
    check(out_path, fps, every)
    output_path(out_path, overwrite)
    with _user_file("FILE"):
        d = load(file)  # before the progress bar: a bad file is one line
    with report.counter("frames", None) as advance:
        n = animate(file, out_path, fps, every, lambda i, total: advance(i + 1, total), d)
    out.print(f"{out_path} ({n} frames)", markup=False)


@app.command("sweep")
def sweep_cmd(
    spec: Annotated[Path, typer.Argument(help="TOML sweep spec: scene, seeds, [fixed] options, [sweep] lists or points.")],
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a running Dask scheduler (tcp://host:8786); default: a LocalCluster here. Its workers keep their own environment and Dask config: set MALLOC_ARENA_MAX=1 there (docs/performance.md#what-to-set).")] = None,
    workers: Annotated[Optional[int], typer.Option(help="LocalCluster worker processes (default: one per core).")] = None,
    out_dir: Annotated[Optional[Path], typer.Option("--out", help="Directory for the runs and manifest.csv (default: outputs/<spec name>).")] = None,
    retry_failed: Annotated[bool, typer.Option("--retry-failed", help="Run the points recorded as failed again.")] = False,
):
    """Run every point of a sweep on Dask; a rerun skips what is done and resumes what is not."""
    from .studies.sweep import check_options, load_spec, run_sweep

    _, points = load_spec(spec)
    _check_points(spec, points)
    out_dir = check_options(spec, workers, out_dir)
    with report.sweep_bar(len(points)) as progress, _ensemble_interrupts(out_dir, "squirm sweep"):
        m = run_sweep(points, out_dir, scheduler, workers, retry_failed, progress)
    rows = list(m.rows.values())
    report.sweep_table(rows, f"squirm sweep {spec} -> {m.path}")
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        err.print(f"{len(failed)} of {len(rows)} points failed (see {m.path}); rerun with --retry-failed", markup=False)
        raise typer.Exit(1)


def _check_points(spec: Path, points) -> None:
    """Every point of a sweep through `squirm run SCENE ... --check` (the same conversions and
    checks as the command line) before any cluster starts: one bad point refuses the spec."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for p in points:
            try:
                app(args=p.args(Path(tmp) / "check.h5") + ["--check"], prog_name="squirm", standalone_mode=False)
            except InputError as e:
                raise InputError("SPEC", f"{spec}: point {p.id}: {e}") from None
            except _cx.UsageError as e:
                raise InputError("SPEC", f"{spec}: point {p.id}: {e.format_message()}") from None


@app.command("info")
def info_cmd(file: Annotated[Path, typer.Argument(help="A run's HDF5 file.")],
             resolve: Annotated[Optional[int], typer.Option("--resolve", help="Also solve step K again with the run's parameters and compare with what it stored (eta_app, velocities).")] = None,
             method: Annotated[Optional[str], typer.Option("--method", help="With --resolve: multipole solves step K with the series at --tol and prints the stored solve's per-disk error (worst and median, of the mean |v| and |omega|) and eta_app's.")] = None,
             tol: Annotated[float, typer.Option("--tol", help="The multipole reference's error target [fraction of alpha/2].")] = 1e-8):
    """Parameters, number of steps, time span, min gap, contacts and eta_eff of a run file."""
    from .io import load
    from .studies.resolve import certify_step, resolve_step

    if method is not None and (method != "multipole" or resolve is None):
        raise InputError("--method", "only --resolve K --method multipole (an error certificate) is supported")

    if file.is_dir() and (file / "manifest.csv").is_file():
        raise InputError("FILE", f"{file} is a campaign's directory, not a run file: its table is "
                                 f"squirm viscosity --status {file}; a run: squirm info {file}/RUN.h5")
    with _user_file("FILE"):
        rows = report.info_rows(load(input_file(file, "FILE")))
        if resolve is not None:
            rows += (report.certify_rows(certify_step(file, resolve, tol)) if method else
                     report.resolve_rows(resolve_step(file, resolve)))
    report.print_summary([(k, v.replace("FILE", str(file))) for k, v in rows], f"squirm info {file}")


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
        args = list(sys.argv[1:] if argv is None else argv)
        if args[:1] == ["run"] and "--config" in args and (len(args) < 2 or args[1].startswith("-")):
            from .config import scene_of  # `squirm run --config FILE`: the scene named in the file

            i = args.index("--config")
            if i + 1 >= len(args):
                raise InputError("--config", "give a TOML file")
            args.insert(1, scene_of(Path(args[i + 1])))
        _ARGV.set(args)
        rc = app(args=args, prog_name="squirm", standalone_mode=False)
    except (InputError, DamagedFileError, PlacementError) as e:  # bad input, or a user's file wherever it was read
        err.print(f"squirm: error: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except _cx.NoArgsIsHelpError as e:
        if e.ctx is not None:
            out.print(e.ctx.get_help(), markup=False, highlight=False)
        return 0
    except _cx.UsageError as e:
        if "--resume" in (argv if argv is not None else sys.argv) and isinstance(e, _cx.NoSuchOption):
            err.print(f"squirm: error: --resume: the run continues with the parameters stored in its file; only "
                      f"--t-end, --steps and --quiet may be given (got {e.option_name})", markup=False,
                      highlight=False, soft_wrap=True)
            return 2
        err.print(f"squirm: error: {e.format_message()}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        err.print("squirm: aborted", markup=False)
        return 130
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
