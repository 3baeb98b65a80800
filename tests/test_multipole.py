"""The Laurent-multipole solver (``squirm.multipole``): exact one-body cases, symmetries, the
boundary condition checked by direct evaluation of the series (independent of the translations),
convergence in p, and the sheared channel against its exact and converged values
(docs/physics.md#the-rheometer)."""

import math

import numpy as np
import pytest

from squirm.errors import InputError
from squirm.geometry import Box, Particles
from squirm.multipole.method import MultipoleMethod
from squirm.multipole.series import evaluate
from squirm.multipole.solve import gap_factor, solve_disks
from squirm.multipole.translate import lattice_sums
from squirm.multipole.walls import Channel
from squirm.squirmer import reference_speed, slip

R = 0.05
CHANNEL = (1.0, (-0.5, 0.5))  # H, (S_bottom, S_top): gamma_dot = 1


# -- one body, free space: exact to round-off -------------------------------------------------------

@pytest.mark.parametrize("theta, beta", [(0.0, 0.0), (0.7, 0.4), (-2.3, -1.5)])
def test_isolated_squirmer_is_exact(theta, beta):
    """V = (alpha/2) e^{i theta}, Omega = 0, a1 = (alpha beta R/2) e^{2i theta} (the one-body map is
    exact: round-off, 1e-15 of alpha)."""
    alpha = 0.5
    s = solve_disks([0.3 + 0.2j], [theta], [alpha], [beta], R, 8)
    assert abs(s.V[0] - alpha / 2 * np.exp(1j * theta)) < 1e-15
    assert abs(s.Omega[0]) < 1e-15
    assert abs(s.a1[0] - alpha * beta * R / 2 * np.exp(2j * theta)) < 1e-17
    assert s.bc_residual[0] < 1e-16


def test_isolated_squirmer_field_is_the_exact_exterior():
    """The series' field is squirmer.exact_exterior (mode 1 and mode 2) outside the disk."""
    from squirm.squirmer import exact_exterior

    s = solve_disks([0.0j], [0.4], [0.5], [0.7], R, 6)
    pts = np.array([1.3, 2.0, 5.0]) * R * np.exp(1j * np.array([0.1, 2.0, -1.2]))
    w, _ = evaluate(pts, np.array([0.0j]), s.A, s.B, R)
    u = exact_exterior(np.stack([pts.real, pts.imag], -1), np.zeros(2), 0.4, 0.5, R, 0.7)
    w_exact = u[:, 0] + 1j * u[:, 1]
    assert np.abs(w - (w_exact)).max() < 1e-15


def test_passive_disk_in_shear_is_exact():
    """A passive disk in u = gamma y: V = gamma y_c, Omega = -gamma/2, a1 = i gamma R^2/2 (so
    eta - 1 = 2 phi, 2D Einstein)."""
    g = 1.7
    s = solve_disks([0.3 + 0.2j], [0.0], [0.0], [0.0], R, 8, shear=g)
    assert abs(s.V[0] - g * 0.2) < 1e-15
    assert abs(s.Omega[0] + g / 2) < 1e-15
    assert abs(s.a1[0] - 1j * g * R**2 / 2) < 1e-17


# -- many bodies ---------------------------------------------------------------------------------------

Z3 = np.array([0.3 + 0.2j, 0.3 + 0.2j + 2.27 * R * np.exp(0.6j), 0.55 + 0.12j])
TH3, AL3, BE3 = np.array([0.7, 2.0, -1.0]), np.array([0.5, 0.5, 0.0]), np.array([0.4, 0.0, 0.0])


def _bc_error(s, z, theta, alpha, beta, L=None, channel=None, shear=0.0):
    """max |w - (V + i Omega zeta + u_s)| on every circle, the series summed directly at 64 points."""
    phi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ch = Channel(L, channel[0], channel[1], R, z, s.p) if channel else None
    err = 0.0
    for k in range(len(z)):
        pts = z[k] + R * np.exp(1j * phi)
        w = evaluate(pts, z, s.A, s.B, R, L)[0] + shear * pts.imag
        if ch is not None:
            w = w + ch.evaluate(pts, s.A, s.B)
        us = slip(phi, theta[k], alpha[k], beta[k])
        err = max(err, np.abs(w - (s.V[k] + 1j * s.Omega[k] * (pts - z[k]) + us[:, 0] + 1j * us[:, 1])).max())
    return err


