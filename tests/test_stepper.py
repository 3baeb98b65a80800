"""The time integrators (euler, ab2, rk2) and the divergence guard, on a stub method
with a known velocity field, so the observed orders are exact properties of the schemes."""

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from squirm.geometry import Box, Particles
from squirm.stepper import DivergenceError, Simulation

BOX = Box(10.0, 10.0, (True, True))
C = np.array([5.0, 5.0])


class Field:
    """v = rotation about C plus a nonlinear drift; omega = 1 + sin(theta) / 2."""

    name = "stub"

    def solve(self, P):
        d = P.x - C
        v = np.stack([-d[:, 1], d[:, 0]], 1) + 0.3 * np.stack([np.sin(d[:, 1]), np.cos(d[:, 0])], 1)
        return SimpleNamespace(v=v, omega=1.0 + 0.5 * np.sin(P.theta))


def rhs(t, y):
    P = Particles(y[:2].reshape(1, 2), y[2:], 0.0, 0.1)
    s = Field().solve(P)
    return np.concatenate([s.v[0], s.omega])


def final_error(integrator, dt, t_end=1.0):
    P = Particles([[5.5, 5.2]], 0.3, 0.0, 0.1)
    sim = Simulation(BOX, P, Field(), dt, integrator=integrator, guard=None)
    for _ in sim.run(int(round(t_end / dt))):
        pass
    ref = solve_ivp(rhs, (0, t_end), [5.5, 5.2, 0.3], rtol=1e-12, atol=1e-12).y[:, -1]
    got = np.concatenate([sim.particles.unwrapped(BOX)[0], sim.particles.theta])
    return np.abs(got - ref).max()


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("ab2", 2), ("rk2", 2)])
def test_observed_order_in_dt(integrator, order):
    e = [final_error(integrator, dt) for dt in (0.02, 0.01, 0.005)]
    p = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    # asymptotic range: the two observed orders agree with the scheme's to 0.1
    assert np.all(np.abs(p - order) < 0.1), p


def test_nan_velocity_stops_the_step_naming_the_particle():
    class Bad(Field):
        def solve(self, P):
            s = super().solve(P)
            s.v[1] = np.nan
            return s

    P = Particles([[5.5, 5.2], [3.0, 3.0]], 0.3, 1.0, 0.1)
    sim = Simulation(BOX, P, Bad(), 0.01)
    with pytest.raises(DivergenceError, match="particle 1"):
        sim.step()
    assert sim.step_index == 0 and np.array_equal(sim.particles.x, P.x)  # nothing moved


def test_absurd_speed_stops_the_run():
    class Fast(Field):
        def solve(self, P):
            s = super().solve(P)
            s.v *= 1e4  # |v| ~ 5e3 > 100 (alpha/2) = 50
            return s

    sim = Simulation(BOX, Particles([[5.5, 5.2]], 0.3, 1.0, 0.1), Fast(), 0.01)
    with pytest.raises(DivergenceError, match="bound"):
        sim.step()


@pytest.mark.parametrize("periodic", [(True, True), (True, False), (False, False)])
def test_min_gap_is_the_every_pair_minimum(periodic):
    """``Box.min_gap`` (each disk's nearest neighbour from the k-d tree) equals the minimum over
    every pair (minimum image) and every wall, to round-off."""
    from squirm.geometry import Box

    rng = np.random.default_rng(0)
    b = Box(1.0, 1.0, periodic)
    for _ in range(20):
        x, R = rng.uniform(0.02, 0.98, (30, 2)), 0.01
        i, j = np.triu_indices(30, 1)
        d = b.minimum_image(x[j] - x[i])
        wg = b.wall_gaps(x, R)
        ref = min(np.sqrt((d**2).sum(-1)).min() - 2 * R, wg.min() if wg.size else np.inf)
        assert abs(b.min_gap(x, R) - ref) < 1e-14
