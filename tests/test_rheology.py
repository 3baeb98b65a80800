"""The 2D rheometer (paper §6.4): eta_app from the wall reactions, eta_eff with an error bar."""

import numpy as np
import pytest

from squirm.cli import main
from squirm.io import read
from squirm.rheology import eta_eff


@pytest.mark.parametrize("method", ["cutfem", "penalty", "lagrange"])
def test_empty_channel_gives_the_fluid_viscosity(tmp_path, method):
    out = tmp_path / "r.h5"
    assert main(["run", "rheometer", "--n", "0", "--grid", "20", "--steps", "2", "--method", method, "--quiet",
                 "--out", str(out)]) == 0
    eta = read(out)["observables"]["eta_app"]["value"]
    assert np.abs(eta - 1.0).max() < 1e-10


def test_one_passive_disk_follows_the_2d_einstein_coefficient(tmp_path):
    """eta/mu - 1 = 2 phi_A + O(phi^2) for dilute disks (2D Einstein); one disk of R = 0.05 at
    the centre of the channel: measured 2.02 phi (walls at 10 R add a few percent)."""
    f = tmp_path / "one.csv"
    f.write_text("0.5,0.5,0\n")
    out = tmp_path / "r.h5"
    assert main(["run", "rheometer", "--init", str(f), "--radius", "0.05", "--grid", "100", "--passive",
                 "--steps", "1", "--quiet", "--out", str(out)]) == 0
    d = read(out)
    phi = d["parameters"]["area_fraction"]
    coef = (d["observables"]["eta_app"]["value"][0] - 1.0) / phi
    assert 1.9 < coef < 2.2


def test_eta_eff_block_average_error_matches_white_noise():
    rng = np.random.default_rng(0)
    x = 1.3 + 0.1 * rng.standard_normal(10000)
    mean, err, used = eta_eff(x, discard=0.2)
    assert used == 8000 and abs(mean - 1.3) < 4 * err
    assert 0.7 < err / (0.1 / np.sqrt(8000)) < 1.4
    assert eta_eff(np.full(50, 2.0))[1] == 0.0
