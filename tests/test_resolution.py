"""``--grid auto`` / ``--tol``: the cheapest measured resolution meeting each scene's targets
for the run's margin / R and beta (tests/test_grid_auto.py checks that the promise holds)."""

import math

import pytest

from squirm import resolution
from squirm.cli import main
from squirm.grid_table import ERRORS
from squirm.io import read
from squirm.scenes import PAPER_MARGIN


@pytest.mark.parametrize("scene", list(resolution.TARGETS))
@pytest.mark.parametrize("tol", [0.005, 0.01, 0.02])
@pytest.mark.parametrize("margin_R", [0.09, 0.27, 0.6])
@pytest.mark.parametrize("beta", [0.0, -1.0, 2.0])
def test_choice_is_the_cheapest_row_meeting_every_target(scene, tol, margin_R, beta):
    """At the chosen R/dx every target of the scene holds in the rows the run reads (the next
    smaller tabulated margin; for beta != 0 the worse of beta = 0 and 2 sign(beta)), and at every
    coarser tabulated R/dx at least one fails (so the choice is the cheapest)."""
    R = 0.015
    m = resolution.tabulated_margins(margin_R)
    assert m[0] <= margin_R and not any(m[0] < t <= margin_R for t in resolution.margins())
    try:
        c = resolution.choose(scene, R, tol, margin_R * R, beta)
    except resolution.NoResolution as e:
        assert not resolution.expected(scene, resolution.ratios()[-1], tol, m, beta)[3]
        assert "would be needed" in str(e)
        return
    assert c.margin_R == (m if any(q in resolution.AT_MARGIN for q, _ in resolution.TARGETS[scene]) else ())
    for q, k in resolution.TARGETS[scene]:
        assert resolution.SAFETY * resolution.row(q, m, beta)[c.r] <= k * tol
        if beta:
            assert resolution.row(q, m, beta)[c.r] >= resolution.row(q, m, 0.0)[c.r]
        assert resolution.row(q, m, beta)[c.r] >= max(resolution.row(q, (t,), beta)[c.r] for t in m)
    at_margin = any(q in resolution.AT_MARGIN for q, _ in resolution.TARGETS[scene])
    assert not at_margin or c.r * margin_R >= resolution.MIN_GAP_CELLS - 1e-9  # the margin spans a cell
    for r in resolution.ratios():
        if r < c.r:
            assert not resolution.expected(scene, r, tol, m, beta)[3] or (
                at_margin and r * margin_R < resolution.MIN_GAP_CELLS)
    assert c.grid == math.ceil(c.r / R - 1e-9) and c.grid * R >= c.r - 1e-9


def test_every_quantity_is_measured_at_every_margin_and_beta():
    """Each target quantity has a row for every tabulated margin (or none depends on it) and for
    beta = 0, -2, 2 (or it does not depend on beta), all at the same R/dx."""
    r = set(resolution.ratios())
    for scene, targets in resolution.TARGETS.items():
        for q, _ in targets:
            for m in resolution.margins():
                for b in (0.0, -2.0, 2.0):
                    assert set(resolution.row(q, (m,), b)) == r, (q, m, b)
    assert all(q in ERRORS for q in resolution.NAMES)


def test_a_margin_between_rows_reads_the_worse_of_both():
    """Between two tabulated margins the claimed error is the larger of their rows (the errors
    fall with the margin at the grids --grid auto picks, but not always at coarse ones)."""
    ms = resolution.margins()
    for lo, hi in zip(ms, ms[1:]):
        mid = (lo + hi) / 2
        assert resolution.tabulated_margins(mid) == (lo, hi)
        for q in ("pairM_omega", "dense_omega", "shearwallM_active"):
            both = resolution.row(q, (lo, hi), 0.0)
            for r, e in both.items():
                assert e == max(resolution.row(q, (lo,), 0.0)[r], resolution.row(q, (hi,), 0.0)[r])
    assert resolution.tabulated_margins(ms[-1] * 2) == (ms[-1],)
    assert resolution.tabulated_margins(ms[2]) == (ms[2],)
    assert resolution.tabulated_margins(ms[0] / 2) == ()


def test_dense_scenes_need_more_cells_than_isolated_ones():
    """At the paper's margin and R = 0.015: the rheometer needs more cells per radius than one
    squirmer."""
    assert resolution.choose("single", 0.015, 0.01, PAPER_MARGIN).r < resolution.choose(
        "rheometer", 0.015, 0.01, PAPER_MARGIN).r


def test_below_the_table_and_beyond_beta_there_is_no_promise():
    lo = resolution.margins()[0]
    with pytest.raises(resolution.NoResolution, match="would be needed"):
        resolution.choose("pair", 0.05, 0.01, 0.5 * lo * 0.05)
    with pytest.raises(resolution.NoResolution, match="beta"):
        resolution.choose("pair", 0.05, 0.01, 0.3 * 0.05, beta=3.0)


def test_a_grid_below_the_promise_is_warned_about(tmp_path, capsys):
    g = resolution.choose("pair", 0.05, 0.01, 0.3 * 0.05).grid
    assert resolution.shortfall("pair", g, 0.05, 0.01, 0.3 * 0.05) is None
    word = resolution.shortfall("pair", g - 1, 0.05, 0.01, 0.3 * 0.05)
    assert word.startswith(f"--grid {g - 1} ") and f"needs (grid {g})" in word and "expected" in word
    assert main(["run", "pair", "--grid", str(g - 1), "--margin", str(0.3 * 0.05), "--check",
                 "--out", str(tmp_path / "x.h5")]) == 0
    err = capsys.readouterr().err
    assert "below what --tol 0.01 needs" in err and len([ln for ln in err.splitlines() if "--grid" in ln]) == 1


def test_auto_grid_is_resolved_and_recorded(tmp_path, capsys):
    out = tmp_path / "s.h5"
    assert main(["run", "single", "--steps", "1", "--out", str(out)]) == 0
    p = read(out)["parameters"]
    c = resolution.choose("single", 0.05, 0.01, PAPER_MARGIN)
    assert p["grid"] == c.grid
    assert p["grid_auto"] == f"tol 0.01, {c.describe()}" and "margin" not in c.describe() and p["tol"] == 0.01
    text = capsys.readouterr().out
    assert "grid (cells per unit length)" in text and "auto: tol 0.01" in text
    out2 = tmp_path / "g.h5"
    assert main(["run", "single", "--steps", "1", "--grid", "64", "--quiet", "--out", str(out2)]) == 0
    p = read(out2)["parameters"]
    assert p["grid"] == 64 and p["grid_auto"] == "no"


def test_rheometer_default_grid_meets_the_dense_target(capsys):
    assert main(["run", "rheometer", "--n", "2", "--check"]) == 0
    assert f"grid {resolution.choose('rheometer', 0.015, 0.01, PAPER_MARGIN).grid} (auto: " in capsys.readouterr().out


@pytest.mark.parametrize("args, option", [
    (["--tol", "1e-5"], "--grid"),  # finer than anything measured: auto cannot keep it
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


def test_a_grid_whose_margin_spans_under_a_cell_is_warned_about_for_that_reason():
    """The wall scene at the default margin (0.081 R at R = 0.05): at grid 200 every tabulated error
    is within its target, but the margin spans 0.81 cells, which the promise excludes; the warning
    says so instead of quoting an error below its target."""
    c = resolution.choose("wall", 0.05, 0.01, PAPER_MARGIN)
    word = resolution.shortfall("wall", 200, 0.05, 0.01, PAPER_MARGIN)
    assert c.grid > 200 and word is not None
    assert "margin spans 0.81 cells" in word and "expected" not in word
