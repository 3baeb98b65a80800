"""Contacts (paper eq. 22 with the h margin), placement and the many-particle scenes."""

import numpy as np
import pytest

from squirm.cli import main
from squirm.contact import Contacts, kkt_residuals, near_gaps, project_newton, project_osqp, project_uzawa
from squirm.geometry import Box, Particles
from squirm.io import read
from squirm.placement import PlacementError, check_configuration, random_placement, read_init
from squirm.stepper import min_gap


def hex_packing(box: Box, R: float, fraction: float, rng):
    """A jittered triangular lattice at about ``fraction`` with every gap positive."""
    a = np.sqrt(2 * np.pi * R**2 / (np.sqrt(3) * fraction))  # lattice spacing
    nx, ny = int(np.ceil(box.Lx / a)), int(np.ceil(box.Ly / (a * np.sqrt(3) / 2)))
    ny += ny % 2
    ax, ay = box.Lx / nx, box.Ly / ny
    x = np.array([[(i + 0.5 * (j % 2)) * ax, (j + 0.5) * ay] for j in range(ny) for i in range(nx)])
    return x + 0.01 * (min(ax, ay) - 2 * R) * rng.standard_normal(x.shape)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_osqp_and_uzawa_agree_on_dense_random_configurations(seed):
    rng = np.random.default_rng(seed)
    box, R, h = Box(), 0.02, 0.004
    x = random_placement(box, 300, R, h, rng)  # ~38 %
    v = rng.standard_normal(x.shape)
    g = near_gaps(box, x, R, v, 0.01, h)
    V1, _, _ = project_osqp(v.ravel(), g)
    V2, _, _ = project_uzawa(v.ravel(), g)
    assert len(g.b) > 100 and np.sum(g.G @ v.ravel() < g.b) > 20  # many constraints, many violated a priori
    assert np.abs(V1 - V2).max() / np.abs(V2).max() < 1e-6


@pytest.mark.parametrize("box", [Box(), Box(1.0, 1.0, (True, False)), Box(1.0, 1.0, (False, False))])
def test_no_gap_below_h_after_any_step_of_a_45_percent_packing(box):
    rng = np.random.default_rng(3)
    R, h, dt = 0.02, 0.004, 0.01
    x = hex_packing(box, R, 0.45, rng)
    if not box.periodic[1]:  # keep the wall gaps >= h: squeeze the lattice vertically
        x[:, 1] = R + h + (box.Ly - 2 * (R + h)) * (x[:, 1] - x[:, 1].min()) / np.ptp(x[:, 1])
    if not box.periodic[0]:
        x[:, 0] = R + h + (box.Lx - 2 * (R + h)) * (x[:, 0] - x[:, 0].min()) / np.ptp(x[:, 0])
    x, _ = box.wrap(x)
    P = Particles(x, 0.0, 1.0, R)
    check_configuration(box, P.x, R, 0.0)
    assert len(x) * np.pi * R**2 > 0.44
    proj = Contacts(h=h)
    start = min(min_gap(box, P), h)
    for _ in range(15):
        v = 2.0 * rng.standard_normal(P.x.shape)  # a step moves a particle by ~ 5 h a priori
        V = proj(box, P, v, dt)
        xn, _ = box.wrap(P.x + dt * V)
        P = Particles(xn, 0.0, 1.0, R)
        assert min_gap(box, P) >= min(start, h) - 1e-9
    assert proj.calls == 15


def test_qp_is_skipped_when_nothing_is_near():
    box = Box()
    P = Particles([[0.2, 0.2], [0.7, 0.7]], 0.0, 1.0, 0.05)
    proj = Contacts(h=0.01)
    v = proj(box, P, np.array([[0.1, 0.0], [0.0, 0.1]]), 0.01)
    assert proj.skipped == 1 and proj.calls == 0 and np.array_equal(v, [[0.1, 0.0], [0.0, 0.1]])


def test_wall_gap_is_kept():
    box = Box(1.0, 1.0, (True, False))
    P = Particles([[0.5, 0.06]], 0.0, 1.0, 0.05)
    proj = Contacts(h=0.005)
    V = proj(box, P, np.array([[0.3, -1.0]]), 0.01)
    assert abs(P.x[0, 1] + 0.01 * V[0, 1] - 0.05 - 0.005) < 1e-10 and abs(V[0, 0] - 0.3) < 1e-10


def test_random_placement_is_reproducible_and_respects_h():
    box = Box(1.0, 1.0, (True, False))
    a = random_placement(box, 100, 0.02, 0.005, np.random.default_rng(7))
    b = random_placement(box, 100, 0.02, 0.005, np.random.default_rng(7))
    assert np.array_equal(a, b)
    check_configuration(box, a, 0.02, 0.005)
    with pytest.raises(PlacementError, match="placed only"):
        random_placement(Box(), 2000, 0.02, 0.005, np.random.default_rng(0), attempts_per_particle=200)


def test_init_file_errors(tmp_path):
    f = tmp_path / "init.csv"
    f.write_text("# x,y,theta\n0.2,0.2,0\n0.5,0.5,1.0\n")
    x, th = read_init(f)
    assert x.shape == (2, 2) and th[1] == 1.0
    f.write_text("0.2,0.2,0\n0.5,oops,1\n")
    with pytest.raises(PlacementError, match=":2:"):
        read_init(f)
    with pytest.raises(PlacementError, match="does not exist"):
        read_init(tmp_path / "nope.csv")
    with pytest.raises(PlacementError, match="particles 0 and 1 overlap"):
        check_configuration(Box(), np.array([[0.5, 0.5], [0.55, 0.5]]), 0.05, 0.01)
    with pytest.raises(PlacementError, match="particles 0 and 1 overlap"):  # across the periodic side
        check_configuration(Box(), np.array([[0.01, 0.5], [0.98, 0.5]]), 0.05, 0.01)
    with pytest.raises(PlacementError, match="outside"):
        check_configuration(Box(), np.array([[1.5, 0.5]]), 0.05, 0.01)


