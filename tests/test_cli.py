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