@pytest.mark.parametrize("L, channel", [(None, None), (1.0, None), (1.0, CHANNEL), (0.7, (0.65, (0.2, -0.3)))],
                         ids=["free", "periodic-row", "channel", "channel-0.7x0.65"])
def test_boundary_condition_by_direct_evaluation(L, channel):
    """Three disks (a pair at 0.27 R, squirmers and a passive disk): the rigid-body condition, checked
    by summing every series (and the wall correction) on each circle directly, falls with p like
    the boundary residual the solver reports, r*^p; the translations and the feedback of the walls
    are thereby checked against a computation that uses neither."""
    shear = 1.0 if L is None else 0.0
    errs = []
    for p in (8, 16):
        s = solve_disks(Z3, TH3, AL3, BE3, R, p, L=L, channel=channel, shear=shear)
        errs.append(_bc_error(s, Z3, TH3, AL3, BE3, L, channel, shear))
        assert errs[-1] < 5 * s.bc_residual.max() + 1e-12
    r = gap_factor(0.27)
    assert errs[1] < 3 * errs[0] * r**8  # the r*^p rate (0.6^8 = 0.017)
    assert errs[1] < 1e-4


def test_walls_are_no_slip():
    """The wall correction makes the total velocity exactly the wall speed on both walls."""
    s = solve_disks(Z3, TH3, AL3, BE3, R, 12, L=1.0, channel=CHANNEL)
    ch = Channel(1.0, 1.0, (-0.5, 0.5), R, Z3, s.p)
    x = np.linspace(0, 1, 41)
    for y, S in ((0.0, -0.5), (1.0, 0.5)):
        w = evaluate(x + 1j * y, Z3, s.A, s.B, R, 1.0)[0] + ch.evaluate(x + 1j * y, s.A, s.B)
        assert np.abs(w - S).max() < 1e-14


def test_mirror_symmetry_of_a_pair():
    """Reflection y -> -y (theta -> -theta) conjugates V and reverses Omega, to round-off; side-by-side
    squirmers turn outwards (docs/physics.md#exact-values)."""
    z = np.array([0.1 + 0.2j, 0.1 + 0.2j + 2.3 * R * np.exp(1.1j)])
    th, al, be = np.array([0.3, -2.0]), np.array([0.5, 0.5]), np.array([0.5, -1.0])
    a = solve_disks(z, th, al, be, R, 14, tol=1e-14)
    b = solve_disks(np.conj(z), -th, al, be, R, 14, tol=1e-14)
    assert np.abs(b.V - np.conj(a.V)).max() < 1e-14
    assert np.abs(b.Omega + a.Omega).max() < 1e-13
    side = solve_disks([0.0j, 2.5j * R], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], R, 14)
    assert side.Omega[0] < 0 < side.Omega[1] and abs(side.Omega[0] + side.Omega[1]) < 1e-13
    assert abs(side.V[0] - side.V[1]) < 1e-14


@pytest.mark.parametrize("gap, p_1e6", [(0.5, 12), (0.27, 16), (0.08, 32)])
def test_convergence_in_p_of_a_pair(gap, p_1e6):
    """A squirmer pair in shear at gap 0.5 R, 0.27 R (the margin), 0.08 R: the rigid velocities
    (|dV| and R |dOmega|, alpha = 0.5) of p against p + 8 fall below 1e-6 of alpha at the measured p
    (research/multipole/README.md), and each 8 more terms gain at least r*^12 (the rate is r*^16)."""
    z = np.array([0.0j, (2 + gap) * R * np.exp(1j * math.radians(35))])

    def solve(p):
        return solve_disks(z, [0.3, 2.1], [0.5, 0.5], [0.0, 0.0], R, p, shear=1.0, tol=1e-14)

    def diff(a, b):
        return max(np.abs(a.V - b.V).max(), R * np.abs(a.Omega - b.Omega).max())

    s = {p: solve(p) for p in (p_1e6 - 8, p_1e6, p_1e6 + 8)}
    e0, e1 = diff(s[p_1e6 - 8], s[p_1e6]), diff(s[p_1e6], s[p_1e6 + 8])
    assert e1 < 0.5e-6
    assert e1 < e0 * gap_factor(gap) ** 12