@pytest.mark.parametrize("args, option", [
    (["suspension", "--n", "0"], "--n"),
    (["suspension", "--fraction", "0.85"], "--fraction"),  # 0.92 with the margin: above close packing
    (["pair", "--distance", "2.05"], "--distance"),  # gap 0.0025 < the margin 0.00404
    (["wall", "--distance", "1.05"], "--distance"),
    (["suspension", "--init", "/nonexistent.csv"], "--init"),
])
def test_scene_bad_input(tmp_path, capsys, args, option):
    rc = main(["run", *args, "--grid", "50", "--radius", "0.05", "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and option in err[-1] and len([e for e in err if e.startswith("squirm: error")]) == 1


def test_pair_turns_outwards_and_gap_never_decreases(tmp_path):
    out = tmp_path / "pair.h5"
    assert main(["run", "pair", "--grid", "40", "--radius", "0.1", "--distance", "2.5", "--steps", "4",
                 "--dt", "0.02", "--quiet", "--out", str(out)]) == 0
    d = read(out)
    th = d["orientation"]["value"]
    assert np.all(np.diff(th[:, 0]) < 0) and np.all(np.diff(th[:, 1]) > 0)  # lower turns down, upper up
    x = d["position"]["value"]
    gap = np.abs(x[:, 1, 1] - x[:, 0, 1])
    assert np.all(np.diff(gap) >= -1e-12)
    assert "active_contacts" in d["observables"]


def test_wall_squirmer_turns_away_and_leaves(tmp_path):
    out = tmp_path / "wall.h5"
    assert main(["run", "wall", "--grid", "80", "--radius", "0.1", "--distance", "1.8", "--steps", "4",
                 "--dt", "0.02", "--quiet", "--out", str(out)]) == 0
    d = read(out)
    assert np.all(np.diff(d["orientation"]["value"][:, 0]) > 0)
    y = d["position"]["value"][:, 0, 1]
    # parallel to the wall at t = 0 the normal velocity is -5.4e-6 at grid 80 and -3.9e-6 at
    # grid 120 (towards the wall): the first step may approach by ~1e-7; then it turns away
    assert np.all(np.diff(y) >= -1e-5 * 0.1) and np.all(np.diff(y)[1:] > 0) and y[-1] > y[0]


def test_suspension_runs_with_contacts(tmp_path):
    out = tmp_path / "s.h5"
    assert main(["run", "suspension", "--grid", "48", "--radius", "0.05", "--n", "30", "--steps", "2",
                 "--dt", "0.02", "--quiet", "--seed", "3", "--out", str(out)]) == 0
    d = read(out)
    assert d["position"]["value"].shape == (3, 30, 2)
    assert np.all(d["observables"]["min_gap"]["value"] >= d["parameters"]["margin"] - 1e-9)


@pytest.mark.parametrize("margin", [0.012, 0.002])
def test_margin_is_honoured_by_placement_and_contacts(tmp_path, margin):
    """--margin is the smallest gap of placement and of every step, whatever the grid (0.002 is a
    tenth of a cell at grid 48: gaps under a cell, two circles cutting one element); the
    margin binds (active contacts), and it is recorded."""
    out = tmp_path / "m.h5"
    assert main(["run", "suspension", "--grid", "48", "--radius", "0.05", "--fraction", "0.4", "--steps", "3",
                 "--dt", "0.05", "--quiet", "--seed", "2", "--margin", str(margin), "--out", str(out)]) == 0
    d = read(out)
    assert d["parameters"]["margin"] == margin
    box = Box(1.0, 1.0, (True, True))
    x = d["position"]["value"]
    gaps = [min_gap(box, Particles(x[k], 0.0, 1.0, 0.05)) for k in range(len(x))]
    assert min(gaps) >= margin - 1e-9
    assert np.all(d["observables"]["min_gap"]["value"] >= margin - 1e-9)
    assert d["observables"]["active_contacts"]["value"].sum() > 0
    assert min(gaps[1:]) < margin * 1.05  # some gap sits at the margin: the constraint is the margin, not h


def _stalling_instance():
    """A contact QP of the 30 % rheometer (seed 3, active, step 429 of a default campaign) with
    the previous step's multipliers as warm start: from it, OSQP's polish fails at 1e-9 and the
    1e-13 pass stalls (the campaign stopped on it); from a cold start both polish."""
    from pathlib import Path

    d = np.load(Path(__file__).parent / "reference" / "contact_qp_warm_stall.npz")
    box = Box(1.0, 1.0, (True, False), (-0.5, 0.5))
    gaps = near_gaps(box, d["x"], float(d["R"]), d["v"], float(d["dt"]), float(d["h"]))
    warm = {("p", int(i), int(j)): float(lam) for (i, j), lam in zip(d["warm_pairs"], d["warm_pairs_lam"])}
    warm |= {("w", int(a), int(s), int(i)): float(lam) for (a, s, i), lam in zip(d["warm_walls"], d["warm_walls_lam"])}
    return d["v"].ravel(), gaps, warm


def test_a_warm_start_that_stalls_osqp_falls_back_to_a_cold_start():
    Vs, gaps, warm = _stalling_instance()
    assert len(gaps.b) > 1000 and np.sum(gaps.G @ Vs < gaps.b) > 200
    assert sum(k in warm for k in gaps.keys) > 200  # the warm start names most of today's contacts
    V, lam, _ = project_osqp(Vs, gaps, warm)
    Vc, lamc, _ = project_osqp(Vs, gaps)
    scale = 1.0 + np.abs(gaps.b).max()
    # the KKT conditions of the projection, to round-off (measured 8e-17, 3e-16, 4e-17): feasible,
    # V = V* + G^T lam with lam >= 0, complementary; and the same projection as from a cold start
    # (it is unique; measured identical)
    assert (gaps.b - gaps.G @ V).max() <= 1e-12 * scale
    assert np.abs(V - Vs - gaps.G.T @ lam).max() <= 1e-12 * np.abs(Vs).max()
    assert np.abs(lam * (gaps.G @ V - gaps.b)).max() <= 1e-12 * scale * max(1.0, lam.max())
    assert np.abs(V - Vc).max() <= 1e-12 * np.abs(Vs).max()


_SIGINTS_DURING_OSQP = """
import signal
import numpy as np
from test_contact import _stalling_instance
from squirm.contact import project_osqp
Vs, gaps, _ = _stalling_instance()
first = project_osqp(Vs, gaps)
seen = 0
def handler(s, f):
    global seen
    seen += 1
    print("seen", seen, flush=True)
signal.signal(signal.SIGINT, handler)
print("ready", flush=True)
while True:
    V, lam, its = project_osqp(Vs, gaps)
    assert np.array_equal(V, first[0]) and np.array_equal(lam, first[1]) and its == first[2]
"""


def test_a_sigint_during_the_contact_qp_reaches_the_handler_and_leaves_the_projection():
    """OSQP catches SIGINT while it iterates and returns "interrupted".  Each of 40 SIGINTs at a
    loop of projections must reach the process's handler (acknowledged before the next is
    sent), and every projection equal the uninterrupted one bit for bit (iterations included).
    Most of the loop's time is in OSQP's iterations, so most signals land there: in the process
    alone the first such SIGINT was lost; handing on only those that stopped OSQP
    ("interrupted") still lost one after its last check in 7 of 10 loops beside a busy core."""
    import os
    import queue
    import signal
    import subprocess
    import sys
    import threading
    import time
    from pathlib import Path

    path = os.pathsep.join(p for p in (str(Path(__file__).parent), os.environ.get("PYTHONPATH")) if p)
    proc = subprocess.Popen([sys.executable, "-c", _SIGINTS_DURING_OSQP], env=dict(os.environ, PYTHONPATH=path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x.strip()) for x in proc.stdout], daemon=True).start()

    def next_seen():  # OSQP prints "Solver interrupted" (C stdout) besides
        while (line := lines.get(timeout=10.0)) is not None and not line.startswith("seen"):
            pass
        return line

    try:
        assert lines.get(timeout=60) == "ready"
        rng = np.random.default_rng()
        for k in range(1, 41):
            time.sleep(float(rng.uniform(0, 0.02)))
            proc.send_signal(signal.SIGINT)
            try:
                assert next_seen() == f"seen {k}"
            except queue.Empty:
                pytest.fail(f"SIGINT {k} never reached the handler")
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=30)
    assert "Traceback" not in err, err


