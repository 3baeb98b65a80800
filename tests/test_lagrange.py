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