# -- the channel ---------------------------------------------------------------------------------------

def test_lattice_sums_closed_form():
    """P_1 = (pi/L) cot(pi w/L), P_2 = (pi/L)^2 / sin^2(pi w/L): the image sum plus its Hurwitz tail."""
    L = 1.3
    for w in (0.2 + 0.1j, -0.6 + 1.1j, 0.05 - 0.9j):
        S = lattice_sums(w, 3, L, 1.0)
        assert abs(S[1] - math.pi / L / np.tan(math.pi * w / L)) < 1e-14
        assert abs(S[2] - (math.pi / L) ** 2 / np.sin(math.pi * w / L) ** 2) < 1e-13


def test_empty_channel():
    """No disks: eta_app = 1 exactly, for either direction of the walls."""
    for ws in ((-0.5, 0.5), (0.5, -0.5)):
        m = MultipoleMethod(Box(1.0, 1.0, (True, False), ws))
        sol = m.solve(Particles(np.zeros((0, 2)), [], [], R))
        assert sol.eta_app == 1.0 and sol.v.shape == (0, 2)


def test_passive_disk_in_the_channel_against_the_converged_values():
    """docs/physics.md: R = 0.05 at the centre gives eta - 1 = 2.02 phi and Omega = -0.4977; at y = 0.3 it
    moves at -0.20487 (cut-FEM converged to those digits; the series to 1e-12 at p = 8, so the
    tolerance is the reference's last digit).  Reversing the walls reverses the motion to round-off
    and leaves eta_app unchanged."""
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    m = MultipoleMethod(box, p=10)
    c = m.solve(Particles([[0.5, 0.5]], 0.0, 0.0, R))
    assert abs((c.eta_app - 1) / (math.pi * R**2) - 2.02) < 0.005
    assert abs(c.omega[0] + 0.4977) < 1e-4
    assert abs(c.v[0]).max() < 1e-15
    off = m.solve(Particles([[0.5, 0.3]], 0.0, 0.0, R))
    assert abs(off.v[0, 0] + 0.20487) < 1e-5
    rev = MultipoleMethod(Box(1.0, 1.0, (True, False), (0.5, -0.5)), p=10).solve(Particles([[0.5, 0.3]], 0.0, 0.0, R))
    assert np.abs(rev.v + off.v).max() < 1e-15 and abs(rev.omega[0] + off.omega[0]) < 1e-15
    assert abs(rev.eta_app - off.eta_app) < 1e-15


def test_eta_app_is_the_stresslet_sum():
    """eta_app from the mean wall shear equals 1 + 4 pi sum Im a1 / (gamma L H); a small passive disk
    gives the 2D Einstein coefficient 2 (walls 100 radii away: O(R^2) off)."""
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    P = Particles(np.array([[0.5, 0.5], [0.31, 0.2], [0.4, 0.07]]), [0.3, 1.0, 2.0], [0.5, 0.0, 0.5], R,
                  beta=[0.0, 0.0, 1.0])
    sol = MultipoleMethod(box, p=12).solve(P)
    assert abs(sol.eta_app - (1 + 4 * math.pi * sol.a1.imag.sum())) < 1e-14
    L, H, S = 0.8, 0.6, (0.1, -0.4)  # gamma_dot = -5/6
    Q = Particles([[0.4, 0.3], [0.2, 0.15], [0.65, 0.45]], P.theta, P.alpha, R, beta=P.beta)
    other = MultipoleMethod(Box(L, H, (True, False), S), p=12).solve(Q)
    gamma = (S[1] - S[0]) / H
    assert abs(other.eta_app - (1 + 4 * math.pi * other.a1.imag.sum() / (gamma * L * H))) < 1e-13
    small = MultipoleMethod(box, p=6).solve(Particles([[0.5, 0.5]], 0.0, 0.0, 0.005))
    assert abs((small.eta_app - 1) / (math.pi * 0.005**2) - 2) < 1e-3


