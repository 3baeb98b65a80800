"""The tree far field (``squirm.multipole.tree``): the pseudo-disk's M2M against the series summed
directly, every cell opened equals the every-pair sums to round-off, and the tree's solves against
the direct ones to the translation tolerance in free space, the x-periodic channel and the
biperiodic box."""

import numpy as np
import pytest

from squirm.errors import InputError
from squirm.geometry import Box
from squirm.multipole.method import MultipoleMethod
from squirm.multipole.series import evaluate
from squirm.multipole.solve import TREE_MIN_N, solve_disks, uses_tree
from squirm.multipole.translate import all_pairs, binomials
from squirm.multipole.tree import Tree, _m2m

R = 0.015
CHANNEL = (1.0, (-0.5, 0.5))


def _disks(n, seed, L=1.0, H=1.0, gap=0.3):
    """``n`` random centres in ``[0, L) x [R, H - R]``, every (minimum-image) gap above ``gap`` R."""
    rng = np.random.default_rng(seed)
    z = []
    while len(z) < n:
        q = rng.uniform(0, L) + 1j * rng.uniform(1.2 * R, H - 1.2 * R)
        d = q - np.array(z) if z else np.array([np.inf])
        d = d - L * np.round(d.real / L) if z else d
        if np.all(np.abs(d) > (2 + gap) * R):
            z.append(q)
    return np.array(z), rng


def _series(n, p, rng):
    A = np.zeros((n, p + 1), dtype=complex)
    B = np.zeros((n, p + 3), dtype=complex)
    A[:, 1:] = (rng.normal(size=(n, p)) + 1j * rng.normal(size=(n, p))) * 0.5 ** np.arange(p)
    B[:, 2:] = (rng.normal(size=(n, p + 1)) + 1j * rng.normal(size=(n, p + 1))) * 0.5 ** np.arange(p + 1)
    return A, B


@pytest.mark.parametrize("L", [None, 1.0])
def test_pseudo_disk_is_the_disks_field(L):
    """Two disks re-expanded about a leaf centre, the leaf about its parent's (two M2M steps): the
    field of the parent's series is the disks' (series.evaluate) to round-off, in free space and
    x-periodic, at points 4 cell radii away."""
    rng = np.random.default_rng(1)
    p, P = 8, 60
    z = np.array([0.4 + 0.5j, 0.43 + 0.47j])
    A, B = _series(2, p, rng)
    leaf, parent = 0.41 + 0.49j, 0.38 + 0.52j
    C = binomials(P + 1)
    cA, cB = np.zeros((1, P + 1), complex), np.zeros((1, P + 1), complex)
    _m2m(np.array([0, 1]), np.array([0, 0]), z - leaf, R, A, B, C, cA, cB)
    pA, pB = np.zeros((1, P + 1), complex), np.zeros((1, P + 1), complex)
    _m2m(np.array([0]), np.array([0]), np.array([leaf - parent]), R, cA, cB, C, pA, pB)
    rho = np.abs(z - parent).max() + R
    pts = parent + 4 * rho * np.exp(1j * np.linspace(0, 2 * np.pi, 9, endpoint=False))
    w0 = evaluate(pts, z, A, B, R, L)[0]
    w1 = evaluate(pts, np.array([parent]), pA, np.pad(pB, ((0, 0), (0, 2))), R, L)[0]
    assert np.abs(w1 - w0).max() < 1e-14 * np.abs(w0).max()


@pytest.mark.parametrize("L, H", [(None, None), (1.0, None), (1.0, 1.0)])
def test_every_cell_opened_is_direct(L, H):
    """theta = 0 opens every cell: the interactions are the every-pair ones, to round-off."""
    z, rng = _disks(120, 2)
    p, n = 6, len(z)
    A, B = _series(n, p, rng)
    J = 2 if H else 0
    mf, mh = p + 3, p + 1
    out = []
    for t in (all_pairs(z, R, p, 1e-12, L, H, J), Tree(z, R, p, 1e-12, L, H, J, theta=0.0, leaf=8)):
        al, ga = np.zeros((n, mf), complex), np.zeros((n, mh), complex)
        t.accumulate(A, B, mf, mh, al, ga)
        out.append((al, ga))
    assert len(t.far.targets) == 0 and len(t.centre) > 10
    for x, y in zip(out[0], out[1]):
        assert np.abs(x - y).max() < 1e-13 * np.abs(x).max()


