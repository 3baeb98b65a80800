"""The command line: a real run, and one-line errors with exit code 2 for bad input."""

import subprocess
import sys

import pytest

from squirm.cli import main
from squirm.io import read


def test_run_single_writes_a_file_and_prints_the_error(tmp_path, capsys):
    out = tmp_path / "s.h5"
    rc = main(["run", "single", "--grid", "40", "--radius", "0.1", "--steps", "2", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "error against exact" in text and "speed / (alpha/2)" in text
    assert len(read(out)["velocity"]["step"]) == 2
    # refuses to overwrite
    assert main(["run", "single", "--grid", "40", "--radius", "0.1", "--steps", "1", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, option",
    [
        (["--radius", "-0.1"], "--radius"),
        (["--radius", "0.01", "--grid", "100"], "--radius"),  # 2 cells across a diameter
        (["--eps", "1"], "--eps"),
        (["--eps", "1e-12"], "--eps"),
        (["--dt", "0"], "--dt"),
        (["--grid", "4"], "--grid"),
        (["--position", "1.5,0.5"], "--position"),
        (["--position", "abc"], "--position"),
        (["--boundary", "walls", "--position", "0.5,0.102"], "--position"),  # closer than the margin to a wall
        (["--method", "magic"], "--method"),
        (["--grid", "ten"], "--grid"),
    ],
)
def test_bad_input_is_one_line_naming_the_option(tmp_path, capsys, args, option):
    rc = main(["run", "single", "--grid", "40", "--radius", "0.1", "--out", str(tmp_path / "x.h5"), *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and option in err and "Traceback" not in err
    assert not (tmp_path / "x.h5").exists()


def test_few_cells_per_diameter_warns(tmp_path, capsys):
    rc = main(["run", "single", "--grid", "30", "--radius", "0.1", "--steps", "1", "--quiet",
               "--out", str(tmp_path / "w.h5")])
    assert rc == 0
    assert "warning" in capsys.readouterr().err


def test_console_script_help_lists_units():
    r = subprocess.run([sys.executable, "-m", "squirm", "run", "single", "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    for opt in ("--grid", "--radius", "--alpha", "--theta", "--eps", "--dt", "--steps", "--t-end", "--boundary",
                "--method", "--out", "--overwrite", "--quiet", "--seed", "--position"):
        assert opt in r.stdout
    assert "[radians]" in r.stdout and "[box units]" in r.stdout


def test_every_option_of_every_command_has_its_name_and_a_help_text():
    """``--help`` explains every option: no option of any command is bare, and the shared output
    options keep their names (typer 0.29.5 took ``out_path: Path`` from the scene function's own
    annotations and offered a bare ``--out-path``; a substring check of ``--help`` missed it)."""
    import typer.main

    from squirm.cli import app

    group = typer.main.get_command(app)
    commands = [(f"{g} {n}", c) for g, grp in group.commands.items()
                for n, c in getattr(grp, "commands", {g: grp}).items()]
    assert len(commands) >= 12
    for name, cmd in commands:
        for p in cmd.params:
            if p.param_type_name == "option":
                assert p.help, f"squirm {name}: {p.opts} has no help"
        if name.startswith("run "):
            opts = {o for p in cmd.params for o in p.opts}
            assert {"--out", "--overwrite", "--quiet", "--config", "--check"} <= opts, name
            assert "--out-path" not in opts, name


def test_unwritable_output_fails_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a directory")
    rc = main(["run", "single", "--grid", "40", "--radius", "0.1", "--out", str(blocker / "sub" / "x.h5")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--out" in err and len(err.splitlines()) == 1


def test_suspension_defaults_give_the_papers_area_fractions():
    """Paper §6.3: 100 squirmers are 12 % and 300 are 36 % of the unit box, which fixes
    the default radius (the paper gives none there).  The paper rounds to whole percents,
    so N pi R^2 must match to half a percentage point; R = 0.015 (§7) gives 7 % and 21 %."""
    import math

    import typer

    from squirm.cli import app

    cmd = typer.main.get_command(app).commands["run"].commands["suspension"]
    R = next(p.default for p in cmd.params if p.name == "radius")
    grid = next(p.default for p in cmd.params if p.name == "grid")
    assert grid == "auto"  # the grid is chosen by measured error (tests/test_resolution.py)
    for n, phi in ((100, 0.12), (300, 0.36)):
        assert n * math.pi * R**2 == pytest.approx(phi, abs=5e-3)


def _one_line_exit_2(capsys, args):
    """The class of input that once ended in a traceback: out-of-range indices, and paths that
    exist but are of the wrong kind.  Each is one line on stderr and exit code 2."""
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and err.startswith("squirm: error: ")
    return err


def test_out_of_range_indices_and_paths_of_the_wrong_kind_are_one_line(tmp_path, capsys):
    run = tmp_path / "a.h5"
    assert main(["run", "single", "--grid", "40", "--steps", "2", "--save-fields", "1", "--out", str(run),
                 "--quiet"]) == 0
    capsys.readouterr()  # the coarse grid's warning
    d = tmp_path / "d"
    d.mkdir()
    (tmp_path / "m.gif").mkdir()
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    assert "--step" in _one_line_exit_2(capsys, ["plot", str(run), "--step", "99"])
    assert "--step" in _one_line_exit_2(capsys, ["plot", str(run), "--kind", "snapshot", "--step", "-4"])
    assert "--step" in _one_line_exit_2(capsys, ["plot", str(run), "--kind", "field", "--step", "2"])
    assert "--out" in _one_line_exit_2(capsys, ["plot", str(run), "--out", str(a_file)])
    assert "directory" in _one_line_exit_2(capsys, ["run", "single", "--grid", "40", "--radius", "0.1", "--steps", "1",
                                                    "--out", str(d), "--overwrite", "--quiet"])
    assert "directory" in _one_line_exit_2(capsys, ["animate", str(run), "--out", str(tmp_path / "m.gif"),
                                                    "--overwrite"])
    for args in (["info", str(d)], ["plot", str(d)], ["animate", str(d)], ["run", "--resume", str(d)],
                 ["run", "single", "--config", str(d)], ["sweep", str(d)],
                 ["run", "rheometer", "--init", str(d), "--grid", "40", "--radius", "0.1", "--steps", "1"]):
        assert "is a directory, not a file" in _one_line_exit_2(capsys, args), args
    (d / "manifest.csv").write_text("run\n")  # a campaign's directory: info names the command for it
    assert f"squirm viscosity --status {d}" in _one_line_exit_2(capsys, ["info", str(d)])
    assert main(["plot", str(run), "--step", "-1", "--kind", "snapshot", "--out", str(d)]) == 0  # in range: fine
