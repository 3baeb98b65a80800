"""``--method multipole`` through the command line: the scenes it solves, the options it refuses in
one line, the run file (terms per series per step, fields), ``--resume`` bit for bit, and the
error certificate ``squirm info FILE --resolve K --method multipole`` of another method's run."""

import numpy as np
import pytest

from squirm.cli import main
from squirm.io import load
from squirm.studies.resolve import certify_step


def _run(tmp_path, name, *args):
    out = tmp_path / name
    assert main(["run", *args, "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("args, option", [
    (["rheometer", "--n", "5", "--grid", "100"], "--grid"),
    (["suspension", "--n", "5", "--solver", "superlu"], "--solver"),
    (["single", "--boundary", "walls"], "--method"),
    (["pair", "--tol", "0"], "--tol"),
    (["pair", "--tol", "1e-12", "--margin", "0.0005", "--distance", "2.01"], "--tol"),  # a gap p cannot resolve
    (["pair", "--beta", "12"], "--beta"),  # beyond what the terms rule was measured at
])
def test_options_it_does_not_take_are_one_line_and_exit_2(args, option, capsys):
    assert main(["run", *args, "--method", "multipole", "--steps", "1", "--out", "/tmp/never.h5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and option in err and "Traceback" not in err


def test_a_rheometer_run_records_its_series_and_fields(tmp_path):
    """Per step the terms per series and GMRES's iterations; the per-disk truncation bound within
    the velocity scale times --tol; eta_app from the stresslets; the field on the channel's mesh."""
    out = _run(tmp_path, "r.h5", "rheometer", "--method", "multipole", "--n", "12", "--steps", "3",
               "--save-fields", "2", "--tol", "1e-4")
    run = load(out)
    obs = run.observables
    assert run.parameters["method"] == "multipole" and float(run.parameters["multipole_tol"]) == 1e-4
    assert obs["series_terms"].shape == (3,) and np.all(obs["series_terms"] >= 6)
    assert obs["constraint_error"].shape == (3, 12) and np.all(np.isfinite(obs["eta_app"]))
    assert list(run.fields["velocity"].step) == [0, 2]


def test_a_biperiodic_suspension_saves_its_field(tmp_path):
    out = _run(tmp_path, "s.h5", "suspension", "--method", "multipole", "--n", "6", "--radius", "0.05",
               "--steps", "1", "--save-fields", "1")
    f = load(out).fields["velocity"]
    assert f.value.shape[0] == 1 and f.value.shape[-1] == 2 and np.all(np.isfinite(f.value))


def test_resume_continues_bit_for_bit(tmp_path):
    """Four steps at once against two and a resume to four: the solve carries no state between steps
    (no warm start), so the positions are equal to the last bit."""
    args = ["rheometer", "--method", "multipole", "--n", "10", "--tol", "1e-3"]
    full = load(_run(tmp_path, "full.h5", *args, "--steps", "4"))
    half = _run(tmp_path, "half.h5", *args, "--steps", "2")
    assert main(["run", "--resume", str(half), "--steps", "4", "--quiet"]) == 0
    again = load(half)
    assert again.steps == 4 and np.array_equal(again.position, full.position)
    assert np.array_equal(again.observables["eta_app"], full.observables["eta_app"])


def test_the_certificate_of_a_cutfem_run_converges_with_its_grid(tmp_path, capsys):
    """``info --resolve K --method multipole`` on cut-FEM runs of the same configuration at two
    grids: the stored solve's worst velocity error falls by more than 2 (cut-FEM converges at about
    third order onto the series, research/multipole), and the line is printed."""
    args = ["rheometer", "--n", "8", "--radius", "0.04", "--steps", "1", "--seed", "3"]
    errs = []
    for g in (100, 200):
        out = _run(tmp_path, f"c{g}.h5", *args, "--grid", str(g))
        r = certify_step(out, 0)
        assert r["method"] == "cutfem" and r["p"] >= 10 and abs(r["eta_app_error"]) < 1e-2
        errs.append(r["v_worst"])
    assert errs[1] < errs[0] / 2 and errs[1] < 1e-2
    assert main(["info", str(out), "--resolve", "0", "--method", "multipole"]) == 0
    assert "against multipole" in capsys.readouterr().out
    assert main(["info", str(out), "--method", "multipole"]) == 2