def _dense_qp(seed, fraction, box, dt):
    """A shaken triangular lattice at ``fraction`` (gaps >= h, many at h) with random speeds of
    size 1: at ``dt`` a step moves a disk by ``dt``, against ``h = 0.004`` and ``R = 0.02``."""
    from squirm.placement import lattice_placement

    rng = np.random.default_rng(seed)
    R, h = 0.02, 0.004
    n = int(round(fraction * box.area / (np.pi * R**2)))
    x = lattice_placement(box, n, R, h, rng, sweeps=3)
    v = rng.standard_normal(x.shape)
    return v.ravel(), near_gaps(box, x, R, v, dt, h)


@pytest.mark.parametrize("seed, fraction, box, dt", [
    (0, 0.6, Box(), 0.01), (1, 0.6, Box(), 0.1), (2, 0.45, Box(1.0, 1.0, (True, False)), 0.05),
    (3, 0.5, Box(1.0, 1.0, (False, False)), 0.02)])
def test_newton_projection_meets_its_kkt_conditions_on_dense_configurations(seed, fraction, box, dt):
    """The KKT conditions of eq. (22)'s projection at the Newton method's (V, lam), each a residual
    of ``kkt_residuals``: primal, dual and complementarity <= 1e-13 (its stopping tolerance; a
    constraint violated by 1e-13 of the speed scale moves a gap by 1e-13 dt), stationarity
    <= 16 eps rho (1 + max|b|) = 3.6e-11 (1 + max|b|), the round-off of the penalty term at
    rho = 1e4; and the constraints are many and many are violated a priori."""
    Vs, gaps = _dense_qp(seed, fraction, box, dt)
    assert len(gaps.b) > 500 and np.sum(gaps.G @ Vs < gaps.b) > 100
    V, lam, its = project_newton(Vs, gaps)
    assert V is not None and its > 0
    k = kkt_residuals(Vs, gaps, V, lam)
    assert max(k["primal"], k["dual"], k["complementarity"]) <= 1e-13
    assert k["stationarity"] <= 16 * np.finfo(float).eps * 1e4 * (1 + np.abs(gaps.b).max())


@pytest.mark.parametrize("seed, dt", [(0, 0.01), (1, 0.02)])
def test_newton_and_osqp_give_the_same_projection(seed, dt):
    """The projection is unique (strictly convex): the Newton method's V equals OSQP's (polished to
    round-off) to 1e-10 of the largest speed (measured 1e-12 to 1e-15 on these and on the
    benchmark's QPs; a projection to 1e-13 KKT residuals differs from the exact one by about
    the residual times the conditioning of G_A G_A^T on its range)."""
    Vs, gaps = _dense_qp(seed, 0.6, Box(), dt)
    V, _, _ = project_newton(Vs, gaps)
    Vo, _, _ = project_osqp(Vs, gaps)
    assert np.abs(V - Vo).max() <= 1e-10 * np.abs(Vo).max()


def test_the_newton_projection_depends_on_the_step_alone():
    """Bit for bit: the Newton projection carries no state between steps, so a projection after
    other steps (a run) equals the same projection done first (a resumed run)."""
    from squirm.placement import lattice_placement

    box, R, h = Box(), 0.02, 0.004
    x = lattice_placement(box, int(round(0.6 / (np.pi * R**2))), R, h, np.random.default_rng(4), sweeps=3)
    P = Particles(x, 0.0, 1.0, R)
    v = np.random.default_rng(4).standard_normal(x.shape)
    first = Contacts(h=h)
    V = first(box, P, v, 0.01)
    used = Contacts(h=h)
    for k in range(3):
        used(box, P, np.random.default_rng(10 + k).standard_normal(x.shape), 0.01)
    assert first.active > 100 and np.array_equal(used(box, P, v, 0.01), V)


def test_a_disk_at_the_margin_from_both_walls_of_a_narrow_channel_slides_along_it():
    """A channel 2 (R + h) wide: the two wall constraints are ``v_y >= 0`` and ``-v_y >= 0`` with
    linearly dependent rows (``G_A G_A^T`` singular); the projection is ``(v_x, 0)``, to
    round-off (the Newton matrix ``I + rho G_A^T G_A`` is positive definite all the same)."""
    R, h = 0.05, 0.004
    box = Box(1.0, 2 * (R + h), (True, False))
    P = Particles([[0.5, R + h]], 0.0, 1.0, R)
    proj = Contacts(h=h)
    V = proj(box, P, np.array([[0.3, -1.0]]), 0.01)
    assert proj.fallbacks == 0 and abs(V[0, 0] - 0.3) <= 1e-15 and abs(V[0, 1]) <= 1e-12


def test_a_chain_of_contacts_across_the_periodic_box_moves_as_one():
    """20 disks in a row along x at gaps exactly h, closing through the periodic side: the
    constraints ``v_{i+1,x} - v_{i,x} >= 0`` around the ring force every x speed to be equal,
    so the projection of random speeds gives each disk the mean x speed (the ring's momentum is
    kept) and leaves the y speeds (normal to every contact) as they were, to 1e-12 of the speeds
    (the gaps are h up to the round-off of the positions, 1e-16 / dt)."""
    n, h = 20, 0.004
    R = (1.0 / n - h) / 2
    box = Box()
    P = Particles(np.stack([(np.arange(n) + 0.5) / n, np.full(n, 0.5)], 1), 0.0, 1.0, R)
    v = np.random.default_rng(5).standard_normal((n, 2))
    V = Contacts(h=h)(box, P, v, 0.01)
    assert np.abs(V[:, 0] - v[:, 0].mean()).max() <= 1e-12 and np.abs(V[:, 1] - v[:, 1]).max() <= 1e-12


def _stored_qp(name: str):
    """The projection QP stored in ``tests/reference/name`` (positions, radius, velocities, dt, h)
    solved by Newton: its gaps, the unprojected and projected velocities, the multipliers and
    the KKT residuals."""
    from pathlib import Path

    d = np.load(Path(__file__).parent / "reference" / name)
    gaps = near_gaps(Box(), d["x"], float(d["R"]), d["v"], float(d["dt"]), float(d["h"]))
    Vs = d["v"].ravel()
    V, lam, _ = project_newton(Vs, gaps)
    assert V is not None
    return gaps, Vs, V, lam, kkt_residuals(Vs, gaps, V, lam)


