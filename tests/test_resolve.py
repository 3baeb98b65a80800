"""``squirm info FILE --resolve K``: a stored step solved again with the run's own parameters gives
what the run recorded on it.  The solve is deterministic (the same assembly, METIS order and
factorisation), so the tolerance is round-off."""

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
