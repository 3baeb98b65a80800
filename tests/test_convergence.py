"""`squirm convergence`: the table, CSV and figure of error against run time."""

import csv

import numpy as np

from squirm.cli import main
from squirm.studies.convergence import richardson


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_space_study_writes_table_csv_and_figure(tmp_path, capsys):
    rc = main(["convergence", "--case", "shear-disk", "--methods", "cutfem,penalty", "--grids", "24,32,48",
               "--eps", "1e-3", "--radius", "0.1", "--out", str(tmp_path)])
    assert rc == 0
    rows = _rows(tmp_path / "convergence.csv")
    assert len(rows) == 6 and (tmp_path / "convergence.png").stat().st_size > 10_000
    cut = [r for r in rows if r["method"] == "cutfem"]
    assert all(float(r["reference"]) == -0.5 and r["reference_kind"] == "exact" for r in rows)
    # omega = -gamma_dot/2 up to the confinement at R/H = 0.1 (a few per mille) and resolution
    assert all(float(r["rel_error"]) < 0.02 for r in cut)
    assert all(float(r["time_per_step_s"]) > 0 for r in rows)
    assert "rel_error" in capsys.readouterr().out


def test_multipole_rows_and_the_series_reference(tmp_path):
    """The multipole rows are series tolerances; with them in the study the wall case's reference
    is the series at 1e-12, which cut-FEM converges onto (its error falls with the grid, at about
    second order or better), and each row of the series meets its own tolerance against it."""
    rc = main(["convergence", "--case", "wall", "--methods", "cutfem,multipole", "--grids", "40,80",
               "--tols", "1e-2,1e-6", "--out", str(tmp_path)])
    assert rc == 0
    rows = _rows(tmp_path / "convergence.csv")
    series = [r for r in rows if r["method"] == "multipole"]
    cut = [r for r in rows if r["method"] == "cutfem"]
    assert [float(r["tol"]) for r in series] == [1e-2, 1e-6] and all(r["grid"] == "" for r in series)
    assert all(r["reference_kind"].startswith("multipole at 1e-12") for r in rows)
    assert int(series[1]["series_terms"]) > int(series[0]["series_terms"])
    # rotations are held to the tolerance of alpha/2 = 0.5; the value is omega (D = 1.5)
    assert all(float(r["rel_error"]) * abs(float(r["value"])) < float(r["tol"]) * 0.5 for r in series)
    assert float(cut[1]["rel_error"]) < float(cut[0]["rel_error"]) / 3


def test_time_study_orders(tmp_path):
    rc = main(["convergence", "--case", "pair", "--dts", "0.1,0.05", "--integrators", "euler,rk2",
               "--grids", "24", "--radius", "0.1", "--t-end", "0.2", "--out", str(tmp_path)])
    assert rc == 0
    rows = _rows(tmp_path / "convergence.csv")
    assert [r["integrator"] for r in rows] == ["euler", "euler", "rk2", "rk2", "rk2"]
    assert float(rows[-1]["error"]) == 0.0 and float(rows[-1]["dt"]) == 0.0125  # the reference


def test_richardson_recovers_a_known_limit():
    g = np.array([20, 40, 80])
    v = 1.0 + 3.0 / g**2
    ref, p = richardson(g, v)
    assert abs(ref - 1.0) < 1e-12 and abs(p - 2) < 1e-9


def test_bad_lists_are_one_line_errors(tmp_path, capsys):
    for args, opt in ((["--grids", "a,b"], "--grids"), (["--case", "triple"], "--case"),
                      (["--methods", "fem"], "--methods"), (["--dts", "0.1", "--case", "single"], "--dts"),
                      (["--tols", "2"], "--tols")):
        assert main(["convergence", *args, "--out", str(tmp_path)]) == 2
        e = capsys.readouterr().err.strip()
        assert len(e.splitlines()) == 1 and opt in e
