"""Closed forms of DESIGN §1 checked against their definitions."""

import numpy as np
import pytest

from squirm.squirmer import D_u_theta, exact_exterior, slip, u_theta

R, ALPHA = 0.3, 1.7


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.1])
def test_u_theta_trace_is_the_slip(theta):
    phi = np.linspace(0, 2 * np.pi, 50)
    c = np.array([0.2, -0.4])
    x = c + R * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    assert np.allclose(u_theta(x, c, theta, ALPHA, R), slip(phi, theta, ALPHA), atol=1e-14)


@pytest.mark.parametrize("theta", [0.0, 0.7, 2.5])
def test_strain_rate_matches_finite_differences_and_is_divergence_free(theta, rng):
    c = np.array([0.1, 0.2])
    x = c + R * 0.5 * rng.standard_normal((20, 2))
    hstep = 1e-6
    J = np.zeros((20, 2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = hstep
        J[:, :, k] = (u_theta(x + e, c, theta, ALPHA, R) - u_theta(x - e, c, theta, ALPHA, R)) / (2 * hstep)
    D = D_u_theta(x, c, theta, ALPHA, R)
    assert np.allclose(D[:, 0], J[:, 0, 0], atol=1e-7)
    assert np.allclose(D[:, 1], J[:, 1, 1], atol=1e-7)
    assert np.allclose(D[:, 2], 0.5 * (J[:, 0, 1] + J[:, 1, 0]), atol=1e-7)
    assert np.allclose(J[:, 0, 0] + J[:, 1, 1], 0.0, atol=1e-7)


def test_zero_mean_and_zero_mean_rotation_over_the_disk():
    # polar Gauss quadrature, exact for these polynomials
    rr, wr = np.polynomial.legendre.leggauss(8)
    rr, wr = 0.5 * R * (rr + 1), 0.5 * R * wr
    ph = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    Rg, Pg = np.meshgrid(rr, ph, indexing="ij")
    W = (wr[:, None] * Rg) * (2 * np.pi / len(ph))
    x = np.stack([Rg * np.cos(Pg), Rg * np.sin(Pg)], axis=-1).reshape(-1, 2)
    u = u_theta(x, np.zeros(2), 0.9, ALPHA, R)
    w = W.ravel()
    assert np.abs(w @ u).max() < 1e-14
    assert abs(w @ (x[:, 0] * u[:, 1] - x[:, 1] * u[:, 0])) < 1e-14


@pytest.mark.parametrize("theta", [0.0, 1.1])
def test_exterior_flow_on_the_circle_is_swimming_plus_slip(theta):
    phi = np.linspace(0, 2 * np.pi, 40)
    c = np.zeros(2)
    x = R * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    swim = 0.5 * ALPHA * np.array([np.cos(theta), np.sin(theta)])
    assert np.allclose(exact_exterior(x, c, theta, ALPHA, R), swim + slip(phi, theta, ALPHA), atol=1e-14)
