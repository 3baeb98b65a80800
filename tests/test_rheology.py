"""The 2D rheometer (paper §6.4): eta_app from the wall reactions, eta_eff with an error bar."""

import numpy as np
import pytest

from squirm.cli import main
from squirm.io import read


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


def _rheo(tmp_path, name, csv, *args):
    f = tmp_path / f"{name}.csv"
    f.write_text(csv)
    out = tmp_path / f"{name}.h5"
    assert main(["run", "rheometer", "--init", str(f), "--radius", "0.05", "--grid", "60", "--steps", "1",
                 "--quiet", "--out", str(out), *args]) == 0
    return read(out)


def test_reversing_the_walls_leaves_eta_app_unchanged(tmp_path):
    a = _rheo(tmp_path, "a", "0.45,0.52,0.3\n", "--passive")
    b = _rheo(tmp_path, "b", "0.45,0.52,0.3\n", "--passive", "--wall-speed", "-0.5")
    ea, eb = a["observables"]["eta_app"]["value"][0], b["observables"]["eta_app"]["value"][0]
    assert abs(ea - eb) < 1e-10 * ea and ea > 1.0
    assert np.allclose(a["velocity"]["value"][0], -b["velocity"]["value"][0], atol=1e-12)


def test_passive_disk_drifts_with_the_local_flow_and_active_one_crosses_streamlines(tmp_path):
    """Couette flow u = S (2y - 1) e_x: a passive disk at y = 0.3 moves with the local flow, -0.2,
    up to the lag a wall imposes (relative to the bottom wall, at 5 radii, it moves at 0.2951
    instead of 0.3: -0.20487 at grid 60 and 120, converged); an active squirmer pointing up
    at Phi = 0.06 (alpha = 1.67) swims across the streamlines."""
    p = _rheo(tmp_path, "p", "0.5,0.3,1.5707963\n", "--passive")
    v = p["velocity"]["value"][0, 0]
    lag = 1 - (v[0] + 0.5) / 0.3  # relative to the nearer (bottom) wall
    assert 0 < lag < 0.03 and abs(v[1]) < 1e-4
    q = _rheo(tmp_path, "q", "0.5,0.3,1.5707963\n", "--phi", "0.06")
    assert q["velocity"]["value"][0, 0, 1] > 0.5  # ~ alpha/2 = 0.83 across the streamlines


def _ar1(rng, phi, n, k):
    e = rng.normal(size=(k, n))
    x = np.empty((k, n))
    x[:, 0] = e[:, 0] / np.sqrt(1 - phi**2)  # stationary from the start
    for t in range(1, n):
        x[:, t] = phi * x[:, t - 1] + e[:, t]
    return x


def test_correlated_standard_error_recovers_the_known_one():
    """AR(1) with phi = 0.9: tau_int = (1 + phi) / (2 (1 - phi)) = 9.5 exactly, and the standard
    error of the mean of n samples is sqrt((1 + phi)/(1 - phi) / (1 - phi^2) / n).  Over 200
    series of 4000 samples the estimator's mean standard error is within 10 % of the exact one
    and of the spread of the 200 means (the naive sqrt(var/n) is 4.4x too small, so the test
    can fail); tau_int within 15 %."""
    from squirm.rheology import integrated_autocorrelation_time, steady_mean

    phi, n, k = 0.9, 4000, 200
    x = _ar1(np.random.default_rng(7), phi, n, k)
    exact = np.sqrt((1 + phi) / (1 - phi) / (1 - phi**2) / n)
    est = np.array([np.sqrt(2 * integrated_autocorrelation_time(s) * s.var(ddof=1) / n) for s in x])
    assert abs(est.mean() / exact - 1) < 0.10
    assert abs(x.mean(axis=1).std(ddof=1) / exact - 1) < 0.15  # the spread itself, a check of the setup
    taus = np.array([integrated_autocorrelation_time(s) for s in x[:50]])
    assert abs(taus.mean() / 9.5 - 1) < 0.15
    naive = np.sqrt(x[0].var() / n)
    assert exact / naive > 3.5
    r = steady_mean(x[0])
    assert r["start"] <= n // 2 and r["n"] == n - r["start"] and r["stderr"] > 3 * naive * 0.9


def test_steady_window_cuts_the_transient():
    """A decaying start 20 exp(-t/100) on AR(1) noise (phi = 0.8): MSER-5 starts the window
    after it has decayed into the noise (t = 210-300 over seeds 3-8), and the window's mean is
    within 3 standard errors of the stationary mean 0, where the whole-series mean is 5-8
    standard errors off."""
    from squirm.rheology import steady_mean

    n = 3000
    t = np.arange(n)
    x = _ar1(np.random.default_rng(3), 0.8, n, 1)[0] + 20 * np.exp(-t / 100)
    r = steady_mean(x)
    assert 150 <= r["start"] <= 600
    assert abs(r["mean"]) < 3 * r["stderr"]
    assert abs(x.mean()) > 3 * r["stderr"]


def test_a_series_still_drifting_is_flagged():
    """A steady ramp under white noise has no steady window: MSER-5 truncates as late as it may
    (half the series) and the result says so; stationary AR(1) noise is not flagged."""
    from squirm.rheology import steady_mean

    rng = np.random.default_rng(5)
    n = 2000
    assert steady_mean(np.linspace(0, 10, n) + rng.normal(size=n))["drifting"]
    assert not steady_mean(_ar1(rng, 0.8, n, 1)[0])["drifting"]


def test_the_error_bar_calibration_finds_the_short_series_bias():
    """``rheology.calibration`` on a case with a known answer: AR(1) series of 620
    samples with tau_int = 27 exactly (the cut-FEM passive run's window).  On series this short
    the estimator reports a lower tau_int and a lower error than the truth; given the estimator's
    mean tau_int, the calibration must find the true tau_int back (within 15 %: four rescalings
    of 1000 series, each tau estimate scattered by ~30 %) and a ratio estimated/true below 0.9,
    as the ensemble itself shows.  A long series (4000 samples, tau 2) calibrates to 1 within 6 %
    (4000 series: the true error to 1.1 %)."""
    from squirm.rheology import ar1, calibration, integrated_autocorrelation_time

    tau, n = 27.0, 620
    x = ar1(np.random.default_rng(11), (2 * tau - 1) / (2 * tau + 1), n, 1000)
    taus = np.array([integrated_autocorrelation_time(s) for s in x])
    est = np.sqrt(2 * taus * x.var(axis=1, ddof=1) / n)
    ratio = est.mean() / x.mean(axis=1).std(ddof=1)
    assert taus.mean() < 0.85 * tau and ratio < 0.9  # the bias exists, so the test can fail
    c = calibration(float(taus.mean()), n)
    assert c["resolved"] and abs(c["tau_true"] / tau - 1) < 0.15
    assert abs(c["calibration"] - ratio) < 0.08 and c["calibration"] < 0.9
    long = calibration(2.0, 4000)
    assert abs(long["calibration"] - 1) < 0.06 and abs(long["tau_true"] / 2.0 - 1) < 0.05