@pytest.mark.parametrize("L, H", [(None, None), (1.0, None), (1.0, 1.0)])
def test_tree_interactions_to_the_cut(L, H):
    """With the cells at the default theta the Taylor coefficients are the every-pair ones summed to
    round-off (eps = 1e-16) to 10 times the translation cut eps (relative to the largest), and to
    round-off at eps = 1e-16.  (In the biperiodic box the every-pair table at eps = 1e-8 is itself
    50 eps off: it leaves out the y-rows that send less than eps per pair.)"""
    z, rng = _disks(300, 3)
    p, n = 8, len(z)
    A, B = _series(n, p, rng)
    J = 3 if H else 0
    mf, mh = p + 3, p + 1

    def sums(table):
        al, ga = np.zeros((n, mf), complex), np.zeros((n, mh), complex)
        table.accumulate(A, B, mf, mh, al, ga)
        return al, ga

    exact = sums(all_pairs(z, R, p, 1e-16, L, H, J))
    for eps in (1e-8, 1e-16):
        t = Tree(z, R, p, eps, L, H, J)
        assert len(t.far.targets) > 10 * n
        for x, y in zip(exact, sums(t)):
            assert np.abs(x - y).max() < max(10 * eps, 1e-14) * np.abs(x).max()


@pytest.mark.parametrize("box", ["free", "channel", "biperiodic"])
def test_tree_solve_against_direct(box):
    """Solves of 200 squirmers (the active part random, some passive) by the tree and by every pair agree to the
    translation tolerance: velocities, rotations, stresslets (so eta_app) and the dropped-mode bound."""
    z, rng = _disks(200, 4)
    n = len(z)
    th, al, be = rng.uniform(0, 2 * np.pi, n), rng.choice([0.0, 1.0], n), rng.uniform(-1, 1, n)
    kw = {"free": dict(shear=1.0), "channel": dict(L=1.0, channel=CHANNEL), "biperiodic": dict(L=1.0, biperiodic=1.0)}
    eps = 1e-10
    a, b = (solve_disks(z, th, al, be, R, 8, tol=1e-12, eps=eps, far_field=f, **kw[box]) for f in ("direct", "tree"))
    assert a.far_field == "direct" and b.far_field == "tree"
    scale = np.abs(a.V).max()
    assert np.abs(a.V - b.V).max() < 1e-8 * scale
    assert np.abs(a.Omega - b.Omega).max() < 1e-8 * scale / R
    assert np.abs(a.a1 - b.a1).max() < 1e-8 * np.abs(a.a1).max()
    assert np.abs(a.bc_residual - b.bc_residual).max() < 1e-8 * scale
    if box == "channel":
        assert abs(a.G - b.G) < 1e-9


def test_eta_app_and_the_method_switch():
    """MultipoleMethod(far_field=...) on a 150-disk channel: the tree's eta_app is the direct one to
    1e-3 tol; "auto" is direct below TREE_MIN_N disks; an unknown far field is refused."""
    from squirm.geometry import Particles

    z, rng = _disks(150, 5)
    P = Particles(np.stack([z.real, z.imag], 1), rng.uniform(0, 2 * np.pi, len(z)), 1.0, R)
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    tol = 1e-6
    a, b = (MultipoleMethod(box, tol=tol, far_field=f).solve(P) for f in ("direct", "tree"))
    assert abs(a.eta_app - b.eta_app) < 1e-3 * tol
    assert np.abs(a.v - b.v).max() < 1e-2 * tol * np.abs(a.v).max()
    assert not uses_tree("auto", TREE_MIN_N - 1) and uses_tree("auto", TREE_MIN_N) and uses_tree("tree", 2)
    with pytest.raises(InputError):
        MultipoleMethod(box, far_field="fmm")
