"""Closed forms of docs/physics.md#units-and-conventions (and of the second mode, beta) checked against
their definitions."""

import numpy as np
import pytest

from squirm.squirmer import D_u_theta, exact_exterior, slip, u_theta

R, ALPHA = 0.3, 1.7


BETAS = [0.0, 1.3, -2.0]


@pytest.mark.parametrize("beta", BETAS)
@pytest.mark.parametrize("theta", [0.0, 0.7, -2.1])
def test_u_theta_trace_is_the_slip(theta, beta):
    phi = np.linspace(0, 2 * np.pi, 50)
    c = np.array([0.2, -0.4])
    x = c + R * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    assert np.allclose(u_theta(x, c, theta, ALPHA, R, beta), slip(phi, theta, ALPHA, beta), atol=1e-14)
    ps = phi - theta
    tangential = ALPHA * (np.sin(ps) + beta * np.sin(2 * ps))
    assert np.allclose(slip(phi, theta, ALPHA, beta), tangential[:, None] * np.stack([-np.sin(phi), np.cos(phi)], 1))


@pytest.mark.parametrize("beta", BETAS)
@pytest.mark.parametrize("theta", [0.0, 0.7, 2.5])
def test_strain_rate_matches_finite_differences_and_is_divergence_free(theta, beta, rng):
    c = np.array([0.1, 0.2])
    x = c + R * 0.5 * rng.standard_normal((20, 2))
    hstep = 1e-6
    J = np.zeros((20, 2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = hstep
        J[:, :, k] = (u_theta(x + e, c, theta, ALPHA, R, beta) - u_theta(x - e, c, theta, ALPHA, R, beta)) / (2 * hstep)
    D = D_u_theta(x, c, theta, ALPHA, R, beta)
    assert np.allclose(D[:, 0], J[:, 0, 0], atol=1e-7)
    assert np.allclose(D[:, 1], J[:, 1, 1], atol=1e-7)
    assert np.allclose(D[:, 2], 0.5 * (J[:, 0, 1] + J[:, 1, 0]), atol=1e-7)
    assert np.allclose(J[:, 0, 0] + J[:, 1, 1], 0.0, atol=1e-7)


@pytest.mark.parametrize("beta", BETAS)
def test_zero_mean_and_zero_mean_rotation_over_the_disk(beta):
    # polar Gauss quadrature, exact for these polynomials
    rr, wr = np.polynomial.legendre.leggauss(8)
    rr, wr = 0.5 * R * (rr + 1), 0.5 * R * wr
    ph = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    Rg, Pg = np.meshgrid(rr, ph, indexing="ij")
    W = (wr[:, None] * Rg) * (2 * np.pi / len(ph))
    x = np.stack([Rg * np.cos(Pg), Rg * np.sin(Pg)], axis=-1).reshape(-1, 2)
    u = u_theta(x, np.zeros(2), 0.9, ALPHA, R, beta)
    w = W.ravel()
    assert np.abs(w @ u).max() < 1e-14
    assert abs(w @ (x[:, 0] * u[:, 1] - x[:, 1] * u[:, 0])) < 1e-14


@pytest.mark.parametrize("beta", BETAS)
@pytest.mark.parametrize("theta", [0.0, 1.1])
def test_exterior_flow_on_the_circle_is_swimming_plus_slip(theta, beta):
    phi = np.linspace(0, 2 * np.pi, 40)
    c = np.zeros(2)
    x = R * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    swim = 0.5 * ALPHA * np.array([np.cos(theta), np.sin(theta)])
    assert np.allclose(exact_exterior(x, c, theta, ALPHA, R, beta), swim + slip(phi, theta, ALPHA, beta), atol=1e-14)


def _curl(f, x, h):
    dvdx = (f(x + [h, 0])[:, 1] - f(x - [h, 0])[:, 1]) / (2 * h)
    dudy = (f(x + [0, h])[:, 0] - f(x - [0, h])[:, 0]) / (2 * h)
    return dvdx - dudy


@pytest.mark.parametrize("beta", BETAS)
def test_exterior_flow_is_a_decaying_stokes_flow(beta, rng):
    """Stokes away from the disk: divergence free and a harmonic vorticity (the curl of
    mu lap u = grad p), by central differences at 1.5 R < r < 4 R; it decays (the stresslet
    as 1/r, the dipole as 1/r^2), and the mode-2 part has no net flux of momentum that a
    force would need: its velocity averaged over a circle vanishes."""
    c, theta = np.zeros(2), 0.4
    f = lambda y: exact_exterior(y, c, theta, ALPHA, R, beta)  # noqa: E731
    r = R * rng.uniform(1.5, 4, 30)
    a = rng.uniform(0, 2 * np.pi, 30)
    x = np.stack([r * np.cos(a), r * np.sin(a)], 1)
    h = 1e-4 * R
    div = ((f(x + [h, 0])[:, 0] - f(x - [h, 0])[:, 0]) + (f(x + [0, h])[:, 1] - f(x - [0, h])[:, 1])) / (2 * h)
    assert np.abs(div).max() < 1e-6 * ALPHA / R
    H = 5e-3 * R
    w0 = _curl(f, x, h)
    lap = sum(_curl(f, x + d, h) + _curl(f, x - d, h) for d in ([H, 0], [0, H])) - 4 * w0
    scale = ALPHA * (1 + abs(beta)) / R**3  # a vorticity over R^2
    assert np.abs(lap / H**2).max() < 1e-4 * scale
    if beta:  # the stresslet carries vorticity (the dipole none), so the check has something to check
        assert np.abs(w0).max() > 0.1 * abs(beta) * ALPHA / R
    far = f(np.array([[100 * R, 0.0]]))  # on the axis of theta = 0.4, not along it
    assert np.linalg.norm(far) < (abs(ALPHA * beta) + ALPHA) * 0.02
    ring = 3 * R * np.stack([np.cos(np.linspace(0, 2 * np.pi, 64, endpoint=False)),
                             np.sin(np.linspace(0, 2 * np.pi, 64, endpoint=False))], 1)
    mode2 = f(ring) - exact_exterior(ring, c, theta, ALPHA, R)
    assert np.abs(mode2.mean(axis=0)).max() < 1e-14 * max(1.0, abs(beta))


@pytest.mark.parametrize("beta, puller", [(2.0, True), (-2.0, False)])
def test_the_sign_of_beta_is_puller_or_pusher(beta, puller):
    """On the swimming axis, far from the body, the mode-2 flow points in (puller: it pulls
    fluid along its axis) for beta > 0 and out (pusher) for beta < 0; beside it the reverse."""
    theta = 0.0
    ahead, side = np.array([[20 * R, 0.0]]), np.array([[0.0, 20 * R]])
    def m2(y):
        return exact_exterior(y, np.zeros(2), theta, ALPHA, R, beta) - exact_exterior(y, np.zeros(2), theta, ALPHA, R)
    assert (m2(ahead)[0, 0] < 0) == puller
    assert (m2(side)[0, 1] > 0) == puller