def test_translation_invariance_along_the_channel():
    """Shifting every disk along x (period 1) leaves the solution unchanged."""
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    x = np.array([[0.2, 0.5], [0.31, 0.55], [0.9, 0.07]])
    P = Particles(x, [0.3, 1.0, 2.0], 0.5, R)
    Q = Particles((x + [0.37, 0.0]) % [1.0, 2.0], [0.3, 1.0, 2.0], 0.5, R)
    m = MultipoleMethod(box, p=10)
    a, b = m.solve(P), m.solve(Q)
    assert np.abs(a.v - b.v).max() < 1e-12 and np.abs(a.omega - b.omega).max() < 1e-11


# -- the biperiodic box ------------------------------------------------------------------------------

@pytest.mark.parametrize("R", [0.015, 0.05, 0.1])
def test_biperiodic_isolated_speed_is_the_converged_value(R):
    """squirmer.EXACT_SPEED_UNIT_BOX (body-fitted FEM converged to 1e-8, zero-mean gauge): all six
    digits (the table is rounded, so to 5e-7), in any direction, with Omega = 0."""
    box = Box(1.0, 1.0, (True, True))
    for theta in (0.0, 2.2):
        sol = MultipoleMethod(box, p=12).solve(Particles([[0.37, 0.81]], theta, 1.0, R))
        assert abs(np.hypot(*sol.v[0]) - reference_speed(R, 1.0, "periodic")) < 5e-7
        assert abs(np.arctan2(sol.v[0, 1], sol.v[0, 0]) - theta) < 1e-8 and abs(sol.omega[0]) < 1e-14


def test_biperiodic_translation_invariance_and_gauge():
    """Shifting every disk by any vector (some across y = 0 and x = 0) leaves the solution unchanged:
    the images, the closing shear and the gauge do not depend on where the cell starts."""
    box = Box(1.0, 1.0, (True, True))
    x = np.array([[0.2, 0.05], [0.2 + 2.3 * R, 0.03], [0.7, 0.6], [0.45, 0.97]])
    th, al, be = [0.3, 2.0, -1.0, 4.0], [0.5, 0.5, 0.0, 0.5], [0.0, 1.0, 0.0, -0.5]
    m = MultipoleMethod(box, p=14, tol=1e-13)
    a = m.solve(Particles(x, th, al, R, beta=be))
    for shift in ([0.61, 0.37], [0.0, 0.01]):
        b = m.solve(Particles((x + shift) % 1.0, th, al, R, beta=be))
        assert np.abs(a.v - b.v).max() < 1e-14 and np.abs(a.omega - b.omega).max() < 1e-14


# -- the method object ------------------------------------------------------------------------------------

def test_method_refuses_boxes_it_does_not_solve():
    with pytest.raises(InputError, match="taller"):
        MultipoleMethod(Box(1.0, 2.0, (True, True)))
    with pytest.raises(InputError, match="cutfem"):
        MultipoleMethod(Box(1.0, 1.0, (False, False)))
    m = MultipoleMethod(Box(1.0, 1.0, (True, False)))
    with pytest.raises(InputError, match="overlap"):
        m.solve(Particles([[0.5, 0.5], [0.5, 0.5 + 1.9 * R]], 0.0, 0.5, R))


def test_method_fields_and_modes_from_tol():
    """The solution's fields; the modes chosen from tol grow as the nearest gap closes and the
    promised per-disk bound (constraint_error) is met."""
    box = Box(1.0, 1.0, (True, False), (0.0, 0.0))
    m = MultipoleMethod(box, tol=1e-6)
    P = Particles([[0.5, 0.5], [0.5, 0.5 + 2.27 * R]], [0.0, 1.0], 0.5, R)
    sol = m.solve(P)
    assert sol.v.shape == (2, 2) and sol.omega.shape == (2,) and sol.constraint_error.shape == (2,)
    assert sol.eta_app is None and sol.residual < 1e-7 and "solve" in sol.timings
    assert m.name == "multipole"
    far = m.modes(Particles([[0.5, 0.5], [0.5, 0.5 + 3 * R]], 0.0, 0.5, R))
    assert far < sol.p
    ref = MultipoleMethod(box, p=sol.p + 12).solve(P)
    assert np.abs(sol.v - ref.v).max() < 1e-6 * 0.25


