"""The paper's second method (§4.2): Lagrange multipliers on the circles, CG-Uzawa."""

import numpy as np
import pytest
from conftest import fluid_el, one

from squirm.fem.lagrange import LagrangeMethod

R = 0.05
EXACT = 0.496073


def lagrange(grid):
    return LagrangeMethod(fluid_el(grid, "mini"))


def high_modes(lam):
    """Fraction of the multiplier's L2 norm in Fourier modes above M/4 (node-to-node oscillation)."""
    z = lam[:, 0] + 1j * lam[:, 1]
    Z = np.fft.fft(z)
    k = np.fft.fftfreq(len(z), 1 / len(z))
    return np.sqrt((np.abs(Z[np.abs(k) > len(z) / 4]) ** 2).sum() / (np.abs(Z) ** 2).sum())


@pytest.fixture(scope="module")
def runs():
    return {g: lagrange(g).solve(one(R=R)) for g in (50, 100, 200)}


def test_speed_converges_about_first_order(runs):
    err = {g: abs(s.v[0, 0] - EXACT) for g, s in runs.items()}
    assert err[50] > err[100] > err[200]
    assert np.log2(err[100] / err[200]) > 0.8  # measured 0.96


def test_multiplier_free_of_node_to_node_oscillation(runs):
    hi = {g: high_modes(s.multipliers[0].reshape(-1, 2)) for g, s in runs.items() if g >= 100}
    assert hi[100] < 0.05 and hi[200] < 0.05  # measured 0.028, 0.006


def test_operator_factored_once_and_warm_start():
    m = lagrange(100)
    a = m.solve(one((0.51, 0.49), theta=0.3, R=R))
    b = m.solve(one((0.51, 0.49), theta=0.3, R=R))
    m.solve(one((0.52, 0.49), theta=0.3, R=R))
    assert m.solver.n_factor == 1
    assert m.iterations[1] == 0 and np.allclose(a.v, b.v, atol=1e-12)


def test_passive_particle_at_rest():
    s = lagrange(50).solve(one((0.45, 0.55), alpha=0.0, R=0.1))
    assert np.abs(s.v).max() < 1e-12 and abs(s.omega[0]) < 1e-12


@pytest.mark.parametrize("alpha", [2.0**-500, 2.0**-900, 2.0**500])
def test_the_solve_is_linear_in_the_slip_down_to_underflow(alpha):
    """Stokes flow is linear in the slip: alpha = 2^-500 (3e-151), 2^-900 (1e-271) and 2^500 give
    alpha times the velocities of alpha = 1.  The CG on the multipliers runs on the system scaled by a power of
    two near |rhs|, so its dot products neither under- nor overflow (at 2^-500 they underflowed
    to 0 and the velocities came out nan: a fuzzed `squirm run pair --alpha 9.45e-151`)."""
    ref = lagrange(50).solve(one((0.45, 0.55), theta=0.4, alpha=1.0, R=0.1))
    s = lagrange(50).solve(one((0.45, 0.55), theta=0.4, alpha=alpha, R=0.1))
    assert np.all(np.isfinite(s.v)) and np.isfinite(s.omega).all()
    assert np.abs(s.v / alpha - ref.v).max() <= 1e-12 * np.abs(ref.v).max()
    assert abs(s.omega[0] / alpha - ref.omega[0]) <= 1e-12 * (np.abs(ref.v).max() / 0.1)
