"""``--grid auto`` / ``--tol``: the cheapest measured resolution meeting each scene's targets."""

import math

import pytest

from squirm import resolution
from squirm.cli import main
from squirm.io import read


@pytest.mark.parametrize("scene", list(resolution.TARGETS))
@pytest.mark.parametrize("tol", [0.005, 0.01, 0.02])
def test_choice_is_the_cheapest_row_meeting_every_target(scene, tol):
    """At the chosen R/dx every target of the scene holds in the measured table, and at every
    coarser tabulated R/dx at least one fails (so the choice is the cheapest)."""
    try:
        c = resolution.choose(scene, 0.015, tol)
    except resolution.NoResolution:
        finest = resolution.ratios()[-1]
        assert not resolution.expected(scene, finest, tol)[3]
        return
    for q, k in resolution.TARGETS[scene]:
        assert resolution.ERRORS[q][c.r] <= k * tol
    for r in resolution.ratios():
        if r < c.r:
            assert any(resolution.ERRORS[q][r] > k * tol for q, k in resolution.TARGETS[scene])
    assert c.grid == math.ceil(c.r / 0.015 - 1e-9) and c.grid * 0.015 >= c.r - 1e-9


def test_dense_scenes_need_more_cells_than_isolated_ones():
    """The measured table: a dense suspension's rotations need R/dx 5.5 at 1 %, one squirmer 2.5."""
    assert resolution.choose("single", 0.05, 0.01).r == 2.5
    assert resolution.choose("rheometer", 0.015, 0.01).r == 5.5


def test_auto_grid_is_resolved_and_recorded(tmp_path, capsys):
    out = tmp_path / "s.h5"
    assert main(["run", "single", "--steps", "1", "--out", str(out)]) == 0
    p = read(out)["parameters"]
    assert p["grid"] == resolution.choose("single", 0.05, 0.01).grid
    assert p["grid_auto"].startswith("tol 0.01, R/dx 2.5") and p["tol"] == 0.01
    text = capsys.readouterr().out
    assert "grid (cells per unit length)" in text and "auto: tol 0.01" in text
    out2 = tmp_path / "g.h5"
    assert main(["run", "single", "--steps", "1", "--grid", "64", "--quiet", "--out", str(out2)]) == 0
    p = read(out2)["parameters"]
    assert p["grid"] == 64 and p["grid_auto"] == "no"


def test_rheometer_default_grid_meets_the_dense_target(capsys):
    assert main(["run", "rheometer", "--n", "2", "--check"]) == 0
    assert f"grid {resolution.choose('rheometer', 0.015, 0.01).grid}," in capsys.readouterr().out


@pytest.mark.parametrize("args, option", [
    (["--tol", "1e-5"], "--tol"),  # finer than anything measured
    (["--tol", "0"], "--tol"),
    (["--method", "penalty"], "--grid"),  # the table is cut-FEM's
    (["--grid", "12.5"], "--grid"),
    (["--margin", "0"], "--margin"),
    (["--margin", "0.2"], "--margin"),  # larger than R
])
def test_bad_grid_tol_margin_is_one_line(tmp_path, capsys, args, option):
    rc = main(["run", "single", "--steps", "1", *args, "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and option in err[-1] and not (tmp_path / "x.h5").exists()
