"""Stiff and extreme cases (issue: error against run time and stability): each asserts
a bounded, meaningful result, with the tolerance's reason next to it."""

import warnings

import numpy as np
import pytest
from conftest import cutfem, one, penalty

from squirm.contact import Contacts
from squirm.geometry import Box, Particles
from squirm.scenes import Common, build_method, single
from squirm.squirmer import reference_speed
from squirm.stepper import Simulation, min_gap


def test_penalty_eps_from_1e_1_to_1e_10_converges_without_loss_to_1e_8():
    """v(eps) = v0 - a eps + conditioning error ~ C / eps; grid 40, R = 0.1 (mini)."""
    P = one(R=0.1)
    sols = {k: penalty(40, eps=10.0**-k).solve(P) for k in range(1, 11)}
    v = {k: s.v[0, 0] for k, s in sols.items()}
    v0 = v[7] + (v[7] - v[6]) / 9  # eps -> 0 limit, linear in eps (checked below)
    assert all(s.residual < 1e-13 for s in sols.values())  # measured ~2e-15 for every eps
    for k in range(3, 7):  # first order in eps: each decade divides the eps-error by 10 (to 20 %)
        assert 8 < (v[k] - v0) / (v[k + 1] - v0) < 12
    assert abs(v[8] - v0) < 1e-6  # no loss at 1e-8 (measured 5e-8; the eps-error at 1e-7 is ~1e-6)
    assert abs(v[10] - v0) < 1e-4  # bounded at 1e-10 (measured 2e-5: conditioning, 1/eps)


@pytest.mark.parametrize("where", [(0.0, 0.5), (0.5, 0.0), (0.0, 0.0), (0.999, 0.001)])
def test_particle_straddling_a_periodic_side_moves_like_one_at_the_centre(where):
    """The mesh is periodic with spacing 1/40: a shift by whole cells is a symmetry,
    so velocities agree to round-off; a shift by a fraction of a cell changes the cut
    geometry only, within the measured jitter (docs/accuracy.md: 0.05 % at grid 350).  R = 0.0937:
    no mesh node on the circle (R = 0.1 = 4 dx puts nodes exactly on it, where
    round-off decides their side and the velocities change by 1e-5)."""
    m = cutfem(40)
    ref = m.solve(one(R=0.0937, theta=0.4))
    s = m.solve(one(x=where, R=0.0937, theta=0.4))
    whole = all(abs(w * 40 - round(w * 40)) < 1e-9 for w in (where[0] - 0.5, where[1] - 0.5))
    tol = 1e-9 if whole else 2e-2
    assert np.abs(s.v - ref.v).max() < tol * 0.5 and abs(s.omega[0] - ref.omega[0]) < tol


def _run(box, P, c, steps, dt):
    m = build_method(box, c)
    contacts = Contacts(h=m.fluid.smesh.h)
    sim = Simulation(box, P, m, dt, project=contacts)
    gaps, active = [], 0
    for rec in sim.run(steps):
        assert np.isfinite(rec.v).all() and rec.solution.residual < 1e-10
        gaps.append(min_gap(box, sim.particles))
        active += contacts.active
    return np.array(gaps), active, m.fluid.smesh.h


def test_particle_at_gap_h_from_a_wall_heading_into_it():
    c = Common(grid=40, radius=0.1)
    box = Box(1.0, 1.0, (True, False))
    h = np.hypot(1 / 40, 1 / 40)
    P = Particles([[0.5, 0.1 + h]], -np.pi / 2, 1.0, 0.1)  # swims straight at the wall y = 0
    gaps, active, _ = _run(box, P, c, 3, 0.05)
    assert gaps.min() >= h - 1e-9 and active > 0


def test_two_particles_at_gap_h_swimming_into_each_other():
    c = Common(grid=40, radius=0.1)
    h = np.hypot(1 / 40, 1 / 40)
    P = Particles([[0.4 - h / 2, 0.5], [0.6 + h / 2, 0.5]], [0.0, np.pi], 1.0, 0.1)
    gaps, active, _ = _run(Box(), P, c, 3, 0.05)
    assert gaps.min() >= h - 1e-9 and active > 0


def test_half_area_fraction_packing_steps_without_overlap():
    """64 disks on a square lattice (spacing 1/8) at 49.7 %: gap 0.0254 > h = 0.0236 at
    grid 60; a step of dt = 0.05 would move a free swimmer by 0.025, ten times the slack."""
    R = 0.0497
    g = (np.arange(8) + 0.5) / 8
    x = np.array([[a, b] for a in g for b in g])
    theta = np.random.default_rng(5).uniform(0, 2 * np.pi, len(x))
    gaps, active, h = _run(Box(), Particles(x, theta, 1.0, R), Common(grid=60, radius=R), 2, 0.05)
    assert len(x) * np.pi * R**2 > 0.49
    assert gaps.min() >= h - 1e-9 and active > 10


def test_alpha_so_large_that_one_step_moves_2h_keeps_every_gap():
    """alpha = 4 h / dt: a free particle would move 2h per step, into its neighbour and the wall."""
    c = Common(grid=40, radius=0.1)
    h, dt = np.hypot(1 / 40, 1 / 40), 0.01
    alpha = 4 * h / dt
    box = Box(1.0, 1.0, (True, False))
    P = Particles([[0.3, 0.5], [0.3 + 0.2 + 2 * h, 0.5], [0.7, 0.1 + 1.5 * h]], [0.0, np.pi, -np.pi / 2], alpha, 0.1)
    gaps, active, _ = _run(box, P, c, 3, dt)
    assert gaps.min() >= h - 1e-9 and active > 0


def test_particle_three_cells_across_warns_and_its_error_is_as_stated():
    c = Common(grid=30, radius=0.05, steps=1)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        single(c)
    assert any("3.0 cells" in str(x.message) and "+3.2%" in str(x.message) for x in w)
    s = build_method(Box(), c).solve(one(R=0.05))
    err = (s.v[0, 0] - reference_speed(0.05, 1.0, "periodic")) / reference_speed(0.05, 1.0, "periodic")
    assert 0.027 < err < 0.037  # the warning's +3.2 % (measured +3.16 %)
