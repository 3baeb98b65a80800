"""The wall-normal profiles (squirm.studies.profiles): the strip areas against the disk's chord
and the total area, the half-turn symmetry of the folding, and the polar order of known
configurations."""

import numpy as np
import pytest

from squirm.studies.profiles import area_below, area_fraction, folded, wall_profiles

R, L, H = 0.015, 1.0, 1.0


def test_the_area_below_a_height_is_the_integral_of_the_chord():
    t = np.linspace(-0.99 * R, 0.99 * R, 41)
    dt = 1e-7 * R
    chord = (area_below(t + dt, R) - area_below(t - dt, R)) / (2 * dt)
    assert np.allclose(chord, 2 * np.sqrt(R * R - t * t), rtol=1e-6)
    assert area_below(-2 * R, R) == 0 and area_below(0.0, R) == pytest.approx(np.pi * R * R / 2, rel=1e-15)
    assert area_below(3 * R, R) == pytest.approx(np.pi * R * R, rel=1e-15)


def test_strips_that_tile_the_channel_hold_all_the_disks_area():
    rng = np.random.default_rng(1)
    y = rng.uniform(R, H - R, size=(3, 200))
    y[:, :4] = [R, H - R, 0.5, 0.5 + R / 3]  # at the walls, on an edge, across one
    e = np.linspace(0, H, 21)
    phi = area_fraction(y, R, L, e)
    assert np.sum(phi * np.diff(e)) / H == pytest.approx(200 * np.pi * R * R / (L * H), rel=1e-12)
    # a disk centred on an edge puts half its area on each side
    half = area_fraction(np.array([0.5]), R, L, np.array([0.5 - 2 * R, 0.5, 0.5 + 2 * R]))
    assert half[0] == pytest.approx(half[1], rel=1e-14)


def test_the_half_turn_leaves_the_folded_profiles_unchanged():
    rng = np.random.default_rng(2)
    y, th = rng.uniform(R, H - R, size=(4, 300)), rng.uniform(0, 2 * np.pi, size=(4, 300))
    a = wall_profiles(y, th, R, L, H, width=R)
    b = wall_profiles(H - y, th + np.pi, R, L, H, width=R)
    for k in ("area_fraction", "centres_per_frame", "p_x", "p_y"):
        assert np.allclose(a[k], b[k], rtol=1e-12, atol=1e-12, equal_nan=True)


def test_swimmers_against_each_wall_have_polar_order_one():
    """Along +x at the bottom (against its motion, -S e_x) and along -x at the top: p_x = 1 in
    every strip after folding; toward the nearer wall: p_y = -1."""
    y = np.array([[0.02, 0.1, 0.3, 0.7, 0.9, 0.98]])
    th = np.where(y < 0.5, 0.0, np.pi)
    p = wall_profiles(y, th, R, L, H, width=0.05)
    k = p["centres_per_frame"] > 0
    assert np.allclose(p["p_x"][k], 1.0) and np.allclose(p["p_y"][k], 0.0, atol=1e-15)
    d, px, py = folded(y, np.where(y < 0.5, -np.pi / 2, np.pi / 2), H)
    assert np.allclose(py, -1.0) and np.allclose(d, [0.02, 0.1, 0.3, 0.3, 0.1, 0.02])
    assert p["centres_per_frame"].sum() == 6