def test_squirmer_along_a_wall_turns_away():
    """The wall scene (still walls): a squirmer parallel to the bottom wall turns away from it and a
    mirror squirmer at the top wall turns away from that one (paper §6.2), mirror images to round-off."""
    box = Box(1.0, 1.0, (True, False))
    m = MultipoleMethod(box, tol=1e-8)
    low = m.solve(Particles([[0.5, 1.5 * R]], 0.0, 1.0, R))
    high = m.solve(Particles([[0.5, 1 - 1.5 * R]], 0.0, 1.0, R))
    assert low.omega[0] > 0 > high.omega[0]
    assert abs(low.omega[0] + high.omega[0]) < 1e-13 and abs(low.v[0, 1] + high.v[0, 1]) < 1e-14
    assert low.eta_app is None


def test_velocity_at_points():
    """velocity_at: the wall speed on the walls, the rigid motion inside a disk, and on a disk's
    circle the rigid motion plus the slip (to the truncation's residual)."""
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    P = Particles([[0.3, 0.4], [0.3 + 2.5 * R, 0.4]], [0.5, 2.0], 0.5, R)
    sol = MultipoleMethod(box, p=16).solve(P)
    u = sol.velocity_at([[0.1, 0.0], [0.7, 1.0], [0.3, 0.4 + 0.5 * R], [0.3 - R * (1 + 1e-12), 0.4]])
    assert np.abs(u[0] - [-0.5, 0]).max() < 1e-14 and np.abs(u[1] - [0.5, 0]).max() < 1e-14
    assert np.abs(u[2] - (sol.v[0] + sol.omega[0] * np.array([-0.5 * R, 0.0]))).max() < 1e-15
    us = slip(np.pi, 0.5, 0.5)
    rigid = sol.v[0] + sol.omega[0] * np.array([0.0, -R])
    assert np.abs(u[3] - (rigid + us)).max() < 1e-5


def test_plugs_into_the_stepper():
    """squirm.stepper.Simulation steps with MultipoleMethod as with cut-FEM: two ab2 steps of a
    sheared pair move each disk by dt times the solved velocity on the first (euler) step."""
    from squirm.stepper import Simulation

    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    P = Particles([[0.3, 0.4], [0.3 + 2.5 * R, 0.45]], [0.5, 2.0], 0.5, R)
    sim = Simulation(box, P, MultipoleMethod(box, tol=1e-8), dt=0.01, integrator="ab2")
    rec = sim.step()
    assert np.abs(sim.particles.x - box.wrap(P.x + 0.01 * rec.u)[0]).max() < 1e-15
    rec2 = sim.step()
    assert rec2.solution.p >= 1 and np.isfinite(rec2.solution.eta_app)


def test_warm_start_agrees_to_the_tolerance():
    """warm_start (off by default, for exact resumes) starts GMRES from the previous coefficients:
    the same answer to the tolerance, in fewer or as many iterations."""
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    P = Particles([[0.3, 0.4], [0.3 + 2.4 * R, 0.43], [0.6, 0.08]], [0.5, 2.0, 1.0], 0.5, R)
    Q = Particles(P.x + 0.002, P.theta + 0.01, 0.5, R)
    cold = MultipoleMethod(box, tol=1e-8)
    warm = MultipoleMethod(box, tol=1e-8, warm_start=True)
    a = cold.solve(Q)
    warm.solve(P)
    b = warm.solve(Q)
    assert b.iterations <= a.iterations and np.abs(a.v - b.v).max() < 1e-8 * 0.25


def test_biperiodic_field_is_periodic_and_meets_the_disks():
    """velocity_at in the biperiodic box: the same on y = 0 and y = H and on x = 0 and x = L (the
    closing shear and the images), and on a circle the rigid motion plus the slip."""
    box = Box(1.0, 1.0, (True, True))
    P = Particles([[0.3, 0.06], [0.3 + 2.4 * R, 0.1], [0.75, 0.6]], [0.5, 2.0, 4.0], 0.5, R, beta=[1.0, 0.0, -1.0])
    sol = MultipoleMethod(box, p=16, tol=1e-12).solve(P)
    s = np.linspace(0.05, 0.95, 7)
    bottom, top = sol.velocity_at(np.stack([s, 0 * s], 1)), sol.velocity_at(np.stack([s, 0 * s + 1 - 1e-15], 1))
    left, right = sol.velocity_at(np.stack([0 * s, s], 1)), sol.velocity_at(np.stack([0 * s + 1 - 1e-15, s], 1))
    assert np.abs(bottom - top).max() < 1e-12 and np.abs(left - right).max() < 1e-12
    phi = np.array([0.3, 2.5, 4.4])
    r = R * (1 + 1e-13)  # just outside: the fluid's side
    on = sol.velocity_at(np.stack([0.75 + r * np.cos(phi), 0.6 + r * np.sin(phi)], 1))
    rigid = sol.v[2] + sol.omega[2] * R * np.stack([-np.sin(phi), np.cos(phi)], 1)
    assert np.abs(on - rigid - slip(phi, 4.0, 0.5, -1.0)).max() < 1e-6