def test_the_newton_projection_ends_on_a_jammed_2000_disk_packing():
    """Step 3 of ``benchmarks/contacts.py``'s 2,000 disks at 60 % (compression placement, seed 0):
    3,124 active gaps on 4,000 unknowns, and a nearly self-balanced loop of contacts on which the
    multiplier updates at rho = 1e4 shrank by less than 1e-3 per iteration, so the method of
    multipliers alone did not end in 50 outer iterations (primal residual stuck at 1.7e-10).
    With the updates extrapolated it ends, to the KKT tolerances of
    ``test_newton_projection_meets_its_kkt_conditions_on_dense_configurations``, and equals
    OSQP's polished projection (measured 2.7e-14 of the largest speed; 1e-10 as there)."""
    gaps, Vs, V, lam, k = _stored_qp("contact_qp_jammed_2000.npz")
    assert int((lam > 0).sum()) > 3000
    assert max(k["primal"], k["dual"], k["complementarity"]) <= 1e-13
    assert k["stationarity"] <= 16 * np.finfo(float).eps * 1e4 * (1 + np.abs(gaps.b).max())
    Vo, _, _ = project_osqp(Vs, gaps)
    assert np.abs(V - Vo).max() <= 1e-10 * np.abs(Vo).max()


@pytest.mark.parametrize("seed", range(5))
def test_the_line_search_finds_the_root_of_the_directional_derivative(seed):
    """``_line_search`` returns the root of the increasing piecewise linear
    ``psi(t) = Vd + t dd - sum_k q_k max(0, r_k - t q_k) / rho``: psi there is 0 to round-off
    (1e-12 of its scale), checked against psi evaluated directly, with every kind of term
    (switching off, switching on, always on, never on)."""
    from squirm.contact import _line_search

    rng = np.random.default_rng(seed)
    m, rho = 200, 10.0 ** rng.uniform(0, 4)
    r, q = rng.standard_normal(m), rng.standard_normal(m)
    dd = rng.uniform(0.1, 2.0)

    def psi(t, Vd):
        return Vd + t * dd - q @ np.maximum(0.0, r - t * q) / rho

    Vd = -abs(rng.standard_normal()) - psi(0.0, 0.0) * (psi(0.0, 0.0) > 0)  # psi(0) < 0: a descent direction
    assert psi(0.0, Vd) < 0
    t = _line_search(Vd, dd, r, q, rho)
    scale = abs(Vd) + dd * t + np.abs(q) @ (np.abs(r) + t * np.abs(q)) / rho
    assert t > 0 and abs(psi(t, Vd)) <= 1e-12 * scale


