"""``squirm info FILE --resolve K``: a stored step solved again with the run's own parameters gives
what the run recorded on it.  The solve is deterministic (the same assembly, METIS order and
factorisation), so the tolerance is round-off."""

import pytest

from squirm.cli import main
from squirm.io import read
from squirm.studies.resolve import resolve_step


def test_a_resolved_step_reproduces_the_stored_eta_app_and_velocities(tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert main(["run", "rheometer", "--n", "6", "--grid", "40", "--radius", "0.05", "--phi", "0.06",
                 "--steps", "3", "--integrator", "ab2", "--quiet", "--out", str(out)]) == 0
    stored = read(out)["observables"]["eta_app"]["value"]
    for k in (0, 2):
        r = resolve_step(out, k)
        assert r["eta_app_stored"] == stored[k]
        assert r["eta_app_difference"] <= 1e-12 and r["velocity_difference"] <= 1e-12
    capsys.readouterr()
    assert main(["info", str(out), "--resolve", "2"]) == 0
    assert "step 2 solved again" in capsys.readouterr().out
    assert main(["info", str(out), "--resolve", "3"]) == 2  # step 3 is the final configuration, not solved
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resolve" in err[0] and "0 .. 2" in err[0]


def test_a_trajectory_file_is_read_like_its_run_and_its_steps_resolve_to_the_stored_eta_app(tmp_path):
    """``io.trajectory``: the run's series in single precision, the rest as stored; a step solved
    again from it reproduces the run's eta_app to what single-precision positions allow (6e-8 of
    the box: measured 3e-8 to 6e-8 relative here, asserted at 1e-6)."""
    import numpy as np

    from squirm.io import trajectory

    out = tmp_path / "r.h5"
    assert main(["run", "rheometer", "--n", "6", "--grid", "40", "--radius", "0.05", "--phi", "0.06",
                 "--steps", "3", "--integrator", "ab2", "--quiet", "--out", str(out)]) == 0
    run = read(out)
    small = trajectory.write(run, tmp_path / "t" / "r.h5")
    t = read(small)
    assert t["complete_steps"] == run["complete_steps"] and t["parameters"] == run["parameters"]
    for name in ("position", "orientation", "velocity", "angular_velocity"):
        a, b = t[name]["value"], run[name]["value"]
        assert a.shape == b.shape and np.abs(a - b).max() <= 2**-23 * max(1.0, np.abs(b).max())
        assert np.array_equal(t[name]["step"], run[name]["step"])
    assert np.array_equal(t["observables"]["eta_app"]["value"], run["observables"]["eta_app"]["value"])
    for k in (0, 2):
        r = resolve_step(small, k)
        assert r["eta_app_stored"] == run["observables"]["eta_app"]["value"][k]
        assert r["eta_app_difference"] <= 1e-6
    from squirm import load

    a, b = load(small), load(out)
    assert a.steps == b.steps and np.array_equal(a.eta_app, b.eta_app)
    assert np.abs(a.position - b.position).max() <= 2**-23


def test_a_step_resolved_passive_or_on_another_grid_moves_eta_app_by_its_physics(tmp_path):
    """``passive=True`` solves the active configuration with alpha = 0: the active stress goes (the
    stored, active eta_app differs); ``grid`` another grid: eta_app converges as the grid is refined
    (grids 40, 60, 90 at R/dx 2-4.5, before the asymptotic range: the second change is 0.57 of the
    first, measured)."""
    out = tmp_path / "r.h5"
    assert main(["run", "rheometer", "--n", "6", "--grid", "40", "--radius", "0.05", "--phi", "0.06",
                 "--steps", "2", "--quiet", "--out", str(out)]) == 0
    same = resolve_step(out, 1)
    passive = resolve_step(out, 1, passive=True)
    assert passive["passive"] and passive["grid"] == 40
    assert same["eta_app_difference"] <= 1e-12
    for r in (same, passive):  # the momentum balance: both plates carry the same stress
        assert abs(r["eta_top"] - r["eta_bottom"]) <= 1e-9 * r["eta_app"]
        assert 0.5 * (r["eta_top"] + r["eta_bottom"]) == pytest.approx(r["eta_app"], rel=1e-14)
    assert passive["eta_app_difference"] > 0.01 and passive["velocity_difference"] > 0.1
    split = resolve_step(out, 1, shares=True)  # one factorisation: both eta and each disk's share
    assert split["eta_app_difference"] <= 1e-12
    assert split["eta_passive"] == pytest.approx(passive["eta_app"], rel=1e-12)
    assert abs(sum(split["shares"]) - (split["eta_app"] - split["eta_passive"])) <= 1e-9 * split["eta_app"]
    assert len(split["shares"]) == 6
    eta = [resolve_step(out, 1, grid=g)["eta_app"] for g in (40, 60, 90)]
    assert abs(eta[2] - eta[1]) < 0.8 * abs(eta[1] - eta[0])


def test_a_damaged_trajectory_file_is_one_line_and_exit_2(tmp_path, capsys):
    from squirm.io import trajectory

    out = tmp_path / "r.h5"
    assert main(["run", "rheometer", "--n", "6", "--grid", "40", "--radius", "0.05", "--phi", "0.06",
                 "--steps", "2", "--quiet", "--out", str(out)]) == 0
    good = trajectory.write(read(out), tmp_path / "t.h5")
    b = bytearray(good.read_bytes())
    n = len(b) // 3
    b[n:2 * n] = bytes(n)  # its middle third zeroed: metadata and compressed data
    bad = tmp_path / "bad.h5"
    bad.write_bytes(bytes(b))
    capsys.readouterr()
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