def test_the_terms_rule_holds_for_strong_pushers_at_a_small_gap():
    """At a gap of 0.08 R with beta = -10 the r* rule alone missed 1e-4 by 6x (research/multipole/
    beta_rule.txt); dividing the tolerance by (1 + |beta|)^1.5 meets it (v and R omega of alpha/2)."""
    R = 0.05
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    g = 0.08
    x = np.array([[0.5, 0.5], [0.5 + (2 + g) * R * np.cos(0.6), 0.5 + (2 + g) * R * np.sin(0.6)], [0.3, R * (1 + g)]])
    P = Particles(x, [0.3, 2.0, 0.0], 1.0, R, beta=-10.0)
    s = MultipoleMethod(box, tol=1e-4).solve(P)
    ref = MultipoleMethod(box, tol=1e-4, p=s.p + 10)
    ref.gmres_tol = 1e-13
    r = ref.solve(P)
    assert np.abs(s.v - r.v).max() / 0.5 < 1e-4 and R * np.abs(s.omega - r.omega).max() / 0.5 < 1e-4


@pytest.mark.parametrize("L", [None, 1.0])
def test_the_translation_kernel_at_the_largest_orders(L):
    """``translate._translate`` against the binomial sums written out, at p = 96 (orders to
    2p + 2 = 194, past 171! where unscaled factorials overflow), free space and x-periodic."""
    from squirm.multipole.translate import _translate, all_pairs, binomials

    rng = np.random.default_rng(3)
    R, p = 0.05, 96
    z = np.array([0.3 + 0.4j, 0.42 + 0.41j, 0.6 + 0.7j])
    pt = all_pairs(z, R, p, 1e-16, L)
    n = len(z)
    A = np.zeros((n, p + 1), complex)
    A[:, 1:] = (rng.standard_normal((n, p)) + 1j * rng.standard_normal((n, p))) * 0.5 ** np.arange(1, p + 1)
    hb = np.zeros((n, p + 3), complex)
    hb[:, 1:] = (rng.standard_normal((n, p + 2)) + 1j * rng.standard_normal((n, p + 2))) * 0.5 ** np.arange(1, p + 3)
    hs = np.zeros_like(hb)
    hs[:, 2:] = rng.standard_normal((n, p + 1)) * 0.5 ** np.arange(2, p + 3)
    mf, mh = p + 3, p + 1
    al, ga = np.zeros((n, mf), complex), np.zeros((n, mh), complex)
    _translate(pt.targets, pt.sources, pt.coef, pt.smax, pt.offsets, pt.S, pt.C, A, hb, hs, mf, mh, al, ga)
    C = binomials(2 * p + 4)
    ra, rg = np.zeros_like(al), np.zeros_like(ga)
    for i in range(len(pt.targets)):
        j, k, o, sm, c = pt.targets[i], pt.sources[i], pt.offsets[i], pt.smax[i], pt.coef[i]
        S = pt.S[o: o + sm]
        h = hb[k] + c * hs[k]
        for m in range(min(mf, sm)):
            nA = np.arange(1, min(p + 1, sm - m + 1))
            ra[j, m] += (-1) ** m * (C[nA + m - 1, m] * S[nA + m - 1] * A[k, nA]).sum()
        for m in range(min(mh, sm)):
            nH = np.arange(1, min(p + 3, sm - m + 1))
            rg[j, m] += (-1) ** m * (C[nH + m - 1, m] * S[nH + m - 1] * h[nH]).sum()
    assert np.all(np.isfinite(al)) and np.all(np.isfinite(ga))
    assert np.abs(al - ra).max() <= 1e-12 * np.abs(ra).max()
    assert np.abs(ga - rg).max() <= 1e-12 * np.abs(rg).max()