@pytest.mark.parametrize("ties", [False, True])
def test_the_line_search_passes_many_breakpoints_in_order(ties):
    """The root far out along the direction (``Vd`` large and negative, so ``psi`` climbs through
    hundreds of breakpoints before it reaches 0; with ``ties``, the breakpoints in groups of equal
    values): ``_line_search`` takes them from its heap in increasing order, so its root is the one
    found by sorting all of them (a direct evaluation of each piece), to round-off, and psi is 0
    there."""
    from squirm.contact import _line_search

    rng = np.random.default_rng(3)
    m, rho, dd = 2000, 30.0, 0.5
    r, q = rng.uniform(0.1, 1.0, m), rng.uniform(0.1, 1.0, m)  # all switch off at t_k = r_k / q_k
    if ties:
        q = r / np.repeat(rng.uniform(0.1, 10.0, m // 8), 8)
    t_k = np.sort(r / q)

    def psi(t, Vd):
        return Vd + t * dd - q @ np.maximum(0.0, r - t * q) / rho

    Vd = -psi(t_k[m // 2], 0.0) + 1e-3  # the root just before the median breakpoint
    t = _line_search(Vd, dd, r, q, rho)
    passed = int(np.sum(t_k < t))
    assert 0.4 * m < passed < 0.6 * m
    k = np.searchsorted(t_k, t)  # the piece [t_k[k-1], t_k[k]] of the root, its line through both ends
    lo, hi = t_k[k - 1], t_k[k]
    t_ref = lo - psi(lo, Vd) * (hi - lo) / (psi(hi, Vd) - psi(lo, Vd))
    scale = abs(Vd) + dd * t + np.abs(q) @ (np.abs(r) + t * np.abs(q)) / rho
    assert abs(t - t_ref) <= 1e-12 * t_ref and abs(psi(t, Vd)) <= 1e-12 * scale


@pytest.mark.parametrize("solver, project",
                         [("uzawa", project_uzawa), ("osqp", project_osqp), ("newton", project_newton)])
def test_each_contact_solver_is_the_one_that_runs(solver, project):
    """``Contacts(solver=...)`` projects by that solver: its V and iteration count are the
    solver's own on the same QP, bit for bit (``--contact uzawa`` once ran OSQP)."""
    box, R, h = Box(), 0.02, 0.004
    from squirm.placement import lattice_placement

    rng = np.random.default_rng(5)
    x = lattice_placement(box, int(round(0.45 * box.area / (np.pi * R**2))), R, h, rng, sweeps=3)
    v = rng.standard_normal(x.shape)
    proj = Contacts(h=h, solver=solver)
    V = proj(box, Particles(x, 0.0, 1.0, R), v, 0.01)
    gaps = near_gaps(box, x, R, v, 0.01, h)
    V1, _, it = project(v.ravel(), gaps)
    assert proj.calls == 1 and proj.iterations == it and np.array_equal(V, V1.reshape(-1, 2))


@pytest.mark.parametrize("fraction", [0.6, 0.7])
def test_placement_beyond_random_addition_is_reproducible_from_its_seed(fraction):
    """53 / 62 disks of R = 0.06 (60 / 70 %), where random sequential addition stops at 45 %: the
    compression places them all, every gap at least the margin, the same centres from the
    same seed and others from another."""
    from squirm.placement import place

    box, R, h = Box(), 0.06, np.sqrt(2) / 350
    n = int(round(fraction / (np.pi * R**2)))
    with pytest.raises(PlacementError):
        random_placement(box, n, R, h, np.random.default_rng(0))
    x = place(box, n, R, h, np.random.default_rng(0))
    assert len(x) == n and min_gap(box, Particles(x, 0.0, 1.0, R)) >= h
    assert np.array_equal(x, place(box, n, R, h, np.random.default_rng(0)))
    assert not np.array_equal(x, place(box, n, R, h, np.random.default_rng(1)))


def test_the_newton_projection_ends_where_a_loop_of_contacts_stalls_it():
    """Step 4 of ``benchmarks/contacts.py --placement lattice``'s 300 disks at 60 % (a shaken
    triangular lattice), a nearly self-balanced loop of contacts: OSQP itself ends at primal
    7.8e-12 after 50,950 iterations.  The Newton method ends either at 1e-13 or by its stall rule
    (``stalled_tol``; the path depends on the round-off and the extrapolation: measured ends at
    8.1e-15, 6.5e-12, 7.1e-13 and 1.6e-16) instead of falling back to OSQP.  On such a loop V is
    known to the residual over the loop's small singular value only, so OSQP's V is held to 1e-9
    (measured 2.0e-10 from the 8.1e-15, 7.1e-13 and 1.6e-16 ends, 8.7e-12 from the 6.5e-12 one:
    OSQP's own V is the less accurate there)."""
    gaps, Vs, V, _, k = _stored_qp("contact_qp_lattice_300_stall.npz")
    assert max(k["primal"], k["dual"], k["complementarity"]) <= 1e-10
    assert k["stationarity"] <= 16 * np.finfo(float).eps * 1e4 * (1 + np.abs(gaps.b).max())
    Vo, _, _ = project_osqp(Vs, gaps)
    assert np.abs(V - Vo).max() <= 1e-9 * np.abs(Vo).max()


def test_the_newton_projection_ends_on_a_stalling_2000_disk_lattice():
    """Step 2 of the same benchmark's 2,000 disks: the augmented Lagrangian's primal residual
    stays at 1.5e-10 from the 6th outer iteration on (once the step fell back to OSQP: 23,925
    iterations, 19 s of CPU, to 3.7e-17).  The active-set step from its multipliers solves it
    exactly: every KKT residual at most 1.5e-16 (measured), V 7e-16 of the largest speed from
    OSQP's (stored in the file as ``V_osqp``, not solved again for its cost); held to the
    projection's tolerance 1e-13."""
    from pathlib import Path

    gaps, Vs, V, _, k = _stored_qp("contact_qp_lattice_2000_stall.npz")
    assert max(k.values()) <= 1e-13
    Vo = np.load(Path(__file__).parent / "reference" / "contact_qp_lattice_2000_stall.npz")["V_osqp"]
    assert np.abs(V - Vo).max() <= 1e-13 * np.abs(Vo).max()


def test_max_outer_ends_a_stalled_projection_within_stalled_tol():
    """The 300-disk lattice above, stopped by ``max_outer`` before the stall rule ends it: from the
    7th outer iteration the iterate is within ``stalled_tol`` = 1e-8 (1.7e-10 measured) and is
    returned, not left to OSQP; at 6 it is not yet, and the step is left."""
    gaps, Vs, _, _, _ = _stored_qp("contact_qp_lattice_300_stall.npz")
    V, lam, _ = project_newton(Vs, gaps, max_outer=7)
    k = kkt_residuals(Vs, gaps, V, lam)
    assert max(k["primal"], k["dual"], k["complementarity"]) <= 1e-8
    assert k["stationarity"] <= max(1e-8, 16 * np.finfo(float).eps * 1e4 * (1 + np.abs(gaps.b).max()))
    assert project_newton(Vs, gaps, max_outer=6)[0] is None


def test_the_newton_projection_ends_on_the_loops_of_a_10000_disk_packing():
    """Step 5 of 20 steps of ``benchmarks/contacts.py``'s swimmers on the shaken 10,000-disk lattice
    at 60 % (seed 0, ``--warmup 5``): 16,511 active gaps, some 20 nearly self-balanced loops of
    contacts drifting at once under the multiplier updates.  Extrapolated along the whole update,
    the jump stopped at the first multiplier of any loop to reach 0 and let one gap go per two
    outer iterations: 50 outer iterations passed at a primal residual of 1e-8, and the step fell
    back to OSQP, which ran for more than 15 minutes (13 of steps 5-19 did).  Each loop
    extrapolated on its own, the stall rule ends it well within those 50 (measured: at most 32
    outer iterations, 46 factorisations, every KKT residual at most 3.7e-12, against
    ``stalled_tol`` = 1e-8 here; OSQP is not run for its cost)."""
    from pathlib import Path

    d = np.load(Path(__file__).parent / "reference" / "contact_qp_lattice_10000_loops.npz")
    gaps = near_gaps(Box(), d["x"], float(d["R"]), d["v"], float(d["dt"]), float(d["h"]))
    Vs = d["v"].ravel()
    V, lam, _ = project_newton(Vs, gaps, max_outer=50)
    assert V is not None and int((lam > 0).sum()) > 16000
    k = kkt_residuals(Vs, gaps, V, lam)
    assert max(k["primal"], k["dual"], k["complementarity"]) <= 1e-8
    assert k["stationarity"] <= max(1e-8, 16 * np.finfo(float).eps * 1e4 * (1 + np.abs(gaps.b).max()))


def test_each_loop_of_contacts_is_extrapolated_on_its_own():
    """``_extrapolate`` on loops of gaps with no disk in common (triangles of disks, their rows
    interleaved, a wall row on one of them): one whose updates shrink by c = 1/2 (summed:
    ``lam + step``), two that drift (c = 1) until their first multiplier reaches 0 (at tau = 2
    and 6), one whose updates turned, one that drifts with no multiplier falling (unbounded), one
    that grows (c > 1) and one at c = 1 - 1e-6 with no multiplier falling (more than ``MAX_JUMP``
    updates): the first three jump in the same call, each to its own limit, the others stay.  A
    jump along the whole update stops at the first zero of any loop (tau = 2: one gap let go).  A
    falling multiplier below ``LOOP_FLOOR`` of the largest update belongs to no loop and stays;
    a loop whose ratio test gives tau = 0 (a multiplier at 0 and falling) is no jump."""
    import scipy.sparse as sp

    from squirm.contact import LOOP_FLOOR, _extrapolate

    tri = [(3 * t + i, 3 * t + j) for t in range(7) for i, j in ((0, 1), (1, 2), (0, 2))]
    perm = np.random.default_rng(0).permutation(len(tri) + 2)  # rows interleaved across loops
    rows, cols, vals = [], [], []
    for k, (i, j) in enumerate(tri):
        rows += [perm[k]] * 4
        cols += [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
        vals += [-1.0, 0.0, 1.0, 0.0]
    wall, lone = perm[len(tri)], perm[len(tri) + 1]
    rows += [wall, lone, lone]  # a wall row on disk 0 (loop 0), and a pair of two free disks
    cols += [1, 2 * 21, 2 * 22]
    vals += [1.0, -1.0, 1.0]
    G = sp.csr_matrix((vals, (rows, cols)), shape=(len(tri) + 2, 46))
    lam_t = np.array([1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 3.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
                      1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 5.0])
    step_t = np.array([0.4, 0.2, 0.2, -0.5, 0.1, -0.2, -0.5, 0.1, 0.1, 0.3, 0.3, 0.3, 0.2, 0.2, 0.2,
                       0.3, 0.2, 0.2, 0.2, 0.3, 0.1, 0.2, -0.5 * LOOP_FLOOR * 0.5])
    last_t = step_t.copy()
    last_t[[0, 1, 2, 21]] *= 2.0             # loop 0 and its wall row: c = 1/2, tau = 1
    last_t[9:12] = [0.3, -0.3, 0.3]          # loop 3 turned: cosine 1/3
    last_t[15:18] *= 0.5                     # loop 5 grows: c = 2
    last_t[18:21] *= 1.0 + 1e-6              # loop 6: c = 1 - 1e-6, nothing falls
    lam, step, last = (np.empty_like(lam_t) for _ in range(3))
    for a, b in ((lam, lam_t), (step, step_t), (last, last_t)):
        a[perm] = b
    out_t = np.empty_like(lam_t)
    out, jumped = _extrapolate(lam, step, last, G)
    out_t[:] = out[perm]
    assert jumped
    assert np.array_equal(out_t[[0, 1, 2, 21]], lam_t[[0, 1, 2, 21]] + step_t[[0, 1, 2, 21]])
    assert np.array_equal(out_t[3:6], np.maximum(0.0, lam_t[3:6] + 2.0 * step_t[3:6])) and out_t[3] == 0.0
    assert np.array_equal(out_t[6:9], np.maximum(0.0, lam_t[6:9] + 6.0 * step_t[6:9])) and out_t[6] == 0.0
    assert np.array_equal(out_t[9:21], lam_t[9:21]) and out_t[22] == lam_t[22]
    assert np.min(lam_t[step_t < -1e-3] / -step_t[step_t < -1e-3]) == 2.0  # the whole update's jump
    turned = np.where(np.arange(len(step)) % 2 == 0, step, -step)
    out, jumped = _extrapolate(lam, step, turned, G)
    assert not jumped and np.array_equal(out, lam)
    at_zero = lam.copy()
    at_zero[perm[3]] = 0.0  # loop 1's falling multiplier already at 0: tau = 0
    only = np.zeros_like(step)
    only[perm[3:6]] = step_t[3:6]
    out, jumped = _extrapolate(at_zero, only, only, G)
    assert not jumped and np.array_equal(out, at_zero)


def _pair_rows(rng, n: int, m: int):
    """``m`` gap rows ``e . (v_j - v_i)`` of ``n`` disks with random pairs and unit vectors."""
    import scipy.sparse as sp

    i = rng.integers(0, n, m)
    j = (i + rng.integers(1, n, m)) % n
    a = rng.uniform(0, 2 * np.pi, m)
    e = np.stack([np.cos(a), np.sin(a)], 1)
    rows = np.repeat(np.arange(m), 4)
    cols = np.stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1], 1).ravel()
    vals = np.concatenate([-e, e], 1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, 2 * n))


def test_the_newton_matrix_and_its_factor_equal_the_dense_product():
    """``_Gram`` against ``I + rho G_A^T G_A`` formed densely: the upper triangle it factorises,
    and its solves, for a first active set, a subset of it (the pattern kept, rows weighted 0)
    and a set with rows outside (the pattern made again); exact up to round-off."""
    from squirm.contact import _Gram

    rng = np.random.default_rng(5)
    G = _pair_rows(rng, 40, 120)
    gram = _Gram(G)
    A1 = np.sort(rng.choice(120, 60, replace=False))
    for A, rho, rebuilt in ((A1, 3.0, True), (A1[::2], 300.0, False), (np.arange(0, 120, 3), 1e4, True)):
        S_before = None if gram.S is None else gram.S.copy()
        lu = gram.factor(A, 1.0, rho)
        H = np.eye(80) + rho * (G[A].T @ G[A]).toarray()
        assert np.abs(gram.U.toarray() - np.triu(H)).max() <= 1e-12 * rho
        r = rng.standard_normal(80)
        assert np.abs(H @ lu.solve(r) - r).max() <= 1e-9 * np.abs(r).max()
        assert rebuilt == (S_before is None or not np.array_equal(S_before, gram.S))


def test_the_woodbury_solve_equals_the_modified_matrix_solve():
    """``_Woodbury`` from the factorisation of ``I + rho G_A0^T G_A0`` solves with
    ``I + rho G_A^T G_A`` for sets ``A`` that add gaps, drop gaps and do both, at rho = 3 and 1e4:
    the residual against the matrix formed densely is round-off, held to 1e-10 of |r| (the plain
    factorisation's own is eps rho |G|^2 ~ 1e-11 at rho = 1e4; measured 3.2e-12 to 6.3e-12); more
    changed gaps than half the budget are declined and leave the solver as it was."""
    from squirm.contact import _Gram, _Woodbury

    rng = np.random.default_rng(7)
    G = _pair_rows(rng, 40, 120)
    GT = G.T.tocsr()
    A0 = np.sort(rng.choice(120, 60, replace=False))
    out = np.setdiff1d(np.arange(120), A0)
    for rho in (3.0, 1e4):
        gram = _Gram(G)
        in0 = np.zeros(120, bool)
        in0[A0] = True
        lu = _Woodbury(gram.factor(A0, 1.0, rho), 100.0, G, GT, in0, rho)
        for A in (A0, np.union1d(A0, out[:3]), A0[4:], np.union1d(A0[2:], out[5:7])):
            inA = np.zeros(120, bool)
            inA[A] = True
            assert lu.modify(inA)
            H = np.eye(80) + rho * (G[A].T @ G[A]).toarray()
            r = rng.standard_normal(80)
            assert np.abs(H @ lu.solve(r) - r).max() <= 1e-10 * np.abs(r).max()
        C_before = lu.C.copy()
        many = np.zeros(120, bool)
        many[out[:51]] = True
        many[A0] = True
        assert not lu.modify(many) and np.array_equal(lu.C, C_before)


def test_gauss_seidel_sweeps_keep_v_and_lower_the_dual():
    """Each projected Gauss-Seidel sweep minimises the dual ``1/2 |G^T lam|^2 - lam . (b - G V*)``
    exactly in one multiplier at a time: the multipliers stay >= 0, ``V = V* + G^T lam`` holds
    throughout, and the dual never rises from one sweep to the next.  Pair rows (in either column
    order) and wall rows mixed, on a subset of the rows in a shuffled order: the sweeps equal a
    plain sweep over the CSR rows written out here (the kernel sweeps pairs from compact copies)."""
    import scipy.sparse as sp

    from squirm.contact import _gauss_seidel

    rng = np.random.default_rng(6)
    walls = sp.csr_matrix((rng.choice([-1.0, 1.0], 40), (np.arange(40), rng.integers(0, 100, 40))),
                          shape=(40, 100))
    G = sp.vstack([_pair_rows(rng, 50, 200), walls]).tocsr()
    m = G.shape[0]
    Vs = rng.standard_normal(100)
    b = G @ Vs + rng.uniform(-1, 1, m)
    lam, V = np.zeros(m), Vs.copy()
    dual = []
    for _ in range(6):
        _gauss_seidel(G.indptr, G.indices, G.data, b, np.arange(m), V, lam, 1)
        assert lam.min() >= 0 and np.abs(V - Vs - G.T @ lam).max() <= 1e-12 * (1 + lam.max())
        dual.append(0.5 * np.sum((G.T @ lam) ** 2) - lam @ (b - G @ Vs))
    assert np.all(np.diff(dual) <= 1e-12 * abs(dual[0])) and dual[-1] < dual[0]
    rows = rng.permutation(m)[: m - 30]
    lam, V = np.zeros(m), Vs.copy()
    _gauss_seidel(G.indptr, G.indices, G.data, b, rows, V, lam, 3)
    lam_ref, V_ref = np.zeros(m), Vs.copy()
    for _ in range(3):
        for k in rows:
            g = G[k].toarray().ravel()
            new = max(0.0, lam_ref[k] + (b[k] - g @ V_ref) / (g @ g))
            V_ref += g * (new - lam_ref[k])
            lam_ref[k] = new
    assert np.abs(lam - lam_ref).max() <= 1e-12 * (1 + lam_ref.max()) and np.abs(V - V_ref).max() <= 1e-12


def test_near_gaps_assembles_the_rows_written_out():
    """``near_gaps``'s ``G``, ``b`` and ``D`` against the rows assembled here from its pairs and
    wall gaps (minimum image, ``-e`` and ``e`` in the columns of ``i`` and ``j``, ``+-1`` for a
    wall, ``b = (h - D) / dt``), in a periodic box, a channel and a walled box: equal to 1e-15."""
    import scipy.sparse as sp

    rng = np.random.default_rng(8)
    R, h, dt = 0.03, 0.004, 0.05
    for box in (Box(), Box(Lx=2.0, periodic=(True, False)), Box(periodic=(False, False))):
        x = rng.uniform(R, 1 - R, (60, 2)) * box.lengths
        v = rng.standard_normal((60, 2))
        g = near_gaps(box, x, R, v, dt, h)
        rows, cols, vals, D = [], [], [], []
        for k, (i, j) in enumerate(g.pairs):
            d = box.minimum_image(x[j] - x[i])
            e = d / np.linalg.norm(d)
            rows += [k] * 4
            cols += [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
            vals += [-e[0], -e[1], e[0], e[1]]
            D.append(np.linalg.norm(d) - 2 * R)
        for k, (axis, side, i) in enumerate(g.walls, start=len(g.pairs)):
            rows.append(k)
            cols.append(2 * i + axis)
            vals.append(1.0 if side == 0 else -1.0)
            D.append(x[i, axis] - R if side == 0 else box.lengths[axis] - x[i, axis] - R)
        assert len(g.pairs) > 50 and (box.periodic == (True, True) or len(g.walls) > 0)
        ref = sp.csr_matrix((vals, (rows, cols)), shape=g.G.shape)
        assert np.abs((g.G - ref).toarray()).max() <= 1e-15
        assert np.abs(g.D - np.array(D)).max() <= 1e-15 and np.abs(g.b - (h - np.array(D)) / dt).max() <= 1e-13


def _free_swimmers(seed: int, dt: float):
    """300 disks of R = 0.02 at 38 % (margin 0.004, random placement from ``seed``) swimming at
    speed 0.5 in random directions: their speeds and the gaps of a step ``dt``."""
    rng = np.random.default_rng(seed)
    box, R, h = Box(), 0.02, 0.004
    x = random_placement(box, 300, R, h, rng)
    th = rng.uniform(0, 2 * np.pi, 300)
    v = 0.5 * np.stack([np.cos(th), np.sin(th)], 1)
    return v, near_gaps(box, x, R, v, dt, h)


@pytest.mark.parametrize("dt", [0.02, 0.5])
def test_the_active_set_step_returns_a_kkt_point_or_nothing(dt):
    """``_active_set`` from ``lam = 0`` on 300 disks at 38 %: at dt 0.02 it ends (three steps were
    measured) with every KKT residual <= 1e-13 and OSQP's projection to 1e-10; at dt 0.5, far
    from the solution, what it returns, if anything, is a KKT point (it gave up when measured)."""
    from squirm.contact import _active_set

    v, g = _free_swimmers(7, dt)
    done, made = _active_set(v.ravel(), g.G.tocsr(), g.b, np.zeros(len(g.b)), 6, 1e-13)
    if dt == 0.02:
        V, lam = done
        assert max(kkt_residuals(v.ravel(), g, V, lam).values()) <= 1e-13
        Vo, _, _ = project_osqp(v.ravel(), g)
        assert np.abs(V - Vo).max() <= 1e-10 * np.abs(Vo).max()
    elif done is not None:
        assert max(kkt_residuals(v.ravel(), g, *done).values()) <= 1e-13


def test_the_active_set_step_on_a_working_set_is_checked_on_all_gaps():
    """``_active_set(..., whole=(G, b, W))`` on 300 disks at 38 %, dt 0.02: on a working set that
    holds every gap of the solution it returns the projection onto all the gaps, its multipliers
    on all of them (0 outside ``W``), equal to the one computed on all the gaps; on a working set
    without a gap the answer violates, it returns nothing, since its KKT residuals are those of
    all the gaps."""
    from squirm.contact import _active_set

    v, g = _free_swimmers(7, 0.02)
    G, b, Vs = g.G.tocsr(), g.b, v.ravel()
    (V, lam), _ = _active_set(Vs, G, b, np.zeros(len(b)), 6, 1e-13)
    W = np.flatnonzero((G @ Vs - b < 0.5 * np.abs(Vs).max()) | (lam > 0))
    assert len(W) < len(b) and np.all(np.isin(np.flatnonzero(lam > 0), W))
    done, _ = _active_set(Vs, G[W], b[W], np.zeros(len(W)), 6, 1e-13, whole=(G, b, W))
    Vw, lam_w = done
    assert len(lam_w) == len(b) and np.all(lam_w[np.setdiff1d(np.arange(len(b)), W)] == 0)
    assert max(kkt_residuals(Vs, g, Vw, lam_w).values()) <= 1e-13
    assert np.abs(Vw - V).max() <= 1e-12 * np.abs(V).max()
    k = np.flatnonzero(lam > 0)[0]  # an active gap left out of the working set
    Wk = np.setdiff1d(W, [k])
    (V_Wk, _), _ = _active_set(Vs, G[Wk], b[Wk], np.zeros(len(Wk)), 6, 1e-13)
    assert G[k] @ V_Wk - b[k] < -1e-3  # the working set's own answer violates gap k ...
    done, _ = _active_set(Vs, G[Wk], b[Wk], np.zeros(len(Wk)), 6, 1e-13, whole=(G, b, Wk))
    assert done is None  # ... and the check on all gaps refuses it


def test_the_newton_projection_ends_where_its_working_set_grows():
    """A narrow window (0.02 of max|V*|, no sweeps; 300 disks at 38 %, dt 0.1, seed 2): the first
    working set misses gaps the projection makes active, so the inner solve's check of all gaps
    brings ``W`` up to date (from 485 to 610 gaps in four steps when measured) and the outer iteration's KKT
    residuals, taken from ``W``'s, must still be those of all the gaps: every residual of the
    result over all gaps <= 1e-13 (stationarity within its round-off floor), and the projection
    that of the default window to 1e-12."""
    import squirm.contact as contact

    v, g = _free_swimmers(2, 0.1)
    sizes = []
    gram = contact._Gram

    class Spy(gram):
        def __init__(self, B):
            sizes.append(B.shape)
            super().__init__(B)

    contact._Gram = Spy
    try:
        V, lam, _ = project_newton(v.ravel(), g, window=0.02, sweeps=0)
    finally:
        contact._Gram = gram
    newton = [m for m, n in sizes if n == 600]  # the Newton matrices' G_W, |W| x 2N (the active-set B: 2N x |A|)
    assert len(set(newton)) >= 2 and newton[-1] > newton[0]  # W grew
    k = kkt_residuals(v.ravel(), g, V, lam)
    assert max(k["primal"], k["dual"], k["complementarity"]) <= 1e-13
    assert k["stationarity"] <= max(1e-13, 16 * np.finfo(float).eps * 1e4 * (1 + np.abs(g.b).max()))
    V0, _, _ = project_newton(v.ravel(), g)
    assert np.abs(V - V0).max() <= 1e-12 * np.abs(V0).max()


def test_the_active_set_step_does_not_return_an_infeasible_v_star():
    """Two gaps, ``V* = 0`` violating the first; from ``lam0 = (1, 1)`` the first step drops both
    multipliers (both come out negative) and adds no violated gap, so the next active set is
    empty: ``V*`` then is no answer, and the step must give up rather than return it."""
    import scipy.sparse as sp

    from squirm.contact import Gaps, _active_set

    G = sp.csr_matrix(np.array([[1.0, 0.0], [-0.9, 0.436]]))
    b = np.array([1.0, -2.0])
    done, _ = _active_set(np.zeros(2), G, b, np.array([1.0, 1.0]), 5, 1e-13)
    assert done is None or max(kkt_residuals(np.zeros(2), Gaps(G, b, np.empty(0)), *done).values()) <= 1e-13
    V, lam, _ = project_newton(np.zeros(2), Gaps(G, b, np.empty(0)), lam0=np.array([1.0, 1.0]))
    assert max(kkt_residuals(np.zeros(2), Gaps(G, b, np.empty(0)), V, lam).values()) <= 1e-12


def test_near_gaps_of_coincident_disks_gives_nan_rows_not_an_exception():
    """Two disks at one point (an overlap no placement makes, but an ``--init`` file or a blown-up
    step can): the compiled row kernel divides by the zero distance as NumPy does, giving ``nan``
    entries (which the stepper reports as a non-finite speed), and raises nothing."""
    x = np.array([[0.5, 0.5], [0.5, 0.5], [0.2, 0.2]])
    g = near_gaps(Box(), x, 0.05, np.ones((3, 2)), 0.01, 0.004)
    assert np.isnan(g.G[0].data).all() and len(g.G[0].data) == 4


def test_the_active_set_step_gives_up_where_a_loop_of_gaps_cannot_hold():
    """Two disks and the same gap twice (``G_A G_A^T`` singular, a loop of two rows).  With
    margins 1 and 2, ``G_A V = b_A`` has no solution: from ``lam0 = (1, 1)`` both rows are in
    ``A``, each refinement adds the same ``1/delta``-sized component along the loop, and the step
    gives up after its one factorisation.  (Here the steps after it would have ended it, dropping
    the negative multiplier, in two factorisations; on dense packings such steps mostly fail, and
    stopping at once saves 10-20 % of the factorisations: docs/methods.md#contacts.)  With equal
    margins the two rows hold together: the refinements converge and it ends at a KKT point."""
    import scipy.sparse as sp

    from squirm.contact import Gaps, _active_set

    G = sp.csr_matrix(np.array([[-1.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 1.0, 0.0]]))
    Vs = np.zeros(4)
    done, made = _active_set(Vs, G, np.array([1.0, 2.0]), np.array([1.0, 1.0]), 5, 1e-13)
    assert done is None and made == 1
    b = np.array([1.0, 1.0])
    done, made = _active_set(Vs, G, b, np.array([1.0, 1.0]), 5, 1e-13)
    assert done is not None and made == 1
    assert max(kkt_residuals(Vs, Gaps(G, b, np.empty(0)), *done).values()) <= 1e-13


def test_the_active_set_step_ends_on_a_ring_of_contacts_that_holds():
    """8 disks in a ring through the periodic side at gaps h, random speeds (seed 1), from
    ``lam0 = 1``: ``G_A G_A^T`` is singular (the ring's forces can all grow together) and the
    equations hold together up to the round-off of the gaps, so the refinements converge only to
    the round-off along the ring, about ``eps / delta`` (1e-5 here) of the multipliers a step:
    ``INCONSISTENT`` must stay above it.  The steps then end at a KKT point (three factorisations;
    at ``INCONSISTENT`` = 1e-6 the step gave up after the first)."""
    from squirm.contact import _active_set

    n, h, dt = 8, 0.004, 0.01
    R = (1.0 / n - h) / 2
    x = np.stack([(np.arange(n) + 0.5) / n, np.full(n, 0.5)], 1)
    v = np.random.default_rng(1).standard_normal((n, 2))
    gaps = near_gaps(Box(), x, R, v, dt, h)
    Vs = v.ravel()
    done, made = _active_set(Vs, gaps.G.tocsr(), gaps.b, np.ones(len(gaps.b)), 3, 1e-13)
    assert done is not None
    assert max(kkt_residuals(Vs, gaps, *done).values()) <= 1e-13


def test_the_newton_projection_runs_with_one_blas_thread():
    """Its dot products sum in one order at any thread count (``_one_blas_thread``): inside it,
    BLAS has one thread even where the caller set two."""
    from threadpoolctl import threadpool_info, threadpool_limits

    import squirm.contact as contact

    seen = []
    line_search = contact._line_search
    known = {p["filepath"] for p in contact._blas().info() if p["user_api"] == "blas"}
    assert known  # numpy's BLAS at least

    def spy(*args):  # the libraries the projection limits (those loaded before its first call)
        seen.append(max(p["num_threads"] for p in threadpool_info() if p["filepath"] in known))
        return line_search(*args)

    gaps, Vs, _, _, _ = _stored_qp("contact_qp_lattice_300_stall.npz")
    contact._line_search = spy
    try:
        with threadpool_limits(2, user_api="blas"):
            project_newton(Vs, gaps)
    finally:
        contact._line_search = line_search
    assert seen and max(seen) == 1
